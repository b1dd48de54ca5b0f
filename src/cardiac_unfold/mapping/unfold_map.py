"""The one transform object per unfold: :class:`UnfoldMap` with ``to_uv`` (3D → 2D, through
:class:`~cardiac_unfold.mapping.locate.SurfaceLocator`) and ``to_xyz`` (2D → 3D, through
:class:`~cardiac_unfold.mapping.planar.PlanarLocator`).

Moved from :mod:`cardiac_unfold.mapping.locate` (which re-exports every name).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from cardiac_unfold.errors import MeshError
from cardiac_unfold.mapping.locate import SurfaceLocator
from cardiac_unfold.mapping.planar import PlanarLocator
from cardiac_unfold.mapping.transfer import interpolate
from cardiac_unfold.mesh.core import Mesh, as_faces, as_uv, as_vertices
from cardiac_unfold.mesh.geometry import flipped_faces


@dataclass(frozen=True)
class UVMapping:
    """3D points moved onto the 2D map (unpacks as ``uv, face, distance_mm = ...``).

    Attributes
    ----------
    uv : (k, 2) float64
        Map position of the closest surface point, in the map's unit (mm for ``la``, the unit
        disc for ``lv``); NaN where ``face`` is −1.
    face : (k,) int64
        Triangle of the closest point; −1 beyond ``max_distance_mm``.
    distance_mm : (k,) float64, mm
        Distance from the query to the surface; NaN where ``face`` is −1.
    """

    uv: np.ndarray
    face: np.ndarray
    distance_mm: np.ndarray

    def __iter__(self):
        return iter((self.uv, self.face, self.distance_mm))


@dataclass(frozen=True)
class XYZMapping:
    """2D map points moved onto the 3D surface (unpacks as ``xyz, face = ...``).

    Attributes
    ----------
    xyz : (k, 3) float64, mm
        Surface point; NaN where ``face`` is −1 (outside the map).
    face : (k,) int64
        Triangle containing the map point; −1 outside the map, in a hole or on a fold.
    on_fold : (k,) bool
        Points refused because a folded triangle of the map covers them.
    """

    xyz: np.ndarray
    face: np.ndarray
    on_fold: np.ndarray | None = None

    def __iter__(self):
        return iter((self.xyz, self.face))


# ------------------------------------------------------------------------------------------------
class UnfoldMap:
    """The transform between a surface (3D, mm) and its unfold (2D): one object per unfold.

    Both searches are built on first use and reused: :meth:`to_uv` for catheter tips, CARTO points
    or DE-MRI samples (3D → 2D); :meth:`to_xyz` for points picked on the map (2D → 3D). The map is
    linear on each triangle, so a point on the surface goes to the map and back to itself.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64
        Map position of each vertex (``la``: mm; ``lv``: the unit disc of the bull's-eye).

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    >>> um = UnfoldMap(V, [[0, 1, 2]], V[:, :2] / 10)
    >>> uv, face, d = um.to_uv([[2.0, 3.0, 1.0]])
    >>> uv.round(12).tolist(), face.tolist(), d.round(12).tolist()
    ([[0.2, 0.3]], [0], [1.0])
    >>> um.to_xyz(uv).xyz.round(12).tolist()
    [[2.0, 3.0, 0.0]]
    """

    def __init__(self, V, F, uv):
        V = as_vertices(V)
        F = as_faces(F, V.shape[0])
        self.V = V
        self.F = F
        self.uv = as_uv(uv, V.shape[0])

    @classmethod
    def from_mesh(cls, mesh: Mesh, uv_array: str | None = "uv") -> UnfoldMap:
        """The map of an output of ``cardiac-unfold la`` (point array ``uv``) or ``lv``
        (``bullseye``).

        Parameters
        ----------
        mesh : Mesh
        uv_array : str or None
            Point array holding the 2D map. ``None``: ``uv`` if present, else ``bullseye``.

        Raises
        ------
        MeshError
            The array is missing or is not (n, 2).
        """
        names = [uv_array] if uv_array is not None else ["uv", "bullseye"]
        for name in names:
            if name in mesh.point_data:
                return cls(
                    mesh.V,
                    mesh.F,
                    as_uv(mesh.point_data[name], mesh.n_vertices, name=f"point array '{name}'"),
                )
        have = ", ".join(mesh.point_data) or "none"
        want = " or ".join(f"'{n}'" for n in names)
        raise MeshError(
            f"the unfold has no point array {want} (its point arrays: {have}); pass an output of"
            " 'cardiac-unfold la' (uv) or 'lv' (bullseye), or name the 2D map array (--map-array)"
        )

    @cached_property
    def surface(self) -> SurfaceLocator:
        """The 3D locator (built on first use)."""
        return SurfaceLocator(self.V, self.F)

    @cached_property
    def planar(self) -> PlanarLocator:
        """The 2D locator (built on first use)."""
        return PlanarLocator(self.uv, self.F)

    def to_uv(self, xyz, *, max_distance_mm: float | None = None) -> UVMapping:
        """Map position of the closest surface point to each 3D point.

        Parameters
        ----------
        xyz : (k, 3) float64, mm
        max_distance_mm : float, optional
            Farther queries get NaN and face −1.

        Returns
        -------
        UVMapping
            ``uv`` (k, 2) in the map's unit, ``face`` (k,), ``distance_mm`` (k,) in mm.
        """
        hit = self.surface.nearest(xyz, max_distance_mm=max_distance_mm)
        uv = interpolate(self.uv, self.F, hit.face, hit.bary)
        return UVMapping(uv=uv, face=hit.face, distance_mm=hit.distance_mm)

    @cached_property
    def folded(self) -> np.ndarray:
        """(m,) bool: the map's folded triangles (orientation against the majority,
        :func:`cardiac_unfold.mesh.geometry.flipped_faces`)."""
        return flipped_faces(self.uv, self.F)

    def to_xyz(self, uv) -> XYZMapping:
        """Surface point (mm) at each map position.

        Where the map is folded, a 2D position is covered by more than one piece of the surface
        and the answer would be a guess: a position inside any folded triangle is refused
        (NaN, face −1), like one outside the map.

        Parameters
        ----------
        uv : (k, 2) float64
            In the map's unit.

        Returns
        -------
        XYZMapping
            ``xyz`` (k, 3) in mm (NaN outside the map or on a fold) and ``face`` (k,), −1 there.
        """
        hit = self.planar.locate(uv)
        face, bary = hit.face, hit.bary
        on_fold = np.zeros(face.shape, dtype=bool)
        if self.folded.any():
            on_fold = self._fold_locator.locate(uv).face >= 0
            face = np.where(on_fold, -1, face)
            bary = np.where(on_fold[:, None], np.nan, bary)
        xyz = interpolate(self.V, self.F, face, bary)
        return XYZMapping(xyz=xyz, face=face, on_fold=on_fold)

    @cached_property
    def _fold_locator(self) -> PlanarLocator:
        return PlanarLocator(self.uv, self.F[self.folded])
