"""Catheter positions on the unfold (Karim et al. 2014 §4.3): each recorded tip or electrode
position → the closest point of the atrial wall, its distance to the wall, whether it is in contact,
and its place on the 2D map, where the anterior/posterior ambiguity of a 3D view is gone.

One :class:`~cardiac_unfold.mapping.locate.UnfoldMap` (the 3D↔2D transform, with its one surface
locator) serves every position of a trace, so a study's thousands of samples cost one tree build.
``in_contact`` is ``distance_mm <= contact_mm``: mapping systems show a point as on the wall within
a few millimetres (the tip's own radius is ≈ 1.2 mm for a 7 F catheter, and surface
reconstruction is accurate to ≈ 2 mm); the default 3 mm says so and is a parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import OptionError
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import Mesh
from cardiac_unfold.mesh.core import as_points

__all__ = ["CatheterTrace", "CatheterMapper", "map_catheter", "DEFAULT_CONTACT_MM"]

DEFAULT_CONTACT_MM = 3.0


@dataclass(frozen=True)
class CatheterTrace:
    """Positions mapped onto the wall and the unfold.

    Attributes
    ----------
    xyz : (k, 3) float64, mm
        The positions as given.
    wall_xyz : (k, 3) float64, mm
        Closest point on the surface (NaN beyond ``max_distance_mm``).
    distance_mm : (k,) float64, mm
        Distance to the wall (NaN beyond ``max_distance_mm``).
    in_contact : (k,) bool
        ``distance_mm <= contact_mm``.
    uv : (k, 2) float64
        Place on the unfold, in the map's unit (mm for ``la``); NaN beyond ``max_distance_mm``.
    face : (k,) int64
        Triangle of the closest point; −1 beyond ``max_distance_mm``.
    contact_mm : float
    """

    xyz: np.ndarray
    wall_xyz: np.ndarray
    distance_mm: np.ndarray
    in_contact: np.ndarray
    uv: np.ndarray
    face: np.ndarray
    contact_mm: float


class CatheterMapper:
    """Map many positions onto one unfold (build once, query often).

    Parameters
    ----------
    unfold : Mesh or UnfoldMap
        An output of ``cardiac-unfold la`` (point array ``uv``) or an :class:`UnfoldMap`.
    contact_mm : float
        Contact threshold, mm (> 0).

    Examples
    --------
    >>> import numpy as np
    >>> from cardiac_unfold.mesh import Mesh
    >>> V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    >>> m = Mesh(V, [[0, 1, 2]], point_data={"uv": V[:, :2]})
    >>> t = CatheterMapper(m).map([[2.0, 3.0, 1.0], [2.0, 3.0, 5.0]])
    >>> t.in_contact.tolist(), t.uv[0].round(9).tolist()
    ([True, False], [2.0, 3.0])
    """

    def __init__(self, unfold, *, contact_mm: float = DEFAULT_CONTACT_MM):
        if not (np.isfinite(contact_mm) and contact_mm > 0):
            raise OptionError(f"contact_mm={contact_mm}; expected a distance > 0 mm")
        self.map_ = unfold if isinstance(unfold, UnfoldMap) else UnfoldMap.from_mesh(unfold)
        self.contact_mm = float(contact_mm)

    def map(self, xyz, *, max_distance_mm: float | None = None) -> CatheterTrace:
        """Map positions ``xyz`` ((k, 3) mm) onto the wall and the unfold."""
        X = as_points(xyz, name="catheter positions")
        hit = self.map_.surface.nearest(X, max_distance_mm=max_distance_mm)
        from cardiac_unfold.mapping.transfer import interpolate

        uv = interpolate(self.map_.uv, self.map_.F, hit.face, hit.bary)
        with np.errstate(invalid="ignore"):
            contact = hit.distance_mm <= self.contact_mm
        return CatheterTrace(X, hit.point, hit.distance_mm, contact, uv, hit.face, self.contact_mm)


def map_catheter(
    unfold: Mesh,
    xyz,
    *,
    contact_mm: float = DEFAULT_CONTACT_MM,
    max_distance_mm: float | None = None,
) -> CatheterTrace:
    """One-off :meth:`CatheterMapper.map` (see there)."""
    return CatheterMapper(unfold, contact_mm=contact_mm).map(xyz, max_distance_mm=max_distance_mm)
