"""The OpenIGTLink codec: exact bytes, framing at every split, and everything malformed dropped."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from cardiac_unfold.live import igtl


def test_crc64_check_value():
    # CRC-64/ECMA-182 check value of "123456789" (the catalogue of parametrised CRCs, and
    # OpenIGTLink's igtl_util.c uses this polynomial with init 0, no reflection, no xor)
    assert igtl.crc64(b"123456789") == 0x6C40DF5F0B497347
    assert igtl.crc64(b"") == 0


@pytest.mark.parametrize("enc,kind", [(igtl.encode_transform, "TRANSFORM"),
                                      (igtl.encode_position, "POSITION"),
                                      (igtl.encode_point, "POINT")])  # fmt: skip
def test_round_trip(enc, kind):
    msg = enc("cath1", (1.5, -2.25, 300.125), t=1234.5)
    assert len(msg) == 58 + {"TRANSFORM": 48, "POSITION": 28, "POINT": 136}[kind]
    (p,) = igtl.StreamDecoder().feed(msg)
    # float32 holds these values exactly (dyadic fractions)
    assert p == igtl.Position("cath1", (1.5, -2.25, 300.125), 1234.5, kind)


def test_header_layout():
    msg = igtl.encode_transform("tip", (1, 2, 3))
    ver, kind, dev, ts, size, crc = struct.unpack(">H12s20sQQQ", msg[:58])
    assert (ver, kind.rstrip(b"\0"), dev.rstrip(b"\0"), ts, size) == (1, b"TRANSFORM", b"tip", 0, 48)
    assert crc == igtl.crc64(msg[58:])
    assert struct.unpack(">12f", msg[58:]) == (1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 2, 3)


def test_every_split_point():
    stream = b"".join(igtl.encode_transform(f"d{i}", (i, 2 * i, 3 * i)) for i in range(4))
    for cut in range(1, len(stream)):
        dec = igtl.StreamDecoder()
        got = dec.feed(stream[:cut]) + dec.feed(stream[cut:])
        assert [p.xyz for p in got] == [(i, 2 * i, 3 * i) for i in range(4)], cut
        assert dec.dropped == 0


def test_byte_by_byte():
    stream = igtl.encode_position("a", (1, 2, 3)) + igtl.encode_point("b", (4, 5, 6))
    dec = igtl.StreamDecoder()
    got = [p for b in stream for p in dec.feed(bytes([b]))]
    assert [(p.device, p.xyz) for p in got] == [("a", (1, 2, 3)), ("b", (4, 5, 6))]


def _bad_crc(m):
    return m[:-1] + bytes([m[-1] ^ 0xFF])


def test_malformed_are_dropped_and_counted():
    good = igtl.encode_transform("ok", (7, 8, 9))
    nan = igtl.encode("TRANSFORM", "x", struct.pack(">12f", *([0.0] * 9), math.nan, 0, 0))
    short = igtl.encode("TRANSFORM", "x", b"\0" * 40)
    point_bad = igtl.encode("POINT", "x", b"\0" * 135)
    pos_bad = igtl.encode("POSITION", "x", b"\0" * 16)
    big = igtl.encode("TRANSFORM", "x", b"\0" * 70_000)  # > 64 KiB: skipped, never buffered
    garbage = bytes(np.random.default_rng(18).integers(0, 256, 300, dtype=np.uint8))
    status = igtl.encode("STATUS", "x", b"\0" * 30)  # well formed, not a position: ignored
    bad = [_bad_crc(good), nan, short, point_bad, pos_bad, big, garbage]
    dec = igtl.StreamDecoder()
    got = []
    for b in bad:
        got += dec.feed(b + good)
    got += dec.feed(status + good)
    assert len(got) == len(bad) + 1 and all(p.xyz == (7, 8, 9) for p in got)
    assert dec.dropped == len(bad)
    assert dec.ignored == 1


def test_oversized_body_is_not_buffered():
    dec = igtl.StreamDecoder(max_body=1000)
    hdr = igtl.encode("TRANSFORM", "x", b"\0" * 48)[:58]
    hdr = hdr[:42] + struct.pack(">Q", 10**6) + hdr[50:]
    dec.feed(hdr)
    for _ in range(100):
        dec.feed(b"\0" * 10_000)
        assert len(dec._buf) < 100
    assert dec.feed(igtl.encode_transform("a", (1, 1, 1)))[0].xyz == (1, 1, 1)
    assert dec.dropped == 1


def test_version2_body_with_metadata():
    content = struct.pack(">12f", 1, 0, 0, 0, 1, 0, 0, 0, 1, 4, 5, 6)
    meta_hdr = struct.pack(">H", 1) + struct.pack(">HHI", 3, 3, 5)  # one entry: key 3, value 5
    meta = b"key" + b"value"
    body = struct.pack(">HHII", 12, len(meta_hdr), len(meta), 7) + content + meta_hdr + meta
    msg = struct.pack(">H12s20sQQQ", 2, b"TRANSFORM", b"v2", 0, len(body), igtl.crc64(body)) + body
    (p,) = igtl.StreamDecoder().feed(msg)
    assert p.xyz == (4, 5, 6) and p.device == "v2"


def test_multi_point_message_names_each_point():
    one = igtl.encode_point("x", (1, 2, 3), name="p1")[58:]
    two = igtl.encode_point("x", (4, 5, 6), name="p2")[58:]
    got = igtl.StreamDecoder().feed(igtl.encode("POINT", "fid", one + two))
    assert [(p.device, p.xyz) for p in got] == [("fid/p1", (1, 2, 3)), ("fid/p2", (4, 5, 6))]


def test_against_pyigtl():
    """pyigtl (an independent implementation) reads our bytes, and we read its bytes."""
    pyigtl = pytest.importorskip("pyigtl", reason="pyigtl (extra 'test') not installed")
    M = np.eye(4)
    M[:3, 3] = (10.5, -20.25, 30.0)
    theirs = pyigtl.TransformMessage(M, device_name="tracker").pack()
    (p,) = igtl.StreamDecoder().feed(theirs)
    assert p.device == "tracker" and p.xyz == (10.5, -20.25, 30.0)
    pos = pyigtl.PositionMessage([1.5, 2.5, 3.5], [0, 0, 0, 1], device_name="needle").pack()
    (q,) = igtl.StreamDecoder().feed(pos)
    assert q.device == "needle" and q.xyz == (1.5, 2.5, 3.5)
    # and pyigtl's own unpacking of our message gives the same matrix
    ours = igtl.encode_transform("tracker", (10.5, -20.25, 30.0))
    hdr = pyigtl.MessageBase.parse_header(ours[:58])
    msg = pyigtl.MessageBase.create_message(hdr["message_type"])
    msg.unpack(hdr, ours[58:])
    np.testing.assert_array_equal(msg.matrix, M)
