"""Shared fixtures. Real data is read in place from ../shared/data and skipped when absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("CARDIAC_UNFOLD_DATA", ROOT.parent / "shared" / "data"))

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("MPLBACKEND", "Agg")


def data_path(rel: str) -> Path:
    """Path of a file under ../shared/data; skips the calling test when it is absent."""
    p = SHARED_DATA / rel
    if not p.exists():
        pytest.skip(f"real data not available: {p} (tests read ../shared/data in place)")
    return p


@pytest.fixture
def shared_data():
    return data_path
