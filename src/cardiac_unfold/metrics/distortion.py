"""Local distortion of a piecewise-linear map from a surface (3D, mm) to the plane (2D, mm).

Two families of measures, all vectorised over vertices and triangles:

* **The paper's map** (Karim et al. 2014, §2.2.1, Figs. 6(d), 8(d)-(f), 11): for every vertex, the
  ratio 2D/3D of the mean distance to its adjacent vertices (``edge_ratio``). 1 is no distortion,
  > 1 stretching, < 1 shrinking. It mixes area and angle distortion and depends on the edge
  directions at the vertex.
* **Per-triangle Jacobian measures.** On each triangle the map is affine; its Jacobian J (2 × 2,
  from an orthonormal frame of the 3D triangle to the plane) has singular values σ1 ≥ σ2, computed
  in closed form (no per-triangle SVD):

  - ``area_ratio`` = σ1·σ2 = A2D / A3D (≥ 0, not normalised);
  - ``area_ratio_normalised`` = ``area_ratio`` / s with the global area scale
    s = Σ|A2D| / ΣA3D (1 for the output of ``cardiac-unfold la``, whose ``uv`` is scaled so that the
    total areas match): a map that is a uniform scaling has ``area_ratio_normalised`` = 1;
  - ``conformal`` = σ1/σ2 (≥ 1; 1 = angles preserved) — scale-free;
  - ``sigma_max``, ``sigma_min`` = σ1, σ2 (the largest and smallest stretch of a direction);
  - ``flipped``: the triangle's 2D orientation is against that of the whole map (the sign of its
    total signed area, which for a map of a disc with its rim drawn as a simple curve is the
    rim's orientation); zero-area triangles are not counted. The one definition,
    :func:`cardiac_unfold.mesh.geometry.flipped_faces`, also gives every unfold's ``n_flipped``.

Summaries are weighted by 3D area (triangles) or by vertex area (one third of the incident
triangles' area), so that a finely meshed region does not count more than a coarse one.

References
----------
Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 2014;38(4):251-266. §2.2.1.

Hormann K, Lévy B, Sheffer A. Mesh parameterization: theory and practice. SIGGRAPH course notes,
2007, §4 (singular values of the Jacobian as distortion measures).

Examples
--------
>>> import numpy as np
>>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
>>> F = np.array([[0, 1, 2], [1, 3, 2]])
>>> d = distortion(V, F, np.c_[2 * V[:, 0], V[:, 1]])
>>> d.area_ratio.tolist(), d.conformal.tolist()
([2.0, 2.0], [2.0, 2.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import MeshError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh, as_faces, as_uv, as_vertices

#: quantiles reported by :func:`summarize` (per cent)
PERCENTILES = (5, 25, 50, 75, 95)

#: point arrays written by :func:`add_distortion_arrays`: name -> description (unit)
POINT_ARRAYS = {
    "distortion_edge_ratio": "2D/3D ratio of the mean distance to adjacent vertices (Karim 2014)",
    "distortion_area_ratio": "A2D/A3D of the incident triangles, area-weighted (not normalised)",
    "distortion_conformal": "sigma1/sigma2 of the incident triangles, area-weighted",
}
#: cell arrays written by :func:`add_distortion_arrays`
CELL_ARRAYS = {
    "distortion_face_area_ratio": "A2D/A3D (not normalised)",
    "distortion_face_area_ratio_normalised": "A2D/A3D divided by the global area scale",
    "distortion_face_conformal": "sigma1/sigma2 of the Jacobian",
    "distortion_face_sigma_max": "largest singular value sigma1 (stretch, mm/mm)",
    "distortion_face_sigma_min": "smallest singular value sigma2 (stretch, mm/mm)",
    "distortion_face_flipped": "1 where the triangle is folded (orientation against the map's)",
}


def triangle_jacobians(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Jacobian of the affine map of each triangle from 3D to 2D, ``(m, 2, 2)``.

    The 3D side is expressed in the orthonormal frame (t1, n × t1) of the triangle, t1 along its
    first edge and n its normal (from the face orientation), so ``det J > 0`` exactly when the
    triangle keeps its orientation in 2D. Degenerate 3D triangles give NaN.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm

    Returns
    -------
    J : (m, 2, 2) float64, mm/mm
    """
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    l1 = np.linalg.norm(e1, axis=1)
    twice_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x2 = np.einsum("ij,ij->i", e2, e1) / l1
        y2 = twice_area / l1
        # X = [[l1, x2], [0, y2]] holds the 3D edges in the local frame; J = U X^-1
        inv = np.zeros((F.shape[0], 2, 2))
        inv[:, 0, 0] = 1.0 / l1
        inv[:, 0, 1] = -x2 / (l1 * y2)
        inv[:, 1, 1] = 1.0 / y2
    bad = ~((l1 > 0) & (y2 > 0))
    inv[bad] = np.nan
    U = np.stack([uv[F[:, 1]] - uv[F[:, 0]], uv[F[:, 2]] - uv[F[:, 0]]], axis=2)  # (m, 2, 2)
    return U @ inv


def singular_values_2x2(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form singular values of a stack of 2 × 2 matrices.

    Parameters
    ----------
    J : (m, 2, 2) float64

    Returns
    -------
    sigma_max : (m,) float64, ≥ 0
    sigma_min_signed : (m,) float64
        The smaller singular value carrying the sign of ``det J`` (negative for a reflection), so
        that ``sigma_max * sigma_min_signed == det J``.

    Notes
    -----
    With E = (a + d)/2, F = (a − d)/2, G = (c + b)/2, H = (c − b)/2 for J = [[a, b], [c, d]]:
    σ1 = hypot(E, H) + hypot(F, G) and σ2 = hypot(E, H) − hypot(F, G) (Blinn 1996).
    """
    a, b, c, d = J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1]
    q = np.hypot(0.5 * (a + d), 0.5 * (c - b))
    r = np.hypot(0.5 * (a - d), 0.5 * (c + b))
    return q + r, q - r


def edge_length_ratio(V: np.ndarray, F: np.ndarray, uv: np.ndarray, *, edges=None) -> np.ndarray:
    """The paper's distortion map: per vertex, mean 2D edge length over mean 3D edge length.

    For vertex i with neighbours j (every vertex sharing an edge with i):
    ``mean_j |uv_i − uv_j| / mean_j |x_i − x_j|`` (Karim et al. 2014, §2.2.1).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm
    edges : (e, 2) int64, optional
        Unique edges (``topology.edge_topology(F).edges``) if already computed.

    Returns
    -------
    (n,) float64
        NaN for vertices without edges.
    """
    E = topology.edge_topology(F).edges if edges is None else edges
    n = V.shape[0]
    l3 = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    l2 = np.linalg.norm(uv[E[:, 0]] - uv[E[:, 1]], axis=1)
    s3 = np.bincount(E[:, 0], l3, n) + np.bincount(E[:, 1], l3, n)
    s2 = np.bincount(E[:, 0], l2, n) + np.bincount(E[:, 1], l2, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s3 > 0, s2 / s3, np.nan)


def weighted_quantile(x: np.ndarray, w: np.ndarray, q) -> np.ndarray:
    """Quantiles ``q`` (in [0, 1]) of ``x`` with non-negative weights ``w`` (midpoint rule).

    Non-finite values and zero weights are ignored. Returns NaN when nothing is left.
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    w = np.asarray(w, dtype=np.float64).ravel()
    keep = np.isfinite(x) & np.isfinite(w) & (w > 0)
    q = np.atleast_1d(np.asarray(q, dtype=np.float64))
    if not keep.any():
        return np.full(q.shape, np.nan)
    x, w = x[keep], w[keep]
    o = np.argsort(x, kind="stable")
    x, w = x[o], w[o]
    c = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(q, c, x)


def summarize(values: np.ndarray, weights: np.ndarray) -> dict:
    """Weighted mean, standard deviation, min, max and percentiles of a distortion measure.

    Parameters
    ----------
    values : (k,) float64
    weights : (k,) float64
        Areas (mm²); non-finite values and zero weights are left out (``n`` counts the rest).

    Returns
    -------
    dict
        ``mean``, ``sd``, ``min``, ``max``, ``p5``, ``p25``, ``median``, ``p75``, ``p95``, ``n``,
        and ``mean_abs_log2``: the weighted mean of |log2 value| (0 = no distortion; 1 = a factor
        of two), the natural average of a ratio.
    """
    x = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    keep = np.isfinite(x) & np.isfinite(w) & (w > 0)
    if not keep.any():
        nan = float("nan")
        out = {k: nan for k in ("mean", "sd", "min", "max", "mean_abs_log2")}
        out.update({f"p{p}" if p != 50 else "median": nan for p in PERCENTILES})
        out["n"] = 0
        return out
    x, w = x[keep], w[keep]
    mean = float(np.average(x, weights=w))
    qs = weighted_quantile(x, w, np.asarray(PERCENTILES) / 100.0)
    out = {
        "mean": mean,
        "sd": float(np.sqrt(np.average((x - mean) ** 2, weights=w))),
        "min": float(x.min()),
        "max": float(x.max()),
    }
    for p, v in zip(PERCENTILES, qs):
        out["median" if p == 50 else f"p{p}"] = float(v)
    pos = x > 0
    out["mean_abs_log2"] = (
        float(np.average(np.abs(np.log2(x[pos])), weights=w[pos])) if pos.any() else float("nan")
    )
    out["n"] = int(x.size)
    return out


@dataclass(frozen=True, eq=False)
class Distortion:
    """Distortion of one map, per vertex and per triangle.

    Attributes
    ----------
    edge_ratio : (n,) float64
        The paper's per-vertex map: 2D/3D ratio of the mean distance to adjacent vertices.
    area_ratio : (m,) float64
        A2D/A3D = σ1·σ2 (≥ 0, not normalised; NaN for degenerate 3D triangles).
    area_ratio_normalised : (m,) float64
        ``area_ratio / area_scale``.
    conformal : (m,) float64
        σ1/σ2 ≥ 1 (inf for a triangle collapsed in 2D).
    sigma_max, sigma_min : (m,) float64, mm/mm
        Singular values σ1 ≥ σ2 ≥ 0 of the 3D→2D Jacobian.
    flipped : (m,) bool
        2D orientation against the majority orientation of the map.
    area_scale : float
        Σ|A2D| / ΣA3D (mm²/mm²).
    face_area_mm2 : (m,) float64, mm²
        3D triangle areas (the summary weights).
    vertex_area_mm2 : (n,) float64, mm²
        One third of the incident triangles' 3D area.
    """

    edge_ratio: np.ndarray = field(repr=False)
    area_ratio: np.ndarray = field(repr=False)
    area_ratio_normalised: np.ndarray = field(repr=False)
    conformal: np.ndarray = field(repr=False)
    sigma_max: np.ndarray = field(repr=False)
    sigma_min: np.ndarray = field(repr=False)
    flipped: np.ndarray = field(repr=False)
    area_scale: float
    face_area_mm2: np.ndarray = field(repr=False)
    vertex_area_mm2: np.ndarray = field(repr=False)
    F: np.ndarray = field(repr=False)

    @property
    def n_flipped(self) -> int:
        return int(self.flipped.sum())

    def vertex_average(self, face_values: np.ndarray) -> np.ndarray:
        """Area-weighted mean of a per-triangle value over each vertex's triangles, ``(n,)``."""
        w = np.where(np.isfinite(face_values), self.face_area_mm2, 0.0)
        v = np.where(np.isfinite(face_values), face_values, 0.0)
        n = self.vertex_area_mm2.size
        num = np.zeros(n)
        den = np.zeros(n)
        for k in range(3):
            num += np.bincount(self.F[:, k], w * v, n)
            den += np.bincount(self.F[:, k], w, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, num / den, np.nan)

    def point_arrays(self) -> dict[str, np.ndarray]:
        """The per-vertex arrays of :data:`POINT_ARRAYS`."""
        return {
            "distortion_edge_ratio": self.edge_ratio,
            "distortion_area_ratio": self.vertex_average(self.area_ratio),
            "distortion_conformal": self.vertex_average(
                np.where(np.isfinite(self.conformal), self.conformal, np.nan)
            ),
        }

    def cell_arrays(self) -> dict[str, np.ndarray]:
        """The per-triangle arrays of :data:`CELL_ARRAYS` (``flipped`` as uint8)."""
        return {
            "distortion_face_area_ratio": self.area_ratio,
            "distortion_face_area_ratio_normalised": self.area_ratio_normalised,
            "distortion_face_conformal": self.conformal,
            "distortion_face_sigma_max": self.sigma_max,
            "distortion_face_sigma_min": self.sigma_min,
            "distortion_face_flipped": self.flipped.astype(np.uint8),
        }

    def summary(self) -> dict:
        """JSON-ready summary: per measure :func:`summarize` (area-weighted), flips, area scale."""
        fa = self.face_area_mm2
        return {
            "area_scale": self.area_scale,
            "n_faces": int(fa.size),
            "n_flipped": self.n_flipped,
            "flipped_area_fraction": float(fa[self.flipped].sum() / max(fa.sum(), 1e-300)),
            "edge_ratio": summarize(self.edge_ratio, self.vertex_area_mm2),
            "area_ratio": summarize(self.area_ratio, fa),
            "area_ratio_normalised": summarize(self.area_ratio_normalised, fa),
            "conformal": summarize(self.conformal, fa),
            "sigma_max": summarize(self.sigma_max, fa),
            "sigma_min": summarize(self.sigma_min, fa),
            "weights": "3D area (triangles) / vertex area (vertices)",
            "definitions": {**POINT_ARRAYS, **CELL_ARRAYS},
        }


def distortion(V, F, uv) -> Distortion:
    """Per-vertex and per-triangle distortion of the map ``uv`` of the surface ``(V, F)``.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
        Consistently oriented triangles (the real surface triangles of an unfold).
    uv : (n, 2) float64, mm
        2D position of each vertex.

    Returns
    -------
    Distortion

    Raises
    ------
    MeshError
        Bad shapes, NaN, out-of-range indices, or a map with zero total 2D area.

    References
    ----------
    Karim et al. 2014, §2.2.1 (edge-length ratio map).

    Examples
    --------
    A planar mesh mapped to itself has no distortion:

    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [3, 0, 0], [0, 2, 0], [3, 2, 0]])
    >>> d = distortion(V, [[0, 1, 2], [1, 3, 2]], V[:, :2])
    >>> d.edge_ratio.tolist(), d.conformal.tolist(), d.n_flipped
    ([1.0, 1.0, 1.0, 1.0], [1.0, 1.0], 0)
    """
    V = as_vertices(V)
    F = as_faces(F, V.shape[0])
    uv = as_uv(uv, V.shape[0])
    a3 = geometry.face_areas(V, F)
    a2 = geometry.face_areas(uv, F)  # signed, CCW positive
    tot2 = float(np.abs(a2).sum())
    if not tot2 > 0:
        raise MeshError("the map has zero total 2D area (all uv points collinear or equal)")
    J = triangle_jacobians(V, F, uv)
    s1, s2 = singular_values_2x2(J)
    # a fold is the one definition of geometry.flipped_faces (as every unfold's n_flipped): the
    # 2D orientation against that of the whole map, zero-area triangles excepted
    flipped = geometry.flipped_faces(uv, F, areas=a2)
    s2a = np.abs(s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        conformal = np.where(s2a > 0, s1 / s2a, np.inf)
    conformal[~np.isfinite(s1)] = np.nan
    area_ratio = s1 * s2a
    scale = tot2 / float(a3.sum()) if a3.sum() > 0 else float("nan")
    va = geometry.vertex_areas(V, F)
    return Distortion(
        edge_ratio=edge_length_ratio(V, F, uv),
        area_ratio=area_ratio,
        area_ratio_normalised=area_ratio / scale,
        conformal=conformal,
        sigma_max=s1,
        sigma_min=s2a,
        flipped=flipped,
        area_scale=scale,
        face_area_mm2=a3,
        vertex_area_mm2=va,
        F=F,
    )


def add_distortion_arrays(mesh: Mesh, d: Distortion) -> Mesh:
    """A copy of ``mesh`` with the point and cell arrays of ``d`` added (names in
    :data:`POINT_ARRAYS`, :data:`CELL_ARRAYS`)."""
    if d.edge_ratio.shape[0] != mesh.n_vertices or d.area_ratio.shape[0] != mesh.n_faces:
        raise MeshError(
            f"the distortion belongs to a mesh of {d.edge_ratio.shape[0]} vertices and"
            f" {d.area_ratio.shape[0]} triangles, not {mesh.n_vertices} and {mesh.n_faces}"
        )
    return mesh.with_point_data(**d.point_arrays()).with_cell_data(**d.cell_arrays())


__all__ = [
    "Distortion",
    "distortion",
    "add_distortion_arrays",
    "triangle_jacobians",
    "singular_values_2x2",
    "edge_length_ratio",
    "summarize",
    "weighted_quantile",
    "POINT_ARRAYS",
    "CELL_ARRAYS",
]
