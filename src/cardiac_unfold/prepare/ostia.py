"""Find a pulmonary-vein (or appendage) ostium from one point on or in the vein.

Method (geodesic rings)
-----------------------
Given a point anywhere on or inside a vein, from its ostium to its far end:

1. **seed**: the nearest surface vertex (it must lie within ``max_distance_mm``, default 15 mm, of
   the point, so a point on the vein's centreline is accepted);
2. **sources**: if the surface around the seed is tubular (within ``axis_radius_mm`` = 5 mm the
   vertex normals are perpendicular to one axis: smallest/middle eigenvalue of their scatter
   < ``tube_ratio`` = 0.3), the rings start from the vein's cross-section through the seed (the
   plane through it perpendicular to that axis, the section piece nearest the seed, accepted if
   its equivalent radius is < 15 mm); otherwise (a seed on a vein's end cap) from the seed itself;
3. **geodesic distance** ``d`` from the sources by the heat method (Crane et al. 2013;
   potpourri3d's ``MeshHeatMethodDistanceSolver``, factorised once per mesh and reused for every
   vein);
4. **ring profile**: for levels ``t = δ, 2δ, ...`` (δ = max(0.75 mm, half the mean edge)) the
   *body-side ring* is the boundary of the largest connected part of ``{d > t}`` (the body and
   everything on it; the vein's far end beyond a mid-vein seed is a smaller, separate part). Its
   perimeter ``P(t)`` is measured exactly on the mesh (``d`` interpolated linearly along edges) and
   expressed as an equivalent radius ``r(t) = P / 2π``;
5. **ostium**: with the slope ``s = dr/dt`` (``r`` Gaussian-smoothed, σ = ``sigma_mm`` = 1 mm):
   along a vein ``s`` stays low (0 in a tube, ≈ 0.3–0.5 in a funnel-shaped vein, negative at a
   neck); where the vein opens into the body the ring becomes a geodesic circle on the wall and
   ``s`` rises towards 1 and beyond. Walking out from the seed, once ``s`` has been below
   ``tube_slope`` = 0.75 (the lowest slope so far is ``s_min``), the *flare* is the first level
   where ``s ≥ max(flare_slope, s_min + rise)`` = max(0.85, s_min + 0.35) and ``s`` stays above
   ``(s_min + flare_slope) / 2`` for ``sustain_mm`` = 5 mm (a bump or a bifurcation that
   flattens again is passed over). The ostium is the *onset* of that flare: walking back, the
   last level where ``s ≤ s_min + onset · (s_flare − s_min)``, ``onset`` = 0.4. When no flare
   of the whole profile reaches ``flare_slope``, the test is repeated with
   ``weak_flare_slope`` = 0.75 (a vein or appendage next to another protrusion: its rings run
   into the neighbour as they open, which slows the flare);
6. **plane**: the ring at that level is fitted with a plane (PCA, length-weighted): centroid, unit
   normal (from the body into the vein) and equivalent radius. A ring that cuts off more than
   25 % of the surface, or is wider than 0.7 × the LA's equivalent radius √(area/4π), is the body,
   not a vein: :class:`~cardiac_unfold.errors.LandmarkError`.

``weak_flare_slope`` was chosen by leave-one-out over the LA phantom family and the labelled
real atria in ``../shared/data`` (LASC b002 mesh and label volume, Nuñez et al.;
``benchmarks/prepare_loo.py``): without it (0.85 alone) the common-trunk phantom's appendage,
whose flare, slowed by the trunk beside it, stays below 0.85 (0.80 finds it), is missed; a single threshold of
0.55-0.75 finds the same openings but moves the rings of the real atria (and makes the automatic
MV of the CARTO-like phantom run into its appendage). The other thresholds were set on the
phantom and on b002 and Nuñez. See ``docs/prepare.md`` for the measured errors. A seed on the body,
or on a short, wide vein without a tube stretch, gives a
:class:`~cardiac_unfold.errors.LandmarkError` that says to move the point onto the vein.

References
----------
Crane K, Weischedel C, Wardetzky M. Geodesics in heat. ACM TOG 32(5), 2013.
Karim R et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 38(4), 2014 (§2.1.4: the manual cuts this replaces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from cardiac_unfold.errors import LandmarkError, OptionError, require
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import face_areas, vertex_normals
from cardiac_unfold.mesh.topology import (
    directed_edges,
    edge_connected_components,
    edge_topology,
    interior_halfedge_pairs,
    unique_edges,
)

__all__ = ["OstiumRing", "OstiumFinder", "find_ostium", "ring_profile", "WEAK_FLARE_SLOPE"]

#: The flare threshold taken when no flare of a profile reaches ``flare_slope`` (module
#: docstring, step 5), chosen by leave-one-out (``benchmarks/prepare_loo.py``, docs/prepare.md).
WEAK_FLARE_SLOPE = 0.75


@dataclass(frozen=True, eq=False)
class OstiumRing:
    """An ostium found from a seed point.

    Attributes
    ----------
    name : str
    seed_vertex : int
        Surface vertex nearest the given point.
    seed_offset_mm : float, mm
        Distance from the given point to that vertex.
    distance_mm : float, mm
        Geodesic distance from the seed to the ostium ring.
    centroid : (3,) float64, mm
        Length-weighted centroid of the ring.
    normal : (3,) float64
        Unit normal of the ring's plane, pointing from the body into the vein (seed side).
    radius_mm : float, mm
        Equivalent radius of the ring, perimeter / 2π.
    ring : (k, 3) float64, mm
        Midpoints of the ring's segments (unordered).
    vein_faces : (m,) bool
        Faces on the vein side of the ring (geodesic distance from the seed below the ring level
        and not attached to the body).
    profile_t, profile_r : (s,) float64, mm
        The ring profile: level and equivalent radius (for plots and diagnostics).
    source : str
        ``"section"``: the rings grew from the vein's cross-section through the seed (the seed is
        on a tube); ``"point"``: from the seed vertex itself (e.g. on a vein's end cap).
    """

    name: str
    seed_vertex: int
    seed_offset_mm: float
    distance_mm: float
    centroid: np.ndarray
    normal: np.ndarray
    radius_mm: float
    ring: np.ndarray
    vein_faces: np.ndarray
    profile_t: np.ndarray
    profile_r: np.ndarray
    source: str = "point"


def _ring_at(V, F, E, d, t, fmin=None, fmax=None):
    """Body side of level t: (body vertex mask, segment endpoints (k, 2, 3)).

    ``fmin``/``fmax`` (per-face min/max of ``d``) may be given to skip faces away from the level."""
    above = d > t
    if not above.any():
        return above, np.empty((0, 2, 3))
    body = _largest_part(above, E[above[E[:, 0]] & above[E[:, 1]]])
    if fmin is None:
        cand = np.arange(F.shape[0])
    else:
        cand = np.flatnonzero((fmin <= t) & (fmax > t))
    Fm = F[cand]
    b = body[Fm]
    # a face with a body vertex and another vertex above t would join that vertex to the body:
    # on these faces body and above coincide, so the ring is where they cross t
    Fm = Fm[b.any(axis=1) & ~b.all(axis=1)]
    seg = _crossing_segments(V, Fm, d, t)
    return body, seg


def ring_profile(V, F, d, levels, *, edges=None):
    """Equivalent radius ``P / 2π`` (mm) of the body-side ring of ``d`` at each level.

    All levels at once: the number of connected parts of ``{d > t}`` at every level comes from
    one maximum spanning forest of the edges weighted by ``min(d_i, d_j)`` (its edges heavier
    than ``t`` span the parts of ``{d > t}``, so the count is the vertices above ``t`` minus
    those forest edges); where ``{d > t}`` is one part, the ring is every face crossing ``t``
    and all those levels' segments are measured in one vectorised pass over the (face, level)
    crossings. Only the levels where ``{d > t}`` falls apart (beyond other protrusions' ends)
    take the per-level connected components of :func:`_ring_at`. The result is the same,
    bit for bit, as :func:`_ring_at` at each level (``tests/prepare/test_ostia.py``).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    d : (n,) float64, mm
        Geodesic distance from a seed.
    levels : (s,) float64, mm

    Returns
    -------
    (s,) float64, mm
    """
    E = unique_edges(F) if edges is None else edges
    return _ring_radii(V, F, E, d, levels, _superlevel_forest(d, E))


def _ring_radii(V, F, E, d, levels, forest):
    """:func:`ring_profile` with the spanning forest of ``d`` given (one per distance field)."""
    levels = np.asarray(levels, dtype=np.float64).reshape(-1)
    out = np.zeros(levels.size)
    if levels.size == 0:
        return out
    order = np.argsort(levels, kind="stable")
    ts = levels[order]
    dF = d[F]
    fmin, fmax = dF.min(axis=1), dF.max(axis=1)
    tree_e, tree_w = forest
    ds = np.sort(d)
    parts = ((d.size - np.searchsorted(ds, ts, side="right"))
             - (tree_w.size - np.searchsorted(tree_w, ts, side="right")))
    # (face, level) crossings fmin <= t < fmax, level-major and faces ascending within a level:
    # the order _ring_at measures and sums them in
    lo = np.searchsorted(ts, fmin, side="left")
    hi = np.searchsorted(ts, fmax, side="left")
    cnt = hi - lo
    face = np.repeat(np.arange(F.shape[0]), cnt)
    lev = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(face.size)
    srt = np.argsort(lev, kind="stable")
    face, lev = face[srt], lev[srt]
    length = np.linalg.norm(np.diff(_crossing_segments(V, F[face], d, ts[lev]), axis=1)[:, 0],
                            axis=1)
    bounds = np.searchsorted(lev, np.arange(ts.size + 1))
    r = np.empty(ts.size)
    for i in range(ts.size):  # one sum per level, in np.sum's order as _ring_at's
        seg_len = length[bounds[i]:bounds[i + 1]]
        if parts[i] > 1:
            # {d > t} falls apart: only the faces crossing t on its largest part are the ring
            t = ts[i]
            body = _largest_part(d > t, tree_e[np.searchsorted(tree_w, t, side="right"):])
            seg_len = seg_len[body[F[face[bounds[i]:bounds[i + 1]]]].any(axis=1)]
        r[i] = seg_len.sum() / (2 * np.pi)
    out[order] = r
    return out


def _largest_part(above, edges):
    """Vertex mask of the largest connected part of ``above`` joined by ``edges`` (pairs of
    vertices above; the part with the lowest vertex first among equally large ones)."""
    n = above.size
    G = sp.coo_matrix((np.ones(edges.shape[0], dtype=np.int8), (edges[:, 0], edges[:, 1])),
                      shape=(n, n))
    _, lab = connected_components(G, directed=False)
    return above & (lab == np.argmax(np.bincount(lab[above])))


def _superlevel_forest(d, E):
    """A maximum spanning forest of the edges weighted by ``min(d_i, d_j)``: its edges (k, 2)
    and weights (k,), by weight ascending. An edge lies in ``{d > t}`` exactly when its weight
    is above ``t``, and the forest's edges above ``t`` span the same connected parts of
    ``{d > t}`` as all of them (Kruskal): so the parts at level ``t`` number the vertices above
    ``t`` minus these edges above ``t``."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    n = d.shape[0]
    w = np.minimum(d[E[:, 0]], d[E[:, 1]])
    # heaviest edge first as the smallest key; ranks are exact and keep the order of w
    by_w = np.argsort(-w, kind="stable")
    key = np.empty(w.size)
    key[by_w] = np.arange(1, w.size + 1)
    T = minimum_spanning_tree(sp.coo_matrix((key, (E[:, 0], E[:, 1])), shape=(n, n)).tocsr())
    picked = by_w[np.asarray(T.data, dtype=np.int64) - 1][::-1]  # weight ascending
    idx = picked[np.argsort(w[picked], kind="stable")]
    return E[idx], w[idx]


def _crossing_segments(V, Fm, d, t):
    """(k, 2, 3) segment of level ``t`` (per face, or one for all) across faces ``Fm`` that
    cross it (some vertex above, some not): the two points where ``d`` interpolated linearly
    along the face's edges equals ``t``."""
    above = d[Fm] > (t[:, None] if np.ndim(t) else t)
    pts = np.empty((Fm.shape[0], 3, 3))
    cross = np.zeros((Fm.shape[0], 3), dtype=bool)
    for k in range(3):
        i, j = Fm[:, k], Fm[:, (k + 1) % 3]
        c = above[:, k] != above[:, (k + 1) % 3]
        cross[:, k] = c
        di, dj = d[i], d[j]
        den = np.where(c, di - dj, 1.0)
        w = np.clip((di - t) / np.where(np.abs(den) < 1e-300, 1.0, den), 0.0, 1.0)
        pts[:, k] = V[i] + w[:, None] * (V[j] - V[i])
    # each crossing face crosses exactly two of its edges
    order = np.argsort(~cross, axis=1, kind="stable")[:, :2]
    return np.take_along_axis(pts, order[:, :, None], axis=1)


class OstiumFinder:
    """Reusable ostium finder for one closed surface (the heat-method solver is built once).

    Parameters
    ----------
    mesh : Mesh
        Closed LA surface (mm).
    step_mm : float, mm, optional
        Spacing of the ring levels (default: half the mean edge length, at least 0.75 mm).
    sigma_mm : float, mm
        Smoothing of the ring profile before its slope is taken (1 mm).
    tube_slope, flare_slope, rise, sustain_mm, onset : float
        The flare test of the module docstring (0.75, 0.85, 0.35, 5 mm, 0.4).
    weak_flare_slope : float
        The flare threshold when no flare reaches ``flare_slope`` (0.75; step 5).

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.la(closed=True, edge_mm=2.0)
    >>> o = ph.ostia["LSPV"]
    >>> ring = OstiumFinder(ph.mesh).find(o.center + 10 * o.normal, name="LSPV")
    >>> bool(np.linalg.norm(ring.centroid - o.center) < 4.0)
    True
    """

    def __init__(self, mesh: Mesh, *, step_mm: float | None = None, sigma_mm: float = 1.0,
                 tube_slope: float = 0.75, flare_slope: float = 0.85, rise: float = 0.35,
                 sustain_mm: float = 5.0, onset: float = 0.4,
                 weak_flare_slope: float = WEAK_FLARE_SLOPE):
        pp3d = require("potpourri3d", "geodesic", "finding ostia from vein points (--pv)")
        self.mesh = mesh
        self.V = np.asarray(mesh.V)
        self.F = np.asarray(mesh.F)
        topo = edge_topology(self.F)
        self.E = topo.edges
        self._pairs = interior_halfedge_pairs(self.F, topo)  # the faces on each interior edge
        self._pair_edge = directed_edges(self.F)[self._pairs[:, 0]]  # that edge's two vertices
        mean_edge = float(np.linalg.norm(self.V[self.E[:, 0]] - self.V[self.E[:, 1]], axis=1).mean())
        self.step_mm = float(step_mm) if step_mm is not None else max(0.75, 0.5 * mean_edge)
        if not self.step_mm > 0:
            raise OptionError(f"step_mm={self.step_mm:g}; expected a positive level spacing in mm")
        if not (0 < tube_slope <= flare_slope and 0 <= onset <= 1 and sigma_mm > 0
                and tube_slope <= weak_flare_slope):
            raise OptionError(
                f"ring-profile thresholds tube_slope={tube_slope}, flare_slope={flare_slope},"
                f" weak_flare_slope={weak_flare_slope}, onset={onset}, sigma_mm={sigma_mm}: need"
                " 0 < tube_slope <= flare_slope, tube_slope <= weak_flare_slope, 0 <= onset <= 1,"
                " sigma_mm > 0"
            )
        self.weak_flare_slope = float(weak_flare_slope)
        self.sigma_mm = float(sigma_mm)
        self.tube_slope = float(tube_slope)
        self.flare_slope = float(flare_slope)
        self.rise = float(rise)
        self.sustain_mm = float(sustain_mm)
        self.onset = float(onset)
        self.axis_radius_mm = 5.0
        self.tube_ratio = 0.3
        self.max_section_radius_mm = 15.0
        self.max_area_fraction = 0.25
        self.max_radius_fraction = 0.7
        self._solver = pp3d.MeshHeatMethodDistanceSolver(self.V, self.F)
        self._normals = vertex_normals(self.V, self.F)

    def nearest_vertex(self, point) -> tuple[int, float]:
        """The surface vertex nearest a point and its distance (mm)."""
        # a few queries per mesh: a scan of the vertices (no KD-tree, whose scipy.spatial import
        # alone costs a quarter of the bare numpy + scipy.sparse start-up)
        d2 = ((self.V - np.asarray(point, dtype=np.float64).reshape(3)) ** 2).sum(axis=1)
        v = int(np.argmin(d2))
        return v, float(np.sqrt(d2[v]))

    def distance(self, vertex: int) -> np.ndarray:
        """Geodesic (heat-method) distance in mm from one vertex to every vertex."""
        d = np.asarray(self._solver.compute_distance(int(vertex)), dtype=np.float64)
        d[int(vertex)] = 0.0
        return np.maximum(d, 0.0)

    def find(self, point, *, name: str = "vein", max_distance_mm: float = 15.0) -> OstiumRing:
        """Find the ostium of the vein (or appendage) that ``point`` lies on or in.

        Parameters
        ----------
        point : (3,) float, mm
            On the vein wall or inside its lumen, anywhere from the ostium to the far end.
        name : str
            Used in messages and in the result.
        max_distance_mm : float, mm
            The point must be this close to the surface (default 15 mm, a vein's diameter).

        Raises
        ------
        LandmarkError
            The point is too far from the surface, or no ostium is found along the vein.
        """
        p = np.asarray(point, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise OptionError(f"{name} point {point!r} is not three finite coordinates in mm")
        seed, off = self.nearest_vertex(p)
        if off > max_distance_mm:
            raise LandmarkError(
                f"{name} point ({', '.join(f'{x:.1f}' for x in p)}) is {off:.1f} mm from the surface"
                f" (limit {max_distance_mm:g} mm); give a point on or in the {name} (--pv {name}:X,Y,Z)"
            )
        d = self.distance(seed)
        axis, tubular = self._local_axis(d)
        source = "point"
        if tubular:
            ring_src = self._section_sources(p, int(seed), axis)
            if ring_src is not None:
                d = np.maximum(np.asarray(self._solver.compute_distance_multisource(ring_src),
                                          dtype=np.float64), 0.0)
                d[ring_src] = 0.0
                source = "section"
        t, r, k = self._scan(d, name, p)
        t_star = float(t[k])
        body, seg = _ring_at(self.V, self.F, self.E, d, t_star)
        mid = 0.5 * (seg[:, 0] + seg[:, 1])
        w = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        c = (mid * w[:, None]).sum(axis=0) / w.sum()
        X = (mid - c) * np.sqrt(w)[:, None]
        _, U = np.linalg.eigh(X.T @ X)
        n = U[:, 0]
        # vein side: faces not in the body part at that level
        vein_faces = ~body[self.F].all(axis=1)
        A = face_areas(self.V, self.F)
        frac = float(A[vein_faces].sum() / A.sum())
        r_ring = float(w.sum() / (2 * np.pi))
        r_body = float(np.sqrt(A.sum() / (4 * np.pi)))
        if frac > self.max_area_fraction or r_ring > self.max_radius_fraction * r_body:
            raise LandmarkError(
                f"the {name} point ({', '.join(f'{x:.1f}' for x in p)}) seems to be on the LA body,"
                f" not on a vein: the only ring found (radius {r_ring:.1f} mm, the LA's equivalent"
                f" radius is {r_body:.1f} mm) cuts off {100 * frac:.0f}% of the surface; give a"
                f" point on the {name} itself, between its ostium and its far end"
                f" (--pv {name}:X,Y,Z)"
            )
        vc = self.V[self.F[vein_faces]].mean(axis=(0, 1)) if vein_faces.any() else self.V[seed]
        if n @ (vc - c) < 0:
            n = -n
        return OstiumRing(
            name=name, seed_vertex=int(seed), seed_offset_mm=float(off), distance_mm=t_star,
            centroid=c, normal=n, radius_mm=float(w.sum() / (2 * np.pi)), ring=mid,
            vein_faces=vein_faces, profile_t=t[: k + 1].copy(), profile_r=r[: k + 1].copy(),
            source=source,
        )

    def _local_axis(self, d: np.ndarray):
        """Axis of the vein at the seed: the direction the normals within ``axis_radius_mm`` are
        perpendicular to (smallest eigenvector of their scatter). Tubular when that eigenvalue is
        below ``tube_ratio`` times the middle one (a cylinder gives 0, a sphere cap ~1)."""
        near = d < self.axis_radius_mm
        N = self._normals[near]
        M = N.T @ N / max(1, N.shape[0])
        w, U = np.linalg.eigh(M)
        return U[:, 0], bool(w[0] < self.tube_ratio * w[1])

    def _section_sources(self, p: np.ndarray, seed: int, axis: np.ndarray):
        """Vertices along the cross-section of the vein through the seed (plane ⊥ axis), or None."""
        V, F = self.V, self.F
        q = V[seed]
        s = (V - q) @ axis
        s[np.abs(s) < 1e-9] = 1e-9
        pos = s > 0
        crossed = pos[F].any(axis=1) & ~pos[F].all(axis=1)
        fidx = np.flatnonzero(crossed)
        if fidx.size < 3:
            return None
        # faces of the section linked through shared crossed edges
        e = self._pair_edge
        through = self._pairs[pos[e[:, 0]] != pos[e[:, 1]]]
        lab = edge_connected_components(F, crossed, pairs=through)[fidx]
        # the component of the face nearest the seed vertex
        fc = V[F[fidx]].mean(axis=1)
        target = lab[int(np.argmin(np.linalg.norm(fc - q, axis=1)))]
        comp = fidx[lab == target]
        # a vein section is a small closed ring; a section that runs into the body is not
        Fc = F[comp]
        pts = np.zeros((comp.size, 3, 3))
        cr = np.zeros((comp.size, 3), dtype=bool)
        for k in range(3):
            i, j = Fc[:, k], Fc[:, (k + 1) % 3]
            cr[:, k] = pos[i] != pos[j]
            w = np.where(cr[:, k], s[i] / np.where(cr[:, k], s[i] - s[j], 1.0), 0.0)
            pts[:, k] = V[i] + w[:, None] * (V[j] - V[i])
        order = np.argsort(~cr, axis=1, kind="stable")[:, :2]
        seg = np.take_along_axis(pts, order[:, :, None], axis=1)
        if np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum() / (2 * np.pi) > self.max_section_radius_mm:
            return None
        verts = np.unique(F[comp])
        return verts.astype(np.int64)

    def _scan(self, d: np.ndarray, name: str, p: np.ndarray):
        """Walk the levels; return (levels, radii, index of the ostium level)."""
        dt = self.step_mm
        levels = np.arange(dt, float(d.max()), dt)
        r = np.empty(0)
        margin = int(np.ceil((self.sustain_mm + 3 * self.sigma_mm) / dt)) + 1
        chunk = 8
        forest = _superlevel_forest(d, self.E)
        while True:
            n0 = r.size
            n1 = min(levels.size, n0 + chunk)
            if n1 > n0:
                r = np.r_[r, _ring_radii(self.V, self.F, self.E, d, levels[n0:n1], forest)]
            complete = r.size == levels.size
            k = _detect_ostium(levels[: r.size], r, sigma_mm=self.sigma_mm,
                               tube_slope=self.tube_slope, flare_slope=self.flare_slope,
                               rise=self.rise, sustain_mm=self.sustain_mm,
                               onset=self.onset, limit=None if complete else r.size - margin)
            if k is not None:
                return levels[: r.size], r, k
            if complete:
                break
        if self.weak_flare_slope < self.flare_slope:
            # no flare reached flare_slope: a weaker one (a vein beside another protrusion, whose
            # rings run into it as they open) is taken on the same, complete profile
            k = _detect_ostium(levels, r, sigma_mm=self.sigma_mm, tube_slope=self.tube_slope,
                               flare_slope=self.weak_flare_slope, rise=self.rise,
                               sustain_mm=self.sustain_mm, onset=self.onset)
            if k is not None:
                return levels, r, k
        raise LandmarkError(
            f"no ostium found from the {name} point ({', '.join(f'{x:.1f}' for x in p)}): the rings"
            " around it never narrow to a vein and widen into the body; give a point on the"
            f" {name} itself, between its ostium and its far end (--pv {name}:X,Y,Z)"
        )


def profile_slope(r: np.ndarray, dt: float, sigma_mm: float) -> np.ndarray:
    """Slope ``dr/dt`` of a ring profile sampled every ``dt`` mm, after Gaussian smoothing
    (σ = ``sigma_mm``; kernel truncated at 4 σ, ends extended by their own value).

    The smoothing is ``scipy.ndimage.gaussian_filter1d(r, sigma_mm / dt, mode="nearest")``
    written out (same kernel, same order of the sums, so the same numbers; see
    ``tests/prepare/test_ostia.py``), so that the CLI does not import ``scipy.ndimage`` (0.1 s)
    for it; the slope is ``np.gradient`` of the smoothed profile."""
    r = np.asarray(r, dtype=np.float64)
    sd = float(sigma_mm / dt)
    radius = int(4.0 * sd + 0.5)
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (sd * sd) * x ** 2)
    phi = (phi / phi.sum())[::-1]
    pad = np.concatenate([np.full(radius, r[0]), r, np.full(radius, r[-1])])
    n = r.size
    sm = pad[radius:radius + n] * phi[radius]
    for j in range(radius, 0, -1):  # outermost taps first, as ndimage's symmetric correlation
        sm = sm + (pad[radius - j:radius - j + n] + pad[radius + j:radius + j + n]) * phi[radius + j]
    return np.gradient(sm, dt)


def _detect_ostium(t, r, *, sigma_mm, tube_slope, flare_slope, rise, sustain_mm, onset,
                   limit=None):
    """Index of the ostium level in a ring profile, or None (see the module docstring)."""
    if t.size < 3:
        return None
    dt = float(t[1] - t[0])
    s = profile_slope(r, dt, sigma_mm)
    n_sus = max(1, int(round(sustain_mm / dt)))
    stop = t.size if limit is None else max(0, min(t.size, limit))
    s_min, k_min = np.inf, 0
    for i in range(stop):
        if t[i] <= 2 * sigma_mm:
            continue
        if s[i] < s_min:
            s_min, k_min = s[i], i
        if s_min >= tube_slope:
            continue
        if s[i] >= max(flare_slope, s_min + rise):
            seg = s[i:i + n_sus]
            if seg.size < n_sus:
                return None
            if (seg > 0.5 * (s_min + flare_slope)).all():
                s_on = s_min + onset * (s[i] - s_min)
                k = i
                while k > k_min and s[k] > s_on:
                    k -= 1
                return k
            s_min = np.inf  # a bump or a bifurcation: look for the next tube stretch
    return None


def find_ostium(mesh: Mesh, point, *, name: str = "vein", max_distance_mm: float = 15.0,
                **options) -> OstiumRing:
    """One-off :meth:`OstiumFinder.find` (build an :class:`OstiumFinder` to find several)."""
    return OstiumFinder(mesh, **options).find(point, name=name, max_distance_mm=max_distance_mm)
