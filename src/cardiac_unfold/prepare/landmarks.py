"""Landmark options of the LA preparation: cutting planes and named points.

Kept apart from :mod:`cardiac_unfold.prepare.cut` so that the cutting, the automatic MV
(:mod:`cardiac_unfold.prepare.mitral`) and the command line share them without importing each
other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.anatomy import OPENING_NAMES
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh.geometry import unit

__all__ = ["Plane", "parse_named_point", "parse_named_plane"]


def _unit(v) -> np.ndarray:
    return unit(v, what="normal", error=OptionError, hint="give a direction NX,NY,NZ")


@dataclass(frozen=True, eq=False)
class Plane:
    """A cutting plane: the side ``normal`` points to is removed.

    Attributes
    ----------
    point : (3,) float64, mm
    normal : (3,) float64, unit
    """

    point: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        p = np.asarray(self.point, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise OptionError(f"plane point {self.point!r} is not three finite coordinates (mm)")
        for name, a in (("point", p), ("normal", _unit(self.normal))):
            a = a.copy()
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def signed_distance(self, X) -> np.ndarray:
        """``(X - point) · normal`` in mm (positive on the removed side)."""
        return (np.asarray(X, dtype=np.float64) - self.point) @ self.normal

    def to_dict(self) -> dict:
        return {"point_mm": self.point.tolist(), "normal": self.normal.tolist()}


# ---------------------------------------------------------------------------------------------
# parsing (shared by the CLI commands)

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _name(text: str, what: str, allowed) -> str:
    name = text.strip().upper()
    if name not in allowed:
        raise OptionError(
            f"unknown {what} name '{text}'; use one of {', '.join(allowed)}"
        )
    return name


def _triple(text: str, what: str) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3 or not all(re.fullmatch(_NUM, p) for p in parts):
        raise OptionError(f"{what} '{text}' is not X,Y,Z (three numbers, comma separated)")
    v = np.asarray([float(p) for p in parts])
    if not np.isfinite(v).all():
        raise OptionError(f"{what} '{text}' has a non-finite value")
    return v


def parse_named_point(text: str, *, allowed=OPENING_NAMES) -> tuple[str, np.ndarray]:
    """Parse ``NAME:X,Y,Z`` (mm), e.g. ``LSPV:12.5,-3,40``.

    Raises
    ------
    OptionError
        Malformed text or a name not in ``allowed``.
    """
    if ":" not in text:
        raise OptionError(f"'{text}' is not NAME:X,Y,Z (e.g. LSPV:12.5,-3,40)")
    name, rest = text.split(":", 1)
    return _name(name, "vein", allowed), _triple(rest, f"point of {name.strip()}")


def parse_named_plane(text: str, *, allowed=OPENING_NAMES) -> tuple[str, Plane]:
    """Parse ``NAME:PX,PY,PZ:NX,NY,NZ`` (point in mm, normal toward the removed side)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise OptionError(
            f"'{text}' is not NAME:PX,PY,PZ:NX,NY,NZ (a point and a normal pointing into the vein)"
        )
    name = _name(parts[0], "vein", allowed)
    return name, Plane(_triple(parts[1], f"plane point of {name}"),
                       _triple(parts[2], f"plane normal of {name}"))


