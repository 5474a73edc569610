#!/usr/bin/python3
"""Writes the byte captures that test/test_interrogator.cpp decodes, from the public
descriptions of the two layouts, independently of pbn's C++ encoders:

  hyperion_peaks.bin      Luna / Micron Optics Hyperion peak stream (TCP 51972), laid out as the
                          vendor's Python API (hyperion.py 1.9.0.1, HCommTCPPeaksStreamer and
                          HACQPeaksData) reads it: an 8-byte read header '<BBHI' (status, response
                          type, message length, content length), then the content: a 24-byte
                          header '<HHIQII' (header length = 24 + 2 x channels, version, reserved,
                          serial number, timestamp s, timestamp ns), int16 peak counts per channel,
                          float64 peaks [nm].
  illumisense_records.bin FBGS ILLumiSense TCP output (2055) as ../shared/docs/protocols.md
                          describes it: a 4-byte big-endian length, then tab-separated ASCII:
                          date, time, sample number, channel count, and per channel its number,
                          grating count, status, wavelengths [nm] and powers [dBm].

Run it from anywhere; it writes next to itself. The files are committed: the test reads them,
not this script."""
import math
import os
import struct

here = os.path.dirname(os.path.abspath(__file__))
# Four channels (one per core), three gratings each, 2.4 nm apart; channel c is shifted by c pm.
def peaks(shift_pm=0.0):
    return [[1530.0 + 2.4 * k + 0.001 * c + 0.001 * shift_pm for k in range(3)] for c in range(4)]


def hyperion(serial, sec, ns, chans, status=0, header_len=None, message=b""):
    counts = [len(p) for p in chans]
    h = 24 + 2 * len(chans) if header_len is None else header_len
    content = struct.pack("<HHIQII", h, 1, 0, serial, sec, ns) + struct.pack("<%dh" % len(counts), *counts)
    for p in chans:
        content += struct.pack("<%dd" % len(p), *p)
    return struct.pack("<BBHI", status, 0, len(message), len(content)) + message + content


with open(os.path.join(here, "hyperion_peaks.bin"), "wb") as f:
    f.write(hyperion(1000, 1765000000, 123456789, peaks()))                      # 1: a clean record
    bad = peaks(1.0)
    bad[1][1] = math.nan                                                          # 2: one peak NaN,
    bad[2][0] = 1450.0                                                            #    one out of band
    f.write(hyperion(1001, 1765000000, 133456789, bad))
    f.write(hyperion(1002, 1765000000, 143456789, peaks(2.0), status=1, message=b"laser fault"))  # 3: instrument error
    f.write(hyperion(1003, 1765000000, 153456789, peaks(3.0), header_len=30))    # 4: 3 channels, not 4
    f.write(hyperion(1004, 1765000000, 163456789, peaks(4.0)))                   # 5: a clean record


def illumisense(date, time, number, chans, status=None, text=None):
    status = status or [0] * len(chans)
    fields = [date, time, str(number), str(len(chans))]
    for c, p in enumerate(chans):
        fields += [str(c + 1), str(len(p)), str(status[c])]
        fields += text[c] if text and c in text else ["%.6f" % w for w in p]
        fields += ["%.2f" % (-20.0 - 0.5 * k) for k in range(len(p))]
    body = ("\t".join(fields) + "\r\n").encode("ascii")
    return struct.pack(">I", len(body)) + body


with open(os.path.join(here, "illumisense_records.bin"), "wb") as f:
    f.write(illumisense("2026-12-17", "10:20:30.250000", 5000, peaks()))                       # 1: clean
    f.write(illumisense("2026-12-17", "10:20:30.260000", 5001, peaks(1.0), status=[0, 0, 4, 0]))  # 2: channel 3 faulted
    p = peaks(2.0)
    f.write(illumisense("2026-12-17", "10:20:30.270000", 5002, p,                                # 3: one "nan" and one
                        text={0: ["%.6f" % p[0][0], "nan", "%.6f" % p[0][2]],                  #    out-of-band peak
                              3: ["1620.000000", "%.6f" % p[3][1], "%.6f" % p[3][2]]}))
    f.write(illumisense("2026-12-17", "10:20:30.280000", 5003, peaks(3.0),                      # 4: a broken field
                        text={1: ["%.6f" % peaks(3.0)[1][0], "15x3.2", "%.6f" % peaks(3.0)[1][2]]}))
    f.write(illumisense("2026-12-17", "10:20:30.290000", 5004, peaks(4.0)))                     # 5: clean
