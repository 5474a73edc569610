#!/usr/bin/python3
"""An OpenIGTLink client written from the protocol specification (openigtlink.org, "OpenIGTLink
protocol": the header, version 1 and 2, and the body layouts of TRANSFORM, POLYDATA, POINT,
STATUS and STRING), in plain Python with no OpenIGTLink library and none of pbn's code. It reads
what pbn-igtl sends (docs/slicer.md) and scripts/live_view.py draws with it; the tests use it as
the second, independent decoder of pbn-igtl's messages.

Header, 58 bytes, big-endian:
  VERSION uint16 | TYPE char[12] | DEVICE_NAME char[20] | TIMESTAMP uint64 (seconds in the high
  32 bits, the fraction of a second in units of 2^-32 s in the low 32) | BODY_SIZE uint64 |
  CRC uint64 (CRC-64, ECMA-182 polynomial, of the body alone)
Version 2 bodies start with an extended header (EXT_HEADER_SIZE uint16, METADATA_HEADER_SIZE
uint16, METADATA_SIZE uint32, MESSAGE_ID uint32) and end with the metadata; the content lies
between.

  igtl_client.py [--host H] [--port N] [--idle-s S] [--max-s S] [--dump FILE.jsonl]
                 [--send-target X Y Z]
prints a line per message (or writes each decoded message as a JSON line to FILE), until the
server has been quiet for S seconds. --send-target sends a TRANSFORM "pbn_target" at X Y Z
(RAS, mm) once the first "pbn_tip" has arrived. Exit 1 when a message failed its CRC or its
layout."""
import argparse
import json
import math
import select
import socket
import struct
import sys
import time

HEADER = struct.Struct(">H12s20sQQQ")
HEADER_SIZE = HEADER.size  # 58
EXT_HEADER = struct.Struct(">HHII")

# CRC-64 with the ECMA-182 polynomial, most significant bit first, initial value 0, no final XOR.
_POLY = 0x42F0E1EBA9EA3693
_MASK = (1 << 64) - 1


def _table():
    t = []
    for i in range(256):
        c = i << 56
        for _ in range(8):
            c = ((c << 1) ^ _POLY) if c & (1 << 63) else (c << 1)
        t.append(c & _MASK)
    return t


_TABLE = _table()


def crc64(data, crc=0):
    t = _TABLE
    for b in data:
        crc = t[((crc >> 56) ^ b) & 0xFF] ^ ((crc << 8) & _MASK)
    return crc


class ProtocolError(Exception):
    """A message whose CRC or layout is not the specification's."""


def _text(raw):
    return raw.split(b"\0", 1)[0].decode("ascii", "replace")


def timestamp_to_s(ts):
    return (ts >> 32) + (ts & 0xFFFFFFFF) / 2.0 ** 32


def s_to_timestamp(t):
    sec = int(math.floor(t))
    return (sec << 32) | min(0xFFFFFFFF, int(round((t - sec) * 2.0 ** 32)))


def decode_header(raw):
    version, mtype, device, ts, size, crc = HEADER.unpack(raw)
    return {"version": version, "type": _text(mtype), "device": _text(device), "timestamp": ts,
            "time_s": timestamp_to_s(ts), "body_size": size, "crc": crc}


def content(header, body):
    """The message's content: the body without a version-2 extended header and metadata."""
    if header["version"] < 2:
        return body
    if len(body) < EXT_HEADER.size:
        raise ProtocolError("a version-2 body shorter than its extended header")
    ext, meta_header, meta, _ = EXT_HEADER.unpack_from(body)
    end = len(body) - meta_header - meta
    if ext < EXT_HEADER.size or end < ext:
        raise ProtocolError("a version-2 extended header whose sizes exceed the body")
    return body[ext:end]


def _transform(c):
    if len(c) != 48:
        raise ProtocolError("TRANSFORM: %d bytes, the specification's 48 expected" % len(c))
    v = struct.unpack(">12f", c)
    # R11 R21 R31 R12 R22 R32 R13 R23 R33 TX TY TZ: the rotation's columns, then the translation.
    m = [[v[0], v[3], v[6], v[9]], [v[1], v[4], v[7], v[10]], [v[2], v[5], v[8], v[11]], [0.0, 0.0, 0.0, 1.0]]
    return {"matrix": m}


def _polydata(c):
    if len(c) < 40:
        raise ProtocolError("POLYDATA: %d bytes, shorter than its 40-byte header" % len(c))
    (npoints, nvert, svert, nlines, slines, npoly, spoly, nstrip, sstrip, nattr) = struct.unpack_from(">10I", c)
    off = 40
    if off + 12 * npoints > len(c):
        raise ProtocolError("POLYDATA: %d points do not fit in %d bytes" % (npoints, len(c)))
    flat = struct.unpack_from(">%df" % (3 * npoints), c, off)
    points = [flat[3 * i:3 * i + 3] for i in range(npoints)]
    off += 12 * npoints

    def cells(n, size, name):
        nonlocal off
        if off + size > len(c):
            raise ProtocolError("POLYDATA: the %s (%d bytes) exceed the body" % (name, size))
        out, end = [], off + size
        for _ in range(n):
            if off + 4 > end:
                raise ProtocolError("POLYDATA: the %s are shorter than their count says" % name)
            (k,) = struct.unpack_from(">I", c, off)
            if off + 4 + 4 * k > end:
                raise ProtocolError("POLYDATA: a cell of the %s runs past their size" % name)
            ids = struct.unpack_from(">%dI" % k, c, off + 4)
            if any(i >= npoints for i in ids):
                raise ProtocolError("POLYDATA: a cell of the %s names a point beyond %d" % (name, npoints))
            out.append(list(ids))
            off += 4 + 4 * k
        if off != end:
            raise ProtocolError("POLYDATA: the %s' size is not the sum of their cells" % name)
        return out

    vertices = cells(nvert, svert, "vertices")
    lines = cells(nlines, slines, "lines")
    cells(npoly, spoly, "polygons")
    cells(nstrip, sstrip, "triangle strips")
    return {"points": points, "vertices": vertices, "lines": lines, "attributes": nattr}


POINT_ELEMENT = struct.Struct(">64s32s4B3ff20s")  # 136 bytes


def _point(c):
    if len(c) % POINT_ELEMENT.size != 0:
        raise ProtocolError("POINT: %d bytes, not a multiple of the 136-byte element" % len(c))
    out = []
    for i in range(len(c) // POINT_ELEMENT.size):
        f = POINT_ELEMENT.unpack_from(c, i * POINT_ELEMENT.size)
        out.append({"name": _text(f[0]), "group": _text(f[1]), "rgba": list(f[2:6]), "position": list(f[6:9]),
                    "diameter": f[9], "owner": _text(f[10])})
    return {"points": out}


def _status(c):
    if len(c) < 30:
        raise ProtocolError("STATUS: %d bytes, shorter than its 30 fixed ones" % len(c))
    code, subcode, name = struct.unpack_from(">Hq20s", c)
    return {"code": code, "subcode": subcode, "error_name": _text(name), "message": _text(c[30:])}


def _string(c):
    if len(c) < 4:
        raise ProtocolError("STRING: %d bytes, shorter than its 4 fixed ones" % len(c))
    encoding, length = struct.unpack_from(">HH", c)
    if 4 + length != len(c):
        raise ProtocolError("STRING: a length of %d in a %d-byte body" % (length, len(c)))
    return {"encoding": encoding, "text": c[4:].decode("utf-8" if encoding == 106 else "ascii", "replace")}


DECODERS = {"TRANSFORM": _transform, "POLYDATA": _polydata, "POINT": _point, "STATUS": _status, "STRING": _string}


def decode(header, body):
    """The message as a dict: its header's fields and its decoded content. ProtocolError when the
    CRC or the layout is wrong; an unknown type keeps only its header."""
    if crc64(body) != header["crc"]:
        raise ProtocolError("%s %s: the CRC-64 of the body is not the header's" % (header["type"], header["device"]))
    m = dict(header)
    f = DECODERS.get(header["type"])
    if f is not None:
        m.update(f(content(header, body)))
    return m


def pack(mtype, device, body, time_s=None):
    """A version-1 message: the header with its CRC-64, then the body."""
    ts = s_to_timestamp(time.time() if time_s is None else time_s)
    return HEADER.pack(1, mtype.encode("ascii"), device.encode("ascii"), ts, len(body), crc64(body)) + body


def pack_transform(device, m):
    """m: 3 rows of 4 (the rotation and the translation in mm)."""
    v = [m[0][0], m[1][0], m[2][0], m[0][1], m[1][1], m[2][1], m[0][2], m[1][2], m[2][2], m[0][3], m[1][3], m[2][3]]
    return pack("TRANSFORM", device, struct.pack(">12f", *v))


def pack_point(device, name, xyz, diameter=2.0):
    return pack("POINT", device, POINT_ELEMENT.pack(name.encode(), b"pbn", 255, 64, 0, 255, xyz[0], xyz[1], xyz[2],
                                                    diameter, b""))


class Client:
    """A connection to an OpenIGTLink server. poll() returns the messages that have arrived."""

    def __init__(self, host="127.0.0.1", port=18944, connect_s=10.0):
        deadline = time.time() + connect_s
        while True:
            try:
                self.sock = socket.create_connection((host, port), timeout=1.0)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.1)
        self.sock.setblocking(False)
        self.buf = bytearray()
        self.closed = False

    def send(self, data):
        self.sock.setblocking(True)
        self.sock.sendall(data)
        self.sock.setblocking(False)

    def poll(self, timeout_s):
        """Waits up to timeout_s for data; every whole message received, decoded (a ProtocolError
        is returned in its place, so that a caller counts it and goes on)."""
        r, _, _ = select.select([self.sock], [], [], timeout_s)
        if r:
            while True:
                try:
                    k = self.sock.recv(1 << 16)
                except BlockingIOError:
                    break
                if not k:
                    self.closed = True
                    break
                self.buf += k
        out = []
        while len(self.buf) >= HEADER_SIZE:
            h = decode_header(bytes(self.buf[:HEADER_SIZE]))
            if len(self.buf) < HEADER_SIZE + h["body_size"]:
                break
            body = bytes(self.buf[HEADER_SIZE:HEADER_SIZE + h["body_size"]])
            del self.buf[:HEADER_SIZE + h["body_size"]]
            try:
                out.append(decode(h, body))
            except ProtocolError as e:
                out.append(e)
        return out

    def close(self):
        self.sock.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=18944)
    ap.add_argument("--idle-s", type=float, default=3.0, help="stop after this long without a message")
    ap.add_argument("--max-s", type=float, default=600.0)
    ap.add_argument("--dump", help="each message as a JSON line")
    ap.add_argument("--send-target", type=float, nargs=3, metavar=("X", "Y", "Z"))
    a = ap.parse_args()
    c = Client(a.host, a.port)
    out = open(a.dump, "w") if a.dump else None
    bad = 0
    sent = False
    t0 = last = time.time()
    while time.time() - last < a.idle_s and time.time() - t0 < a.max_s and not c.closed:
        for m in c.poll(0.1):
            last = time.time()
            if isinstance(m, ProtocolError):
                bad += 1
                print("igtl_client: %s" % m, file=sys.stderr)
                continue
            if a.send_target and not sent and m["type"] == "TRANSFORM" and m["device"] == "pbn_tip":
                x, y, z = a.send_target
                c.send(pack_transform("pbn_target", [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z]]))
                sent = True
            if out:
                out.write(json.dumps(m) + "\n")
            else:
                print("%s %-12s %.6f %d bytes" % (m["type"], m["device"], m["time_s"], m["body_size"]))
    c.close()
    if out:
        out.close()
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
