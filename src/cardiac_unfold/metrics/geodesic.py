"""Geodesic distances on the 3D surface against straight-line distances on the 2D map.

* :class:`HeatGeodesics`: the heat method (Crane, Weischedel & Wardetzky 2013) with this project's
  kernels (cotangents, areas) and sparse solver (:mod:`cardiac_unfold.unfold.solvers`: PARDISO
  when installed, else SuperLU). Any number of sources — single vertices or vertex sets such as a
  vein's ostium — are solved together, with **one factorization of each of the two systems**.
  Approximate: on a ~10k-vertex hemisphere the distances are 0.5 % short on average (95 % within
  1.7 %), a little worse within a few edges of the source (tests/metrics/test_geodesic.py).
* :func:`exact_pairwise`: exact polyhedral geodesics between vertex pairs by edge flips
  (Sharp & Crane 2020, potpourri3d's ``EdgeFlipGeodesicSolver``, extra ``geodesic``): within
  0.01 % of the great-circle distance on the same hemisphere, about 10 ms per pair at 10k vertices.
* :func:`compare_distances`: for a set of landmark vertices, every pair's geodesic distance (3D)
  against the Euclidean distance of their ``uv`` (2D), with the best-fit line and Pearson's R
  (Karim et al. 2014, Fig. 10).
* :func:`farthest_point_sampling`, :func:`snap_to_vertices`, :func:`read_landmarks_csv`: where
  landmarks come from.

Why not potpourri3d's heat solver: with its precompiled Eigen factorization, 50 sources on a
100k-vertex mesh took 6.5–8.4 s on the benchmark machine, against ~2.7 s here
(``benchmarks/README.md``); the answers agree (mean relative error −0.56 % vs −0.51 % on the 10k
hemisphere). Its ``use_robust`` mode (intrinsic Delaunay) is what this implementation lacks; the
straight-line self-check of :meth:`HeatGeodesics.distances` catches the rare source for which
that matters (a boundary vertex of a mesh with many non-Delaunay edges).

References
----------
Crane K, Weischedel C, Wardetzky M. Geodesics in heat: a new approach to computing distance based
on heat flow. ACM Trans Graph 2013;32(5):152.

Sharp N, Crane K. You can find geodesic paths in triangle meshes by just flipping edges. ACM Trans
Graph 2020;39(6):249.

Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 2014;38(4):251-266. §2.2.3.4, §3.3, Fig. 10.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from cardiac_unfold.errors import InputFileError, LandmarkError, MeshError, OptionError, require
from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.core import as_faces, as_vertices
from cardiac_unfold.unfold import solvers, weights

METHODS = ("heat", "exact")


# ---------------------------------------------------------------------------------------------
# heat method
class HeatGeodesics:
    """Heat-method geodesic distance from vertices or vertex sets, many sources per factorization.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
        A consistently oriented, manifold triangle mesh (open or closed). Natural (Neumann)
        boundary conditions.
    t_coef : float
        Heat time t = t_coef · h², h the mean edge length (Crane et al.: 1 is the right choice on
        meshes of reasonable quality; smaller is not more accurate on irregular meshes).
    solver : {"auto", "pardiso", "superlu"}

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> m = phantoms.disc(radius_mm=10.0, n_vertices=800)
    >>> hg = HeatGeodesics(m.V, m.F)
    >>> D = hg.distances([0, [1, 2]])      # from vertex 0, and from the set {1, 2}
    >>> D.shape == (m.n_vertices, 2), float(D[0, 0])
    (True, 0.0)
    """

    def __init__(self, V, F, *, t_coef: float = 1.0, solver: str = "auto"):
        t_setup = time.perf_counter()
        self.V = as_vertices(V)
        self.F = as_faces(F, self.V.shape[0])
        if not (np.isfinite(t_coef) and t_coef > 0):
            raise OptionError(f"t_coef={t_coef!r}; expected a positive number")
        if solver not in solvers.SOLVERS:
            raise OptionError(f"unknown solver {solver!r}; use one of {', '.join(solvers.SOLVERS)}")
        self.solver = solver
        V, F = self.V, self.F
        n, m = V.shape[0], F.shape[0]
        cot = geometry.corner_cotangents(V, F)
        area = geometry.face_areas(V, F)
        if not (area > 0).any():
            raise MeshError("every triangle has zero area; the mesh is degenerate")
        # cotangent Laplacian (positive semi-definite): w_ij = (cot a + cot b) / 2, the one
        # kernel of unfold.weights (which sums cot a + cot b) halved
        self.L = (0.5 * weights.laplacian(n, F, weights.cotangent_weights(V, F, cot=cot))).tocsr()
        self.mass = np.bincount(F.ravel(), np.repeat(area / 3.0, 3), n)
        self.h = float(geometry.edge_lengths(V, F).mean())
        self.t = float(t_coef) * self.h**2
        # per-face gradient operator G (3m × n): grad u on face f = Σ_k u_k (N × e_k) / (2A),
        # e_k the edge opposite corner k; the weak divergence is G^T diag(A)
        N = geometry.face_normals(V, F)
        safe = np.where(area > 0, area, np.inf)
        g = np.stack(
            [
                np.cross(N, V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]]) / (2.0 * safe[:, None])
                for k in range(3)
            ],
            axis=1,
        )  # (m, corner, xyz)
        rows = np.broadcast_to(
            3 * np.arange(m)[:, None, None] + np.arange(3)[None, None, :], (m, 3, 3)
        )
        cols = np.broadcast_to(F[:, :, None], (m, 3, 3))
        self.G = sp.csr_matrix((g.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * m, n))
        self.Div = (self.G.T @ sp.diags(np.repeat(area, 3))).tocsr()
        self.timings: dict[str, float] = {"setup": time.perf_counter() - t_setup}
        #: columns solved again with a longer heat time by the last :meth:`distances` call,
        #: as (time factor, number of columns)
        self.retried: list[tuple[float, int]] = []

    @property
    def n_vertices(self) -> int:
        return int(self.V.shape[0])

    def _sources(self, sources) -> list[np.ndarray]:
        out = []
        for s in sources:
            a = np.atleast_1d(np.asarray(s))
            if a.size == 0 or not np.issubdtype(a.dtype, np.integer):
                raise LandmarkError(f"source {s!r} is not a vertex index or a non-empty index list")
            a = a.astype(np.int64).ravel()
            if a.min() < 0 or a.max() >= self.n_vertices:
                raise LandmarkError(
                    f"source vertex {int(a.max() if a.max() >= self.n_vertices else a.min())} is"
                    f" out of range; the mesh has {self.n_vertices} vertices"
                )
            out.append(np.unique(a))
        return out

    def distances(self, sources: Sequence, *, chunk: int = 16) -> np.ndarray:
        """Geodesic distance (mm) from each source to every vertex.

        Parameters
        ----------
        sources : sequence of int or of int arrays
            Each entry is one source: a vertex index, or a set of vertices (distance to the
            nearest of them, e.g. the boundary loop of an ostium).
        chunk : int
            Columns processed together in the gradient step (memory: ~ 72·m·chunk bytes).

        Returns
        -------
        D : (n, k) float64, mm
            ``D[:, c]`` is 0 on source c's vertices (the minimum is shifted to 0 there).

        Notes
        -----
        1. ``(M + tL) u = δ`` (one Cholesky factorization, k right-hand sides);
        2. ``X = −∇u / |∇u|`` per triangle;
        3. ``L φ = −div X`` (one more factorization; ``L`` regularised by 1e-10 of its mean
           diagonal, harmless because the weak divergence sums to zero), then φ is shifted so that
           its mean over the source vertices is 0.
        4. Self-check against the straight-line lower bound at 2000 vertices; failing columns
           are solved again with a 4× (then 16×) longer heat time (``retried``).
        """
        src = self._sources(sources)
        k = len(src)
        n = self.n_vertices
        if k == 0:
            return np.zeros((n, 0))
        t0 = time.perf_counter()
        Phi = self._solve(src, self.t, chunk)
        # Self-check: a geodesic is never shorter than the straight line. On meshes with many
        # non-Delaunay edges a source on the boundary can give a heat field that oscillates in
        # sign far away (the cotangent Laplacian is not an M-matrix) and distances that are far
        # too short (measured: 46 % on a twice-subdivided LASC mesh). Such columns are solved
        # again with a 4× (then 16×) longer heat time, which smooths the oscillation away.
        self.retried = []
        check = np.random.default_rng(0).choice(n, size=min(n, 2000), replace=False)
        for factor in (4.0, 16.0):
            bad = [c for c in range(k) if self._violates(Phi[:, c], src[c], check)]
            if not bad:
                break
            Phi[:, bad] = self._solve([src[c] for c in bad], factor * self.t, chunk)
            self.retried.append((factor, len(bad)))
        self.timings["distances_total"] = time.perf_counter() - t0
        return Phi

    def _violates(self, d: np.ndarray, s: np.ndarray, check: np.ndarray) -> bool:
        """Whether distances ``d`` from vertex set ``s`` are shorter than the straight line by
        more than 5 % + one edge at more than 0.5 % of the check vertices."""
        P = self.V[check]
        if s.size <= 16:
            e = np.sqrt(((P[:, None, :] - self.V[s][None, :, :]) ** 2).sum(axis=2)).min(axis=1)
        else:
            e, _ = cKDTree(self.V[s]).query(P)
        return bool(np.mean(d[check] < 0.95 * e - self.h) > 0.005)

    def _solve(self, src, t: float, chunk: int) -> np.ndarray:
        k = len(src)
        n, m = self.n_vertices, self.F.shape[0]
        t0 = time.perf_counter()
        B = np.zeros((n, k))
        for c, s in enumerate(src):
            B[s, c] = 1.0
        H = (sp.diags(self.mass) + t * self.L).tocsr()
        heat = solvers.solve(H, B, symmetric=True, solver=self.solver)
        U = heat.X
        t1 = time.perf_counter()
        rhs = np.empty((n, k))
        for c0 in range(0, k, max(1, int(chunk))):
            X = (self.G @ U[:, c0 : c0 + chunk]).reshape(m, 3, -1)
            nrm = np.linalg.norm(X, axis=1, keepdims=True)
            X /= -np.where(nrm > 0, nrm, np.inf)
            rhs[:, c0 : c0 + chunk] = self.Div @ X.reshape(3 * m, -1)
        t2 = time.perf_counter()
        eps = 1e-10 * float(self.L.diagonal().mean())
        K = (self.L + eps * sp.identity(n, format="csr")).tocsr()
        poisson = solvers.solve(K, rhs, symmetric=True, solver=self.solver)
        Phi = poisson.X
        for c, s in enumerate(src):
            Phi[:, c] -= Phi[s, c].mean()
        np.maximum(Phi, 0.0, out=Phi)
        for c, s in enumerate(src):
            Phi[s, c] = 0.0
        t3 = time.perf_counter()
        self.timings.update(
            {
                "heat_factorization": heat.factorization_s,
                "heat_solve": heat.solve_s,
                "gradient_divergence": t2 - t1,
                "poisson_factorization": poisson.factorization_s,
                "poisson_solve": poisson.solve_s,
                "solve_total": t3 - t0,
            }
        )
        self.last_solver = heat.solver
        return Phi

    def pairwise(self, vertices) -> np.ndarray:
        """Symmetric matrix of geodesic distances (mm) between vertices, ``(k, k)``.

        The heat method is not exactly symmetric; the mean of both directions is returned.
        """
        v = np.asarray(vertices, dtype=np.int64).ravel()
        D = self.distances(list(v))[v, :]
        D = 0.5 * (D + D.T)
        np.fill_diagonal(D, 0.0)
        return D


# ---------------------------------------------------------------------------------------------
# exact geodesics
class ExactGeodesics:
    """Exact polyhedral geodesics between vertices by edge flips (potpourri3d, extra ``geodesic``).

    Each pair's shortest edge path is straightened into a geodesic by intrinsic edge flips
    (Sharp & Crane 2020); the result is a locally shortest path — the global one in practice on
    atrial meshes. The solver (the intrinsic triangulation) is built once and reused.

    Raises
    ------
    MissingDependencyError
        potpourri3d is not installed (extra ``geodesic``).
    """

    def __init__(self, V, F):
        pp = require("potpourri3d", "geodesic", "exact geodesic distances")
        self.V = as_vertices(V)
        self.F = as_faces(F, self.V.shape[0])
        self._solver = pp.EdgeFlipGeodesicSolver(self.V, self.F)
        self._tree = None

    def _check(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=np.int64).ravel()
        if v.size and (v.min() < 0 or v.max() >= self.V.shape[0]):
            raise LandmarkError(f"landmark vertex out of range [0, {self.V.shape[0]})")
        return v

    def path_length(self, a: int, b: int) -> float:
        """Length (mm) of the geodesic between vertices ``a`` and ``b``."""
        if a == b:
            return 0.0
        path = self._solver.find_geodesic_path(int(a), int(b))
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())

    def pairwise(self, vertices) -> np.ndarray:
        """Symmetric matrix of geodesic distances (mm), ``(k, k)``; k(k−1)/2 paths."""
        v = self._check(vertices)
        D = np.zeros((v.size, v.size))
        for a in range(v.size):
            for b in range(a + 1, v.size):
                D[a, b] = D[b, a] = self.path_length(v[a], v[b])
        return D

    def to_set(self, sources, targets, *, candidates: int = 8, slack_mm: float = 2.0):
        """Geodesic distance (mm) from each source vertex to the nearest of ``targets``.

        Only the ``candidates`` targets nearest in 3D (and within ``slack_mm`` of the nearest) are
        tried: a geodesic is never shorter than the straight distance, and near an ostium the
        shortest geodesic ends at one of the nearest rim vertices.

        Returns
        -------
        distance_mm : (k,) float64
        nearest : (k,) int64, the target vertex reached
        """
        src = self._check(sources)
        tgt = self._check(targets)
        tree = cKDTree(self.V[tgt])
        k = int(min(candidates, tgt.size))
        dist, idx = tree.query(self.V[src], k=k)
        dist = dist.reshape(src.size, k)
        idx = idx.reshape(src.size, k)
        out = np.empty(src.size)
        near = np.empty(src.size, dtype=np.int64)
        for i in range(src.size):
            best, arg = np.inf, -1
            for d0, j in zip(dist[i], idx[i]):
                if d0 > dist[i, 0] + slack_mm or d0 >= best:
                    continue
                L = self.path_length(src[i], tgt[j])
                if L < best:
                    best, arg = L, tgt[j]
            out[i], near[i] = best, arg
        return out, near


def exact_pairwise(V, F, vertices) -> np.ndarray:
    """Exact geodesic distances (mm) between vertices by edge flips, ``(k, k)``
    (:class:`ExactGeodesics`; one-off)."""
    return ExactGeodesics(V, F).pairwise(vertices)


def have_exact() -> bool:
    """Whether exact geodesics are available (potpourri3d installed)."""
    try:
        import potpourri3d  # noqa: F401
    except ImportError:
        return False
    return True


# ---------------------------------------------------------------------------------------------
# comparison 3D vs 2D
@dataclass(frozen=True)
class LineFit:
    """Least-squares line ``y = slope·x + intercept`` and Pearson's correlation R.

    Attributes
    ----------
    slope, intercept : float
        In the units of y per unit of x, and of y.
    r : float
        Pearson's R (NaN for fewer than 3 points or constant data).
    n : int
    rmse : float
        Root-mean-square residual (units of y).
    """

    slope: float
    intercept: float
    r: float
    n: int
    rmse: float

    def to_dict(self) -> dict:
        return {
            "slope": self.slope,
            "intercept": self.intercept,
            "r": self.r,
            "n": self.n,
            "rmse": self.rmse,
        }


def fit_line(x, y) -> LineFit:
    """Best-fit line and Pearson's R of ``y`` against ``x`` (finite pairs only)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    nan = float("nan")
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return LineFit(nan, nan, nan, int(x.size), nan)
    xm, ym = x.mean(), y.mean()
    sxx = float(((x - xm) ** 2).sum())
    sxy = float(((x - xm) * (y - ym)).sum())
    syy = float(((y - ym) ** 2).sum())
    slope = sxy / sxx
    intercept = float(ym - slope * xm)
    res = y - (slope * x + intercept)
    return LineFit(
        slope,
        intercept,
        float(sxy / np.sqrt(sxx * syy)),
        int(x.size),
        float(np.sqrt((res**2).mean())),
    )


def ratio_summary(num, den) -> dict:
    """Mean, SD, median, min, max of ``num/den`` and its geometric mean and SD factor."""
    num = np.asarray(num, dtype=np.float64)
    den = np.asarray(den, dtype=np.float64)
    keep = np.isfinite(num) & np.isfinite(den) & (den > 0) & (num > 0)
    r = num[keep] / den[keep]
    if r.size == 0:
        nan = float("nan")
        return {
            "n": 0,
            "mean": nan,
            "sd": nan,
            "median": nan,
            "min": nan,
            "max": nan,
            "geometric_mean": nan,
            "geometric_sd_factor": nan,
        }
    lg = np.log(r)
    return {
        "n": int(r.size),
        "mean": float(r.mean()),
        "sd": float(r.std(ddof=1)) if r.size > 1 else 0.0,
        "median": float(np.median(r)),
        "min": float(r.min()),
        "max": float(r.max()),
        "geometric_mean": float(np.exp(lg.mean())),
        "geometric_sd_factor": float(np.exp(lg.std(ddof=1))) if r.size > 1 else 1.0,
    }


@dataclass(frozen=True, eq=False)
class DistanceComparison:
    """Every landmark pair's geodesic distance on the surface against its distance on the map.

    Attributes
    ----------
    vertices : (k,) int64
        Landmark vertices.
    pairs : (p, 2) int64
        Positions in ``vertices`` of each pair (i < j).
    d3_mm : (p,) float64, mm
        Geodesic distance on the 3D surface.
    d2_mm : (p,) float64, mm
        Euclidean distance between the pair's ``uv`` points (the straight line on the map).
    fit : LineFit
        ``d2_mm`` against ``d3_mm``.
    ratio : dict
        :func:`ratio_summary` of d2/d3.
    method : str
        ``"heat"`` or ``"exact"``.
    """

    vertices: np.ndarray = field(repr=False)
    pairs: np.ndarray = field(repr=False)
    d3_mm: np.ndarray = field(repr=False)
    d2_mm: np.ndarray = field(repr=False)
    fit: LineFit
    ratio: dict
    method: str

    def to_dict(self, *, arrays: bool = True) -> dict:
        out = {
            "n_landmarks": int(self.vertices.size),
            "n_pairs": int(self.pairs.shape[0]),
            "method": self.method,
            "fit_2d_vs_3d": self.fit.to_dict(),
            "ratio_2d_over_3d": self.ratio,
        }
        if arrays:
            out.update(
                {
                    "landmark_vertices": self.vertices.tolist(),
                    "pairs": self.pairs.tolist(),
                    "geodesic_3d_mm": self.d3_mm.tolist(),
                    "euclidean_2d_mm": self.d2_mm.tolist(),
                }
            )
        return out


def compare_distances(
    V,
    F,
    uv,
    vertices,
    *,
    method: str = "heat",
    D3: np.ndarray | None = None,
    geodesics: HeatGeodesics | None = None,
) -> DistanceComparison:
    """Geodesic (3D) against map (2D) distance for every pair of landmark vertices.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm
    vertices : (k,) int
        Landmark vertices (k ≥ 2; duplicates are dropped).
    method : {"heat", "exact"}
        See the module notes. Ignored when ``D3`` is given.
    D3 : (k, k) float64, mm, optional
        Precomputed geodesic distances between ``vertices`` (e.g. one heat solve shared by many
        landmark sets).
    geodesics : HeatGeodesics, optional
        A solver to reuse for ``method="heat"``.

    Returns
    -------
    DistanceComparison

    Raises
    ------
    LandmarkError
        Fewer than two distinct landmarks, or an index out of range.
    OptionError
        Unknown method.

    Examples
    --------
    >>> import numpy as np
    >>> from cardiac_unfold import phantoms
    >>> m = phantoms.square(side_mm=20.0, n_vertices=400)
    >>> c = compare_distances(m.V, m.F, m.V[:, :2], [0, 100, 200, 300])
    >>> c.pairs.shape, round(c.fit.r, 2), bool(abs(c.ratio["mean"] - 1) < 0.05)
    ((6, 2), 1.0, True)
    """
    if method not in METHODS:
        raise OptionError(f"unknown geodesic method {method!r}; use one of {', '.join(METHODS)}")
    V = as_vertices(V)
    F = as_faces(F, V.shape[0])
    uv = np.asarray(uv, dtype=np.float64)
    if uv.shape != (V.shape[0], 2):
        raise MeshError(f"uv has shape {uv.shape}; expected ({V.shape[0]}, 2)")
    v = np.asarray(vertices).ravel()
    if v.size and not np.issubdtype(v.dtype, np.integer):
        raise LandmarkError(f"landmark vertices must be integers; got dtype {v.dtype}")
    v = v.astype(np.int64)
    _, first = np.unique(v, return_index=True)
    v = v[np.sort(first)]
    if v.size < 2:
        raise LandmarkError(f"{v.size} distinct landmark(s); at least 2 are needed for distances")
    if v.min() < 0 or v.max() >= V.shape[0]:
        raise LandmarkError(f"landmark vertex out of range [0, {V.shape[0]})")
    if D3 is None:
        if method == "exact":
            D3 = exact_pairwise(V, F, v)
        else:
            D3 = (geodesics or HeatGeodesics(V, F)).pairwise(v)
    D3 = np.asarray(D3, dtype=np.float64)
    if D3.shape != (v.size, v.size):
        raise MeshError(f"D3 has shape {D3.shape}; expected ({v.size}, {v.size})")
    a, b = np.triu_indices(v.size, k=1)
    d3 = D3[a, b]
    d2 = np.linalg.norm(uv[v[a]] - uv[v[b]], axis=1)
    return DistanceComparison(
        vertices=v,
        pairs=np.stack([a, b], axis=1).astype(np.int64),
        d3_mm=d3,
        d2_mm=d2,
        fit=fit_line(d3, d2),
        ratio=ratio_summary(d2, d3),
        method=method,
    )


# ---------------------------------------------------------------------------------------------
# landmarks
def farthest_point_sampling(P, k: int, *, start: int | None = None) -> np.ndarray:
    """Indices of ``k`` points of ``P`` spread out by farthest-point sampling (Euclidean, 3D).

    Deterministic: starts at ``start`` or, by default, at the point nearest the centroid of
    ``P``; then repeatedly adds the point farthest from those chosen. O(k·len(P)).

    Parameters
    ----------
    P : (p, 3) float64, mm
    k : int
        Number of samples (at most p).

    Returns
    -------
    (min(k, p),) int64, indices into P
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    k = int(min(max(k, 0), P.shape[0]))
    if k == 0:
        return np.zeros(0, dtype=np.int64)
    if start is None:
        start = int(np.argmin(np.linalg.norm(P - P.mean(axis=0), axis=1)))
    chosen = [int(start)]
    d = np.linalg.norm(P - P[start], axis=1)
    for _ in range(k - 1):
        nxt = int(np.argmax(d))
        chosen.append(nxt)
        d = np.minimum(d, np.linalg.norm(P - P[nxt], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def snap_to_vertices(V, points) -> tuple[np.ndarray, np.ndarray]:
    """Nearest vertex of each point (KD-tree) and its distance (mm).

    Returns
    -------
    vertices : (k,) int64
    distance_mm : (k,) float64
    """
    P = np.asarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or not np.isfinite(P).all():
        raise LandmarkError(f"landmark points have shape {P.shape}; expected (k, 3) finite mm")
    d, i = cKDTree(np.asarray(V)).query(P)
    return i.astype(np.int64), d.astype(np.float64)


@dataclass(frozen=True, eq=False)
class Landmarks:
    """Landmarks read from a CSV file.

    Attributes
    ----------
    points : (k, 3) float64 mm, or None when the file gives vertex ids
    vertices : (k,) int64, or None when the file gives points
    groups : (k,) str
        The ``group`` (or ``region``) column, "landmarks" when absent.
    """

    points: np.ndarray | None
    vertices: np.ndarray | None
    groups: np.ndarray

    def resolve(self, V, *, max_distance_mm: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        """Vertex of each landmark on the mesh ``V`` and its snap distance (mm).

        Raises
        ------
        LandmarkError
            A vertex id out of range, or a point farther than ``max_distance_mm`` from every
            vertex (it is not on this surface: wrong file, or another coordinate system).
        """
        n = np.asarray(V).shape[0]
        if self.vertices is not None:
            bad = (self.vertices < 0) | (self.vertices >= n)
            if bad.any():
                raise LandmarkError(
                    f"landmark vertex id {int(self.vertices[bad][0])} is out of range; the unfold"
                    f" has {n} vertices (ids are 0-based)"
                )
            return self.vertices.copy(), np.zeros(self.vertices.size)
        v, d = snap_to_vertices(V, self.points)
        far = d > max_distance_mm
        if far.any():
            i = int(np.flatnonzero(far)[0])
            raise LandmarkError(
                f"landmark {i} at ({', '.join(f'{x:.2f}' for x in self.points[i])}) is {d[i]:.1f} mm from the"
                f" nearest vertex (> {max_distance_mm:g} mm): it is not on this surface; check the"
                " file and that the landmarks are in the mesh's coordinates (mm)"
            )
        return v, d


def read_landmarks_csv(path) -> Landmarks:
    """Read landmarks: a CSV with header ``x,y,z`` (mm) or ``vertex`` (0-based id), and optionally
    ``group`` (or ``region``) naming the set each landmark belongs to.

    Raises
    ------
    InputFileError
        Missing file, no recognised header, or non-numeric values (the message names the line).
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"landmark file '{p}' does not exist")
    with p.open(newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputFileError(f"{p}: empty landmark file; expected a header x,y,z or vertex")
    head = [c.strip().lower() for c in rows[0]]
    gcol = next((head.index(c) for c in ("group", "region", "set") if c in head), None)
    if all(c in head for c in ("x", "y", "z")):
        cols, kind = [head.index(c) for c in ("x", "y", "z")], "xyz"
    else:
        vc = next((head.index(c) for c in ("vertex", "vertex_id", "id") if c in head), None)
        if vc is None:
            raise InputFileError(
                f"{p}: header {rows[0]} has neither x,y,z nor vertex; expected e.g. 'x,y,z' or"
                " 'vertex' (0-based vertex id), optionally with a 'group' column"
            )
        cols, kind = [vc], "vertex"
    vals, groups = [], []
    for ln, r in enumerate(rows[1:], start=2):
        try:
            vals.append([float(r[c]) for c in cols])
        except (ValueError, IndexError) as exc:
            raise InputFileError(f"{p}, line {ln}: {r} is not numeric in {kind} columns") from exc
        groups.append(r[gcol].strip() if gcol is not None and gcol < len(r) else "landmarks")
    if not vals:
        raise InputFileError(f"{p}: no landmark rows after the header")
    a = np.asarray(vals)
    if not np.isfinite(a).all():
        raise InputFileError(f"{p}: NaN or inf in the landmark coordinates")
    g = np.asarray(groups, dtype=object)
    if kind == "xyz":
        return Landmarks(points=a, vertices=None, groups=g)
    if not np.all(a == np.round(a)):
        raise InputFileError(f"{p}: vertex ids must be integers")
    return Landmarks(points=None, vertices=a[:, 0].astype(np.int64), groups=g)


__all__ = [
    "METHODS",
    "HeatGeodesics",
    "ExactGeodesics",
    "exact_pairwise",
    "have_exact",
    "LineFit",
    "fit_line",
    "ratio_summary",
    "DistanceComparison",
    "compare_distances",
    "farthest_point_sampling",
    "snap_to_vertices",
    "Landmarks",
    "read_landmarks_csv",
]
