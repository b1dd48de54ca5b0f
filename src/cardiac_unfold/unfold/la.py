"""Flatten a left atrium opened at the mitral valve onto a square or a disc (Karim et al. 2014).

Methods. The default, ``method="harmonic"``, makes λ the angle/area trade-off: λ = 1 is the
discrete harmonic map with the rim fixed (cotangent weights and a local repair of the folds that
negative weights cause, :mod:`cardiac_unfold.unfold.harmonic`; a harmonic map, not a conformal
one, since the boundary is prescribed), λ = 0 the area-faithful map obtained from it by a
density-equalizing flow in the square (:mod:`cardiac_unfold.unfold.area`), values between a
measured monotone trade-off. ``method="desbrun"`` is the paper's λ-mix, described next.

The LA surface, cut at the mitral valve (MV) and open at the pulmonary-vein ostia and the LAA, is
mapped onto a fixed convex 2D boundary. Karim et al. (2014, eq. 7) state the map as the
minimiser of

.. math:: E = \\lambda E_A + (1 - \\lambda) E_\\chi,

``E_A`` the Dirichlet energy with cotangent weights (the paper calls it conformal; with the rim
fixed its minimiser is a discrete harmonic map, not a conformal one) and ``E_χ`` Desbrun's
authalic energy with χ-weights (Desbrun, Meyer & Alliez 2002). What ``method="desbrun"`` solves
is the linear system below: at λ = 1 the gradient equation of ``E_A`` (its minimiser exactly), at
λ = 0 Desbrun's χ system, and for 0 < λ < 1 a mix of the two systems *normalised row by row*,
which is **not** the gradient of ``λ E_A + (1 − λ) E_χ``: a gradient would add the two raw
systems with one global factor, while each vertex's equation here weighs the two terms by its
own factors (see *Mixing*), so in general no energy is minimised; it keeps the end points, linear
precision and λ's meaning across meshes. The MV rim is the fixed boundary, spread over the
square or the circle by arc length; every other boundary loop is a hole, closed for the solve
only by a fan to a virtual centre vertex and kept open in the output.

Design choices (each also stated where it is implemented)
--------------------------------------------------------
* **Mixing** (``0 < λ < 1``): the cotangent weights are dimensionless, the χ-weights are in
  1/mm², so each of the two weight sets is normalised *per vertex* by the sum of the absolute
  values of its weights in that vertex's equation before mixing::

      Σ_j [λ a_ij / Σ_k |a_ik| + (1 − λ) χ_ij / Σ_k |χ_ik|] (u_i − u_j) = 0.

  Any per-row factor keeps linear precision (each weight set has it row by row), uniform scaling
  of the mesh only scales ``uv``, and λ weighs the two terms alike in dense and coarse regions of
  one mesh and across meshes. The price: for 0 < λ < 1 the rows are no longer the gradient of
  ``λ E_A + (1 − λ) E_χ`` (the factors differ from row to row), so the result is not that
  energy's minimiser. For λ = 1 the raw cotangent system is solved (the same solution,
  symmetric positive definite: Cholesky); for λ = 0 the normalised χ system (row scaling does
  not change its solution).
* **Authalic angles**: the χ-weight of edge (i, j) uses the two angles at the neighbour ``x_j``
  (see :func:`~cardiac_unfold.unfold.weights.authalic_weights`), the choice for which
  ``Σ_j χ_ij (x_j − x_i)`` is the gradient of the angle sum at ``x_i`` and which reproduces flat
  meshes; the tests check it.
* **Default start**: :func:`~cardiac_unfold.unfold.boundary.default_start`: the rim vertex in the
  direction, within the rim plane, from the rim centroid towards the area centroid of the
  surface (where the chamber leans over its valve). ``start_xyz`` overrides it.
* **Orientation / view**: the rim is traversed with the surface on its left and laid out
  counter-clockwise, so 2D triangles keep the input's face orientation. If the input's faces point
  *into* the atrium (the capped surface has negative signed volume) the map is mirrored so that
  ``view="epi"`` is always the view from outside; ``view="endo"`` mirrors it for the view from
  inside. The mirror keeps the start in place, as the published interface requires: it is the
  reflection in the line through the start and the domain centre ((u, v) → (v, u) on the square,
  (u, v) → (u, −v) on the disc). ``n_flipped`` counts triangles whose 2D orientation is opposite
  to the one the boundary's direction imposes (folds), whatever the view.
* **Holes** below ``defects_below_mm`` (perimeter) are small *defects*: closed by a fan for the
  solve like every hole, reported under ``defects`` rather than ``holes``, and, like every hole,
  left open in the output, whose cells are always the real surface triangles. Nothing is filled
  in the surface: that is :func:`cardiac_unfold.prepare.open_la` (``prepare
  --fill-holes-below``). The keyword was called ``fill_holes_below_mm`` before, a name that said
  the opposite; it is still accepted, with a ``DeprecationWarning``.
* **Scale**: ``uv`` is multiplied by ``scale`` (mm per unit of the normalised domain) chosen so
  that the total 2D area of the real triangles (absolute values) equals their total 3D area.

What λ does in ``method="desbrun"``, measured
---------------------------------------------
The χ-weights are "authalic" in Desbrun's discrete sense (their row is the gradient of the angle
sum), not an area-preserving map: on a mesh of near-equilateral triangles of one size they are the
cotangent weights divided by a constant edge length², so λ changes little. Standard deviation of
log(2D area / 3D area) per triangle, disc boundary: phantom hemisphere 0.395 (λ = 1), 0.396 (0.5),
0.397 (0); LASC b003 atrium 2.49, 2.34, 2.22. Use λ < 1 for the paper's trade-off, not to get an
equal-area map.

References
----------
.. [1] Karim R, Ma Y, Jang M, et al. Surface flattening of the human left atrium and
   proof-of-concept clinical applications. Computerized Medical Imaging and Graphics
   38(4):251-266, 2014. §2.1.
.. [2] Desbrun M, Meyer M, Alliez P. Intrinsic parameterizations of surface meshes. Computer
   Graphics Forum 21(3):209-218, 2002.
.. [3] Floater MS. Mean value coordinates. Computer Aided Geometric Design 20(1):19-27, 2003.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.anatomy import OSTIUM_CODES
from cardiac_unfold.errors import MeshError, OptionError, TopologyError
from cardiac_unfold.mesh import checks, geometry, topology
from cardiac_unfold.mesh.core import Mesh, as_faces, as_vertices
from cardiac_unfold.mesh.io import CardiacUnfoldWarning
from cardiac_unfold.unfold import area, harmonic, solvers, weights
from cardiac_unfold.unfold.boundary import (
    BOUNDARIES,
    Hole,
    boundary_positions,
    default_start,
    hole_fans,
    loop_centroid,
    rim_parameter,
    ring_label,
)

METHODS = ("harmonic", "desbrun", "mvc", "tutte")
VIEWS = ("epi", "endo")
#: a --start / --mv-near point farther than this from the rim is taken for a mistake (mm)
LANDMARK_TOLERANCE_MM = 20.0
#: a 2D triangle whose |area| is below this fraction of the mean |area| counts as degenerate
DEGENERATE_REL_AREA = geometry.DEGENERATE_REL_AREA


# ---------------------------------------------------------------------------------------------
# result
@dataclass(frozen=True, eq=False)
class LAUnfold:
    """One LA unfold: the surface, its 2D map and what happened on the way.

    The single transform object of an unfold: ``V``, ``F`` (the real triangles) and ``uv`` define
    the piecewise-linear map between the 3D surface and the plane, for locating points and
    transferring data both ways.

    Attributes
    ----------
    mesh : Mesh
        The surface that was flattened, in 3D (mm), input vertex order (after the reported
        repairs), real triangles only, with point arrays ``uv`` (n, 2) float64 mm, ``source_id``
        (n,) int64 (index in the input mesh) and every input point array (an input ``source_id``
        is kept as ``input_source_id``); input cell arrays kept.
    uv : (n, 2) float64, mm
        2D position of every vertex. Square: the domain is ``[0, scale]²`` with the start at
        (0, 0); disc: the circle of radius ``scale`` centred at (0, 0), start at angle 0.
    scale : float, mm
        mm per unit of the normalised domain (unit square or unit disc).
    rim : (k,) int64
        The MV rim in output numbering, starting at the start vertex, in the order the 2D
        boundary is laid out.
    holes : tuple of Hole
        The other boundary loops (PV ostia, LAA, defects), longest first.
    defects : tuple of Hole
        Holes with perimeter below ``defects_below_mm`` (reported apart, still open).
    n_flipped : int
        Real triangles with 2D orientation against the map's (a fold).
    n_degenerate : int
        Real triangles with (numerically) zero 2D area.
    solver : str
        Back end that solved the system (see :mod:`cardiac_unfold.unfold.solvers`).
    timings : mapping of str to float, seconds
        ``prepare`` (checks, repairs, loops), ``assembly``, ``factorization``, ``solve``,
        ``total``.
    boundary, method, view : str
    lam : float
    orientation : str
        Input face orientation found: ``"outward"``, ``"inward"`` (the map was mirrored for the
        requested view) or ``"flat"`` (undecidable; face orientation kept).
    repairs : tuple of str
        What :func:`cardiac_unfold.mesh.checks.repair` changed before unfolding.
    folds_repaired : int
        ``method="harmonic"``: triangles that folded (or collapsed) in the solve and were
        repaired locally (:func:`cardiac_unfold.unfold.harmonic.repair_folds`).
    area_flow : mapping or None
        ``method="harmonic"`` with λ < 1: what the area flow did
        (:meth:`cardiac_unfold.unfold.area.AreaFlow.to_dict`).
    """

    mesh: Mesh
    uv: np.ndarray
    scale: float
    rim: np.ndarray
    holes: tuple[Hole, ...]
    defects: tuple[Hole, ...]
    n_flipped: int
    n_degenerate: int
    solver: str
    timings: Mapping[str, float]
    boundary: str
    lam: float
    method: str
    view: str
    orientation: str
    repairs: tuple[str, ...] = ()
    folds_repaired: int = 0
    area_flow: Mapping | None = None

    def __post_init__(self):
        for name in ("uv", "rim"):
            a = np.asarray(getattr(self, name)).copy()
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "timings", MappingProxyType(dict(self.timings)))

    @property
    def V(self) -> np.ndarray:
        """(n, 3) float64, mm: vertices of the flattened surface."""
        return self.mesh.V

    @property
    def F(self) -> np.ndarray:
        """(m, 3) int64: its real triangles."""
        return self.mesh.F

    @property
    def start_vertex(self) -> int:
        """Output index of the rim vertex at the start of the 2D boundary."""
        return int(self.rim[0])

    def flat_mesh(self) -> Mesh:
        """The map as a flat mesh: points ``(u, v, 0)`` mm, same triangles and arrays, plus the
        point array ``xyz`` (n, 3) float64 mm holding the 3D positions (for ParaView)."""
        V2 = np.c_[self.uv, np.zeros(self.mesh.n_vertices)]
        return self.mesh.replace(V=V2).with_point_data(xyz=self.mesh.V)

    def to_dict(self) -> dict:
        """JSON-ready summary (no per-vertex arrays); lengths mm, areas mm², times s."""
        A3 = geometry.surface_area(self.V, self.F)
        return {
            "method": self.method,
            "lambda": self.lam,
            "boundary": self.boundary,
            "view": self.view,
            "orientation": self.orientation,
            "n_vertices": self.mesh.n_vertices,
            "n_faces": self.mesh.n_faces,
            "area_mm2": A3,
            "scale_mm": self.scale,
            "domain": (
                {"shape": "square", "side_mm": self.scale, "start_uv_mm": [0.0, 0.0]}
                if self.boundary == "square"
                else {
                    "shape": "disc",
                    "radius_mm": self.scale,
                    "center_uv_mm": [0.0, 0.0],
                    "start_uv_mm": [self.scale, 0.0],
                }
            ),
            "rim": {
                "n_vertices": int(self.rim.size),
                "perimeter_mm": topology.loop_length(self.V, self.rim),
                "start_vertex": self.start_vertex,
                "start_xyz_mm": self.V[self.start_vertex].tolist(),
            },
            "n_holes": len(self.holes),
            "holes": [h.to_dict() for h in self.holes],
            "n_defects": len(self.defects),
            "defects": [h.to_dict() for h in self.defects],
            "n_flipped": self.n_flipped,
            "n_degenerate": self.n_degenerate,
            "solver": self.solver,
            "timings_s": dict(self.timings),
            "repairs": list(self.repairs),
            "folds_repaired": self.folds_repaired,
            "area_flow": dict(self.area_flow) if self.area_flow is not None else None,
            "units": {"xyz": "mm", "uv": "mm", "area": "mm^2", "timings": "s"},
        }


# ---------------------------------------------------------------------------------------------
# validation helpers
def _check_lam(lam) -> float:
    try:
        lam = float(lam)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"lambda {lam!r} is not a number; expected 0 <= lambda <= 1") from exc
    if not (0.0 <= lam <= 1.0):
        raise OptionError(
            f"lambda {lam:g} is out of range; expected 0 <= lambda <= 1 (1 = angle-faithful,"
            " 0 = area-faithful, in between a trade-off)"
        )
    return lam


def _check_choice(value, allowed, what: str) -> str:
    if value not in allowed:
        raise OptionError(f"unknown {what} {value!r}; use one of {', '.join(allowed)}")
    return value


def _check_point(p, what: str) -> np.ndarray | None:
    if p is None:
        return None
    a = np.asarray(p, dtype=np.float64).ravel()
    if a.shape != (3,) or not np.isfinite(a).all():
        raise OptionError(f"{what} must be three finite coordinates (x, y, z) in mm; got {p!r}")
    return a


# ---------------------------------------------------------------------------------------------
# the linear system
def _directed_weights(V, F, lam: float, method: str, *, cot=None) -> tuple[np.ndarray, bool]:
    """Per-triangle directed weights of the chosen method and whether the system is SPD.

    SPD systems (cotangent, uniform) get the symmetric half only (blocks 0–2, what
    :func:`_assemble` reads with ``upper=True``). ``cot``: the corner cotangents of ``F`` when
    already known (:func:`~cardiac_unfold.mesh.geometry.normals_and_cotangents`)."""
    if method == "tutte":
        return weights.uniform_weights(F)[: 3 * F.shape[0]], True
    if method == "mvc":
        return weights.mean_value_weights(V, F), False
    cot = geometry.corner_cotangents(V, F) if cot is None else cot
    if method == "harmonic" or lam == 1.0:
        return weights.cotangent_weights(V, F, cot=cot, half=True), True
    rows, _ = weights.halfedge_pairs(F)
    n = V.shape[0]
    wx = weights.authalic_weights(V, F, cot=cot)
    sx = np.bincount(rows, np.abs(wx), minlength=n)
    w = (1.0 - lam) * wx / np.where(sx > 0, sx, 1.0)[rows]
    if lam > 0.0:
        wa = weights.cotangent_weights(V, F, cot=cot)
        sa = np.bincount(rows, np.abs(wa), minlength=n)
        w += lam * wa / np.where(sa > 0, sa, 1.0)[rows]
    return w, False


def _assemble(n: int, F, w, fixed, fixed_uv, *, upper: bool = False):
    """Interior system ``A x = b`` of ``Σ_j w_ij (u_i − u_j) = 0`` with ``u`` fixed on ``fixed``.

    Built straight from the per-triangle entries, never slicing a full matrix: the vertices are
    renumbered free first (0 … n_free − 1, in their order) and fixed last, so that one gather of
    the triangles gives every entry's row and column, the diagonal is a ``bincount`` whose tail
    (the fixed rows) is dropped, and one COO→CSR conversion sums the two triangles of each edge.
    ``upper``: ``w`` is symmetric (``w_ij = w_ji`` within each triangle); only one entry per
    triangle edge is used (blocks 0–2, stored at (min, max); ``w`` may hold just those ``3m``)
    and only the upper triangle with the diagonal is stored (what a Cholesky factorization
    reads; half the assembly). Returns ``A`` (CSR), ``b`` (n_free, 2) and the free vertices.
    """
    idx = np.int32 if 6 * F.shape[0] + n < 2**31 - 1 else np.int64  # int32: half the traffic
    m = F.shape[0]
    is_fixed = np.zeros(n, dtype=bool)
    is_fixed[fixed] = True
    free = np.flatnonzero(~is_fixed)
    nf = free.size
    p = np.empty(n, dtype=idx)
    p[free] = np.arange(nf, dtype=idx)
    p[fixed] = np.arange(nf, n, dtype=idx)  # fixed vertex k of `fixed` -> nf + k
    U = np.asarray(fixed_uv, dtype=np.float64)
    PF = np.take(p, F)
    k = 3 if upper else 6  # the symmetric blocks 3..5 repeat 0..2
    r = PF[:, weights._ROW[:k]].T.ravel()
    c = PF[:, weights._COL[:k]].T.ravel()
    wk = w[: k * m]
    if upper:
        self_pair = r == c  # a triangle with a repeated index: w (u_i − u_i) = 0 contributes nothing
        if self_pair.any():
            wk = np.where(self_pair, 0.0, wk)
    diag = np.bincount(r, wk, minlength=n)[:nf]
    if upper:
        diag += np.bincount(c, wk, minlength=n)[:nf]
    r_free, c_free = r < nf, c < nf
    b = np.zeros((nf, 2))
    cross = r_free & ~c_free  # free row, fixed column: moves to the right-hand side
    if upper:
        cross_t = c_free & ~r_free  # the same entry seen from the column's row
        rr = np.concatenate([r[cross], c[cross_t]])
        cc = np.concatenate([c[cross], r[cross_t]]) - nf
        ww = np.concatenate([wk[cross], wk[cross_t]])
    else:
        rr, cc, ww = r[cross], c[cross] - nf, wk[cross]
    for d in (0, 1):
        b[:, d] = np.bincount(rr, ww * U[cc, d], minlength=nf)
    inner = r_free & c_free
    if upper:
        ar, ac = np.minimum(r, c)[inner], np.maximum(r, c)[inner]
    else:
        ar, ac = r[inner], c[inner]
    diag_i = np.arange(nf, dtype=idx)
    A = sp.csr_matrix(
        (np.concatenate([-wk[inner], diag]), (np.concatenate([ar, diag_i]), np.concatenate([ac, diag_i]))),
        shape=(nf, nf),
    )
    return A, b, free


def _solve_uv(V, F, fixed, fixed_uv, *, lam: float, method: str, solver: str, cot=None):
    """Assemble and solve; returns (uv (n, 2), SparseSolve, assembly seconds, Repair or None,
    signed 2D areas (m,) of ``uv`` on ``F``).

    ``method="harmonic"``: the fold-free harmonic map of :mod:`cardiac_unfold.unfold.harmonic`
    (the cotangent system, then the local fold repair; λ is applied afterwards by the caller).
    ``cot``: the corner cotangents of ``F`` when already known."""
    t0 = time.perf_counter()
    n = V.shape[0]
    w, spd = _directed_weights(V, F, lam, method, cot=cot)
    A, b, free = _assemble(n, F, w, fixed, fixed_uv, upper=spd)
    del w
    t1 = time.perf_counter()
    uv = np.empty((n, 2))
    uv[fixed] = fixed_uv
    if free.size == 0:
        res = solvers.SparseSolve(np.empty((0, 2)), "none", 0.0, 0.0, 0.0)
    else:
        res = solvers.solve(A, b, symmetric=spd, solver=solver, storage="upper" if spd else "full")
        uv[free] = res.X
    del A
    a2 = geometry.face_areas(uv, F)
    rep = None
    if method == "harmonic":
        rep = harmonic.repair_folds(V, F, uv, fixed, areas=a2)
        if rep.n_folded_before:
            uv = rep.uv
            a2 = geometry.face_areas(uv, F)
    return uv, res, t1 - t0, rep, a2


def parameterize(
    V,
    F,
    boundary_vertices,
    boundary_uv,
    *,
    lam: float = 1.0,
    method: str = "desbrun",
    solver: str = "auto",
) -> np.ndarray:
    """Fixed-boundary linear parameterization of a triangle mesh.

    Solves ``Σ_j w_ij (u_i − u_j) = 0`` for every vertex not in ``boundary_vertices``, with the
    weights of ``method``; no hole filling, no scaling (see :func:`unfold_la` for the LA
    pipeline).

    Parameters
    ----------
    V : (n, 3) or (n, 2) float64, mm
    F : (m, 3) int64
        Consistently oriented triangles; every vertex must be used and every connected part must
        contain a fixed vertex.
    boundary_vertices : (b,) int
        Fixed vertices (b ≥ 3, distinct).
    boundary_uv : (b, 2) float64
        Their 2D positions (any unit; the result has the same).
    lam : float, 0 ≤ lam ≤ 1
        ``method="desbrun"`` only: weight of the Dirichlet term; 1 − lam weighs the authalic
        term (Karim et al. 2014, eq. 7); see the module notes on how the two are normalised.
    method : {"desbrun", "harmonic", "mvc", "tutte"}
        ``"harmonic"`` (lam = 1 only): cotangent weights and the local fold repair of
        :mod:`cardiac_unfold.unfold.harmonic`;
        ``"desbrun"``: cotangent/χ mix (linear precision for every lam); ``"mvc"``: Floater's
        mean-value weights (linear precision; one-to-one for a convex boundary); ``"tutte"``:
        uniform weights (one-to-one for a convex boundary, no linear precision).
    solver : {"auto", "pardiso", "superlu"}

    Returns
    -------
    uv : (n, 2) float64
        ``uv[boundary_vertices] == boundary_uv``.

    Raises
    ------
    MeshError, OptionError, TopologyError

    References
    ----------
    Karim et al. 2014, §2.1; Desbrun, Meyer & Alliez 2002; Floater 2003.

    Examples
    --------
    A flat mesh whose boundary keeps its own coordinates is reproduced (linear precision):

    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [0.7, 1.2, 0]])
    >>> F = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    >>> uv = parameterize(V, F, [0, 1, 2, 3], V[:4, :2], lam=0.5)
    >>> bool(np.allclose(uv[4], [0.7, 1.2]))
    True
    """
    V = np.asarray(V, dtype=np.float64)
    if V.ndim == 2 and V.shape[1] == 2:
        V = np.c_[V, np.zeros(V.shape[0])]
    V = as_vertices(V)
    F = as_faces(F, V.shape[0])
    lam = _check_lam(lam)
    _check_choice(method, METHODS, "method")
    _check_choice(solver, solvers.SOLVERS, "solver")
    if method != "desbrun" and lam != 1.0:
        raise OptionError(
            f"lambda applies to method 'desbrun' only; method {method!r} has no lambda"
        )
    bv = np.asarray(boundary_vertices)
    if bv.ndim != 1 or bv.size < 3 or not np.issubdtype(bv.dtype, np.integer):
        raise MeshError(
            f"boundary_vertices must be a 1-D integer array of at least 3 indices; got {bv.shape}"
        )
    if bv.min() < 0 or bv.max() >= V.shape[0]:
        raise MeshError(
            f"boundary_vertices must be in [0, {V.shape[0]}); got {int(bv.min())}..{int(bv.max())}"
        )
    if np.unique(bv).size != bv.size:
        raise MeshError("boundary_vertices has repeated indices")
    buv = np.asarray(boundary_uv, dtype=np.float64)
    if buv.shape != (bv.size, 2) or not np.isfinite(buv).all():
        raise MeshError(f"boundary_uv has shape {buv.shape}; expected ({bv.size}, 2) finite values")
    used = np.zeros(V.shape[0], dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise MeshError(
            f"{int((~used).sum())} vertices are not used by any triangle; drop them first"
            " (cardiac_unfold.mesh.checks.repair)"
        )
    uv = _solve_uv(V, F, bv.astype(np.int64), buv, lam=lam, method=method, solver=solver)[0]
    return uv


# ---------------------------------------------------------------------------------------------
# the LA pipeline
def _nearest_on(V: np.ndarray, idx: np.ndarray, p: np.ndarray) -> tuple[int, float]:
    d = np.linalg.norm(V[idx] - p, axis=1)
    k = int(np.argmin(d))
    return k, float(d[k])


def _named_mv_loop(mesh: Mesh, loops: list[np.ndarray]) -> int | None:
    """Index of the loop whose vertices carry ``ostium`` code 1 (the MV rim of an opened LA,
    :mod:`cardiac_unfold.prepare`), or None when no loop is named MV."""
    code = mesh.point_data.get("ostium")
    if code is None:
        return None
    code = np.asarray(code)
    share = [float(np.mean(code[lp] == OSTIUM_CODES["MV"])) for lp in loops]
    best = int(np.argmax(share))
    return best if share[best] > 0.5 else None


def _clean(mesh: Mesh, twice_area: np.ndarray) -> np.ndarray | None:
    """The boundary half-edges when :func:`checks.repair` would change nothing, else ``None``.

    Clean: every vertex used, no zero-area triangle (``twice_area``: the norms of the
    unnormalised face normals, reused), no directed edge twice (which rules out non-manifold
    edges, inconsistent orientation and duplicate triangles: a duplicate pair of opposite
    orientation makes an edge non-manifold or is a separate component, unless it touches the rest
    at a single vertex, which the Euler-characteristic check then rejects) and one connected
    component."""
    F, n = mesh.F, mesh.n_vertices
    if np.bincount(F.ravel(), minlength=n).min() == 0:
        return None
    if checks.degenerate_faces(mesh.V, F, areas=twice_area).any():
        return None
    bh = topology.oriented_boundary(F, n)
    if bh is None:
        return None
    return bh if topology.is_connected(F, n) else None


def _capped_orientation(V, F, N, centres, fans, area: float) -> str:
    """``"outward"``, ``"inward"`` or ``"flat"``: sign of the volume inside the surface once every
    loop is capped by a fan (``N``: the unnormalised face normals of ``F``, reused; ``centres``,
    ``fans``: :func:`hole_fans` of every boundary loop)."""
    o = V.mean(axis=0)
    # Σ (a − o)·N = Σ a·N − o·Σ N: one gather of the first corners, no (m, 3) temporaries
    vol = float(np.einsum("ij,ij->", np.take(V, F[:, 0], axis=0), N) - o @ N.sum(axis=0))
    if fans.size:  # fan (loop[i+1], loop[i], centre): two surface vertices and a centre
        a, b = V[fans[:, 0]] - o, V[fans[:, 1]] - o
        c = centres[fans[:, 2] - V.shape[0]] - o
        vol += float(np.einsum("ij,ij->", a, np.cross(b, c)))
    vol /= 6.0
    if abs(vol) <= 1e-6 * area**1.5:
        return "flat"
    return "outward" if vol > 0 else "inward"


def _without_loop(centres, fans, loops, k: int, n: int):
    """:func:`hole_fans` of ``loops`` without loop ``k``'s centre and fan (the others' centres
    renumbered ``n, n + 1, ...``): the same arrays ``hole_fans`` gives for the other loops."""
    if not loops:
        return centres, fans
    sizes = np.array([lp.size for lp in loops])
    start = int(sizes[:k].sum())
    fans = np.delete(fans, np.s_[start : start + int(sizes[k])], axis=0)
    fans[:, 2] -= fans[:, 2] > n + k  # centres after loop k move down by one
    return np.delete(centres, k, axis=0), fans


def unfold_la(
    mesh: Mesh,
    *,
    boundary: str = "square",
    lam: float = 1.0,
    method: str = "harmonic",
    start_xyz=None,
    mv_near_xyz=None,
    defects_below_mm: float | None = None,
    view: str = "epi",
    keep_largest: bool = False,
    solver: str = "auto",
    fill_holes_below_mm: float | None = None,
) -> LAUnfold:
    """Flatten an LA surface opened at the mitral valve onto a square or a disc.

    Parameters
    ----------
    mesh : Mesh
        LA surface in mm, opened at the MV: one boundary loop is the MV rim — the one near
        ``mv_near_xyz`` when given, else the loop named MV in point array ``ostium`` (an LA opened
        by :mod:`cardiac_unfold.prepare`), else the longest by perimeter — every other loop is a hole (PV ostium, LAA or a
        defect). Duplicate and zero-area triangles are removed and the orientation made consistent
        first (:func:`cardiac_unfold.mesh.checks.repair`, reported with a warning).
    boundary : {"square", "disc"}
        2D boundary the rim is mapped to, by arc length.
    lam : float, 0 ≤ lam ≤ 1, default 1.0
        The angle/area trade-off. ``method="harmonic"``: 1 = the angle-faithful discrete harmonic
        map (:mod:`cardiac_unfold.unfold.harmonic`), 0 = the area-faithful map (every triangle
        keeps its share of the area, :mod:`cardiac_unfold.unfold.area`), in between the
        harmonic map moved by the area flow towards target areas ``A3^(1−λ) · A2^λ`` (a measured
        monotone trade-off, ``docs/la_unfold.md``). ``method="desbrun"``: the weight of the
        Dirichlet term in Karim et al.'s eq. 7 (1 − lam weighs Desbrun's χ term; the two systems
        are mixed row by row after normalisation, not as the gradient of that energy; see the
        module notes; λ changes little).
    method : {"harmonic", "desbrun", "mvc", "tutte"}
        ``"harmonic"`` (default): intrinsic-Delaunay cotangent weights plus a local repair, no
        folds on the real atria (:mod:`cardiac_unfold.unfold.harmonic`), and λ as above;
        ``"desbrun"``: the paper's λ-mix of the mesh's cotangent and χ weights (may fold on
        obtuse triangles); ``"mvc"``: Floater's mean-value weights, never folds with this convex
        boundary; ``"tutte"``: uniform weights (one-to-one, but neither conformal nor authalic).
    start_xyz : (3,) float, mm, optional
        The rim vertex nearest this point is mapped to the start of the boundary: the corner
        uv = (0, 0) of the square or angle 0 of the disc. Default: see
        :func:`cardiac_unfold.unfold.boundary.default_start`.
    mv_near_xyz : (3,) float, mm, optional
        A point near the MV rim: the boundary loop with the vertex nearest to it is the rim.
    defects_below_mm : float, mm, optional
        Holes whose perimeter is below this are small defects: reported in ``defects`` instead
        of ``holes`` (closed by a fan for the solve like every hole, open in the output). Nothing
        is filled: to fill small holes in the surface use :func:`cardiac_unfold.prepare.open_la`
        (``cardiac-unfold prepare --fill-holes-below``).
    view : {"epi", "endo"}
        ``"epi"``: the map as seen from outside the atrium; ``"endo"``: from inside (mirrored
        about the line through the start and the domain centre, so the start stays in place).
    keep_largest : bool
        Keep only the largest connected component instead of failing on several.
    solver : {"auto", "pardiso", "superlu"}
        Sparse direct solver (:mod:`cardiac_unfold.unfold.solvers`).
    fill_holes_below_mm : float, mm, optional
        Deprecated name of ``defects_below_mm`` (it never filled anything); warns.

    Returns
    -------
    LAUnfold

    Raises
    ------
    TopologyError
        Closed surface (no MV opening), non-manifold edges, several components (without
        ``keep_largest``), handles (not a disc with holes), a rim with fewer than 4 vertices.
    OptionError
        Out-of-range or unknown options; ``start_xyz`` or ``mv_near_xyz`` more than
        :data:`LANDMARK_TOLERANCE_MM` from the rim.

    Warns
    -----
    CardiacUnfoldWarning
        Repairs made; flipped or degenerate 2D triangles (with what to do).

    References
    ----------
    Karim et al. 2014, §2.1 (eq. 7); Desbrun, Meyer & Alliez 2002; Floater 2003.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> hemi = phantoms.hemisphere(radius_mm=20.0, n_vertices=600, seed=0)
    >>> res = unfold_la(hemi, boundary="disc")
    >>> res.uv.shape == (hemi.n_vertices, 2), res.n_flipped, len(res.holes)
    (True, 0, 0)
    """
    t_start = time.perf_counter()
    if not isinstance(mesh, Mesh):
        raise MeshError(
            f"expected a cardiac_unfold Mesh; got {type(mesh).__name__} (use Mesh(V, F))"
        )
    _check_choice(boundary, BOUNDARIES, "boundary")
    _check_choice(method, METHODS, "method")
    _check_choice(view, VIEWS, "view")
    _check_choice(solver, solvers.SOLVERS, "solver")
    lam = _check_lam(lam)
    if method not in ("desbrun", "harmonic") and lam != 1.0:
        raise OptionError(
            f"--lambda applies to --method harmonic and desbrun only; --method {method} has no"
            " lambda"
        )
    if method == "harmonic" and lam < 1.0 and boundary != "square":
        raise OptionError(
            f"--lambda {lam:g} (the area flow) is available on the square only; use --boundary"
            " square, or --method desbrun for the paper's lambda mix on the disc"
        )
    start_xyz = _check_point(start_xyz, "the start point")
    mv_near_xyz = _check_point(mv_near_xyz, "the MV point")
    if fill_holes_below_mm is not None:
        if defects_below_mm is not None:
            raise OptionError(
                "give defects_below_mm only (fill_holes_below_mm is its deprecated name)"
            )
        warnings.warn(
            "unfold_la(fill_holes_below_mm=...) is deprecated: it never filled holes, it only"
            " reports the small ones as defects; use defects_below_mm=... (to fill small holes"
            " use cardiac_unfold.prepare.open_la / prepare --fill-holes-below)",
            DeprecationWarning,
            stacklevel=2,
        )
        defects_below_mm = fill_holes_below_mm
    if defects_below_mm is not None:
        try:
            defects_below_mm = float(defects_below_mm)
        except (TypeError, ValueError) as exc:
            raise OptionError(
                f"defects-below {defects_below_mm!r} is not a number; expected a length in mm"
            ) from exc
        if not (defects_below_mm >= 0 and np.isfinite(defects_below_mm)):
            raise OptionError(
                f"defects-below {defects_below_mm:g} mm must be a finite length >= 0"
            )

    # --- prepare: repairs, loops, topology ------------------------------------------------------
    pdata = dict(mesh.point_data)
    if "source_id" in pdata:  # ours will index *this* input; keep the caller's under another name
        pdata["input_source_id"] = pdata.pop("source_id")
    prepared = mesh.replace(point_data=pdata)
    # |N| = 2 × area; the cotangents come from the same gather of the corners (for the weights)
    normals, twice_area, cot = geometry.normals_and_cotangents(prepared.V, prepared.F)
    bh = _clean(prepared, twice_area)
    if bh is not None:  # nothing checks.repair would change: skip its (slower) passes
        n0 = prepared.n_vertices
        out = prepared.with_point_data(source_id=np.arange(n0, dtype=np.int64))
        actions: tuple[str, ...] = ()
    else:
        orient = topology.oriented_boundary(prepared.F, prepared.n_vertices) is None
        rep = checks.repair(prepared, keep_largest=keep_largest, orient=orient)
        out, actions = rep.mesh, rep.actions
        normals, twice_area, cot = geometry.normals_and_cotangents(out.V, out.F)
    if actions:
        warnings.warn(
            "repaired the mesh before unfolding: " + "; ".join(actions),
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    V, F = out.V, out.F
    n = out.n_vertices
    loops = topology.boundary_loops(F, n, halfedges=bh)
    if not loops:
        raise TopologyError(
            "the mesh is closed (it has no boundary loop): the LA must be opened at the mitral"
            " valve before it can be flattened; cut it at the MV (e.g. ParaView Clip with the"
            " valve plane)"
            " and pass the opened surface"
        )
    n_boundary_edges = int(sum(lp.size for lp in loops))
    chi = n - (3 * out.n_faces + n_boundary_edges) // 2 + out.n_faces
    genus = (2 - len(loops) - chi) / 2
    if genus != 0 and genus == int(genus) and genus > 0:
        raise TopologyError(
            f"the surface has {genus:g} handle(s) (Euler characteristic {chi} with {len(loops)}"
            " boundary loops): it is not a disc with holes and cannot be flattened; remove the"
            " tunnel(s) (e.g. a vein bridging another) and try again"
        )
    if genus != 0:
        raise TopologyError(
            f"the surface is not one disc with holes (Euler characteristic {chi} with"
            f" {len(loops)} boundary loops): a piece touches the rest at a single vertex or is"
            " closed; run cardiac-unfold info on the mesh and repair it"
        )
    perim = np.array([topology.loop_length(V, lp) for lp in loops])
    areas3 = 0.5 * twice_area
    tot3 = float(areas3.sum())
    if mv_near_xyz is not None:
        allv = np.concatenate(loops)
        owner = np.repeat(np.arange(len(loops)), [lp.size for lp in loops])
        k, dist = _nearest_on(V, allv, mv_near_xyz)
        if dist > LANDMARK_TOLERANCE_MM:
            raise OptionError(
                f"the MV point ({', '.join(f'{x:.2f}' for x in mv_near_xyz)}) is {dist:.1f} mm from the nearest"
                f" boundary loop (> {LANDMARK_TOLERANCE_MM:g} mm); give a point near the"
                " mitral-valve rim (in the mesh's coordinates, mm)"
            )
        mv = int(owner[k])
    elif (named := _named_mv_loop(out, loops)) is not None:
        mv = named  # the loop the MV cut made (point array 'ostium' == 1): never "the longest"
    else:
        mv = int(np.argmax(perim))
    rim = loops[mv]
    if rim.size < 4:
        raise TopologyError(
            f"the mitral-valve rim has only {rim.size} vertices; at least 4 are needed"
        )
    if start_xyz is not None:
        s, dist = _nearest_on(V, rim, start_xyz)
        if dist > LANDMARK_TOLERANCE_MM:
            raise OptionError(
                f"the start point ({', '.join(f'{x:.2f}' for x in start_xyz)}) is {dist:.1f} mm from the nearest"
                f" MV-rim vertex (> {LANDMARK_TOLERANCE_MM:g} mm); give a point on or near the"
                " mitral-valve rim"
                f" (rim vertex {int(rim[s])} is at ({', '.join(f'{x:.1f}' for x in V[rim[s]])}))"
            )
    else:
        s = default_start(V, F, rim, areas=areas3)
    rim = np.roll(rim, -s)
    others = [i for i in range(len(loops)) if i != mv]
    centres_all, fans_all = hole_fans(V, loops)  # every loop capped: the orientation test
    orientation = _capped_orientation(V, F, normals, centres_all, fans_all, tot3)

    records = []
    plab = out.point_data.get("autolabels")
    clab = out.cell_data.get("autolabels")
    for i in others:
        lp = loops[i]
        records.append(
            Hole(
                vertices=lp.copy(),
                n_vertices=int(lp.size),
                perimeter_mm=float(perim[i]),
                centroid_mm=tuple(float(x) for x in loop_centroid(V, lp)),
                label=ring_label(F, lp, point_labels=plab, cell_labels=clab),
            )
        )
    records.sort(key=lambda h: -h.perimeter_mm)
    if defects_below_mm is None:
        holes, defects = tuple(records), ()
    else:
        holes = tuple(h for h in records if h.perimeter_mm >= defects_below_mm)
        defects = tuple(h for h in records if h.perimeter_mm < defects_below_mm)
    t_prep = time.perf_counter()

    # --- solve on the temporarily filled disc ---------------------------------------------------
    # the holes' fans are those of the capped surface without the rim's (hole_fans numbers the
    # centres in loop order, so the rim's centre and fan are dropped and the others renumbered)
    centres, fans = _without_loop(centres_all, fans_all, loops, mv, n)
    Vf = np.concatenate([V, centres]) if centres.size else V
    Ff = np.concatenate([F, fans]) if fans.size else F
    if method in ("harmonic", "desbrun") and fans.size:
        cot = np.concatenate([cot, geometry.corner_cotangents(Vf, fans)])
    elif method not in ("harmonic", "desbrun"):
        cot = None
    buv = boundary_positions(rim_parameter(V, rim), boundary)
    uvf, res, t_asm, repair, a2f = _solve_uv(
        Vf, Ff, rim, buv, lam=lam, method=method, solver=solver, cot=cot
    )
    t_flow = 0.0
    flow = None
    if method == "harmonic" and lam < 1.0:
        t0 = time.perf_counter()
        target = geometry.face_areas(Vf, Ff)
        target = np.maximum(target, 1e-9 * target.mean())  # a degenerate fan triangle: ~0, not 0
        flow = area.equalize(
            uvf, Ff, target, boundary=boundary, lam=lam, fixed=rim, V=Vf, n_counted=F.shape[0]
        )
        uvf = flow.uv
        a2f = None
        t_flow = time.perf_counter() - t0
    uv = uvf[:n]

    # --- scale, flips, view ---------------------------------------------------------------------
    # the real triangles come first in Ff and use only real vertices: their areas are a2f[:m]
    a2 = a2f[: F.shape[0]] if a2f is not None else geometry.face_areas(uv, F)
    tot2 = float(np.abs(a2).sum())
    scale = float(np.sqrt(tot3 / tot2)) if tot2 > 0 else 1.0
    n_deg = int(geometry.degenerate_faces_2d(uv, F, areas=a2).sum())
    n_flip = int(geometry.flipped_faces(uv, F, areas=a2).sum())  # the one definition of a fold
    uv = uv * scale
    mirror = (orientation == "inward") != (view == "endo")
    if mirror:
        uv = uv[:, ::-1].copy() if boundary == "square" else uv * np.array([1.0, -1.0])
    uv = np.ascontiguousarray(uv)
    if n_flip:
        hint = (
            " the default --method harmonic repairs folds; --method mvc never folds with this"
            " convex boundary"
            if method == "desbrun"
            else " check the mesh for overlapping or folded triangles"
        )
        warnings.warn(
            f"{n_flip} of {F.shape[0]} triangles are flipped (folded) in the 2D map;{hint}",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    if n_deg:
        warnings.warn(
            f"{n_deg} triangles have zero area in the 2D map (e.g. three MV-rim vertices on one"
            " side of the square); --boundary disc avoids those on the rim",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    result_mesh = out.with_point_data(uv=uv)
    t_end = time.perf_counter()
    timings = {
        "prepare": t_prep - t_start,
        "assembly": t_asm,
        "factorization": res.factorization_s,
        "solve": res.solve_s,
        "area_flow": t_flow,
        "total": t_end - t_start,
    }
    return LAUnfold(
        mesh=result_mesh,
        uv=uv,
        scale=scale,
        rim=rim,
        holes=holes,
        defects=defects,
        n_flipped=n_flip,
        n_degenerate=n_deg,
        solver=res.solver,
        timings=timings,
        boundary=boundary,
        lam=lam,
        method=method,
        view=view,
        orientation=orientation,
        repairs=actions,
        folds_repaired=repair.n_folded_before if repair is not None else 0,
        area_flow=flow.to_dict() if flow is not None else None,
    )


__all__ = ["LAUnfold", "Hole", "unfold_la", "parameterize", "METHODS", "VIEWS", "BOUNDARIES"]
