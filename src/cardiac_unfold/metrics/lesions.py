"""Lesion rings around the pulmonary veins: isolines of geodesic distance from each named
ostium, measured in 3D and on the map (Karim et al. 2014, §3.3).

Moved from :mod:`cardiac_unfold.metrics.regions` (which re-exports every name); the method is in
that module's docstring, section *Lesion rings*.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import LandmarkError, OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.metrics.geodesic import (
    ExactGeodesics,
    HeatGeodesics,
    have_exact,
    ratio_summary,
)
from cardiac_unfold.metrics.openings import PV_NAMES, SIDES, AtrialOpenings
from cardiac_unfold.unfold.boundary import rim_plane_normal

#: Karim et al. 2014, §3.3: ratio 2D/3D of lesion points' distance to the vein ostium
PAPER_LESION_RATIOS = {
    "left": {"mean": 1.032, "sd": 0.034},
    "right": {"mean": 0.964, "sd": 0.039},
    "source": "Karim et al. 2014, §3.3 and Fig. 13 (14 patients). The text prints"
    " L = (1.032, 1.034) and R = (0.964, 1.039) under 'mean and standard deviations' of ratios"
    " plotted on a log scale; read here as mean ± SD 0.034 / 0.039 (the second numbers may be"
    " geometric SD factors, which we also report as 'geometric_sd_factor').",
}


# ---------------------------------------------------------------------------------------------
# lesion rings
@dataclass(frozen=True, eq=False)
class LesionRing:
    """Lesion points on the iso-line at ``ring_mm`` geodesic distance around one ostium.

    Attributes
    ----------
    name, side : str
        Vein and side (``"left"``/``"right"``).
    ring_mm : float, mm
    xyz : (k, 3) float64, mm
    uv : (k, 2) float64, mm
    d3_mm : (k,) float64, mm
        Geodesic distance to the ostium's boundary: exact (edge flips) from the lesion point, a
        vertex next to the iso-line, or the heat value ``ring_mm`` (``method="heat"``).
    d3_chord_mm : (k,) float64, mm
        Straight 3D distance to the ostium's boundary polyline (a check: close to ``d3_mm``).
    d2_mm : (k,) float64, mm
        Distance on the map to the ostium's 2D boundary polygon.
    ratio : (k,) float64
        ``d2_mm / d3_mm``.
    ring_length_mm : float, mm
        3D length of the iso-line.
    local_scale : float
        Linear scale of the map inside the ring: sqrt(2D area / 3D area) of the triangles closer
        than ``ring_mm`` to the ostium. ``ratio / local_scale`` is the ring's distortion once the
        uniform shrinking or growing of the vein's neighbourhood is taken out.
    """

    name: str
    side: str
    ring_mm: float
    xyz: np.ndarray = field(repr=False)
    uv: np.ndarray = field(repr=False)
    d3_mm: np.ndarray = field(repr=False)
    d3_chord_mm: np.ndarray = field(repr=False)
    d2_mm: np.ndarray = field(repr=False)
    ratio: np.ndarray = field(repr=False)
    ring_length_mm: float
    local_scale: float

    @property
    def ratio_local(self) -> np.ndarray:
        """``ratio / local_scale``, (k,)."""
        return self.ratio / self.local_scale

    def to_dict(self, *, arrays: bool = True) -> dict:
        out = {
            "name": self.name,
            "side": self.side,
            "ring_mm": self.ring_mm,
            "n_points": int(self.ratio.size),
            "ring_length_mm": self.ring_length_mm,
            "local_scale": self.local_scale,
            "ratio_2d_over_3d": ratio_summary(self.d2_mm, self.d3_mm),
            "ratio_over_local_scale": ratio_summary(self.ratio_local, np.ones(self.ratio.size)),
        }
        if arrays:
            out.update(
                {
                    "xyz_mm": self.xyz.tolist(),
                    "uv_mm": self.uv.tolist(),
                    "geodesic_3d_mm": self.d3_mm.tolist(),
                    "chord_3d_mm": self.d3_chord_mm.tolist(),
                    "map_2d_mm": self.d2_mm.tolist(),
                    "ratio": self.ratio.tolist(),
                }
            )
        return out


def _point_polyline_distance(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Distance from points ``P (k, d)`` to the closed polyline through ``Q (l, d)``."""
    A = Q
    B = np.roll(Q, -1, axis=0)
    AB = B - A
    ab2 = np.maximum((AB * AB).sum(axis=1), 1e-300)
    t = np.clip(np.einsum("kld,ld->kl", P[:, None, :] - A[None], AB) / ab2, 0.0, 1.0)
    C = A[None] + t[..., None] * AB[None]
    return np.linalg.norm(P[:, None, :] - C, axis=2).min(axis=1)


def isoline_segments(V, F, values, level, *, extra=None, faces: bool = False):
    """Segments of the iso-line ``values == level`` of a piecewise-linear field, vectorised.

    Returns the two end points of each segment in 3D and, if given, in the ``extra`` per-vertex
    coordinates (e.g. ``uv``), ``((s, 2, 3), (s, 2, d) or None)``, and with ``faces=True`` also
    the triangle of each segment ``(s,) int64``.
    """
    f = np.asarray(values, dtype=np.float64)[F] - level
    pos = f > 0
    cross = np.stack([pos[:, k] != pos[:, (k + 1) % 3] for k in range(3)], axis=1)  # edge k→k+1
    fidx = np.flatnonzero(cross.sum(axis=1) == 2)
    if fidx.size == 0:
        empty = (np.zeros((0, 2, 3)), None if extra is None else np.zeros((0, 2, extra.shape[1])))
        return (*empty, fidx) if faces else empty
    c = cross[fidx]
    first = np.argmax(c, axis=1)
    second = 2 - np.argmax(c[:, ::-1], axis=1)
    ends = []
    ends_x = []
    for e in (first, second):
        a = F[fidx, e]
        b = F[fidx, (e + 1) % 3]
        fa = f[fidx, e]
        fb = f[fidx, (e + 1) % 3]
        t = fa / (fa - fb)
        ends.append(V[a] + t[:, None] * (V[b] - V[a]))
        if extra is not None:
            ends_x.append(extra[a] + t[:, None] * (extra[b] - extra[a]))
    seg = np.stack(ends, axis=1)
    out = (seg, np.stack(ends_x, axis=1) if extra is not None else None)
    return (*out, fidx) if faces else out


def lesion_rings(
    V,
    F,
    uv,
    openings: AtrialOpenings,
    *,
    ring_mm: float = 5.0,
    n_points: int = 24,
    geodesics: HeatGeodesics | None = None,
    veins=PV_NAMES,
    method: str = "auto",
) -> tuple[LesionRing, ...]:
    """Lesion points around each named pulmonary vein and their 2D/3D distance ratio.

    Parameters
    ----------
    V, F, uv : the unfold (mm)
    openings : AtrialOpenings
        With the veins named (:func:`find_openings`).
    ring_mm : float, mm
        Geodesic distance of the ring from the ostium's boundary (> 0).
    n_points : int
        Lesion points per vein, spread evenly by 3D arc length along the ring.
    geodesics : HeatGeodesics, optional
    veins : names to process (those that are named)
    method : {"auto", "exact", "heat"}
        3D distance of each lesion point to the ostium. ``"exact"``: the points are moved to the
        nearest vertex of the heat iso-line's triangles and their distance to the ostium's rim
        vertices is measured by exact geodesics (:class:`ExactGeodesics`, extra ``geodesic``);
        ``"heat"``: the heat-method value (= ``ring_mm`` on the iso-line), which overestimates by
        ~2–6 % at 5 mm from a small hole on 1 mm meshes (tests/metrics/test_regions.py);
        ``"auto"``: exact when potpourri3d is installed.

    Returns
    -------
    tuple of LesionRing, in the order of ``veins`` (unnamed veins are skipped)

    Raises
    ------
    OptionError
        ``ring_mm`` not positive.
    LandmarkError
        No vein named.
    """
    if not (np.isfinite(ring_mm) and ring_mm > 0):
        raise OptionError(f"ring distance {ring_mm!r} mm must be a positive number of mm")
    if method not in ("auto", "exact", "heat"):
        raise OptionError(f"unknown ring method {method!r}; use auto, exact or heat")
    exact = method == "exact" or (method == "auto" and have_exact())
    nm = openings.named()
    todo = [v for v in veins if v in nm]
    if not todo:
        raise LandmarkError(
            f"no pulmonary vein is named (naming: {openings.naming}); lesion rings need the veins:"
            " pass --ostia JSON or --left-dir/--superior-dir"
        )
    hg = geodesics or HeatGeodesics(V, F)
    D = hg.distances([nm[v].vertices for v in todo])
    eg = ExactGeodesics(V, F) if exact else None
    a3 = geometry.face_areas(V, F)
    a2 = np.abs(geometry.face_areas(uv, F))
    out = []
    for c, name in enumerate(todo):
        op = nm[name]
        seg, seg_uv, seg_face = isoline_segments(V, F, D[:, c], ring_mm, extra=uv, faces=True)
        if seg.shape[0] == 0:
            continue
        mid = seg.mean(axis=1)
        mid_uv = seg_uv.mean(axis=1)
        ln = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        cen = np.asarray(op.centroid_mm)
        nrm = rim_plane_normal(V, op.vertices)
        e1 = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nrm, e1)
        ang = np.arctan2((mid - cen) @ e2, (mid - cen) @ e1)
        o = np.argsort(ang, kind="stable")
        cum = np.cumsum(ln[o])
        total = float(cum[-1])
        targets = (np.arange(n_points) + 0.5) / n_points * total
        pick = o[np.minimum(np.searchsorted(cum, targets), o.size - 1)]
        if eg is not None:
            # the nearest corner of the iso-line's triangle, then an exact geodesic to the rim
            tri = F[seg_face[pick]]
            k = np.argmin(np.linalg.norm(V[tri] - mid[pick][:, None, :], axis=2), axis=1)
            pv = tri[np.arange(tri.shape[0]), k]
            xyz, puv = V[pv], uv[pv]
            d3, _ = eg.to_set(pv, op.vertices)
        else:
            xyz, puv = mid[pick], mid_uv[pick]
            d3 = np.full(pick.size, float(ring_mm))
        d2 = _point_polyline_distance(puv, uv[op.vertices])
        chord = _point_polyline_distance(xyz, V[op.vertices])
        inside = (D[:, c][F] < ring_mm).all(axis=1)
        scale = float(np.sqrt(a2[inside].sum() / a3[inside].sum())) if inside.any() else np.nan
        out.append(
            LesionRing(
                name=name,
                side=SIDES.get(name, "other"),
                ring_mm=float(ring_mm),
                xyz=xyz,
                uv=puv,
                d3_mm=d3,
                d3_chord_mm=chord,
                d2_mm=d2,
                ratio=d2 / d3,
                ring_length_mm=total,
                local_scale=scale,
            )
        )
    return tuple(out)


def lesion_summary(rings) -> dict:
    """Ratios per side (left = LSPV + LIPV, right = RSPV + RIPV) and per vein, with the paper's.

    ``left``/``right``: :func:`~cardiac_unfold.metrics.geodesic.ratio_summary` of the 2D/3D
    ratios; ``left_over_local_scale``/``right_over_local_scale``: of the ratios divided by each
    vein's ``local_scale``."""
    out: dict = {"per_vein": {}, "paper": dict(PAPER_LESION_RATIOS)}
    for side in ("left", "right"):
        rs = [r for r in rings if r.side == side]
        if rs:
            out[side] = ratio_summary(
                np.concatenate([r.d2_mm for r in rs]), np.concatenate([r.d3_mm for r in rs])
            )
            out[side]["veins"] = [r.name for r in rs]
            loc = np.concatenate([r.ratio_local for r in rs])
            out[side + "_over_local_scale"] = ratio_summary(loc, np.ones(loc.size))
    for r in rings:
        out["per_vein"][r.name] = {**ratio_summary(r.d2_mm, r.d3_mm), "local_scale": r.local_scale}
    return out
