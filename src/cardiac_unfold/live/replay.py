"""Send a recorded position trace over OpenIGTLink at its recorded rate (for demos and tests).

A trace is a CSV with header ``x,y,z`` (mm) and optional ``id`` (device name, default ``trace``)
and ``t`` (seconds; rows are sent at ``t`` relative to the first row, divided by ``speed``;
without ``t``, at ``rate_hz``).
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.live import igtl

__all__ = ["Trace", "read_trace", "replay"]

KINDS = ("TRANSFORM", "POSITION", "POINT")


@dataclass(frozen=True)
class Trace:
    """ids (k,) str; xyz (k, 3) float64 mm; t (k,) float64 s (from the first row)."""

    ids: tuple[str, ...]
    xyz: np.ndarray
    t: np.ndarray


def read_trace(path, *, rate_hz: float = 50.0) -> Trace:
    from cardiac_unfold.cli.locate import read_points_csv

    header, body, xyz = read_points_csv(path, ("x", "y", "z"))
    lower = [h.lower() for h in header]
    ids = tuple(r[lower.index("id")] or "trace" for r in body) if "id" in lower else (
        ("trace",) * len(body))
    bad = [i for i in ids if not i.isascii() or len(i) > 20]
    if bad:
        raise InputFileError(
            f"{path}: device id {bad[0]!r} is not ASCII of at most 20 characters"
            " (OpenIGTLink device names are char[20])"
        )
    if "t" in lower:
        _, _, t = read_points_csv(path, ("t",))
        t = t[:, 0] - t[0, 0]
        if np.any(np.diff(t) < 0):
            i = int(np.flatnonzero(np.diff(t) < 0)[0])
            raise InputFileError(f"{path}: column t decreases at line {i + 3}; sort the trace by t")
    else:
        if not rate_hz > 0:
            raise OptionError(f"--rate {rate_hz!r}; expected positions per second > 0")
        t = np.arange(len(body)) / rate_hz
    return Trace(ids, xyz, t)


def replay(trace: Trace, host: str, port: int, *, speed: float = 1.0, kind: str = "TRANSFORM",
           timeout_s: float = 5.0) -> int:
    """Connect to ``host:port`` and send each row at its time; returns the number sent."""
    if kind not in KINDS:
        raise OptionError(f"--kind {kind!r}; expected one of {', '.join(KINDS)}")
    if not speed > 0:
        raise OptionError(f"--speed {speed!r}; expected a factor > 0")
    enc = {"TRANSFORM": igtl.encode_transform, "POSITION": igtl.encode_position,
           "POINT": igtl.encode_point}[kind]
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as exc:
        raise InputFileError(
            f"cannot connect to {host}:{port} ({exc.strerror or exc}); is the server running?"
        ) from None
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    t0 = time.perf_counter()
    wall0 = time.time()
    try:
        for i in range(len(trace.ids)):
            due = t0 + trace.t[i] / speed
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            sock.sendall(enc(trace.ids[i], trace.xyz[i], t=wall0 + trace.t[i] / speed))
    except OSError as exc:
        raise InputFileError(f"{host}:{port} closed the connection ({exc.strerror or exc})") from None
    finally:
        sock.close()
    return len(trace.ids)
