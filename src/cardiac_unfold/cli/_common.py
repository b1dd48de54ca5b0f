"""Helpers shared by the command modules: argument types, reading inputs, writing outputs."""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import read_mesh, write_atomic


def parse_xyz(text: str, *, what: str = "point") -> np.ndarray:
    """Parse ``X,Y,Z`` (mm) into a (3,) float64 array or raise OptionError."""
    parts = text.replace(" ", "").split(",")
    try:
        vals = np.asarray([float(p) for p in parts])
    except ValueError:
        vals = np.empty(0)
    if vals.shape != (3,) or not np.isfinite(vals).all():
        raise OptionError(
            f"{what} '{text}' is not X,Y,Z (three finite numbers in mm, comma separated)"
        )
    return vals


def parse_pair(text: str, *, what: str) -> tuple[float, float]:
    """Parse ``A,B`` (two finite numbers, mm) or raise OptionError."""
    parts = text.replace(" ", "").split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 2 or not all(np.isfinite(vals)):
        raise OptionError(f"{what} '{text}' is not A,B (two numbers in mm, comma separated)")
    return vals


def formatter(prog):
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32)


def add_units(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--units",
        choices=("mm", "cm", "m"),
        default="mm",
        help="unit of the input coordinates; converted to mm (default: mm)",
    )


def load(path: str, units: str = "mm"):
    return read_mesh(path, units=units)


def write_json(path, obj) -> Path:
    def writer(tmp: Path) -> None:
        tmp.write_text(json.dumps(obj, indent=2, default=_jsonable) + "\n")

    return write_atomic(path, writer)


def _jsonable(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer | np.floating):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


_KINDS = {
    "png": (".png",),
    "json": (".json",),
    "csv": (".csv",),
}


def check_output(path: str, *, kind: str = "mesh", inputs=()) -> Path:
    """Check an output path *before* any work is done, so a bad path never leaves other outputs
    behind: its folder exists, it is not a folder itself, its suffix suits ``kind`` ("mesh",
    "png", "json", "csv") and it is not one of the ``inputs`` (inputs are never overwritten)."""
    from cardiac_unfold.mesh.io import MESH_SUFFIXES

    p = Path(path)
    if not p.parent.exists():
        raise InputFileError(f"output folder '{p.parent}' does not exist; create it first")
    if p.is_dir():
        raise InputFileError(f"output '{p}' is a folder; give a file name")
    allowed = MESH_SUFFIXES if kind == "mesh" else _KINDS.get(kind, ())
    if allowed and p.suffix.lower() not in allowed:
        raise InputFileError(
            f"output '{p}': unsupported suffix '{p.suffix or '(none)'}' for a {kind} file;"
            f" use {', '.join(allowed)}"
        )
    for q in inputs:
        if q and Path(q).exists() and p.exists() and p.resolve() == Path(q).resolve():
            raise InputFileError(f"output '{p}' is the input file; inputs are never overwritten")
    return p


def _progress_enabled() -> bool:
    """Stage lines go to stderr only on a terminal (never into pipes, files or tests), unless
    ``CARDIAC_UNFOLD_PROGRESS`` is ``1`` (always) or ``0`` (never)."""
    env = os.environ.get("CARDIAC_UNFOLD_PROGRESS")
    if env in ("0", "1"):
        return env == "1"
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


class stage:
    """Context manager showing a long step on stderr: a live ``label … 3.5 s`` line while it runs
    (after half a second: quick steps print nothing) and ``label: 7.2 s`` when it is done.

    Only on a terminal (see :func:`_progress_enabled`), so that a failing command still prints
    exactly one line, its ``error:``, wherever its stderr is captured. Lines the step prints to
    stdout meanwhile first clear the live line, which is redrawn at the next tick.

    >>> with stage("unfolding 989,759 vertices"):
    ...     pass
    """

    DELAY_S = 0.5
    TICK_S = 0.25

    def __init__(self, label: str):
        self.label = label
        self.on = _progress_enabled()

    def __enter__(self):
        self.t0 = time.perf_counter()
        if self.on:
            self._lock = threading.Lock()
            self._stop = threading.Event()
            self._shown = False
            self._stdout = sys.stdout
            sys.stdout = _ClearingStream(self, self._stdout)
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()
        return self

    def _clear(self) -> None:
        """Erase the live line (caller holds the lock)."""
        if self._shown:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
            self._shown = False

    def _tick(self) -> None:
        if self._stop.wait(self.DELAY_S):
            return
        while not self._stop.is_set():
            with self._lock:
                sys.stderr.write(f"\r{self.label} … {time.perf_counter() - self.t0:.1f} s")
                sys.stderr.flush()
                self._shown = True
            self._stop.wait(self.TICK_S)

    def __exit__(self, exc_type, exc, tb):
        if not self.on:
            return False
        self._stop.set()
        self._thread.join()
        sys.stdout = self._stdout
        dt = time.perf_counter() - self.t0
        with self._lock:
            if exc_type is None and dt >= self.DELAY_S:
                sys.stderr.write(f"\r{self.label}: {dt:.1f} s\033[K\n")
                sys.stderr.flush()
            else:
                self._clear()  # leave the terminal clean for the error line
        return False


class _ClearingStream:
    """stdout while a :class:`stage` runs: clears the live line before each write."""

    def __init__(self, owner: stage, stream):
        self._owner = owner
        self._stream = stream

    def write(self, text: str) -> int:
        with self._owner._lock:
            self._owner._clear()
            n = self._stream.write(text)
            self._stream.flush()
        return n

    def __getattr__(self, name):
        return getattr(self._stream, name)
