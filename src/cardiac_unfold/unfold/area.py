"""The area-faithful LA map: a density-equalizing flow in the plane, starting from the harmonic map.

The harmonic map of a nearly closed surface opened at one rim shrinks the far side: on real LAs
the pulmonary-vein antra keep 2–7 % of their share of the area. An area-faithful map onto the same
square (or disc) is obtained by moving the harmonic map's vertices with the flow of a
density-equalizing map (Gastner & Newman 2004; Gastner, Seguy & More 2018; on meshes, Choi &
Rycroft 2018), which is how diffusion cartograms are drawn:

1. *Density.* Each triangle t of the map has a target area ``T_t`` (its 3D area, scaled so that the
   targets sum to the domain's area) and a 2D area ``A_t``; the density ``ρ = T/A`` is rasterised
   on an ``N × N`` grid over the square (each triangle deposits its target and its area at
   stratified points inside it, spread by cloud-in-cell; ``ρ`` is the ratio of the two deposits).
2. *Flow.* ``ρ`` diffuses in the square with reflecting (Neumann) walls, solved exactly by the
   cosine transform, and every point moves with the velocity ``v = −∇ρ / ρ`` until ``ρ`` is
   uniform. The motion conserves the target mass of every region, so at the end every region's
   2D area equals its target. The walls have ``v·n = 0``: the MV rim's vertices slide along the
   border and the four corners stay where they are (the start at (0, 0) included). The flow of
   the grid nodes is integrated (Heun, step limited so that each step moves a node by at most
   half a cell and is injective), and the mesh moves by the bilinear interpolation of the nodes'
   displacement, so the cost of a pass does not grow with the mesh.
3. *Passes.* A pass equalizes what the grid resolves; the mesh is rasterised again and the flow
   repeated until the areas are right (:data:`TARGET_FRACTION` of the area within
   [0.8, 1.25], at most :data:`MAX_PASSES`). The result is the most area-faithful pass whose
   folds the local repair removed, so it is never folded where the harmonic map was not.

**λ** (``0 ≤ λ ≤ 1``): the target areas are ``T = A3^(1−λ) · A2^λ`` (``A2`` the harmonic map's
areas), so λ = 1 is the harmonic map, λ = 0 the area-faithful one and in between the log area
ratio of every triangle is ``λ`` times the harmonic map's: a monotone trade-off between angles
and areas (measured, ``docs/la_unfold.md``).

**Disc** (library only, not used by :func:`~cardiac_unfold.unfold.la.unfold_la`): the disc is
mapped onto the square by the elliptical grid mapping (smooth inside, singular only at the
corners), turned so that the start (angle 0) lands on a corner; the flow runs in the square
towards targets divided by that map's area factor, and the result is mapped back. Measured on the
12 real atria at λ = 0: 93.7–99.3 % of the wall within [0.8, 1.25], but 1–24 folded triangles on
6 of them, made when mapping back: the area-faithful map's long thin triangles around the veins
(aspect up to ~1:40) fold under even the smooth map's small non-linearity, and the local repair
does not remove them. (Shirley & Chiu's equal-area concentric map, tried first, folds all 12:
it has a kink along the diagonals.) ``unfold_la`` therefore offers λ < 1 on the square only.

The flow of a smooth velocity field is a diffeomorphism; the mesh's straight edges follow it
closely where triangles are small against the grid. Folds are counted afterwards and repaired
locally (:func:`cardiac_unfold.unfold.harmonic.repair_folds`).

References
----------
.. [1] Gastner MT, Newman MEJ. Diffusion-based method for producing density-equalizing maps.
   PNAS 101(20):7499-7504, 2004.
.. [2] Gastner MT, Seguy V, More P. Fast flow-based algorithm for creating density-equalizing map
   projections. PNAS 115(10):E2156-E2164, 2018.
.. [3] Choi GPT, Rycroft CH. Density-equalizing maps for simply connected open surfaces. SIAM J
   Imaging Sci 11(2):1134-1178, 2018.
.. [4] Fong C. Analytical methods for squaring the disc. arXiv:1509.06344, 2015 (elliptical
   grid mapping).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.unfold.harmonic import folded, repair_folds

#: grid cells per side of the square (measured on the real atria, docs/la_unfold.md)
GRID = 128
#: stop the passes when this fraction of the target area has 2D/target ratio in [0.8, 1.25]
TARGET_FRACTION = 0.97
#: at most this many passes
MAX_PASSES = 6
#: samples per grid cell when rasterising (triangles smaller than a cell get one)
SAMPLES_PER_CELL = 4.0
#: a step moves no node by more than this many cells
MAX_STEP_CELLS = 0.5
#: and keeps dt · max|∇v| below this (x ↦ x + dt v is injective for dt · Lip(v) < 1)
MAX_STEP_STRAIN = 0.5
#: stop the flow when the displacement still to come (≈ max|v| / π²) is below this (cells)
REST_CELLS = 0.02
MAX_STEPS = 2000

_R2 = (0.7548776662466927, 0.5698402909980532)  # the R2 low-discrepancy sequence


# ---------------------------------------------------------------------------------------------
# disc <-> square
_C45, _S45 = np.cos(np.pi / 4), np.sin(np.pi / 4)


def disc_to_square(p: np.ndarray) -> np.ndarray:
    """Unit disc → unit square [0, 1]² by the elliptical grid mapping (Fong 2015: smooth inside,
    singular only at the four corners), turned so that angle 0 of the disc goes to the corner
    (1, 1)."""
    u = _C45 * p[:, 0] - _S45 * p[:, 1]
    v = _S45 * p[:, 0] + _C45 * p[:, 1]
    a, b = u * u - v * v, 2.0 * np.sqrt(2.0)
    x = 0.5 * np.sqrt(np.maximum(2 + a + b * u, 0)) - 0.5 * np.sqrt(np.maximum(2 + a - b * u, 0))
    y = 0.5 * np.sqrt(np.maximum(2 - a + b * v, 0)) - 0.5 * np.sqrt(np.maximum(2 - a - b * v, 0))
    return np.c_[(np.clip(x, -1, 1) + 1) / 2, (np.clip(y, -1, 1) + 1) / 2]


def square_to_disc(q: np.ndarray) -> np.ndarray:
    """Inverse of :func:`disc_to_square`: u = x √(1 − y²/2), v = y √(1 − x²/2), turned back."""
    x, y = 2 * q[:, 0] - 1, 2 * q[:, 1] - 1
    u = x * np.sqrt(1 - y * y / 2)
    v = y * np.sqrt(1 - x * x / 2)
    return np.c_[_C45 * u + _S45 * v, -_S45 * u + _C45 * v]


def square_to_disc_jacobian(q: np.ndarray) -> np.ndarray:
    """Area factor (disc area per unit-square area) of :func:`square_to_disc` at points ``q``."""
    x, y = 2 * q[:, 0] - 1, 2 * q[:, 1] - 1
    a, b = np.sqrt(1 - y * y / 2), np.sqrt(1 - x * x / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = a * b - (x * y) ** 2 / (4 * a * b)
    return 4.0 * np.maximum(det, 0.0)


# ---------------------------------------------------------------------------------------------
# rasterisation
def _deposit(P: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """Cloud-in-cell deposit of weights ``w`` at points ``P`` (unit square) on n × n cells."""
    g = P * n - 0.5
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    out = np.zeros(n * n)
    for dx in (0, 1):
        wx = f[:, 0] if dx else 1.0 - f[:, 0]
        ix = np.clip(i0[:, 0] + dx, 0, n - 1)
        for dy in (0, 1):
            wy = f[:, 1] if dy else 1.0 - f[:, 1]
            iy = np.clip(i0[:, 1] + dy, 0, n - 1)
            out += np.bincount(ix * n + iy, w * wx * wy, minlength=n * n)
    return out.reshape(n, n)


def rasterize(uv: np.ndarray, F: np.ndarray, target: np.ndarray, n: int) -> np.ndarray:
    """Density target/area on n × n cells of the unit square (index [i, j]: x cell i, y cell j).

    Cells no triangle reaches get density 1 (neutral)."""
    a, b, c = uv[F[:, 0]], uv[F[:, 1]], uv[F[:, 2]]
    area = np.abs(geometry.face_areas(uv, F))
    k = np.clip(np.ceil(area * n * n * SAMPLES_PER_CELL), 1, None).astype(np.int64)
    t = np.repeat(np.arange(F.shape[0]), k)
    j = np.arange(t.size) - np.repeat(np.cumsum(k) - k, k)  # sample index within its triangle
    r1 = (0.5 + j * _R2[0]) % 1.0
    r2 = (0.5 + j * _R2[1]) % 1.0
    flip = r1 + r2 > 1.0
    r1 = np.where(flip, 1.0 - r1, r1)
    r2 = np.where(flip, 1.0 - r2, r2)
    P = a[t] + r1[:, None] * (b[t] - a[t]) + r2[:, None] * (c[t] - a[t])
    P = np.clip(P, 0.0, 1.0)
    mass = _deposit(P, (target / k)[t], n)
    cover = _deposit(P, (area / k)[t], n)
    eps = 1e-3 / (n * n)
    return (mass + eps) / (cover + eps)


# ---------------------------------------------------------------------------------------------
# the flow
def _node_velocity(rho: np.ndarray, n: int) -> np.ndarray:
    """v = −∇ρ/ρ at the (n+1)² grid nodes, with ∂ρ/∂n = 0 (so v·n = 0) on the walls."""
    p = np.pad(rho, 1, mode="edge")
    dx = (p[1:, :] - p[:-1, :]) * n
    dy = (p[:, 1:] - p[:, :-1]) * n
    gx = 0.5 * (dx[:, 1:] + dx[:, :-1])
    gy = 0.5 * (dy[1:, :] + dy[:-1, :])
    r = 0.25 * (p[1:, 1:] + p[:-1, 1:] + p[1:, :-1] + p[:-1, :-1])
    return np.stack([-gx / r, -gy / r], axis=-1)


def _bilinear(field: np.ndarray, P: np.ndarray, n: int) -> np.ndarray:
    """Bilinear interpolation of a node field (n+1, n+1, d) at points P in the unit square."""
    g = np.clip(P, 0.0, 1.0) * n
    i = np.minimum(g.astype(np.int64), n - 1)
    f = g - i
    fx, fy = f[:, :1], f[:, 1:]
    # one flat index per point (half the time of indexing by (i, j) pairs)
    k = i[:, 0] * (n + 1) + i[:, 1]
    flat = field.reshape((n + 1) * (n + 1), -1)
    gx = 1 - fx
    return (flat[k] * gx + flat[k + n + 1] * fx) * (1 - fy) + (
        flat[k + 1] * gx + flat[k + n + 2] * fx
    ) * fy


def flow_grid(rho: np.ndarray) -> tuple[np.ndarray, int]:
    """Final positions of the (n+1)² grid nodes under the density-equalizing flow of ``rho``.

    Returns the displacement (n+1, n+1, 2) and the number of steps."""
    from scipy import fft  # only the area-faithful flow needs it (25 ms of every start-up)

    n = rho.shape[0]
    h = 1.0 / n
    k = np.arange(n)
    decay = -(np.pi**2) * (k[:, None] ** 2 + k[None, :] ** 2)
    rhat = fft.dctn(rho, type=2, norm="ortho")
    x = np.linspace(0.0, 1.0, n + 1)
    X0 = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    X = X0.copy()

    def field(t):
        return _node_velocity(fft.idctn(rhat * np.exp(decay * t), type=2, norm="ortho"), n)

    t = 0.0
    steps = 0
    v_t = field(t)
    while steps < MAX_STEPS:
        vmax = float(np.abs(v_t).max())
        if vmax / np.pi**2 < REST_CELLS * h:
            break
        strain = max(
            float(np.abs(np.diff(v_t, axis=0)).max()), float(np.abs(np.diff(v_t, axis=1)).max())
        ) * n
        dt = min(MAX_STEP_CELLS * h / vmax, MAX_STEP_STRAIN / max(strain, 1e-300))
        v1 = _bilinear(v_t, X, n)
        v_next = field(t + dt)
        v2 = _bilinear(v_next, np.clip(X + dt * v1, 0.0, 1.0), n)
        X = np.clip(X + 0.5 * dt * (v1 + v2), 0.0, 1.0)
        t += dt
        v_t = v_next
        steps += 1
    return (X - X0).reshape(n + 1, n + 1, 2), steps


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AreaFlow:
    """Result of :func:`equalize`.

    Attributes
    ----------
    uv : (n, 2) float64
        The moved map, in the same normalised domain as the input.
    passes, steps : int
        Flow passes and time steps in total.
    fraction_within : float
        Fraction of the target area whose 2D/target area ratio is in [0.8, 1.25] (before any
        fold repair).
    n_folds_repaired : int
        Counted triangles that folded in the flow and were repaired locally (summed over passes).
    n_folded : int
        Counted triangles still folded at the end.
    grid : int
    stopped_on_fold : bool
        The last pass left folds the repair could not remove; the result is the best earlier
        fold-free pass.
    """

    uv: np.ndarray
    passes: int
    steps: int
    fraction_within: float
    n_folds_repaired: int
    n_folded: int
    grid: int
    stopped_on_fold: bool = False

    def to_dict(self) -> dict:
        return {
            "passes": self.passes,
            "steps": self.steps,
            "fraction_within_0.8_1.25": self.fraction_within,
            "n_folds_repaired": self.n_folds_repaired,
            "n_folded": self.n_folded,
            "grid": self.grid,
            "stopped_on_fold": self.stopped_on_fold,
        }


def _fraction_within(uv, F, target) -> float:
    a = np.abs(geometry.face_areas(uv, F))
    r = a / np.maximum(target, 1e-300)
    ok = (r >= 0.8) & (r <= 1.25)
    return float(target[ok].sum() / target.sum())


def equalize(
    uv: np.ndarray,
    F: np.ndarray,
    target_area: np.ndarray,
    *,
    boundary: str = "square",
    lam: float = 0.0,
    fixed: np.ndarray | None = None,
    V: np.ndarray | None = None,
    n_counted: int | None = None,
    grid: int = GRID,
    max_passes: int = MAX_PASSES,
) -> AreaFlow:
    """Move a fold-free map of the unit square (or disc) so that triangles get their target areas.

    Parameters
    ----------
    uv : (n, 2) float64
        The map, in the unit square [0, 1]² (``boundary="square"``) or the unit disc (``"disc"``),
        triangles positively oriented, covering the domain.
    F : (m, 3) int64
    target_area : (m,) float64, > 0
        The area each triangle should have (any unit: only the shares matter), e.g. its 3D area
        in mm².
    boundary : {"square", "disc"}
    lam : float, 0 ≤ lam < 1
        Trade-off: the targets used are ``target^(1−λ) · A2^λ`` (module notes).
    fixed : (k,) int, optional
        Vertices held for the fold repair (the rim); default none.
    V : (n, 3) float64, optional
        3D vertices for the first pass's fold repair (mean-value weights); default: the input map.
    n_counted : int, optional
        Only the first ``n_counted`` triangles count for folds (the real ones; hole fillings may
        fold). Default: all.
    grid : int
        Grid cells per side.
    max_passes : int

    Returns
    -------
    AreaFlow

    Examples
    --------
    Two triangles of the unit square whose targets are 1 : 3 end with those areas:

    >>> import numpy as np
    >>> uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    >>> F = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    >>> res = equalize(uv, F, np.array([1.0, 1.0, 3.0, 3.0]))
    >>> a = np.abs(geometry.face_areas(res.uv, F)); bool(abs(a[2] / a[0] - 3) < 0.3)
    True
    """
    if boundary not in ("square", "disc"):
        raise OptionError(f"unknown boundary {boundary!r}; use square or disc")
    uv = np.asarray(uv, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    target = np.asarray(target_area, dtype=np.float64)
    if target.shape != (F.shape[0],) or not (np.isfinite(target).all() and (target > 0).all()):
        raise OptionError("target_area must hold one finite positive area per triangle")
    disc = boundary == "disc"
    q = np.clip(disc_to_square(uv) if disc else uv, 0.0, 1.0)
    a0 = np.abs(geometry.face_areas(uv, F))  # in the domain itself (square or disc)
    tgt_dom = target ** (1.0 - lam) * np.maximum(a0, 1e-300) ** lam if lam > 0 else target.copy()
    tgt_dom *= a0.sum() / tgt_dom.sum()  # the targets share the area the map covers

    def square_targets(q):
        # disc: a triangle's target in the square is its disc target over the map's area factor
        if not disc:
            return tgt_dom
        J = square_to_disc_jacobian(q[F].mean(axis=1))
        t = tgt_dom / np.maximum(J, 1e-6 * J.max())
        return t * np.abs(geometry.face_areas(q, F)).sum() / t.sum()

    tgt = square_targets(q)
    held = np.asarray(fixed if fixed is not None else [], dtype=np.int64)
    counted = F.shape[0] if n_counted is None else int(n_counted)
    passes = steps = repaired = 0
    reverted = False
    within = _fraction_within(q, F, tgt)
    best = (within, q, 0)  # the best fold-free map so far (the input is fold-free)
    while within < TARGET_FRACTION and passes < max_passes:
        rho = rasterize(q, F, tgt, grid)
        disp, s = flow_grid(rho)
        ref = q if passes else (V if V is not None else q)
        moved = np.clip(q + _bilinear(disp, q, grid), 0.0, 1.0)
        # straight edges of long triangles can fold where the flow bends across them: re-solve
        # those few with the mean-value weights of the map before this pass (fold-free)
        rep = repair_folds(ref, F, moved, held, n_counted=counted, collapsed=False)
        steps += s
        q, repaired = rep.uv, repaired + rep.n_folded_before
        passes += 1
        tgt = square_targets(q)
        within = _fraction_within(q, F, tgt)
        if rep.n_folded_after == 0 and within > best[0]:
            best = (within, q, passes)
    if best[1] is not q:  # the last pass left folds: return the best fold-free pass
        reverted = True
        within, q, passes = best
    out = q
    if boundary == "disc":
        out = square_to_disc(q)
        if held.size:
            out[held] /= np.linalg.norm(out[held], axis=1, keepdims=True)  # rounding only
    n_left = int(folded(out, F)[:counted].sum())
    return AreaFlow(out, passes, steps, within, repaired, n_left, grid, reverted)


__all__ = [
    "equalize",
    "AreaFlow",
    "disc_to_square",
    "square_to_disc",
    "square_to_disc_jacobian",
    "rasterize",
    "flow_grid",
]
