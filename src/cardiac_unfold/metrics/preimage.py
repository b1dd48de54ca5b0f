"""Areas of 2D triangles drawn on a map and of their preimage on the 3D surface (polygon
clipping of the map's triangles against each drawn triangle).

Moved from :mod:`cardiac_unfold.metrics.regions` (which re-exports every name).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.metrics.geodesic import (
    fit_line,
    ratio_summary,
)


# ---------------------------------------------------------------------------------------------
# areas: 2D triangles of landmarks and their preimage on the surface
def _clip_halfplane(P: np.ndarray, cnt: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Clip convex polygons ``P (k, M, 2)`` (first ``cnt`` points valid, CCW) to the left of a→b."""
    k, M, _ = P.shape
    idx = np.arange(M)[None, :]
    valid = idx < cnt[:, None]
    nxt = np.where(idx + 1 < cnt[:, None], idx + 1, 0)
    Q = np.take_along_axis(P, nxt[:, :, None].repeat(2, axis=2), axis=1)
    e = b - a
    s0 = e[0] * (P[..., 1] - a[1]) - e[1] * (P[..., 0] - a[0])
    s1 = e[0] * (Q[..., 1] - a[1]) - e[1] * (Q[..., 0] - a[0])
    in0, in1 = s0 >= 0, s1 >= 0
    emit0 = valid & in0
    emit1 = valid & (in0 != in1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(emit1, s0 / (s0 - s1), 0.0)
    X = P + t[..., None] * (Q - P)
    nout = emit0.astype(np.int64) + emit1
    pos = np.minimum(np.cumsum(nout, axis=1) - nout, M)
    out = np.zeros((k, M + 1, 2))
    r0 = np.nonzero(emit0)
    out[r0[0], pos[emit0]] = P[emit0]
    r1 = np.nonzero(emit1)
    out[r1[0], np.minimum(pos[emit1] + emit0[emit1], M)] = X[emit1]
    return out, np.minimum(nout.sum(axis=1), M + 1)


def _polygon_areas(P: np.ndarray, cnt: np.ndarray) -> np.ndarray:
    M = P.shape[1]
    idx = np.arange(M)[None, :]
    valid = idx < cnt[:, None]
    nxt = np.where(idx + 1 < cnt[:, None], idx + 1, 0)
    Q = np.take_along_axis(P, nxt[:, :, None].repeat(2, axis=2), axis=1)
    cr = P[..., 0] * Q[..., 1] - Q[..., 0] * P[..., 1]
    return 0.5 * np.where(valid, cr, 0.0).sum(axis=1)


def preimage_areas(V, F, uv, triangles_uv) -> tuple[np.ndarray, np.ndarray]:
    """3D area of the surface mapped onto each 2D triangle, and the 2D area the map covers there.

    Every map triangle is clipped against the query triangle (Sutherland–Hodgman, vectorised over
    the triangles whose bounding box overlaps); the clipped 2D area times that triangle's
    A3D/A2D is its 3D contribution (the map is affine per triangle, so this is exact).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm
    triangles_uv : (t, 3, 2) float64, mm
        Query triangles on the map (either orientation).

    Returns
    -------
    area3_mm2 : (t,) float64, mm²
    covered2_mm2 : (t,) float64, mm²
        The part of each query triangle covered by the map (less than its area where it overlaps
        a hole or leaves the map).
    """
    T = np.asarray(triangles_uv, dtype=np.float64)
    a3 = geometry.face_areas(V, F)
    a2 = geometry.face_areas(uv, F)
    Fc = np.where((a2 < 0)[:, None], F[:, ::-1], F)  # every map triangle counter-clockwise
    tri = uv[Fc]  # (m, 3, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        dens = np.where(np.abs(a2) > 0, a3 / np.abs(a2), 0.0)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    out3 = np.zeros(T.shape[0])
    out2 = np.zeros(T.shape[0])
    for q, Q in enumerate(T):
        if geometry.face_areas(Q, np.array([[0, 1, 2]]))[0] < 0:
            Q = Q[::-1]
        qlo, qhi = Q.min(axis=0), Q.max(axis=0)
        cand = np.flatnonzero(
            (lo[:, 0] <= qhi[0])
            & (hi[:, 0] >= qlo[0])
            & (lo[:, 1] <= qhi[1])
            & (hi[:, 1] >= qlo[1])
        )
        if cand.size == 0:
            continue
        # edge functions of Q at the candidates' corners: whole triangles inside Q count fully,
        # triangles beyond one edge of Q not at all; only the ones crossing Q's edges are clipped
        T3 = tri[cand]
        s = np.stack(
            [
                (Q[(k + 1) % 3, 0] - Q[k, 0]) * (T3[..., 1] - Q[k, 1])
                - (Q[(k + 1) % 3, 1] - Q[k, 1]) * (T3[..., 0] - Q[k, 0])
                for k in range(3)
            ],
            axis=2,
        )  # (c, corner, edge)
        inside = (s >= 0).all(axis=(1, 2))
        outside = (s < 0).all(axis=1).any(axis=1)
        full = np.abs(a2[cand[inside]])
        out2[q] = full.sum()
        out3[q] = a3[cand[inside]].sum()
        cut = ~inside & ~outside
        if not cut.any():
            continue
        P = T3[cut].copy()
        cnt = np.full(P.shape[0], 3, dtype=np.int64)
        for k in range(3):
            P, cnt = _clip_halfplane(P, cnt, Q[k], Q[(k + 1) % 3])
        ar = np.maximum(_polygon_areas(P, cnt), 0.0)
        out2[q] += ar.sum()
        out3[q] += (ar * dens[cand[cut]]).sum()
    return out3, out2


@dataclass(frozen=True, eq=False)
class AreaComparison:
    """Areas of the triangles spanned by landmark triples: 3D (preimage) against 2D (map).

    Attributes
    ----------
    vertices : (k,) int64
    triangles : (t, 3) int64, positions in ``vertices``
    a3_mm2, a2_mm2 : (t,) float64, mm²
        3D surface area mapped onto the covered part of each 2D triangle, and that 2D area.
    coverage : (t,) float64
        Covered fraction of the 2D triangle (1 unless it overlaps a hole or leaves the map).
    a3_chord_mm2 : (t,) float64, mm²
        Area of the flat 3D triangle through the three landmarks (a second, cruder reading of
        "the area of a landmark triangle in 3D"; it cuts across the chamber for large triangles).
    fit : LineFit
        a2 against a3.
    ratio : dict
        :func:`~cardiac_unfold.metrics.geodesic.ratio_summary` of a2/a3.
    """

    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    a3_mm2: np.ndarray = field(repr=False)
    a2_mm2: np.ndarray = field(repr=False)
    coverage: np.ndarray = field(repr=False)
    fit: object
    ratio: dict
    a3_chord_mm2: np.ndarray = field(repr=False, default=None)

    def to_dict(self, *, arrays: bool = True) -> dict:
        out = {
            "n_triangles": int(self.triangles.shape[0]),
            "n_partly_outside_map": int((self.coverage < 0.999).sum()),
            "fit_2d_vs_3d": self.fit.to_dict(),
            "ratio_2d_over_3d": self.ratio,
        }
        if arrays:
            out.update(
                {
                    "triangles": self.triangles.tolist(),
                    "area_3d_mm2": self.a3_mm2.tolist(),
                    "area_2d_mm2": self.a2_mm2.tolist(),
                    "coverage": self.coverage.tolist(),
                }
            )
            if self.a3_chord_mm2 is not None:
                out["area_3d_flat_triangle_mm2"] = self.a3_chord_mm2.tolist()
        return out


def compare_areas(V, F, uv, vertices, *, min_area_mm2: float = 1.0) -> AreaComparison:
    """3D against 2D area for every triangle of three landmark vertices (Karim 2014, Fig. 10).

    Triangles whose 2D area is below ``min_area_mm2`` (nearly collinear landmarks) are left out.
    """
    v = np.asarray(vertices, dtype=np.int64).ravel()
    if v.size < 3:
        raise LandmarkError(f"{v.size} landmark(s); at least 3 are needed for areas")
    from itertools import combinations

    tris = np.array(list(combinations(range(v.size), 3)), dtype=np.int64)
    Tuv = uv[v[tris]]
    full = np.abs(geometry.face_areas(Tuv.reshape(-1, 2), np.arange(tris.size).reshape(-1, 3)))
    keep = full >= min_area_mm2
    tris, Tuv, full = tris[keep], Tuv[keep], full[keep]
    a3, a2 = preimage_areas(V, F, uv, Tuv)
    cov = np.where(full > 0, a2 / full, 0.0)
    P = np.asarray(V)[v[tris]]
    chord = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    return AreaComparison(
        vertices=v,
        triangles=tris,
        a3_mm2=a3,
        a2_mm2=a2,
        coverage=cov,
        fit=fit_line(a3, a2),
        ratio=ratio_summary(a2, a3),
        a3_chord_mm2=chord,
    )
