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
radius there (0.057–0.121), so that holes only shrink, which the construction below can always do
without folding and which leaves the antra more room.

**Design.** A previous attempt fixed circles in the same harmonic solve as the rim and folded
badly; so did, measured here, fixing the circles and solving the wall with the mean-value weights
of the area-faithful map (20–1458 folds on the three atria): the holes must move 5–45 mm and
shrink, and a convex-combination solve with fixed holes has no one-to-one guarantee. Instead:

1. The standard layout of the harmonic map fixes the rotation (the start); the **area-faithful
   map** (λ = 0, :mod:`cardiac_unfold.unfold.area`) with that start gives every hole its natural
   size and every antrum its area: a fold-free starting map.
2. **Hole flow.** Each hole is carried from where it is to its template centre and size by a
   similarity (translation and scaling, no rotation) applied in :data:`FLOW_STEPS` small steps to
   a grid over the square: in each step the grid nodes inside each hole's current loop (or within
   :data:`MARGIN_CELLS` of it) take that hole's step exactly, the border nodes stay, and the rest
   follow the harmonic interpolation of those displacements (a smooth field that moves the wall
   between the holes). The composition of small smooth steps is a homeomorphism of the square; the
   mesh moves by the bilinear interpolation of the composed node displacement, and the loops are
   then put exactly on their similarity image. Measured: 0–3 folds on the three atria, removed by
   the local repair.
3. **Circles.** Each loop is then put on its circle (each vertex at the angle of its 2D arc length
   from the vertex nearest angle 0, keeping the map's rotation and orientation) and the wall solved
   with the mean-value weights of the map of step 2 (positive, linear precision: the smallest
   change that makes the holes round; one factorization serves every choice of round holes, the
   solution being linear in the held positions). If that folds (b002: 8 triangles, next to a crescent-shaped
   LAA), the holes near the folds keep their own shape, scaled to the template's area at the
   template's centre, and the report says which (``circular``).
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
import scipy.sparse.linalg as sla

from cardiac_unfold.errors import LandmarkError, OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, geometry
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
#: grid cells per side of the hole flow, its steps, and the band (cells) around each loop that
#: moves with the hole (measured on the three named atria: docs/la_unfold.md)
FLOW_GRID = 128
FLOW_STEPS = 12
MARGIN_CELLS = 0.75
#: the standard layout's rotation only needs to bring the holes near their template places (the
#: hole flow does the rest): 10° instead of its 3° saves one or two harmonic solves
ROTATION_TOL_DEG = 10.0
#: loop points used by the hole flow's point-in-polygon and band tests
MAX_LOOP_POINTS = 96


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
    q = a[None] + t[..., None] * ab[None]
    return (np.linalg.norm(P[:, None, :] - q, axis=-1) <= d).any(axis=1)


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
            sel = box[_inside(G[box], cur) | _near(G[box], cur, margin_cells / n)]
            fixed[sel] = True
            D[sel] = cb + (sb / sa) * (G[sel] - ca) - G[sel]
        free = ~fixed
        Lr = L[free]
        D[free] = sla.splu(Lr[:, free].tocsc()).solve(-(Lr[:, fixed] @ D[fixed]))
        X = X + _bilinear(D.reshape(N, N, 2), X, n)
    return (X - G).reshape(N, N, 2)


def _circle_positions(uv: np.ndarray, loop: np.ndarray, centre, radius) -> np.ndarray:
    """Loop vertices on the circle, by 2D arc length from the vertex nearest angle 0, keeping the
    map's rotation and the loop's orientation."""
    P = uv[loop]
    c = P.mean(axis=0)
    ang = np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])
    signed = 0.5 * float(np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1]))
    k = int(np.argmin(np.abs(ang)))
    order = np.roll(np.arange(loop.size), -k)
    Q = P[order]
    seg = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1)
    s = np.r_[0.0, np.cumsum(seg)[:-1]] / seg.sum()
    phi = np.empty(loop.size)
    phi[order] = ang[k] + np.sign(signed) * 2 * np.pi * s
    return np.asarray(centre) + radius * np.c_[np.cos(phi), np.sin(phi)]


def _equivalent_radius(P: np.ndarray) -> float:
    x, y = P[:, 0], P[:, 1]
    return float(np.sqrt(abs(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) / np.pi))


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
    uvn = free.uv / S  # the unit square
    Fo = F if np.median(geometry.face_areas(uvn, F)) > 0 else F[:, ::-1]  # positive orientation
    names = list(where)
    loops = [where[k] for k in names]
    centre = {k: np.array([1.0 - template[k][0][0] if view == "endo" else template[k][0][0],
                           template[k][0][1]]) for k in names}
    c0 = {k: uvn[where[k]].mean(axis=0) for k in names}
    r0 = {k: _equivalent_radius(uvn[where[k]]) for k in names}
    moves = [(c0[k], centre[k], template[k][1] / r0[k]) for k in names]
    # 2. the hole flow, then the loops exactly on their similarity image, then the repair
    disp = hole_flow([uvn[lp] for lp in loops], moves)
    uv1 = np.clip(uvn + _bilinear(disp, uvn, FLOW_GRID), 0.0, 1.0)
    for lp, (a, b, s) in zip(loops, moves):
        uv1[lp] = b + s * (uvn[lp] - a)
    held = np.concatenate([free.rim, *loops])
    rep1 = harmonic.repair_folds(uvn, Fo, uv1, held, collapsed=False)
    uv1 = rep1.uv
    # 3. circles, where they do not fold. The wall's solution is linear in the held positions:
    # one factorization gives the solution with every hole in its own (scaled) shape and, for
    # each hole, the change its circle makes; any choice of circular holes is then a sum.
    Lm = weights.laplacian(V.shape[0], F, weights.mean_value_weights(uv1, F))
    is_held = np.zeros(V.shape[0], dtype=bool)
    is_held[held] = True
    free_v = np.flatnonzero(~is_held)
    Lr = Lm[free_v]
    base = uv1[held]
    deltas = []
    off = free.rim.size
    for lp, k in zip(loops, names):
        d = np.zeros_like(base)
        d[off : off + lp.size] = _circle_positions(uv1, lp, centre[k], template[k][1]) - uv1[lp]
        deltas.append(d)
        off += lp.size
    rhs = -(Lr[:, held] @ np.hstack([base, *deltas]))
    sol = solvers.solve(Lr[:, free_v].tocsr(), rhs, solver=unfold_kw.get("solver", "auto")).X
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
        uv2 = uv1
        circular = dict.fromkeys(names, False)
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
    res = replace(
        free,
        mesh=free.mesh.with_point_data(uv=uv_mm),
        uv=uv_mm,
        scale=scale,
        n_flipped=n_flip,
        area_flow=None,
        folds_repaired=free.folds_repaired + rep1.n_folded_before,
    )
    lay = TemplateLayout(layout=layout, holes=tuple(holes), folds_repaired=rep1.n_folded_before,
                         template=template)
    return res, lay


__all__ = ["TEMPLATE", "TemplateHole", "TemplateLayout", "hole_flow", "unfold_la_template"]
