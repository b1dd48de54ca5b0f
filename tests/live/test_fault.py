"""10,000 malformed messages interleaved with valid ones: every valid position arrives."""

from __future__ import annotations

import math
import socket
import struct

import numpy as np

from cardiac_unfold.live import igtl

N_BAD = 10_000
MAX_BYTES = 4096
VALID_EVERY = 4  # one valid message after every 4th malformed one: 2,500 valid


def _malformed(k: int, rng) -> bytes:
    good = igtl.encode_transform("bad", (1, 2, 3))
    kind = k % 8
    if kind == 0:  # bad CRC
        return good[:-1] + bytes([good[-1] ^ 0x5A])
    if kind == 1:  # NaN position
        return igtl.encode("TRANSFORM", "bad", struct.pack(">12f", *([0.0] * 9), math.nan, 0, 0))
    if kind == 2:  # wrong content size for TRANSFORM
        return igtl.encode("TRANSFORM", "bad", bytes(int(rng.integers(1, 47))))
    if kind == 3:  # POINT not a multiple of 136 bytes
        return igtl.encode("POINT", "bad", bytes(137))
    if kind == 4:  # POSITION of an impossible size
        return igtl.encode("POSITION", "bad", bytes(20))
    if kind == 5:  # oversized body (declared and sent, > --max-message-bytes): skipped unbuffered
        return igtl.encode("TRANSFORM", "bad", bytes(MAX_BYTES + 1))
    if kind == 6:  # random garbage between messages
        return bytes(rng.integers(1, 256, int(rng.integers(1, 200)), dtype=np.uint8))
    # inf in a POSITION
    return igtl.encode("POSITION", "bad", struct.pack(">3f", math.inf, 0, 0))


def test_every_valid_position_arrives(serve, la_unfold):
    rng = np.random.default_rng(10_000)
    chunks, valid = [], []
    for k in range(N_BAD):
        chunks.append(_malformed(k, rng))
        if k % VALID_EVERY == VALID_EVERY - 1:
            xyz = (float(len(valid)), 0.5, -0.25)
            valid.append(xyz)
            chunks.append(igtl.encode_transform("cath", xyz))
    stream = b"".join(chunks)
    with serve(la_unfold, "--max-message-bytes", str(MAX_BYTES)) as srv:
        with socket.create_connection(("127.0.0.1", srv.igtl_port), timeout=30) as s:
            # odd-sized writes so that messages straddle TCP reads
            for i in range(0, len(stream), 7919):
                s.sendall(stream[i : i + 7919])
        st = srv.wait_for(lambda st: st["devices"].get("cath", {}).get("received") == len(valid)
                          or st["dropped"] >= N_BAD, timeout_s=60)  # fmt: skip
        st = srv.wait_for(lambda st: st["devices"].get("cath", {}).get("received") == len(valid),
                          timeout_s=10)  # fmt: skip
        assert srv.proc.poll() is None  # still serving
    d = st["devices"]["cath"]
    assert d["received"] == len(valid) == N_BAD // VALID_EVERY
    assert (d["x"], d["y"], d["z"]) == valid[-1]
    assert set(st["devices"]) == {"cath"}  # nothing malformed became a position
    assert st["dropped"] == N_BAD  # each malformed message counted once
