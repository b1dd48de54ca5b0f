"""3D↔2D point location on a triangle surface and its unfold.

* :class:`SurfaceLocator` — exact closest point on a 3D triangle surface (mm) for many queries
  (this module).
* :class:`PlanarLocator` — which triangle of a 2D map contains a 2D point, with barycentrics
  (:mod:`cardiac_unfold.mapping.planar`).
* :class:`UnfoldMap` — the one transform object per unfold: ``to_uv`` (3D → 2D) and ``to_xyz``
  (2D → 3D), built from an output of ``cardiac-unfold la`` (point array ``uv``) or ``lv``
  (point array ``bullseye``) (:mod:`cardiac_unfold.mapping.unfold_map`).

Every name stays importable from here.
* :func:`locate` / :func:`locate_planar` — one-off versions (expensive setup lives in the classes,
  as potpourri3d's ``MeshHeatMethodDistanceSolver`` beside ``compute_distance``).

How the 3D search is exact
--------------------------
Two back ends give the same answers (the tests run both against brute force):

* ``"bvh"`` (numba, extra ``fast``; ``"auto"`` uses it for large batches): a bounding-volume hierarchy
  traversed by compiled code, nearer child first, skipping every box at least as far as the best
  triangle so far (:mod:`cardiac_unfold.mapping._bvh`): exact because every point of a triangle
  lies inside the box of each node above it. About 3× the throughput of the KD-tree search
  (``benchmarks/README.md``).
* ``"kdtree"`` (always available, SciPy only), as follows.

Every triangle is covered by *cover points* — its centroid, or for a triangle larger than the
others the centroids of a regular ``s × s`` subdivision — so that every point of triangle ``f``
lies within ``eps`` (one radius for the whole mesh) of a cover point of ``f``. A scipy ``cKDTree``
over the cover points gives, for a query ``q``, its ``k`` nearest cover points at distances
``d_1 ≤ … ≤ d_k``; the exact point–triangle distance (Ericson's region test) is evaluated for the
triangles they belong to. A triangle with no cover point among those ``k`` has all of its cover
points at distance ``≥ d_k``, hence every one of its points at distance ``≥ d_k − eps``. So if the
best exact distance found is ``≤ d_k − eps`` it is the global minimum; only queries where this bound
does not hold are searched again with a larger ``k`` (up to every cover point, i.e. brute force).
Large triangles therefore do not loosen the bound for the small ones, which a bound based on the
largest centroid-to-vertex radius would.

Work is saved without weakening the proof: a candidate whose triangle is provably no closer than
the best so far (``d_j −`` its own cover radius ``≥`` best) is not evaluated, and a later round
evaluates only cover points not seen before (every cover point closer than the previous ``d_k``
was among the previous ``k``).

References
----------
C. Ericson, *Real-Time Collision Detection*, Morgan Kaufmann 2005, §5.1.5 "Closest point on
triangle to point".
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from cardiac_unfold.errors import MeshError, OptionError, require
from cardiac_unfold.mapping import THREADS as _THREADS
from cardiac_unfold.mapping.planar import PlanarHit, PlanarLocator, locate_planar  # noqa: F401,E402
from cardiac_unfold.mesh.core import as_faces, as_points, as_vertices

__all__ = [
    "SurfaceHit",
    "PlanarHit",
    "SurfaceLocator",
    "PlanarLocator",
    "UnfoldMap",  # noqa: F822  (lazily re-exported, below)
    "UVMapping",  # noqa: F822  (lazily re-exported, below)
    "XYZMapping",  # noqa: F822  (lazily re-exported, below)
    "locate",
    "locate_planar",
    "closest_point_on_triangles",
]

#: pairs (query, candidate triangle) evaluated at once; bounds temporary memory to a few MB
_PAIRS_PER_CHUNK = 1 << 16
#: queries sent to the KD-tree at once (its output is (chunk, k))
_QUERIES_PER_TREE_CALL = 1 << 17
#: first number of nearest cover points looked at
_K0 = 8
#: 3D search back ends: a compiled BVH (numba, extra ``fast``) or cover points + KD-tree (SciPy)
BACKENDS = ("auto", "bvh", "kdtree")
#: ``backend="auto"`` uses the BVH for batches of at least this many queries (below, loading
#: numba, ≈ 0.5 s per process, costs more than the KD-tree search: 0.45 vs 1.4 M points/s)
BVH_MIN_BATCH = 200_000


@functools.lru_cache(maxsize=1)
def bvh_available() -> bool:
    """Whether the compiled BVH back end can be used (numba importable; checked once)."""
    try:
        import cardiac_unfold.mapping._bvh  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------------------------------------
# results
@dataclass(frozen=True)
class SurfaceHit:
    """Closest points on a 3D surface.

    Attributes
    ----------
    face : (k,) int64
        Triangle holding the closest point; −1 where the query is farther than ``max_distance_mm``.
    bary : (k, 3) float64
        Barycentric coordinates of the closest point in ``F[face]`` (sum 1, each in [0, 1]); NaN
        where ``face`` is −1.
    point : (k, 3) float64, mm
        The closest point; NaN where ``face`` is −1.
    distance_mm : (k,) float64, mm
        Distance from the query to ``point``; NaN where ``face`` is −1.
    """

    face: np.ndarray
    bary: np.ndarray
    point: np.ndarray
    distance_mm: np.ndarray


# ------------------------------------------------------------------------------------------------
# validation helpers
def _check_max_distance(max_distance_mm) -> float:
    if max_distance_mm is None:
        return np.inf
    try:
        d = float(max_distance_mm)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"max_distance_mm={max_distance_mm!r} is not a number") from exc
    if not d >= 0:
        raise OptionError(
            f"max_distance_mm={max_distance_mm!r}; expected a distance ≥ 0 mm (or None)"
        )
    return d


# ------------------------------------------------------------------------------------------------
# exact closest point on a triangle, vectorised over (query, triangle) pairs
def _ericson(apx, apy, apz, abx, aby, abz, acx, acy, acz, aa, abac, acac, inv_gram):
    """Closest point of each pair: parameters (v, w) with point = a + v·ab + w·ac, and the squared
    distance. Inputs are (N,) arrays; ``ap = p - a``. Region order follows Ericson exactly
    (vertex A, vertex B, edge AB, vertex C, edge AC, edge BC, interior), so every pair lands in
    exactly one region; later assignments below have higher precedence."""
    d1 = abx * apx
    d1 += aby * apy
    d1 += abz * apz
    d2 = acx * apx
    d2 += acy * apy
    d2 += acz * apz
    d3 = d1 - aa  # ab·bp
    d4 = d2 - abac  # ac·bp
    d5 = d1 - abac  # ab·cp
    d6 = d2 - acac  # ac·cp
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        # interior: va + vb + vc equals the Gram determinant |ab × ac|², precomputed per triangle
        v = vb * inv_gram
        w = vc * inv_gram
        # edge BC
        e43 = d4 - d3
        e56 = d5 - d6
        m = (va <= 0) & (e43 >= 0) & (e56 >= 0)
        if m.any():
            t = e43[m] / (e43[m] + e56[m])
            v[m] = 1.0 - t
            w[m] = t
        # edge AC
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        if m.any():
            v[m] = 0.0
            w[m] = d2[m] / (d2[m] - d6[m])
        # vertex C
        m = (d6 >= 0) & (d5 <= d6)
        v[m] = 0.0
        w[m] = 1.0
        # edge AB
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        if m.any():
            v[m] = d1[m] / (d1[m] - d3[m])
            w[m] = 0.0
        # vertex B
        m = (d3 >= 0) & (d4 <= d3)
        v[m] = 1.0
        w[m] = 0.0
        # vertex A
        m = (d1 <= 0) & (d2 <= 0)
        v[m] = 0.0
        w[m] = 0.0
    dx = apx - v * abx - w * acx
    dy = apy - v * aby - w * acy
    dz = apz - v * abz - w * acz
    dist2 = dx * dx
    dist2 += dy * dy
    dist2 += dz * dz
    return v, w, dist2


class _TriangleTable:
    """Per-triangle constants for the closest-point kernel, stored column-wise for fast gathers."""

    def __init__(self, V: np.ndarray, F: np.ndarray):
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        ab, ac = b - a, c - a
        aa = np.einsum("ij,ij->i", ab, ab)
        cc = np.einsum("ij,ij->i", ac, ac)
        abac = np.einsum("ij,ij->i", ab, ac)
        gram = aa * cc - abac * abac
        # A degenerate (collinear) triangle is the segment between its two farthest vertices. It is
        # stored as the triangle (a, b, b) on that segment, for which Ericson's test never reaches
        # the interior branch; ``order`` maps the stored corners back to the face's own corners.
        ln = np.stack(
            [np.einsum("ij,ij->i", c - b, c - b), cc, aa], axis=1
        )  # opposite corner 0,1,2
        scale = np.maximum(aa * cc, np.finfo(float).tiny)
        degen = gram <= 1e-24 * scale
        order = np.tile(np.array([0, 1, 2], dtype=np.int64), (F.shape[0], 1))
        if degen.any():
            opp = np.argmax(ln[degen], axis=1)  # the longest edge is opposite this corner
            i0 = (opp + 1) % 3
            i1 = (opp + 2) % 3
            order[degen] = np.stack([i0, i1, opp], axis=1)
            rows = np.flatnonzero(degen)
            P0 = V[F[rows, i0]]
            P1 = V[F[rows, i1]]
            a[rows] = P0
            ab[rows] = P1 - P0
            ac[rows] = P1 - P0
            aa[rows] = cc[rows] = abac[rows] = np.einsum("ij,ij->i", ab[rows], ab[rows])
        with np.errstate(divide="ignore"):
            inv_gram = np.where(degen, 0.0, 1.0 / np.where(degen, 1.0, gram))
        self.cols = tuple(
            np.ascontiguousarray(x)
            for x in (
                a[:, 0],
                a[:, 1],
                a[:, 2],
                ab[:, 0],
                ab[:, 1],
                ab[:, 2],
                ac[:, 0],
                ac[:, 1],
                ac[:, 2],
                aa,
                abac,
                cc,
                inv_gram,
            )
        )
        self.order = order
        self.degenerate = degen

    def closest(self, Q: tuple[np.ndarray, ...], rows: np.ndarray | None, faces: np.ndarray):
        """Exact closest point of query ``rows[i]`` on triangle ``faces[i]``: (v, w, dist2).

        ``Q`` holds the query coordinates as three contiguous columns (1D gathers are fast)."""
        ax, ay, az, abx, aby, abz, acx, acy, acz, aa, abac, acac, ig = (
            np.take(col, faces) for col in self.cols
        )
        qx, qy, qz = Q if rows is None else (np.take(c, rows) for c in Q)
        return _ericson(qx - ax, qy - ay, qz - az, abx, aby, abz, acx, acy, acz, aa, abac, acac, ig)

    def point(self, faces: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        c = self.cols
        out = np.empty((faces.shape[0], 3))
        for i in range(3):
            out[:, i] = np.take(c[i], faces) + v * np.take(c[3 + i], faces)
            out[:, i] += w * np.take(c[6 + i], faces)
        return out

    def bary(self, faces: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Barycentrics in the face's own corner order from the stored (v, w)."""
        out = np.stack([np.maximum(1.0 - v - w, 0.0), v, w], axis=1)  # 1 - v - w ≥ −1 ulp
        dg = self.degenerate[faces]
        if dg.any():
            # a degenerate face is stored as (a, b, b) on its longest edge, with corners
            # ``order`` = (i0, i1, opposite) of the face: weights (1 - v - w, v + w, 0)
            o = self.order[faces[dg]]
            s = out[dg]
            fix = np.zeros_like(s)
            np.put_along_axis(fix, o[:, :2], np.stack([s[:, 0], s[:, 1] + s[:, 2]], axis=1), axis=1)
            out[dg] = fix
        return out


def closest_point_on_triangles(P, A, B, C) -> tuple[np.ndarray, np.ndarray]:
    """Exact closest point on triangle ``(A[i], B[i], C[i])`` to ``P[i]``, vectorised (Ericson).

    Parameters
    ----------
    P, A, B, C : (N, 3) float64, mm

    Returns
    -------
    point : (N, 3) float64, mm
    distance_mm : (N,) float64, mm

    Examples
    --------
    >>> import numpy as np
    >>> A, B, C = [[0, 0, 0.0]], [[1, 0, 0.0]], [[0, 1, 0.0]]
    >>> p, d = closest_point_on_triangles([[0.2, 0.2, 1.0]], A, B, C)
    >>> p.round(12).tolist(), d.tolist()
    ([[0.2, 0.2, 0.0]], [1.0])
    """
    P = as_points(P, 3, name="P")
    A, B, C = (as_points(X, 3, name=n) for X, n in ((A, "A"), (B, "B"), (C, "C")))
    N = P.shape[0]
    if not (A.shape[0] == B.shape[0] == C.shape[0] == N):
        raise MeshError(
            f"P, A, B, C have {N}, {A.shape[0]}, {B.shape[0]}, {C.shape[0]} rows; expected equal"
        )
    V = np.concatenate([A, B, C])
    F = np.arange(3 * N).reshape(3, N).T
    tab = _TriangleTable(V, F)
    faces = np.arange(N)
    v, w, d2 = tab.closest((P[:, 0], P[:, 1], P[:, 2]), None, faces)
    return tab.point(faces, v, w), np.sqrt(d2)


# ------------------------------------------------------------------------------------------------
def _cover_points(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Cover points of every triangle and the cover radius ``eps`` (mm).

    Every point of triangle f lies within ``eps`` of one of f's cover points: a triangle whose
    centroid-to-vertex radius r ≤ eps is covered by its centroid; a larger one is split into the
    s² congruent sub-triangles of a regular s-subdivision (s = ⌈r / eps⌉), each scaled by 1/s, whose
    centroids are within r / s ≤ eps of every point of their sub-triangle."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cen = (a + b + c) / 3.0
    r = np.sqrt(np.max(np.stack([((x - cen) ** 2).sum(1) for x in (a, b, c)], axis=1), axis=1))
    m = F.shape[0]
    rmax = float(r.max())
    eps = rmax
    if rmax > 0:
        # the smallest radius (from a few quantiles) that keeps the cover within 1.5 points per face
        for q in (0.95, 0.99):
            cand = float(np.quantile(r, q))
            if cand <= 0:
                continue
            s = np.ceil(r / cand)
            if (s * s).sum() <= 1.5 * m and cand < eps:
                eps = cand
                break
    s = (
        np.ones(m, dtype=np.int64)
        if eps <= 0
        else np.maximum(np.ceil(r / eps - 1e-12), 1).astype(np.int64)
    )
    pts = [cen[s == 1]]
    owner = [np.flatnonzero(s == 1)]
    for sv in np.unique(s[s > 1]):  # a handful of subdivision levels; vectorised over faces in each
        rows = np.flatnonzero(s == sv)
        i, j = np.meshgrid(np.arange(sv), np.arange(sv), indexing="ij")
        up = (i + j) <= sv - 1
        dn = (i + j) <= sv - 2
        beta = np.concatenate([(i[up] + 1 / 3) / sv, (i[dn] + 2 / 3) / sv])
        gamma = np.concatenate([(j[up] + 1 / 3) / sv, (j[dn] + 2 / 3) / sv])
        P = (
            a[rows, None, :]
            + beta[None, :, None] * (b - a)[rows, None, :]
            + gamma[None, :, None] * (c - a)[rows, None, :]
        )
        pts.append(P.reshape(-1, 3))
        owner.append(np.repeat(rows, beta.size))
    # a tiny relative margin so that rounding in the bounds can never prove a wrong answer
    margin = 1e-12 * float(np.abs(V).max() + 1.0)
    owner = np.concatenate(owner).astype(np.int64)
    own_rad = (r / s)[owner] * (1 + 1e-9) + margin  # each cover point's own radius, ≤ eps
    return np.concatenate(pts), owner, own_rad, eps * (1 + 1e-9) + margin


class SurfaceLocator:
    """Exact closest points on a triangle surface, for many queries (catheter tips, CARTO points).

    Build once (a bounding-volume hierarchy, or a KD-tree over cover points: a few hundred ms for
    200k triangles), then call :meth:`nearest` as often as needed. The answer is the exact closest
    point on the surface, not the nearest vertex; see the module docstring for why neither search
    can miss a triangle.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    backend : {"auto", "bvh", "kdtree"}
        ``"auto"``: the compiled BVH (numba, extra ``fast``) for batches of at least
        :data:`BVH_MIN_BATCH` queries, the KD-tree for smaller ones (each built on first use and
        kept); ``"bvh"`` / ``"kdtree"``: always that one. The answers are the same (exact);
        where two triangles are equally close, ``face`` may name either.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    >>> loc = SurfaceLocator(V, [[0, 1, 2]])
    >>> hit = loc.nearest([[2.0, 3.0, 4.0], [20.0, 0.0, 0.0]])
    >>> hit.face.tolist(), hit.distance_mm.round(9).tolist()
    ([0, 0], [4.0, 10.0])
    >>> hit.bary[0].round(12).tolist()
    [0.5, 0.2, 0.3]

    References
    ----------
    C. Ericson, *Real-Time Collision Detection*, 2005, §5.1.5.
    """

    def __init__(self, V, F, *, backend: str = "auto"):
        V = as_vertices(V)
        F = as_faces(F, V.shape[0])
        if backend not in BACKENDS:
            raise OptionError(f"unknown locator backend {backend!r}; use one of {', '.join(BACKENDS)}")
        if backend == "bvh":
            require("numba", "fast", "the compiled BVH locator")
        elif backend == "auto" and not bvh_available():
            backend = "kdtree"
        self.V = V
        self.F = F
        self.backend = backend
        #: the back end the last :meth:`nearest` call used ("bvh" or "kdtree")
        self.used_backend: str | None = None
        self._tab = _TriangleTable(V, F)
        if backend == "bvh":
            self._build_bvh()
        elif backend == "kdtree":
            self._build_kdtree()

    def _build_bvh(self):
        if not hasattr(self, "_bvh"):
            from cardiac_unfold.mapping._bvh import TriangleBVH

            self._bvh = TriangleBVH(self.V, self.F, self._tab.cols)

    def _build_kdtree(self):
        if hasattr(self, "_tree"):
            return
        cover, owner, own_rad, eps = _cover_points(self.V, self.F)
        self._owner = np.append(owner, 0)  # KD-tree "no neighbour" index maps to a real face
        self._own_rad = np.append(own_rad, np.inf)
        self._n_cover = cover.shape[0]
        self.cover_radius_mm = eps
        self._tree = cKDTree(cover, leafsize=16)

    @property
    def n_faces(self) -> int:
        return int(self.F.shape[0])

    def nearest(self, points, *, max_distance_mm: float | None = None) -> SurfaceHit:
        """Exact closest point on the surface to each query.

        Parameters
        ----------
        points : (k, 3) float64, mm
        max_distance_mm : float, optional
            Queries farther than this from the surface get ``face`` −1 and NaN (missing on
            purpose); the search is also faster.

        Returns
        -------
        SurfaceHit
            ``face``, ``bary``, ``point`` (mm) and ``distance_mm`` (mm).
        """
        Q = as_points(points, 3, name="points")
        dmax = _check_max_distance(max_distance_mm)
        k = Q.shape[0]
        face = np.full(k, -1, dtype=np.int64)
        v = np.full(k, np.nan)
        w = np.full(k, np.nan)
        d2 = np.full(k, np.inf)
        use = self.backend
        if use == "auto":  # the BVH only where its start-up (numba, first compile) pays off
            use = "bvh" if k >= BVH_MIN_BATCH else "kdtree"
        (self._build_bvh if use == "bvh" else self._build_kdtree)()
        self.used_backend = use
        if use == "bvh":
            # a hair above dmax² (one ulp at least: dmax = 0 must still find points on the
            # surface) so that a point exactly at dmax is found; the bound below decides
            best0 = float(np.nextafter(dmax * dmax * (1 + 1e-12), np.inf)) if np.isfinite(dmax) else np.inf
            if k > 4096:  # nearby queries one after another: the tree stays in cache (1.6x)
                order = _spatial_order(Q)
                fs, vs, ws, ds = self._bvh.nearest(np.take(Q, order, axis=0), best0)
                face[order], v[order], w[order], d2[order] = fs, vs, ws, ds
            else:
                face, v, w, d2 = self._bvh.nearest(Q, best0)
        else:
            for s in range(0, k, _QUERIES_PER_TREE_CALL):
                sl = slice(s, min(k, s + _QUERIES_PER_TREE_CALL))
                face[sl], v[sl], w[sl], d2[sl] = self._search(Q[sl], dmax)
        dist = np.sqrt(d2)
        miss = (face < 0) | ~(dist <= dmax)
        face[miss] = -1
        fs = np.where(miss, 0, face)
        v[miss] = w[miss] = 0.0
        out_bary = self._tab.bary(fs, v, w)
        out_pt = self._tab.point(fs, v, w)
        out_d = dist
        if miss.any():
            out_bary[miss] = np.nan
            out_pt[miss] = np.nan
            out_d[miss] = np.nan
        return SurfaceHit(face=face, bary=out_bary, point=out_pt, distance_mm=out_d)

    # -- search ------------------------------------------------------------------------------
    def _search(self, Q: np.ndarray, dmax: float):
        n = Q.shape[0]
        order = _spatial_order(Q) if n > 4096 else None
        if order is not None:
            Q = np.take(Q, order, axis=0)
        Qc = tuple(np.ascontiguousarray(Q[:, i]) for i in range(3))
        face = np.full(n, -1, dtype=np.int64)
        v = np.full(n, np.nan)
        w = np.full(n, np.nan)
        d2 = np.full(n, np.inf)
        eps = self.cover_radius_mm
        ub = dmax + eps if np.isfinite(dmax) else np.inf
        prev_last = np.full(n, -np.inf)  # cover points closer than this were evaluated already
        kq = np.full(n, min(_K0, self._n_cover), dtype=np.int64)  # neighbours to ask for, per query
        todo = np.arange(n)
        while todo.size:
            failed = []
            for kk in np.unique(kq[todo]):  # a few powers of two: one KD-tree call each
                grp = todo[kq[todo] == kk]
                dk, ik = self._tree.query(
                    np.take(Q, grp, axis=0), k=int(kk), distance_upper_bound=ub, workers=-1
                )
                if kk == 1:
                    dk, ik = dk[:, None], ik[:, None]
                self._improve(Qc, grp, dk, ik, prev_last[grp], face, v, w, d2)
                # Proof of optimality: a triangle with no cover point among the kk nearest has all
                # of them at distance >= d_kk, so all of its points at >= d_kk - eps. With a
                # distance bound, a missing neighbour (d = inf) means all others are > dmax away.
                last = dk[:, -1]
                best = np.sqrt(d2[grp])
                done = (best <= last - eps) | ~np.isfinite(last) | (kk >= self._n_cover)
                prev_last[grp] = last
                grp, best, last = grp[~done], best[~done], last[~done]
                # Ask next for about as many as the bound needs: on a surface the number of cover
                # points within R of a query at height h grows like R² - h², so
                # k' ≈ kk ((best + eps)² - best²) / (d_kk² - best²), with a margin.
                with np.errstate(divide="ignore", invalid="ignore"):
                    need = kk * ((best + eps) ** 2 - best**2) / (last**2 - best**2) * 1.3
                need = np.where(np.isfinite(need) & (last > best), need, 4.0 * kk)
                need = np.clip(need, 2 * kk, self._n_cover)
                kq[grp] = np.minimum(2 ** np.ceil(np.log2(need)).astype(np.int64), self._n_cover)
                failed.append(grp)
            todo = np.concatenate(failed) if failed else todo[:0]
        if order is not None:
            inv = np.empty_like(order)
            inv[order] = np.arange(n)
            face, v, w, d2 = face[inv], v[inv], w[inv], d2[inv]
        return face, v, w, d2

    def _improve(self, Q, rows, dk, ik, prev_last, face, v, w, d2):
        """Evaluate the candidate triangles of queries ``rows`` exactly and keep the best.

        Candidate j (cover point at distance dk[:, j]) is skipped when it cannot beat the best
        distance found so far (its triangle is >= dk_j - eps away) or was evaluated in an earlier
        round (dk_j < prev_last: the kk nearest include every closer cover point)."""
        nr, kk = dk.shape
        step = max(1, _PAIRS_PER_CHUNK // kk)
        starts = range(0, nr, step)

        def work(s: int) -> None:
            e = min(nr, s + step)
            self._improve_rows(Q, rows[s:e], dk[s:e], ik[s:e], prev_last[s:e], face, v, w, d2)

        if _THREADS > 1 and len(starts) > 1:
            # numpy releases the GIL in its loops; sub-chunks write disjoint rows
            with ThreadPoolExecutor(_THREADS) as pool:
                list(pool.map(work, starts))
        else:
            for s in starts:
                work(s)

    def _improve_rows(self, Q, r, D, I, prev_last, face, v, w, d2):
        with np.errstate(invalid="ignore"):  # inf - inf for missing neighbours: never a candidate
            self._improve_rows_(Q, r, D, I, prev_last, face, v, w, d2)

    def _improve_rows_(self, Q, r, D, I, prev_last, face, v, w, d2):
        kk = D.shape[1]
        if np.isneginf(prev_last[0]):
            # first round: the nearest cover point's triangle gives a first upper bound
            f0 = self._owner[I[:, 0]]
            ok = I[:, 0] < self._n_cover
            pv, pw, pd2 = self._tab.closest(Q, r, f0)
            pd2[~ok] = np.inf
            better = pd2 < d2[r]
            rb = r[better]
            face[rb], v[rb], w[rb], d2[rb] = f0[better], pv[better], pw[better], pd2[better]
            if kk == 1:
                return
            # candidate j's triangle is >= D_j - (its own cover radius) away
            cand = D[:, 1:] - np.take(self._own_rad, I[:, 1:]) < np.sqrt(d2[r])[:, None]
            off = 1
        else:
            cand = (D - np.take(self._own_rad, I) < np.sqrt(d2[r])[:, None]) & (
                D >= prev_last[:, None]
            )
            off = 0
        pr, pc = np.nonzero(cand)
        if pr.size == 0:
            return
        f = self._owner[I[pr, pc + off]]
        pv, pw, pd2 = self._tab.closest(Q, np.take(r, pr), f)
        # per-query minimum over its (consecutive) pairs
        starts = np.flatnonzero(np.r_[True, pr[1:] != pr[:-1]])
        mins = np.minimum.reduceat(pd2, starts)
        cnt = np.diff(np.r_[starts, pr.size])
        win = np.flatnonzero(pd2 == np.repeat(mins, cnt))
        first = np.r_[True, pr[win[1:]] != pr[win[:-1]]]
        win = win[first]
        rr = r[pr[win]]
        better = pd2[win] < d2[rr]
        win, rr = win[better], rr[better]
        face[rr], v[rr], w[rr], d2[rr] = f[win], pv[win], pw[win], pd2[win]


def _spatial_order(P: np.ndarray) -> np.ndarray:
    """A permutation that groups nearby points (cells of a 40³ grid, a 16-bit radix sort), so that
    KD-tree queries and table gathers touch memory in order."""
    lo = P.min(axis=0)
    span = float((P.max(axis=0) - lo).max())
    if not span > 0:
        return np.arange(P.shape[0])
    ij = np.minimum(((P - lo) * (40.0 / span)).astype(np.int64), 39)
    key = ((ij[:, 0] * 40 + ij[:, 1]) * 40 + ij[:, 2]).astype(np.uint16)
    return np.argsort(key, kind="stable")


def locate(V, F, points, *, max_distance_mm: float | None = None) -> SurfaceHit:
    """Exact closest points on a surface, one-off (use :class:`SurfaceLocator` for many calls).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    points : (k, 3) float64, mm
    max_distance_mm : float, optional
        Beyond it: face −1 and NaN.

    Returns
    -------
    SurfaceHit

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    >>> locate(V, [[0, 1, 2]], [[1.0, 1.0, 0.0]]).point.round(12).tolist()
    [[0.5, 0.5, 0.0]]
    """
    return SurfaceLocator(V, F).nearest(points, max_distance_mm=max_distance_mm)


def __getattr__(name: str):
    # UnfoldMap and its results moved to mapping/unfold_map.py; they build on SurfaceLocator
    # above, so they are re-exported lazily (an import at the top would be circular)
    if name in ("UnfoldMap", "UVMapping", "XYZMapping"):
        from cardiac_unfold.mapping import unfold_map

        return getattr(unfold_map, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
