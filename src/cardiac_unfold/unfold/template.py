"""The template layout: the four veins and the appendage at fixed places, the same for every case.

``--layout template`` puts every atrium on one template of the unit square (seen from outside,
posterior wall, the standard layout's orientation): each pulmonary-vein ostium and the LAA become
circles of fixed centre and radius, the MV rim the border. Cohort maps and comparisons need that
(SUM, Williams et al. 2017; regional flattening, Nuñez-Garcia et al. 2020).

**Template** (:data:`TEMPLATE`; unit square, ``view="epi"``, ``view="endo"`` mirrors u ↦ 1 − u):
left veins left, superior veins up, the LAA below the left veins towards the MV rim, all of radius
0.05 of the side:

======  ============
name    centre (u,v)
======  ============
LSPV    (0.17, 0.68)
LIPV    (0.21, 0.44)
RSPV    (0.68, 0.61)
RIPV    (0.69, 0.39)
LAA     (0.18, 0.15)
======  ============

The centres are the means (rounded) of where the holes are in the area-faithful, standard-layout
maps of the named real atria in ``../shared/data`` (LASC b002, Nuñez, SUM mock LA: LSPV
(0.12–0.21, 0.66–0.70), LIPV (0.15–0.27, 0.43–0.47), RSPV (0.64–0.70, 0.59–0.64), RIPV
(0.68–0.71, 0.37–0.41), LAA (0.14–0.22, 0.15–0.16)); the radius is below every hole's equivalent
radius there (0.057–0.121), so that on those atria holes only shrink, which leaves the antra more
room. On the atria named from their geometry some holes are much smaller in the area map and
must grow (×1.1–24: b003's and the shape-cohort LAs' left veins).

**Design.** A previous attempt fixed circles in the same harmonic solve as the rim and folded
badly; so did, measured here, fixing the circles and solving the wall with the mean-value weights
of the area-faithful map (20–1458 folds on the three atria): the holes must move 5–45 mm and
shrink, and a convex-combination solve with fixed holes has no one-to-one guarantee. Instead:

1. The standard layout of the harmonic map fixes the rotation (the start); the **area-faithful
   map** (λ = 0, :mod:`cardiac_unfold.unfold.area`) with that start gives every hole its natural
   size and every antrum its area: a fold-free starting map. The standard layout's unfolds (one
   per rotation of the start) and this map's harmonic start solve one cotangent system with
   other boundary values: one Cholesky factorization serves them all
   (:func:`cardiac_unfold.unfold.solvers.reuse_factorizations`).
2. **Hole flow** (tried first). Each hole is carried from where it is to its template centre and
   size by a similarity (translation and scaling, no rotation) applied in :data:`FLOW_STEPS`
   small steps to a grid over the square: in each step the grid nodes inside each hole's
   current loop (or within :data:`MARGIN_CELLS` of it) take that hole's step exactly, the border
   nodes stay, and the rest follow the harmonic interpolation of those displacements. The mesh
   moves by the bilinear interpolation of the composed node displacement, the loops are put
   exactly on their similarity image, and folds are repaired locally. Nothing checks the
   straight triangles on the way, so this folds where holes must move or grow far (the atria
   named from their geometry: 64–570 folded triangles); then step 2b replaces it.

   **2b. Hole carry** (:func:`carry_holes`, when 2 + 3 fold). A flow of the square whose every
   step is checked on the mesh itself, so it never folds a triangle: (A) each hole is scaled
   where it is towards the template radius (a growth capped by the room to its neighbours);
   (B) one hole at a time, the first whose template disc is free of the others, is driven along
   the shortest path that keeps :data:`CLEARANCE` from the other holes' discs and
   :data:`BORDER` from the sides (a visibility graph over points round each obstacle, Dijkstra);
   (C) all holes together take feedback steps until each centre is within :data:`TOL_CENTRE`
   and each radius within :data:`TOL_SCALE`. A step moves the vertices near the hole by
   ``φ(d) (t + (s − 1) min(d, R) r/d)`` (:func:`_displacement`: exactly the similarity inside
   the hole's core of radius R, the wall within a plateau moved with it, falling to rest over a
   fall-off; shrinking holes, and growing ones in the *source* setting, push the wall
   area-preservingly instead), damped on the sides (the rim slides along its side, corners
   stay). Before a step is applied, every triangle with a moving vertex is checked: a step that
   would make a triangle's signed area non-positive (and smaller than before) is halved, up to
   :data:`MAX_HALVINGS` times; if that fails the hole stops there. A sliver of the start map
   (2 area < :data:`SLIVER` × longest edge²) can turn over under any curvature of the field, so
   its cluster moves by the least-squares affine fit of the field over it and its ring. The
   settings (plateau, fall-off, source growth, affine slivers) of :data:`CARRY_SETTINGS` are
   tried in order, the first that puts every hole in place kept, else the one that comes
   nearest; the report says which construction was used (``construction``) and how far each
   hole still is (``centre_error_mm``). Measured (docs/la_unfold.md): 0 flips on every real
   atrium; holes within 1 mm on all but two (b003, the four-chamber LA).
3. **Circles.** Each loop is then put on its circle (each vertex at the angle of its 2D arc length
   from the vertex nearest angle 0, keeping the map's rotation and orientation) and the wall solved
   with the mean-value weights of the map of step 2 (or 2b) (positive, linear precision: the smallest
   change that makes the holes round; one factorization serves every choice of round holes, the
   solution being linear in the held positions). If that folds (b002: 8 triangles, next to a crescent-shaped
   LAA), the holes near the folds keep their own shape, scaled to the template's area at the
   template's centre, and the report says which (``circular``); if even that folds, the map of
   step 2 (2b) is kept as it is.
4. ``uv`` is scaled to the wall's 3D area again; how far each hole was moved (mm) and resized is
   reported (:class:`TemplateHole`).

References
----------
Williams SE et al. Standardized unfold mapping: a technique to permit left atrial regional data
display and analysis. J Interv Card Electrophysiol 50:125-131, 2017.
Nuñez-Garcia M et al. Fast quasi-conformal regional flattening of the left atrium. IEEE TVCG
26(8):2591-2602, 2020.
Floater MS. Mean value coordinates. CAGD 20(1):19-27, 2003.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.errors import LandmarkError, OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, geometry
from cardiac_unfold.prepare.gate import MAX_TEMPLATE_CENTRE_ERROR_MM
from cardiac_unfold.unfold import harmonic, solvers, weights
from cardiac_unfold.unfold.area import _bilinear

#: name → ((u, v) centre, radius), unit square, epi view (module notes)
TEMPLATE = {
    "LSPV": ((0.17, 0.68), 0.05),
    "LIPV": ((0.21, 0.44), 0.05),
    "RSPV": ((0.68, 0.61), 0.05),
    "RIPV": ((0.69, 0.39), 0.05),
    "LAA": ((0.18, 0.15), 0.05),
}
#: the grid hole flow (tried first): grid cells per side, its steps, and the band (cells) around
#: each loop that moves with the hole; loop points used by its point-in-polygon and band tests
FLOW_GRID = 128
FLOW_STEPS = 12
MARGIN_CELLS = 0.75
MAX_LOOP_POINTS = 96
#: the hole carry (unit-square lengths; module notes; measured on every real atrium in
#: docs/la_unfold.md): nothing moves within BORDER of the square's sides; paths keep CLEARANCE
#: between hole discs
#: (plateau, fall-off, source growth, affine slivers) of each try, in order: the first that puts
#: every hole in place is kept (module notes)
CARRY_SETTINGS = ((0.05, 0.2, False, True), (0.04, 0.1, True, True), (0.04, 0.1, True, False))
BORDER = 0.04
CLEARANCE = 0.03
#: a step moves a hole by at most STEP or scales it by at most exp(±MAX_SCALE_STEP); a step that
#: would fold a triangle is halved, at most MAX_HALVINGS times; at most MAX_STEPS steps per leg
STEP = 0.01
MAX_SCALE_STEP = 0.1
MAX_HALVINGS = 8
MAX_STEPS = 400
#: a hole is at its place when its centre is within TOL_CENTRE and its log radius within TOL_SCALE
TOL_CENTRE = 5e-4
TOL_SCALE = 1e-3
#: points around each obstacle of the path search
PATH_POINTS = 12
#: a sliver: 2 area < SLIVER x longest edge² (moves affinely)
SLIVER = 1e-2
#: the standard layout's rotation only needs to bring the holes near their template places (the
#: hole flow does the rest): 10° instead of its 3° saves one or two harmonic solves
ROTATION_TOL_DEG = 10.0


@dataclass(frozen=True)
class TemplateHole:
    """One hole on the template (lengths in mm of the final map).

    Attributes
    ----------
    name : str
    centre_uv_mm, free_centre_uv_mm : (2,) float
        The template centre and the hole's centre (mean of its loop) in the area-faithful map.
    radius_mm, free_radius_mm : float
        The template radius and the free hole's equivalent radius (√(area / π)).
    moved_mm : float
        Distance between the two centres.
    resized : float
        ``radius_mm / free_radius_mm``.
    centre_error_mm : float
        Distance of the final loop's mean from the template centre.
    circular : bool
        The loop is on the template circle (else: its own shape, scaled to the template's area).
    """

    name: str
    centre_uv_mm: tuple[float, float]
    free_centre_uv_mm: tuple[float, float]
    radius_mm: float
    free_radius_mm: float
    moved_mm: float
    resized: float
    centre_error_mm: float
    circular: bool

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "centre_uv_mm": list(self.centre_uv_mm),
            "free_centre_uv_mm": list(self.free_centre_uv_mm),
            "radius_mm": self.radius_mm,
            "free_radius_mm": self.free_radius_mm,
            "moved_mm": self.moved_mm,
            "resized": self.resized,
            "centre_error_mm": self.centre_error_mm,
            "circular": self.circular,
        }


@dataclass(frozen=True)
class TemplateLayout:
    """What the template layout did: the standard layout it started from and each hole's move."""

    layout: object
    holes: tuple[TemplateHole, ...]
    folds_repaired: int
    steps_halved: int = 0
    construction: str = "grid flow"
    template: dict = field(default_factory=lambda: dict(TEMPLATE))

    @property
    def frame_mirrored(self) -> bool:
        return bool(self.layout.frame_mirrored)

    @property
    def quadrants_ok(self) -> bool:
        return bool(self.layout.quadrants_ok)

    @property
    def rotation_residual_deg(self) -> float:
        return float(self.layout.rotation_residual_deg)

    @property
    def n_unfolds(self) -> int:
        return int(self.layout.n_unfolds) + 1

    def to_dict(self) -> dict:
        d = self.layout.to_dict()
        d["template"] = {
            "convention": "unit square, epi view (endo: u -> 1 - u); centre and radius x side",
            "circles": {k: {"centre": list(c), "radius": r} for k, (c, r) in self.template.items()},
            "holes": [h.to_dict() for h in self.holes],
            "folds_repaired": self.folds_repaired,
            "steps_halved": self.steps_halved,
            "construction": self.construction,
        }
        return d


# ---------------------------------------------------------------------------------------------
# geometry helpers (vectorised over points)
def _inside(P: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of points P (k, 2) against one polygon (p, 2)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    y = P[:, 1:2]
    crosses = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    dy = np.where(b[:, 1] != a[:, 1], b[:, 1] - a[:, 1], 1.0)
    xi = a[None, :, 0] + (y - a[None, :, 1]) * ((b[:, 0] - a[:, 0]) / dy)[None, :]
    return (crosses & (P[:, 0:1] < xi)).sum(axis=1) % 2 == 1


def _near(P: np.ndarray, poly: np.ndarray, d: float) -> np.ndarray:
    """Points within distance d of the closed polyline."""
    a, ab = poly, np.roll(poly, -1, axis=0) - poly
    t = np.clip(((P[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    q = P[:, None, :] - a[None] - t[..., None] * ab[None]
    return (np.einsum("kpi,kpi->kp", q, q) <= d * d).any(axis=1)


def _grid_laplacian(n: int) -> sp.csr_matrix:
    """5-point graph Laplacian of the (n+1)² grid nodes (index i (n+1) + j, node (i/n, j/n))."""
    N = n + 1
    idx = np.arange(N * N).reshape(N, N)
    a = np.concatenate([idx[1:, :].ravel(), idx[:, 1:].ravel()])
    b = np.concatenate([idx[:-1, :].ravel(), idx[:, :-1].ravel()])
    W = sp.csr_matrix((np.ones(2 * a.size), (np.r_[a, b], np.r_[b, a])), shape=(N * N, N * N))
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def hole_flow(loops, moves, *, n: int = FLOW_GRID, steps: int = FLOW_STEPS,
              margin_cells: float = MARGIN_CELLS) -> np.ndarray:
    """Displacement of the grid nodes that carries each hole by its similarity (module notes).

    Parameters
    ----------
    loops : sequence of (p, 2) float
        Each hole's loop in the unit square.
    moves : sequence of ((2,) c0, (2,) c1, float s)
        The similarity x ↦ c1 + s (x − c0) of each hole.

    Returns
    -------
    (n+1, n+1, 2) float64: where each node of the original grid goes, minus the node.
    """
    N = n + 1
    x = np.linspace(0.0, 1.0, N)
    G = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    L = _grid_laplacian(n)
    # the region that moves with a hole only needs the loop to a fraction of a cell: long loops
    # (refined meshes) are thinned to at most MAX_LOOP_POINTS points (cost ∝ nodes × points)
    loops = [np.asarray(p)[:: max(1, -(-len(p) // MAX_LOOP_POINTS))] for p in loops]
    border = (G == 0).any(axis=1) | (G == 1).any(axis=1)
    X = G.copy()
    for k in range(steps):
        t0, t1 = k / steps, (k + 1) / steps
        fixed = border.copy()
        D = np.zeros_like(G)
        for poly, (c0, c1, s) in zip(loops, moves):
            ca, sa = c0 + (c1 - c0) * t0, s**t0
            cb, sb = c0 + (c1 - c0) * t1, s**t1
            cur = ca + sa * (poly - c0)
            lo, hi = cur.min(axis=0) - 2.0 / n, cur.max(axis=0) + 2.0 / n
            box = np.flatnonzero(((G >= lo) & (G <= hi)).all(axis=1) & ~border)
            ins = _inside(G[box], cur)  # the band test only for the nodes outside the loop
            ins[~ins] = _near(G[box[~ins]], cur, margin_cells / n)
            sel = box[ins]
            fixed[sel] = True
            D[sel] = cb + (sb / sa) * (G[sel] - ca) - G[sel]
        free = ~fixed
        Lr = L[free]
        D[free] = solvers.solve(Lr[:, free], -(Lr[:, fixed] @ D[fixed]), symmetric=True).X
        X = X + _bilinear(D.reshape(N, N, 2), X, n)
    return (X - G).reshape(N, N, 2)


# ---------------------------------------------------------------------------------------------
# the hole carry: a fold-free flow of the square (module notes)
def _smoothstep_down(d: np.ndarray, a: float, b: float) -> np.ndarray:
    """1 for d ≤ a, 0 for d ≥ b, the C¹ smoothstep between."""
    t = np.clip((d - a) / (b - a), 0.0, 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


@dataclass
class _Hole:
    loop: np.ndarray  # vertex indices
    target: np.ndarray | None  # (2,) template centre, or None (moves with the wall)
    radius: float | None  # template radius


def _state(X: np.ndarray, hole: _Hole):
    """Centre (mean of the loop's vertices), core radius (farthest loop vertex) and equivalent
    radius of one hole in the map X."""
    P = X[hole.loop]
    c = P.mean(axis=0)
    return c, float(np.linalg.norm(P - c, axis=1).max()), _equivalent_radius(P)


def _displacement(X: np.ndarray, idx: np.ndarray, moves, setting=None) -> np.ndarray:
    """The displacement of the points X[idx] by one step of the carry.

    ``moves``: (centre c, core radius R, translation t (2,), scale s) per moving hole. Each hole's
    own part is ``φ(d) (t + (s − 1) min(d, R) r/d)``, r = x − c, d = |r|, φ = 1 up to
    R + plateau and falling (smoothstep) to 0 over the fall-off (``setting``: plateau, fall-off,
    source; default the first of CARRY_SETTINGS): inside the core the step is exactly the
    similarity x ↦ c + t + s (x − c); the plateau around it is translated with the hole and
    pushed radially by its growth (its radial thickness kept); the fall-off absorbs the
    difference. A hole that shrinks, and with ``source`` also one that grows, instead moves the wall
    by ``(s − 1) min(1, R²/d²) r`` (area-preserving outside the core, so its antrum keeps its area;
    around a hole that grows a lot the wall becomes a thin ring), cut off over twice the fall-off. Each component is damped to 0 on the sides it is normal to (over BORDER): the rim
    slides along its side, the corners stay.
    """
    P = X[idx]
    D = np.zeros_like(P)
    for c, R, t, s in moves:
        r = P - c
        d = np.sqrt((r * r).sum(axis=1))
        plateau, falloff, source = (setting or CARRY_SETTINGS[0])[:3]
        phi = _smoothstep_down(d, R + plateau, R + plateau + falloff)
        if s != 1.0:
            if source or s < 1.0:  # area-preserving outside the core, taken up further out
                g = np.minimum(1.0, (R / np.maximum(d, 1e-300)) ** 2)
                g *= _smoothstep_down(d, R + plateau, R + plateau + 2 * falloff)
                D += ((s - 1.0) * g)[:, None] * r
            else:
                g = np.minimum(1.0, R / np.maximum(d, 1e-300))
                D += ((s - 1.0) * phi * g)[:, None] * r
        if np.any(t):
            D += phi[:, None] * t
    # each component damped by the distance to the sides it is normal to: the rim slides along
    # its side, the corners stay
    return D * (1.0 - _smoothstep_down(np.minimum(P, 1.0 - P), 0.0, BORDER))


def _path(start, goal, obstacles, radius: float) -> np.ndarray:
    """Shortest polyline from start to goal whose points stay farther than each obstacle's
    (centre, clearance) and inside the square shrunk by ``radius`` + BORDER (a visibility graph
    over points around the obstacles). Obstacles that already contain the start or the goal are
    ignored; with no path, the straight segment."""
    from scipy.sparse.csgraph import dijkstra

    start, goal = np.asarray(start, float), np.asarray(goal, float)
    obs = [(np.asarray(c), q) for c, q in obstacles
           if np.linalg.norm(start - c) > q and np.linalg.norm(goal - c) > q]
    lo, hi = radius + BORDER, 1.0 - radius - BORDER
    ang = 2 * np.pi * np.arange(PATH_POINTS) / PATH_POINTS
    ring = np.c_[np.cos(ang), np.sin(ang)] / np.cos(np.pi / PATH_POINTS)
    nodes = [start, goal, *[c + 1.02 * q * ring for c, q in obs]]
    N = np.vstack([n.reshape(-1, 2) for n in nodes])
    inside = ((N >= lo) & (N <= hi)).all(axis=1)
    inside[:2] = True
    A, B = N[:, None, :], N[None, :, :]
    ok = inside[:, None] & inside[None, :]
    for c, q in obs:  # segment-point distance > clearance
        ab = B - A
        tt = np.clip(((c - A) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
        ok &= np.linalg.norm(A + tt[..., None] * ab - c, axis=-1) > q
    W = np.where(ok, np.linalg.norm(A - B, axis=-1), 0.0)
    dist, pred = dijkstra(sp.csr_matrix(W), indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return np.vstack([start, goal])
    seq, k = [1], 1
    while k != 0:
        k = pred[k]
        seq.append(k)
    return N[seq[::-1]]



def _rigid_slivers(X: np.ndarray, F: np.ndarray, D: np.ndarray, held: np.ndarray,
                   movable: np.ndarray) -> None:
    """Slivers of X (2 area < SLIVER × longest edge²) move affinely: each connected cluster of
    slivers takes the least-squares affine fit of its vertices' displacements (in place; held
    vertices and those outside ``movable`` keep theirs). A sliver's area is below the field's second-order term over its
    length, so any curvature of the field can turn it over and halving the step does not help;
    an affine motion keeps every triangle's orientation for small steps."""
    from scipy.sparse.csgraph import connected_components

    P = X[F]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    a2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    ln2 = np.max([(e1 * e1).sum(1), (e2 * e2).sum(1), ((e2 - e1) ** 2).sum(1)], axis=0)
    thin = F[a2 < SLIVER * ln2]
    if thin.size == 0:
        return
    n = X.shape[0]
    A = sp.csr_matrix((np.ones(thin.size), (np.repeat(thin[:, 0], 3), thin.ravel())), shape=(n, n))
    _, lab = connected_components(A + A.T, directed=False)
    v = np.unique(thin)
    # each cluster's fit is over the cluster and its ring (a single sliver's three points fix no
    # useful gradient across it)
    lab_v = np.full(n, -1)
    lab_v[v] = lab[v]
    touch = lab_v[F].max(axis=1)
    fw, fl = F[touch >= 0].ravel(), np.repeat(touch[touch >= 0], 3)
    fw, first = np.unique(fw, return_index=True)
    fl = fl[first]
    cl, g = np.unique(fl, return_inverse=True)
    B = np.c_[X[fw], np.ones(fw.size)]
    k = cl.size
    N = np.zeros((k, 3, 3))
    R = np.zeros((k, 3, 2))
    np.add.at(N, g, B[:, :, None] * B[:, None, :])
    np.add.at(R, g, B[:, :, None] * D[fw][:, None, :])
    N += 1e-12 * np.trace(N, axis1=1, axis2=2)[:, None, None] * np.eye(3)
    M = np.linalg.solve(N, R)
    gv = np.searchsorted(cl, lab[v])
    fit = np.einsum("vi,vij->vj", np.c_[X[v], np.ones(v.size)], M[gv])
    free = ~held[v] & movable[v]
    D[v[free]] = fit[free]



def carry_holes(X: np.ndarray, F: np.ndarray, holes, *, setting=None,
                max_step: float | None = None):
    """Carry each hole to its template centre and radius by a fold-free flow of the square.

    Parameters
    ----------
    X : (n, 2) float
        A fold-free map in the unit square (positive orientation of F).
    F : (m, 3) int, positively oriented
    holes : sequence of _Hole
        Holes with a target are carried (phases A–C of the module notes); the others are
        obstacles that move with the wall.
    setting : (plateau, fall-off, source growth, affine slivers), optional
        Default the first of :data:`CARRY_SETTINGS`.
    max_step : float, optional
        Largest translation of a hole per step (default :data:`STEP`).

    Returns
    -------
    (X, n_rejected): the carried map (no triangle's signed area became ≤ 0) and the number of
    steps that were halved because they would have.
    """
    max_step = STEP if max_step is None else max_step
    setting = CARRY_SETTINGS[0] if setting is None else setting
    reach = setting[0] + 2 * setting[1]
    X = np.asarray(X, float).copy()
    n = X.shape[0]
    inc = sp.csr_matrix((np.ones(F.size, bool), (F.ravel(), np.repeat(np.arange(F.shape[0]), 3))),
                        shape=(n, F.shape[0]))
    rejected = 0
    held = np.zeros(n, bool)
    held[np.concatenate([h.loop for h in holes])] = True
    held[(np.minimum(X, 1.0 - X) <= 0).any(axis=1)] = True  # the rim

    def step(moves) -> float:
        """Apply one step (halved while it would fold a triangle); the fraction applied."""
        nonlocal X, rejected
        near = np.zeros(n, bool)
        for c, R, _, _ in moves:
            near |= np.abs(X - c).max(axis=1) < R + reach
        idx = np.flatnonzero(near)
        faces = np.flatnonzero(inc[idx].sum(axis=0).A1 > 0)
        D = np.zeros_like(X)
        D[idx] = _displacement(X, idx, moves, setting)
        if setting[3]:
            _rigid_slivers(X, F[faces], D, held, near)
        # every triangle with a moving vertex is checked (a sliver's far vertex may move too)
        faces = np.flatnonzero(inc[np.flatnonzero(D.any(axis=1))].sum(axis=0).A1 > 0)
        a0 = geometry.face_areas(X, F[faces])
        frac = 1.0
        for _ in range(MAX_HALVINGS):
            Y = X + frac * D
            a1 = geometry.face_areas(Y, F[faces])
            ok = (a1 > 0) | (a1 >= a0)
            if ok.all():
                X = Y
                return frac
            frac *= 0.5
            rejected += 1
        return 0.0

    def drive(k, c_goal, r_goal, others):
        """Move hole k to (c_goal, r_goal) along a path around the others; a few feedback steps."""
        c, R, r = _state(X, holes[k])
        if others is not None:
            obst = []
            for j in others:
                cj, Rj, rj = _state(X, holes[j])
                obst.append((cj, rj + max(r, r_goal) + CLEARANCE))
            path = _path(c, c_goal, obst, max(R, r_goal))
        else:
            path = np.vstack([c, c_goal])
        for w in path[1:]:
            for _ in range(MAX_STEPS):
                c, R, r = _state(X, holes[k])
                gap = w - c
                dist = float(np.linalg.norm(gap))
                if dist < TOL_CENTRE and (w is not path[-1] or abs(np.log(r_goal / r)) < TOL_SCALE):
                    break
                f = min(1.0, max_step / max(dist, 1e-300))
                ls = np.log(r_goal / r)
                f = min(f, MAX_SCALE_STEP / max(abs(ls), 1e-300)) if w is path[-1] else f
                s = float(np.exp(f * ls)) if w is path[-1] else 1.0
                if step([(c, R, f * gap, s)]) == 0.0:
                    return False
        return True

    todo = [k for k, h in enumerate(holes) if h.target is not None]
    # A. every hole to its template size where it is (growth capped by the room around it)
    for _ in range(3):
        moves = []
        for k in todo:
            c, R, r = _state(X, holes[k])
            room = min([np.linalg.norm(c - _state(X, holes[j])[0]) - _state(X, holes[j])[2]
                        for j in range(len(holes)) if j != k] + [np.inf]) - CLEARANCE
            goal = holes[k].radius if holes[k].radius <= r else min(holes[k].radius, max(r, 0.5 * room))
            ls = np.clip(np.log(goal / r), -MAX_SCALE_STEP, MAX_SCALE_STEP)
            if abs(ls) > TOL_SCALE:
                moves.append((c, R, np.zeros(2), float(np.exp(ls))))
        if not moves:
            break
        step(moves)
    # B. one hole at a time, the first whose template disc is free, along a path around the rest
    left = list(todo)
    while left:
        def blocked(k):
            return sum(np.linalg.norm(holes[k].target - _state(X, holes[j])[0])
                       < holes[k].radius + _state(X, holes[j])[2] + CLEARANCE
                       for j in range(len(holes)) if j != k)
        k = min(left, key=blocked)
        left.remove(k)
        drive(k, holes[k].target, holes[k].radius, [j for j in range(len(holes)) if j != k])
    # C. feedback: all holes together, until every centre and radius is right
    for _ in range(MAX_STEPS):
        moves, worst = [], 0.0
        for k in todo:
            c, R, r = _state(X, holes[k])
            gap = holes[k].target - c
            ls = np.log(holes[k].radius / r)
            worst = max(worst, float(np.linalg.norm(gap)), abs(ls) * r)
            f = min(1.0, max_step / max(float(np.linalg.norm(gap)), 1e-300),
                    MAX_SCALE_STEP / max(abs(ls), 1e-300))
            moves.append((c, R, f * gap, float(np.exp(f * ls))))
        if worst < 0.1 * TOL_CENTRE or step(moves) == 0.0:
            break
    return X, rejected


def _circle_positions(uv: np.ndarray, loop: np.ndarray, centre, radius) -> np.ndarray:
    """Loop vertices on the circle, by 2D arc length from the vertex nearest angle 0, keeping the
    map's rotation and the loop's orientation."""
    P = uv[loop]
    c = P.mean(axis=0)
    ang = np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])
    signed = geometry.polygon_signed_area(P)
    k = int(np.argmin(np.abs(ang)))
    order = np.roll(np.arange(loop.size), -k)
    Q = P[order]
    seg = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1)
    s = np.r_[0.0, np.cumsum(seg)[:-1]] / seg.sum()
    phi = np.empty(loop.size)
    phi[order] = ang[k] + np.sign(signed) * 2 * np.pi * s
    return np.asarray(centre) + radius * np.c_[np.cos(phi), np.sin(phi)]


def _equivalent_radius(P: np.ndarray) -> float:
    return float(np.sqrt(abs(geometry.polygon_signed_area(P)) / np.pi))


def _round_holes(uv1, Fo, rim, loops, names, centre, template, solver):
    """Each loop on its circle where that does not fold (module notes, step 3): (uv, circular).
    The wall's solution is linear in the held positions: one factorization gives the solution
    with every hole in its own (scaled) shape and, for each hole, the change its circle makes;
    any choice of circular holes is then a sum."""
    F = Fo
    n = uv1.shape[0]
    held = np.concatenate([rim, *loops])
    Lm = weights.laplacian(n, F, weights.mean_value_weights(uv1, F))
    is_held = np.zeros(n, dtype=bool)
    is_held[held] = True
    free_v = np.flatnonzero(~is_held)
    Lr = Lm[free_v]
    base = uv1[held]
    deltas = []
    off = rim.size
    for lp, k in zip(loops, names):
        d = np.zeros_like(base)
        d[off : off + lp.size] = _circle_positions(uv1, lp, centre[k], template[k][1]) - uv1[lp]
        deltas.append(d)
        off += lp.size
    rhs = -(Lr[:, held] @ np.hstack([base, *deltas]))
    sol = solvers.solve(Lr[:, free_v].tocsr(), rhs, solver=solver).X
    sol = sol.reshape(free_v.size, 1 + len(names), 2)

    def combine(circ):
        uv = uv1.copy()
        uv[free_v] = sol[:, 0] + sum(sol[:, 1 + i] for i, k in enumerate(names) if circ[k])
        uv[held] = base + sum(d for d, k in zip(deltas, names) if circ[k])
        return uv

    circular = dict.fromkeys(names, True)
    uv2 = combine(circular)
    for _ in range(len(names)):
        bad = harmonic.folded(uv2, Fo)
        if not bad.any():
            break
        # the circular holes nearest the folds keep their own (scaled) shape
        fc = uv2[F[bad]].mean(axis=1)
        near = [k for k in names if circular[k]
                and (np.linalg.norm(fc - centre[k], axis=1) < 3 * template[k][1]).any()]
        for k in near or names:  # folds far from every hole: give up on circles
            circular[k] = False
        uv2 = combine(circular)
    if harmonic.folded(uv2, Fo).any():
        return uv1, dict.fromkeys(names, False)
    return uv2, circular


# ---------------------------------------------------------------------------------------------
def unfold_la_template(mesh: Mesh, *, template=None, mirrored_frame: bool = False,
                       **unfold_kw):
    """Unfold an opened LA onto the template (module notes).

    Parameters
    ----------
    mesh : Mesh
        Opened LA whose four veins (and the LAA, if it is a hole) can be named (``ostium`` point
        array or ``autolabels``), as for :func:`cardiac_unfold.unfold.layout.unfold_la_standard`.
    template : mapping of name to ((u, v), radius), optional
        Another template (unit square, epi view); default :data:`TEMPLATE`. Holes it does not
        name move with the wall.
    **unfold_kw
        Passed to :func:`cardiac_unfold.unfold.la.unfold_la`; the boundary is the square and λ,
        the method and the start are chosen here.

    Returns
    -------
    (LAUnfold, TemplateLayout)

    Raises
    ------
    LandmarkError
        A vein cannot be named.
    OptionError
        ``boundary="disc"``, or ``start_xyz``, ``lam`` or ``method`` given.
    """
    # the standard layout's unfolds and the area-faithful map's harmonic start solve one
    # Laplacian with other boundary values: one factorization serves them all
    with solvers.reuse_factorizations():
        return _unfold_la_template(mesh, template, mirrored_frame, unfold_kw)


def _unfold_la_template(mesh, template, mirrored_frame, unfold_kw):
    from cardiac_unfold.unfold.la import unfold_la
    from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard

    template = TEMPLATE if template is None else dict(template)
    if unfold_kw.get("boundary", "square") != "square":
        raise OptionError("--layout template is on the square only; drop --boundary disc")
    for k, free_value in (("start_xyz", None), ("lam", 1.0), ("method", "harmonic")):
        given = unfold_kw.pop(k, free_value)
        if given is not free_value and (given is None or np.any(given != free_value)):
            raise OptionError(
                f"--layout template chooses {'--' + k.replace('_xyz', '').replace('lam', 'lambda')}"
                " itself; drop it"
            )
    view = unfold_kw.get("view", "epi")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)  # said again below, once
        std, layout = unfold_la_standard(mesh, tol_deg=ROTATION_TOL_DEG,
                                         mirrored_frame=mirrored_frame, **unfold_kw)
    if layout.frame_mirrored:
        warnings.warn(
            "the vein names are arranged as in a mirrored (left-handed) coordinate frame, e.g."
            " image voxel coordinates; the template follows the names, so the map is mirrored"
            f" relative to the geometric {view} view",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
        unfold_kw["view"] = "endo" if view == "epi" else "epi"
    free = unfold_la(mesh, start_xyz=std.V[std.start_vertex], lam=0.0, **unfold_kw)
    where = {}
    for h, name in zip(free.holes, hole_names(free, mirrored_frame=mirrored_frame)):
        if name in template and name not in where:
            where[name] = h.vertices
    missing = [k for k in template if k not in where and k != "LAA"]
    if missing:
        raise LandmarkError(
            f"--layout template needs the four pulmonary veins named; {', '.join(missing)} not"
            " found among the holes: open the LA with --pv NAME:X,Y,Z / --labels"
        )
    V, F, S = free.V, free.F, free.scale
    solver = unfold_kw.get("solver", "auto")
    uvn = free.uv / S  # the unit square
    Fo = F if np.median(geometry.face_areas(uvn, F)) > 0 else F[:, ::-1]  # positive orientation
    names = list(where)
    loops = [where[k] for k in names]
    centre = {k: np.array([1.0 - template[k][0][0] if view == "endo" else template[k][0][0],
                           template[k][0][1]]) for k in names}
    c0 = {k: uvn[where[k]].mean(axis=0) for k in names}
    r0 = {k: _equivalent_radius(uvn[where[k]]) for k in names}
    # 2a. the grid hole flow, the loops exactly on their similarity image, the local repair,
    # then round holes: kept when nothing is folded
    moves = [(c0[k], centre[k], template[k][1] / r0[k]) for k in names]
    disp = hole_flow([uvn[lp] for lp in loops], moves)
    uv1 = np.clip(uvn + _bilinear(disp, uvn, FLOW_GRID), 0.0, 1.0)
    for lp, (a, b, s) in zip(loops, moves):
        uv1[lp] = b + s * (uvn[lp] - a)
    held = np.concatenate([free.rim, *loops])
    uv1 = harmonic.repair_folds(uvn, Fo, uv1, held, collapsed=False).uv
    uv2, circular = _round_holes(uv1, Fo, free.rim, loops, names, centre, template, solver)
    construction, n_halved = "grid flow", 0
    if harmonic.folded(uv2, Fo).any():
        # 2b. the hole carry: a flow of the square whose every step is checked (never folds);
        # the first setting that puts every hole in place, else the one that comes nearest
        others = [h.vertices for h in free.holes
                  if not any(h.vertices is where[k] for k in names)]
        carried = [_Hole(where[k], centre[k], template[k][1]) for k in names]
        carried += [_Hole(lp, None, None) for lp in others]
        best = None
        for setting in CARRY_SETTINGS:
            X, halved = carry_holes(uvn, Fo, carried, setting=setting)
            miss = max(float(np.linalg.norm(_state(X, h)[0] - h.target)) for h in carried
                       if h.target is not None)
            if best is None or miss < best[0]:
                best = (miss, X, halved)
            if miss < TOL_CENTRE:
                break
        _, uv1, n_halved = best
        uv2, circular = _round_holes(uv1, Fo, free.rim, loops, names, centre, template, solver)
        construction = "carry"
    n_flip = int(harmonic.folded(uv2, Fo).sum())
    scale = float(np.sqrt(geometry.surface_area(V, F) / np.abs(geometry.face_areas(uv2, F)).sum()))
    uv_mm = uv2 * scale
    holes = []
    for k, lp in zip(names, loops):
        c_mm = centre[k] * scale
        holes.append(
            TemplateHole(
                name=k,
                centre_uv_mm=(float(c_mm[0]), float(c_mm[1])),
                free_centre_uv_mm=(float(c0[k][0] * S), float(c0[k][1] * S)),
                radius_mm=float(template[k][1] * scale),
                free_radius_mm=float(r0[k] * S),
                moved_mm=float(np.linalg.norm(c_mm - c0[k] * S)),
                resized=float(template[k][1] * scale / (r0[k] * S)),
                centre_error_mm=float(np.linalg.norm(uv_mm[lp].mean(axis=0) - c_mm)),
                circular=bool(circular[k]),
            )
        )
    if n_flip:
        warnings.warn(
            f"{n_flip} of {F.shape[0]} triangles are folded in the template map (the holes had to"
            " move far; see the layout report); --layout standard does not fold",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    off = [f"{h.name} {h.centre_error_mm:.1f} mm" for h in holes
           if h.centre_error_mm >= MAX_TEMPLATE_CENTRE_ERROR_MM]
    if off:
        warnings.warn(
            "holes not at their template centres (the carry stopped where a further step would"
            f" fold a triangle): {', '.join(off)}; the map is fold-free, the layout report gives"
            " each hole's centre_error_mm",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    res = replace(
        free,
        mesh=free.mesh.with_point_data(uv=uv_mm),
        uv=uv_mm,
        scale=scale,
        n_flipped=n_flip,
        area_flow=None,
        folds_repaired=free.folds_repaired,
    )
    lay = TemplateLayout(layout=layout, holes=tuple(holes), folds_repaired=0, steps_halved=n_halved,
                         construction=construction,
                         template=template)
    return res, lay


__all__ = ["TEMPLATE", "TemplateHole", "TemplateLayout", "carry_holes", "hole_flow",
           "unfold_la_template"]
