"""Antrum share: how much of the map the wall around each vein gets, against its share in 3D.

Ablation is done in the antra, the wall around the pulmonary-vein ostia. For each named ostium
and radius R (mm), the antrum is the wall within geodesic distance R of the ostium's boundary loop
(heat method, :class:`~cardiac_unfold.metrics.geodesic.HeatGeodesics`). Its **share** is its area
over the whole wall's area, in 3D and on the map; the **share ratio** is the map's share over the
3D share: 1 when the map gives the antrum the area it has, 0.02–0.07 for the harmonic map of a
real LA (the veins are drawn small), about 1 for an area-faithful map.

A triangle belongs to the antrum by the mean of its vertices' distances (< R): the antrum's edge
is resolved to one triangle, which for R ≥ 5 mm and 1–2 mm edges is a few per cent of its area,
alike in 2D and 3D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.metrics.geodesic import HeatGeodesics

#: default radii (mm), issue 11
RADII_MM = (5.0, 10.0, 15.0)


@dataclass(frozen=True)
class AntrumShare:
    """One ostium's antra.

    Attributes
    ----------
    name : str
    radius_mm : (k,) float64, mm
    share_3d, share_2d : (k,) float64
        Antrum area / wall area, on the surface and on the map.
    ratio : (k,) float64
        ``share_2d / share_3d``.
    """

    name: str
    radius_mm: np.ndarray
    share_3d: np.ndarray
    share_2d: np.ndarray
    ratio: np.ndarray

    def to_dict(self) -> dict:
        return {
            f"{r:g}mm": {"share_3d": float(a), "share_2d": float(b), "ratio": float(c)}
            for r, a, b, c in zip(self.radius_mm, self.share_3d, self.share_2d, self.ratio)
        }


def antrum_shares(V, F, uv, loops, names, *, radii_mm=RADII_MM, geodesics=None):
    """Antrum share ratio of each named ostium at each radius.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm
    loops : sequence of (k,) int
        Boundary loop of each ostium.
    names : sequence of str
    radii_mm : sequence of float, mm, > 0
    geodesics : HeatGeodesics, optional
        Reused if given.

    Returns
    -------
    tuple of AntrumShare, in the order of ``loops``

    Examples
    --------
    A map that is the surface itself gives every antrum its share (ratio 1):

    >>> from cardiac_unfold import phantoms
    >>> m = phantoms.disc(radius_mm=20.0, n_vertices=800, seed=0)
    >>> import numpy as np
    >>> rim = np.flatnonzero(np.isclose(np.linalg.norm(m.V[:, :2], axis=1), 20.0))
    >>> s = antrum_shares(m.V, m.F, m.V[:, :2], [rim], ["rim"], radii_mm=[5.0])
    >>> round(float(s[0].ratio[0]), 6)
    1.0
    """
    radii = np.asarray(radii_mm, dtype=np.float64).ravel()
    if radii.size == 0 or not (np.isfinite(radii).all() and (radii > 0).all()):
        raise OptionError(f"antrum radii must be positive distances in mm; got {list(radii_mm)}")
    if len(loops) != len(names):
        raise OptionError(f"{len(loops)} loops but {len(names)} names")
    if not loops:
        return ()
    hg = geodesics if geodesics is not None else HeatGeodesics(V, F)
    D = hg.distances([np.asarray(lp, dtype=np.int64) for lp in loops])  # (n, k) mm
    a3 = geometry.face_areas(V, F)
    a2 = np.abs(geometry.face_areas(uv, F))
    A3, A2 = a3.sum(), a2.sum()
    Dm = D[F].mean(axis=1)  # (m, k): each triangle's mean distance to each ostium
    out = []
    for j, name in enumerate(names):
        inside = Dm[:, j][:, None] < radii[None, :]  # (m, r)
        s3 = (a3 @ inside) / A3
        s2 = (a2 @ inside) / A2
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(s3 > 0, s2 / s3, np.nan)
        out.append(AntrumShare(str(name), radii.copy(), s3, s2, ratio))
    return tuple(out)


__all__ = ["RADII_MM", "AntrumShare", "antrum_shares"]
