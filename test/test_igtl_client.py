#!/usr/bin/python3
"""scripts/igtl_client.py, the OpenIGTLink client written from the protocol specification, on
messages built by hand from the specification's layouts: the CRC-64's published check value, a
body whose CRC is wrong, POLYDATA whose cells run past their size, a STRING whose length lies, and a
version-2 body whose extended header and metadata must be stripped."""
import os
import struct
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts"))
import igtl_client as ig  # noqa: E402


def split(msg):
    return ig.decode_header(msg[:ig.HEADER_SIZE]), msg[ig.HEADER_SIZE:]


class SpecificationClient(unittest.TestCase):
    def test_the_crc64_is_ecma182_with_its_published_check_value(self):
        self.assertEqual(ig.crc64(b"123456789"), 0x6C40DF5F0B497347)  # CRC-64/ECMA-182
        self.assertEqual(ig.crc64(b""), 0)

    def test_a_transform_decodes_to_its_columns_and_translation_and_a_flipped_bit_is_refused(self):
        m = [[0.0, -1.0, 0.0, 10.5], [1.0, 0.0, 0.0, -20.25], [0.0, 0.0, 1.0, 30.0]]
        h, body = split(ig.pack_transform("pbn_tip", m))
        self.assertEqual((h["version"], h["type"], h["device"], h["body_size"]), (1, "TRANSFORM", "pbn_tip", 48))
        self.assertEqual(ig.decode(h, body)["matrix"][:3], m)
        bad = bytearray(body)
        bad[7] ^= 0x10
        with self.assertRaisesRegex(ig.ProtocolError, "CRC-64"):
            ig.decode(h, bytes(bad))

    def test_the_time_stamp_is_32_32_fixed_point_seconds(self):
        ts = ig.s_to_timestamp(1700000000.25)
        self.assertEqual(ts >> 32, 1700000000)
        self.assertEqual(ts & 0xFFFFFFFF, 1 << 30)
        self.assertEqual(ig.timestamp_to_s(ts), 1700000000.25)

    def polydata(self, lines_size_delta=0, index=1):
        body = struct.pack(">10I", 2, 0, 0, 1, 12 + lines_size_delta, 0, 0, 0, 0, 0)
        body += struct.pack(">6f", 0, 0, 0, 1, 2, 3) + struct.pack(">3I", 2, 0, index)
        return split(ig.pack("POLYDATA", "pbn_needle", body))

    def test_a_polydata_line_decodes_and_bad_cells_are_refused(self):
        m = ig.decode(*self.polydata())
        self.assertEqual(m["points"], [(0.0, 0.0, 0.0), (1.0, 2.0, 3.0)])
        self.assertEqual(m["lines"], [[0, 1]])
        with self.assertRaisesRegex(ig.ProtocolError, "exceed the body"):
            ig.decode(*self.polydata(lines_size_delta=4))
        with self.assertRaisesRegex(ig.ProtocolError, "names a point beyond"):
            ig.decode(*self.polydata(index=2))

    def test_a_point_status_and_string_decode_and_a_lying_length_is_refused(self):
        p = ig.decode(*split(ig.pack_point("pbn_target", "t", (1.5, -2.0, 80.0))))
        self.assertEqual(p["points"][0]["position"], [1.5, -2.0, 80.0])
        self.assertEqual(p["points"][0]["group"], "pbn")
        s = ig.decode(*split(ig.pack("STATUS", "pbn_state", struct.pack(">Hq20s", 1, 2, b"drive-fault") + b"fault: EMCY\0")))
        self.assertEqual((s["code"], s["subcode"], s["error_name"], s["message"]), (1, 2, "drive-fault", "fault: EMCY"))
        t = ig.decode(*split(ig.pack("STRING", "pbn_loop", struct.pack(">HH", 3, 2) + b"{}")))
        self.assertEqual(t["text"], "{}")
        with self.assertRaisesRegex(ig.ProtocolError, "length of 3"):
            ig.decode(*split(ig.pack("STRING", "pbn_loop", struct.pack(">HH", 3, 3) + b"{}")))

    def test_a_version_2_body_loses_its_extended_header_and_metadata(self):
        content = struct.pack(">HH", 3, 2) + b"ok"
        meta = struct.pack(">H", 0) + b"xyz"  # a metadata header and metadata the client must skip
        body = struct.pack(">HHII", 12, 2, 3, 7) + content + meta
        h, b = split(ig.pack("STRING", "pbn_loop", body))
        h["version"] = 2
        self.assertEqual(ig.decode(h, b)["text"], "ok")


if __name__ == "__main__":
    unittest.main()
