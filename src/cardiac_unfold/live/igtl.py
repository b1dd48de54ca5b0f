"""OpenIGTLink messages: a small codec for TRANSFORM, POSITION and POINT, and a stream framer.

OpenIGTLink (Tokuda et al. 2009) frames every message with a 58-byte big-endian header::

    uint16 version | char[12] type | char[20] device name | uint64 timestamp (32.32 fixed point,
    seconds) | uint64 body size | uint64 CRC-64 (ECMA-182) of the body

Version 2 and 3 bodies start with a 12-byte extended header (uint16 its size, uint16 metadata
header size, uint32 metadata size, uint32 message id) and end with the metadata; the content lies
between. The contents read here (all float32, big-endian):

* ``TRANSFORM``: 12 values, the 3×3 rotation column by column then the translation (mm); the
  position is the translation.
* ``POSITION``: 3 values (x, y, z in mm), optionally followed by a quaternion (3 or 4 values).
  (pyigtl ≤ 0.3 writes its own list of 152-byte records instead; read too.)
* ``POINT``: n × 136 bytes: name char[64], group char[32], RGBA uint8[4], x, y, z float32 (mm),
  diameter float32, owner char[20].

Why a codec of our own and not ``pyigtl``: the server is one asyncio loop (HTTP, WebSocket and
OpenIGTLink sockets together, no threads, no polling); pyigtl's server and client run their own
socket threads with sleep-based polling and hand over whole numpy-backed message objects, which
adds a thread hop and its polling period to each position's latency; and pyigtl 0.3.4 writes
POSITION in a layout of its own (152-byte point records), not the standard 12/24/28 bytes. The framer below decodes a
TCP byte stream incrementally, never buffers more than one header plus ``max_body`` bytes, skips
oversized bodies without keeping them, and re-synchronises on garbage by scanning for the next
plausible header. The tests cross-check it against pyigtl's encoder where pyigtl is installed.

References
----------
J. Tokuda et al., "OpenIGTLink: an open network protocol for image-guided therapy environment",
Int. J. Med. Robot. Comput. Assist. Surg. 5(4), 2009. Protocol description at openigtlink.org.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

__all__ = [
    "HEADER_SIZE",
    "Position",
    "StreamDecoder",
    "crc64",
    "encode",
    "encode_point",
    "encode_position",
    "encode_transform",
]

HEADER_SIZE = 58
_HEADER = struct.Struct(">H12s20sQQQ")
_EXT = struct.Struct(">HHII")
#: bodies larger than this are skipped (and counted as dropped): a position message is < 1 kB
DEFAULT_MAX_BODY = 64 * 1024
_POINT_SIZE = 136
_PYIGTL_POSITION = 152
_PRINTABLE = frozenset(range(0x20, 0x7F))

_POLY = 0x42F0E1EBA9EA3693
_MASK = (1 << 64) - 1


def _crc_table() -> tuple[int, ...]:
    tab = []
    for i in range(256):
        c = i << 56
        for _ in range(8):
            c = ((c << 1) ^ _POLY) & _MASK if c & (1 << 63) else (c << 1) & _MASK
        tab.append(c)
    return tuple(tab)


_TABLE = _crc_table()


def crc64(data: bytes) -> int:
    """CRC-64/ECMA-182 as OpenIGTLink uses it (non-reflected, init 0, no final xor).

    >>> hex(crc64(b"123456789"))
    '0x6c40df5f0b497347'
    """
    c = 0
    tab = _TABLE
    for b in data:
        c = tab[((c >> 56) ^ b) & 0xFF] ^ ((c << 8) & _MASK)
    return c


@dataclass(frozen=True)
class Position:
    """One received position.

    Attributes
    ----------
    device : str
        Device name (catheter or lead id); for a POINT message with several points,
        ``device/point-name``.
    xyz : tuple of 3 float, mm
    t : float, s
        The sender's timestamp (0 when it sent none).
    kind : str
        Message type (``TRANSFORM``, ``POSITION``, ``POINT``).
    """

    device: str
    xyz: tuple[float, float, float]
    t: float
    kind: str


def _name(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("ascii", "replace")


def _plausible(hdr: bytes) -> bool:
    """A header whose version is 1–3 and whose type and name are printable ASCII, NUL padded."""
    if hdr[0] != 0 or hdr[1] not in (1, 2, 3):
        return False
    for lo, hi in ((2, 14), (14, 34)):
        field = hdr[lo:hi]
        text = field.split(b"\0", 1)[0]
        if not all(b in _PRINTABLE for b in text) or any(field[len(text) :]):
            return False
    return hdr[2] != 0  # a type is never empty


def _finite(vals) -> bool:
    return all(math.isfinite(v) for v in vals)


def decode_content(kind: str, device: str, content: bytes, t: float) -> list[Position]:
    """Positions in one message's content; raises ``ValueError`` when the content is malformed."""
    if kind == "TRANSFORM":
        if len(content) != 48:
            raise ValueError(f"TRANSFORM content has {len(content)} bytes; expected 48")
        vals = struct.unpack(">12f", content)
        if not _finite(vals):
            raise ValueError("TRANSFORM holds NaN or inf")
        return [Position(device, vals[9:12], t, kind)]
    if kind == "POSITION":
        if len(content) >= _PYIGTL_POSITION and len(content) % _PYIGTL_POSITION == 0:
            return _records(device, content, _PYIGTL_POSITION, t, kind)
        if len(content) not in (12, 24, 28):
            raise ValueError(f"POSITION content has {len(content)} bytes; expected 12, 24 or 28")
        vals = struct.unpack(f">{len(content) // 4}f", content)
        if not _finite(vals):
            raise ValueError("POSITION holds NaN or inf")
        return [Position(device, vals[:3], t, kind)]
    if kind == "POINT":
        if len(content) == 0 or len(content) % _POINT_SIZE:
            raise ValueError(f"POINT content has {len(content)} bytes; expected n × 136")
        return _records(device, content, _POINT_SIZE, t, kind)
    raise KeyError(kind)


def _records(device: str, content: bytes, size: int, t: float, kind: str) -> list[Position]:
    """Point records of ``size`` bytes, name char[64] first and x, y, z float32 at bytes 100–111:
    POINT (136 bytes) and pyigtl ≤ 0.3's POSITION (152 bytes: name, group char[32], RGBA, x, y,
    z, quaternion, diameter, owner char[20]), which is not the standard 12/24/28-byte body."""
    n = len(content) // size
    out = []
    for i in range(n):
        rec = content[i * size : (i + 1) * size]
        xyz = struct.unpack(">3f", rec[100:112])
        if not _finite(xyz):
            raise ValueError(f"{kind} holds NaN or inf")
        out.append(Position(device if n == 1 else f"{device}/{_name(rec[:64]) or i}", xyz, t, kind))
    return out


class StreamDecoder:
    """Incremental decoder of an OpenIGTLink byte stream.

    Feed it whatever the socket delivered; it returns the positions of every complete message and
    counts what it discarded: ``dropped`` (bad CRC, malformed content, oversized, garbage),
    ``ignored`` (well-formed messages of other types, e.g. STATUS or IMAGE).

    Parameters
    ----------
    max_body : int, bytes
        Larger bodies are skipped without being buffered and counted as dropped.
    """

    def __init__(self, *, max_body: int = DEFAULT_MAX_BODY):
        self.max_body = int(max_body)
        self.dropped = 0
        self.ignored = 0
        self.messages = 0
        self._buf = bytearray()
        self._skip = 0  # body bytes of an oversized message still to discard
        self._in_garbage = False

    def feed(self, data: bytes) -> list[Position]:
        out: list[Position] = []
        buf = self._buf
        if self._skip:
            k = min(self._skip, len(data))
            self._skip -= k
            data = data[k:]
        buf += data
        pos = 0
        n = len(buf)
        while True:
            if self._skip:
                k = min(self._skip, n - pos)
                self._skip -= k
                pos += k
                if self._skip:
                    break
            if n - pos < HEADER_SIZE:
                break
            hdr = bytes(buf[pos : pos + HEADER_SIZE])
            if not _plausible(hdr):
                if not self._in_garbage:
                    self.dropped += 1
                    self._in_garbage = True
                pos += 1
                continue
            self._in_garbage = False
            version, kind, dev, ts, size, crc = _HEADER.unpack(hdr)
            if size > self.max_body:
                self.dropped += 1
                pos += HEADER_SIZE
                self._skip = size
                continue
            if n - pos < HEADER_SIZE + size:
                break
            body = bytes(buf[pos + HEADER_SIZE : pos + HEADER_SIZE + size])
            pos += HEADER_SIZE + size
            self.messages += 1
            if crc64(body) != crc:
                self.dropped += 1
                continue
            try:
                content = _content(version, body)
                out += decode_content(_name(kind), _name(dev), content, _seconds(ts))
            except KeyError:
                self.ignored += 1
            except (ValueError, struct.error):
                self.dropped += 1
        del buf[:pos]
        return out


def _seconds(ts: int) -> float:
    return (ts >> 32) + (ts & 0xFFFFFFFF) / 2**32


def _content(version: int, body: bytes) -> bytes:
    if version < 2:
        return body
    if len(body) < _EXT.size:
        raise ValueError("version-2 body shorter than its extended header")
    ext, meta_hdr, meta, _ = _EXT.unpack_from(body)
    end = len(body) - meta_hdr - meta
    if ext < _EXT.size or end < ext:
        raise ValueError("inconsistent version-2 extended header")
    return body[ext:end]


# ------------------------------------------------------------------------------------------------
# encoding
def encode(kind: str, device: str, content: bytes, *, t: float = 0.0) -> bytes:
    """One version-1 message: header + ``content`` (its CRC computed)."""
    ts = 0
    if t > 0:
        sec = int(t)
        ts = (sec << 32) | int((t - sec) * 2**32)
    hdr = _HEADER.pack(
        1,
        kind.encode("ascii")[:12],
        device.encode("ascii", "replace")[:20],
        ts,
        len(content),
        crc64(content),
    )
    return hdr + content


def encode_transform(device: str, xyz, *, t: float = 0.0) -> bytes:
    """A TRANSFORM message: identity rotation, translation ``xyz`` (mm)."""
    x, y, z = (float(c) for c in xyz)
    return encode("TRANSFORM", device, struct.pack(">12f", 1, 0, 0, 0, 1, 0, 0, 0, 1, x, y, z), t=t)


def encode_position(device: str, xyz, *, t: float = 0.0) -> bytes:
    """A POSITION message: ``xyz`` (mm) and the identity quaternion."""
    x, y, z = (float(c) for c in xyz)
    return encode("POSITION", device, struct.pack(">7f", x, y, z, 0, 0, 0, 1), t=t)


def encode_point(device: str, xyz, *, name: str = "target", group: str = "target",
                 rgba=(255, 0, 0, 255), diameter_mm: float = 2.0, t: float = 0.0) -> bytes:
    """A POINT message with one point at ``xyz`` (mm)."""
    x, y, z = (float(c) for c in xyz)
    rec = (
        name.encode("ascii", "replace")[:64].ljust(64, b"\0")
        + group.encode("ascii", "replace")[:32].ljust(32, b"\0")
        + bytes(int(c) & 0xFF for c in rgba)
        + struct.pack(">4f", x, y, z, diameter_mm)
        + b"\0" * 20
    )
    return encode("POINT", device, rec, t=t)
