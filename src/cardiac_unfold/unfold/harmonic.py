"""The angle-faithful LA map: a discrete harmonic map that does not fold.

With the MV rim fixed to the square (or the circle) the map that minimises the Dirichlet energy
is a discrete *harmonic* map, not a conformal one: a conformal map would let the boundary find
its own shape. It is the most angle-faithful map with that boundary, and it is the λ = 1 end of
the default method (``method="harmonic"``).

It is the mesh's cotangent-weight harmonic map followed by a **local repair**
(:func:`repair_folds`): where obtuse triangles give negative cotangent weights the map can fold
(the shape-cohort LAs of ``../shared/data/lsprior_la_shapes``: 6–10 folded triangles each, all
at "ears" of a hole, triangles with all three vertices on the hole's loop). The vertices of the
folded triangles, grown by one ring per round, are solved again with Floater's mean-value
weights (positive, linear precision) with everything else held. Measured on the 12 real atria in
``../shared/data`` (square): 0 folds left, after 1–2 rounds touching 41–204 vertices; the
area-weighted mean σ1/σ2 of the map is unchanged to 3 decimals (e.g. LASC b002 1.1741, cohort
shape 1 1.1978 vs 1.1973 with intrinsic weights).

Alternative measured and not chosen: the cotangent Laplacian of the **intrinsic Delaunay
triangulation** (Bobenko & Springborn 2007; package ``robust-laplacian``, ``intrinsic=True``):
non-negative weights, so the *intrinsic* triangulation embeds, but the straight-line drawing of
the original triangles still folds (cohort shapes: 0–6 folds before the same repair), angle
distortion equal to 3 decimals, and its construction takes ~10× the cotangent assembly
(1.6 s at 100k vertices).

References
----------
.. [1] Bobenko AI, Springborn BA. A discrete Laplace-Beltrami operator for simplicial surfaces.
   Discrete Comput Geom 38:740-756, 2007.
.. [2] Sharp N, Crane K. A Laplacian for nonmanifold triangle meshes. Computer Graphics Forum
   39(5), 2020 (``robust-laplacian``).
.. [3] Floater MS. Mean value coordinates. CAGD 20(1):19-27, 2003.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.errors import MissingDependencyError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.unfold import solvers, weights

#: a triangle whose signed 2D area is below −this × the mean |area| is a fold (relative, so that
#: the test does not depend on the size of the domain; zero-area triangles are not folds): the
#: one threshold of :func:`cardiac_unfold.mesh.geometry.degenerate_faces_2d`
FOLD_REL_AREA = geometry.DEGENERATE_REL_AREA
#: rounds of the local repair (each grows the re-solved region by one ring); measured need: 2
MAX_REPAIR_ROUNDS = 8


def intrinsic_laplacian(V: np.ndarray, F: np.ndarray, *, intrinsic: bool = False
                        ) -> tuple[sp.csr_matrix, str]:
    """Cotangent Laplacian of the mesh (default) or of its intrinsic Delaunay triangulation.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    intrinsic : bool
        Use the intrinsic Delaunay triangulation (needs ``robust-laplacian``). Measured on the
        real atria it is no more angle-faithful than the mesh's weights followed by
        :func:`repair_folds` and its construction costs ~10× the assembly (1.6 s at 100k
        vertices), so the default map does not use it.

    Returns
    -------
    L : (n, n) csr_matrix, symmetric
        ``(L u)_i = Σ_j w_ij (u_i − u_j)`` with ``w_ij ≥ 0`` on every interior edge of the
        intrinsic Delaunay triangulation (dimensionless; only ratios matter).
    kind : str
        ``"intrinsic-delaunay"`` (``robust-laplacian`` installed) or ``"cotangent"``.
    """
    if not intrinsic:
        return weights.laplacian(V.shape[0], F, weights.cotangent_weights(V, F)), "cotangent"
    try:
        import robust_laplacian
    except ImportError as exc:
        raise MissingDependencyError(
            "intrinsic Delaunay weights need the package robust-laplacian: pip install"
            " robust-laplacian"
        ) from exc
    # mollify_factor: robust-laplacian's default (1e-5 of the mean edge length), which only
    # lengthens edges of (nearly) degenerate triangles
    L, _ = robust_laplacian.mesh_laplacian(
        np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64)
    )
    return sp.csr_matrix(L), "intrinsic-delaunay"


def solve_fixed(L: sp.csr_matrix, fixed: np.ndarray, fixed_uv: np.ndarray, *, symmetric: bool,
                solver: str = "auto") -> tuple[np.ndarray, solvers.SparseSolve]:
    """Solve ``(L u)_i = 0`` for the vertices not in ``fixed`` (``u`` given there).

    Returns ``uv`` (n, 2) and the :class:`~cardiac_unfold.unfold.solvers.SparseSolve`.
    """
    n = L.shape[0]
    is_fixed = np.zeros(n, dtype=bool)
    is_fixed[fixed] = True
    free = np.flatnonzero(~is_fixed)
    uv = np.empty((n, 2))
    uv[fixed] = fixed_uv
    Lr = L[free]
    A = Lr[:, free]
    b = -(Lr[:, fixed] @ np.asarray(fixed_uv, dtype=np.float64))
    if symmetric:
        res = solvers.solve(sp.triu(A, format="csr"), b, symmetric=True, solver=solver,
                            storage="upper")
    else:
        res = solvers.solve(A.tocsr(), b, symmetric=False, solver=solver)
    uv[free] = res.X
    return uv, res


def folded(uv: np.ndarray, F: np.ndarray, *, degenerate: bool = False,
           areas: np.ndarray | None = None) -> np.ndarray:
    """Boolean (m,): triangles whose 2D orientation is against the positive one (folds), and
    with ``degenerate`` also those of (numerically) zero area. ``areas``: the signed 2D areas
    ``geometry.face_areas(uv, F)`` when already known."""
    a = geometry.face_areas(uv, F) if areas is None else areas
    out = geometry.flipped_faces(uv, F, orientation=1.0, areas=a)
    return out | geometry.degenerate_faces_2d(uv, F, areas=a) if degenerate else out


@dataclass(frozen=True)
class Repair:
    """What :func:`repair_folds` did.

    Attributes
    ----------
    uv : (n, 2) float64
    n_folded_before, n_folded_after : int
        Bad (folded or collapsed, movable) triangles before and after.
    n_vertices : int
        Vertices that were solved again.
    rounds : int
    """

    uv: np.ndarray
    n_folded_before: int
    n_folded_after: int
    n_vertices: int
    rounds: int


def repair_folds(V: np.ndarray, F: np.ndarray, uv: np.ndarray, fixed: np.ndarray, *,
                 n_counted: int | None = None, collapsed: bool = True,
                 max_rounds: int = MAX_REPAIR_ROUNDS, areas: np.ndarray | None = None) -> Repair:
    """Re-solve the neighbourhood of folded (or collapsed) triangles with mean-value weights.

    A triangle is bad when its 2D area is negative or numerically zero while one of its vertices
    may move (an intrinsic triangulation can leave a vertex with a single intrinsic neighbour,
    which collapses its original triangles). Round k re-solves the free vertices of the bad
    triangles grown by k rings, with Floater's
    mean-value weights of the 3D mesh (positive, linear precision) and every other vertex held
    where it is; it stops when nothing is folded.

    Parameters
    ----------
    V : (n, 3) or (n, 2) float64
        The reference shape whose mean-value weights are used: the 3D surface (mm), or a fold-free
        earlier 2D map (then a region whose held ring moved by an affine map follows it exactly).
    F : (m, 3) int64, oriented so that positive 2D area is the map's orientation
    uv : (n, 2) float64
    fixed : (k,) int
        Vertices that never move (the rim).
    n_counted : int, optional
        Only the first ``n_counted`` triangles count as folds (the real ones; the temporary hole
        fillings may fold without harm). Default: all.
    collapsed : bool
        Also repair triangles of (numerically) zero area. The area flow turns this off: the
        harmonic map's deepest cul-de-sacs (an appendage's tip) start with areas at rounding level
        and are left to the flow, which enlarges them.
    max_rounds : int
    areas : (m,) float64, optional
        ``geometry.face_areas(uv, F)`` when already known (the check that nothing folded then
        costs no extra pass over the triangles).

    Returns
    -------
    Repair
    """
    m = F.shape[0] if n_counted is None else int(n_counted)
    n = V.shape[0]
    if areas is not None:  # the usual case, nothing folded or collapsed: one pass, no set-up
        a = areas[:m]
        tol = FOLD_REL_AREA * max(float(np.abs(areas).mean()), np.finfo(float).tiny)
        if not (a <= tol).any():
            return Repair(uv, 0, 0, 0, 0)
    keep = np.zeros(n, dtype=bool)
    keep[fixed] = True
    on_rim = keep[F]
    movable = ~on_rim.all(axis=1)  # a triangle on the held rim alone cannot be repaired
    movable[m:] = False
    # a zero-area triangle touching the rim is the square's side (a vertex whose neighbours are
    # collinear rim vertices): no repair can open it; only interior collapses are repaired
    interior = movable & ~on_rim.any(axis=1)

    def bad_faces(a=None):
        a = geometry.face_areas(uv, F) if a is None else a
        bad = folded(uv, F, areas=a) & movable
        if collapsed:
            bad |= folded(uv, F, degenerate=True, areas=a) & interior
        return bad

    bad = bad_faces(areas)
    n0 = int(bad.sum())
    if n0 == 0:
        return Repair(uv, 0, 0, 0, 0)
    Lm = weights.laplacian(n, F, weights.mean_value_weights(V, F))
    adj = (Lm != 0).astype(np.int8)
    region = np.zeros(n, dtype=bool)
    uv = uv.copy()
    rounds = 0
    while bad.any() and rounds < max_rounds:
        region[F[bad].ravel()] = True
        region |= (adj @ region.astype(np.int8)) > 0
        region &= ~keep
        rounds += 1
        if not region.any():
            break
        held = np.flatnonzero(~region)
        uv, _ = solve_fixed(Lm, held, uv[held], symmetric=False, solver="superlu")
        bad = bad_faces()
    return Repair(uv, n0, int(bad.sum()), int(region.sum()), rounds)


__all__ = ["intrinsic_laplacian", "solve_fixed", "folded", "repair_folds", "Repair"]
