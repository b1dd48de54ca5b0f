"""LA unfold through a trimmed B-spline surface (Ma et al. 2012, §3, Figs. 3–5).

A second, independent LA engine beside the mesh parameterization of :mod:`.la`: the atrium is
described by one smooth tensor-product cubic B-spline surface S(u, v), and its parameter domain,
warped to surface arc lengths, is the map.

Method
------
1. **Contours** (Fig. 3A). The LA, opened at the MV and at each PV / LAA ostium (the LA
   preparation, :func:`cardiac_unfold.prepare.cut.open_la`), has its vein and appendage holes
   capped by flat fans (the PV cut planes of the paper) and is sliced by evenly spaced planes
   ``t = x · d`` (``spacing_mm`` apart). Each plane must give exactly one closed contour; a plane
   giving several is an error naming the slice (cut the vein that causes it at its ostium, or
   choose another ``direction``).
   *Direction.* Foot → head as in the paper, from the inferior to the superior veins' ostium
   centroids (or ⊥ to the MV axis and the veins' left–right axis when the holes are unnamed).
   When its end slices cut two vein stumps apart, or a slice inside gives several contours, the
   direction nearest to it (tilted by 10°, 20°, 30° towards / away from the valve, then sideways)
   whose every slice is one contour is used (``tilt_deg``); failing that, the error for the
   head-to-foot slices. The same search runs when a direction's map has folded triangles: the
   first fold-free one is kept, else the one with the fewest folds. When no plane direction gives
   single contours without folds, the contours are *curved*: the level sets of a harmonic height
   between the same two poles, one loop each by the maximum principle
   (:mod:`.bspline_levels`; ``slicing = "harmonic"``). The MV is capped and trimmed like the veins unless its rim is planar and
   perpendicular to the direction at the bottom end (then it is the first contour itself).
2. **Curve fit** (Fig. 3B). Every contour is resampled at ``n_samples`` points evenly spaced by
   arc length from a start point on the half-plane through the contour's centroid in a fixed
   direction ``e1 ⊥ d`` (the *seam*, put on the side away from the veins, i.e. anteriorly), all
   contours running the same way round d. A closed (periodic) cubic B-spline with
   ``curve_control_points`` (100) control points is fitted to each by least squares. All contours
   share one parameterization, so one pseudo-inverse fits them all at once.
3. **Surface** (Fig. 3C). The curve control points form the control net of a cubic B-spline
   surface: cubic interpolation across the levels (u) of the periodic curves (v). It is rebuilt by
   least squares to ``control_points = (n_u, n_v)`` control points: clamped cubic in u (whose end
   rows are the MV rim side and the pole, a row collapsed to one point), periodic cubic in v. The
   paper's 20 × 10 is the default: it meets the 0.5 mm target on the phantom and on LASC b002,
   and more control points let the surface follow the mesh's wiggles and fold the closest-point
   map (the trade-off is measured in ``docs/bspline.md``).
4. **Closest points.** The fitted surface is tessellated on a fine (u, v) grid (chordal deviation
   below 0.02 mm, see :func:`_tessellation_shape`) and every mesh vertex gets its exact closest
   point on that tessellation (:class:`~cardiac_unfold.mapping.locate.SurfaceLocator`) and, by
   barycentric interpolation, its (u, v). The distance is the **fit error** (mm, Fig. 7A).
5. **Trimming** (Fig. 4). Each hole's ostium loop, projected in this way, is its trimming curve in
   (u, v); the trimmed regions are the holes of the map (no mesh triangle maps there).
6. **Warped map** (Fig. 5). The surface is cut along the seam v = 0 ≡ 1 (the mesh is cut along
   it too: the vertices on the v ≈ 1 side of a seam-crossing triangle are duplicated, ``source_id``
   repeating their input index). The centre meridian v = 0.5 is the map's vertical axis; the
   map's horizontal coordinate is the signed arc length along the iso-line u = const from v = 0.5
   (measured at 256 evenly spaced u levels × 1024 v samples and interpolated), its vertical one the
   arc length along v = 0.5 from u = 0. The paper warps each half iso-line [0, 0.5], [0.5, 1]
   linearly by its length; using the cumulative length is the same warp refined to every v, and
   measuring u along the meridian keeps the u/v length ratio. Both coordinates are mm: lengths
   along every iso-line u = const and along the centre meridian are true surface lengths (exact
   on a surface of revolution, tested). Finally ``uv`` is scaled uniformly so that the 2D area of
   the real triangles equals their 3D area, as the published interface asks of every ``la``
   output (the factor is reported; near 1).

Orientation: MV at the bottom (v = 0 in mm), roof at the top; the map is seen from outside (2D
triangles keep the orientation of outward faces). When the holes are named (point array
``ostium``), the map is mirrored if needed so that the left veins are on the left (−u), as in the
standard layout of :mod:`.layout`; ``mirrored`` in the result says so.

Spline library (measured, ``docs/bspline.md``): scipy (``BSpline.design_matrix`` for sparse
periodic / clamped bases, ``make_interp_spline``): all contours of an LA fit together in ~0.15 s,
and scipy is a core dependency already. splipy's periodic least-squares fit gives the same curve
at 66 ms per contour (a new dependency); geomdl has no periodic least squares and its clamped
``approximate_curve`` took 4 s for one contour.

References
----------
.. [1] Ma Y, Karim R, Housden RJ, et al. Cardiac unfold: a novel technique for image-guided
   cardiac catheterization procedures. IPCAI 2012, LNCS 7330, pp. 104-114. §3, §4.2.
.. [2] Piegl L, Tiller W. The NURBS Book, 2nd ed., Springer 1997, §9.4 (least-squares fitting).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline, make_interp_spline

from cardiac_unfold.anatomy import OSTIUM_CODES
from cardiac_unfold.errors import MeshError, OptionError, TopologyError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import unit as _unit
from cardiac_unfold.mesh.io import CardiacUnfoldWarning
from cardiac_unfold.unfold.boundary import Hole, loop_centroid, ring_label
from cardiac_unfold.unfold.la import LAUnfold

#: defaults (see the module docstring and docs/bspline.md for how they were chosen)
CURVE_CONTROL_POINTS = 100
CONTROL_POINTS = (10, 20)  # (along u: levels, around v: contours): the paper's 20 x 10
SPACING_MM = 2.0
N_SAMPLES = 400  # points per contour for the curve fit
_WARP_U, _WARP_V = 256, 1024
#: at most this many slices at each end may give several contours (left to the pole)
END_SLICES_MAX = 2
DEGREE = 3
#: how the LA is cut into contours: plane slices (the paper's), curved slices (level sets of a
#: harmonic height, always single loops), or planes first and curved slices when no plane
#: direction within 30 degrees of head-to-foot gives single loops without folds
SLICINGS = ("auto", "planes", "harmonic")


# ---------------------------------------------------------------------------------------------
# B-spline bases
def periodic_knots(n_ctrl: int) -> np.ndarray:
    """Uniform knots of a periodic cubic B-spline with ``n_ctrl`` control points on [0, 1)."""
    return (np.arange(n_ctrl + 2 * DEGREE + 1) - DEGREE) / n_ctrl


def clamped_knots(n_ctrl: int) -> np.ndarray:
    """Uniform clamped cubic knots on [0, 1] for ``n_ctrl`` ≥ 4 control points."""
    inner = np.linspace(0.0, 1.0, n_ctrl - DEGREE + 1)
    return np.r_[[0.0] * DEGREE, inner, [1.0] * DEGREE]


def periodic_basis(x, n_ctrl: int) -> sp.csr_matrix:
    """(len(x), n_ctrl) sparse basis of the periodic cubic B-spline at ``x`` (taken mod 1)."""
    x = np.mod(np.asarray(x, dtype=np.float64), 1.0)
    B = BSpline.design_matrix(x, periodic_knots(n_ctrl), DEGREE).tocoo()
    return sp.csr_matrix((B.data, (B.row, B.col % n_ctrl)), shape=(x.size, n_ctrl))


def clamped_basis(x, n_ctrl: int) -> sp.csr_matrix:
    """(len(x), n_ctrl) sparse basis of the clamped cubic B-spline at ``x`` in [0, 1]."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return BSpline.design_matrix(x, clamped_knots(n_ctrl), DEGREE).tocsr()


@dataclass(frozen=True, eq=False)
class BSplineSurface:
    """A cubic tensor-product B-spline surface, clamped in u, periodic in v.

    ``S(u, v) = Σ_i Σ_j N_i(u) M_j(v) P_ij`` with ``ctrl[i, j] = P_ij`` (mm), u ∈ [0, 1],
    v ∈ [0, 1) periodic.
    """

    ctrl: np.ndarray  # (n_u, n_v, 3) mm

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.ctrl.shape[0]), int(self.ctrl.shape[1])

    def grid(self, u, v) -> np.ndarray:
        """S on the grid ``u × v``: (len(u), len(v), 3) mm (separable, two sparse products)."""
        nu, nv = self.shape
        Bu = clamped_basis(u, nu)
        Bv = periodic_basis(v, nv)
        A = (Bu @ self.ctrl.reshape(nu, nv * 3)).reshape(-1, nv, 3)
        return np.einsum("jk,ukc->ujc", Bv.toarray(), A, optimize=True)

    def __call__(self, u, v) -> np.ndarray:
        """S at the points ``(u[p], v[p])``: (p, 3) mm."""
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        v = np.atleast_1d(np.asarray(v, dtype=np.float64))
        nu, nv = self.shape
        Bu = clamped_basis(u, nu)
        Bv = periodic_basis(v, nv).toarray()
        A = (Bu @ self.ctrl.reshape(nu, nv * 3)).reshape(-1, nv, 3)
        return np.einsum("pk,pkc->pc", Bv, A)


def lsq_operator(B: np.ndarray) -> np.ndarray:
    """The least-squares operator ``(BᵀB)⁻¹Bᵀ`` of a B-spline design matrix ``B (m, n)``, m ≥ n
    samples well spread over the knot spans (so BᵀB, banded, is positive definite): a Cholesky
    solve of the normal equations, 10-100× cheaper than an SVD pseudo-inverse."""
    from scipy.linalg import cho_factor, cho_solve

    return cho_solve(cho_factor(B.T @ B), B.T)


def fit_surface_to_grid(G: np.ndarray, u, v, shape: tuple[int, int]) -> BSplineSurface:
    """Least-squares surface (clamped u, periodic v) through grid samples ``G (len(u), len(v), 3)``.

    For grid data the tensor-product least-squares problem separates: ``P = Bu⁺ G Bv⁺ᵀ`` per
    coordinate (Piegl & Tiller §9.4), exact and fast."""
    nu, nv = shape
    Bu = clamped_basis(u, nu).toarray()
    Bv = periodic_basis(v, nv).toarray()
    pu, pv = lsq_operator(Bu), lsq_operator(Bv)
    P = np.einsum("iu,ujc,kj->ikc", pu, G, pv, optimize=True)
    return BSplineSurface(np.ascontiguousarray(P))


# ---------------------------------------------------------------------------------------------
# contours
def _plane_contours(V, F, E, t, level: float):
    """Contours of the closed, consistently oriented surface ``(V, F)`` with the plane t = level.

    Returns a list of (k, 3) closed polylines (not repeating their first point), each running
    with the region t < level on its right as seen from outside (the same sense for every
    level)."""
    s = t - level
    crossing = (s[E[:, 0]] < 0) != (s[E[:, 1]] < 0)
    eid = np.flatnonzero(crossing)
    if eid.size == 0:
        return []
    a, b = E[eid, 0], E[eid, 1]
    w = s[a] / (s[a] - s[b])
    pts = V[a] + w[:, None] * (V[b] - V[a])
    # map each crossing edge (as a sorted key) to its point index
    n = V.shape[0]
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key)
    skey = key[order]
    below = s[F] < 0
    cnt = below.sum(axis=1)
    tri = np.flatnonzero((cnt == 1) | (cnt == 2))
    Ft, bt = F[tri], below[tri]
    # the directed edges (f0→f1, f1→f2, f2→f0); "entering" = below → above, "leaving" = above → below
    i0, i1 = Ft, np.roll(Ft, -1, axis=1)
    b0, b1 = bt, np.roll(bt, -1, axis=1)
    enter = b0 & ~b1
    leave = ~b0 & b1
    ek = np.minimum(i0, i1) * n + np.maximum(i0, i1)
    frm = np.searchsorted(skey, ek[leave])
    to = np.searchsorted(skey, ek[enter])
    # rows of 'leave' and 'enter' are in the same triangle order (one of each per triangle)
    nxt = np.full(eid.size, -1, dtype=np.int64)
    nxt[order[frm]] = order[to]
    if (nxt < 0).any():
        raise TopologyError("a slicing plane met an open boundary: the capped LA is not closed")
    seen = np.zeros(eid.size, dtype=bool)
    out = []
    for start in range(eid.size):
        if seen[start]:
            continue
        idx = []
        j = start
        while not seen[j]:
            seen[j] = True
            idx.append(j)
            j = nxt[j]
        out.append(pts[np.asarray(idx)])
    return out


def _resample_closed(P: np.ndarray, start: np.ndarray, start_seg: int, n: int) -> np.ndarray:
    """``n`` points evenly spaced by arc length along the closed polyline ``P`` from ``start``
    (a point on segment ``start_seg`` → ``start_seg + 1``)."""
    Q = np.vstack([start, np.roll(P, -(start_seg + 1), axis=0), start])
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    target = np.arange(n) / n * s[-1]
    return np.stack([np.interp(target, s, Q[:, c]) for c in range(3)], axis=1)


def _start_on_seam(P: np.ndarray, c: np.ndarray, e1: np.ndarray, e2: np.ndarray):
    """Where the half-plane from ``c`` towards ``e1`` (bounded by the axis) crosses the contour:
    the outermost crossing (segment index and point)."""
    x, y = (P - c) @ e1, (P - c) @ e2
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = (np.sign(y) != np.sign(y1)) & ((y != 0) | (y1 != 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(cross, y / (y - y1), 0.0)
    xc = x + f * (x1 - x)
    ok = cross & (xc > 0)
    if not ok.any():  # the centroid is outside the contour: take the point farthest along e1
        k = int(np.argmax(x))
        return k, P[k]
    k = int(np.flatnonzero(ok)[np.argmax(xc[ok])])
    return k, P[k] + f[k] * (P[(k + 1) % len(P)] - P[k])


# ---------------------------------------------------------------------------------------------
# result
@dataclass(frozen=True, eq=False)
class BSplineUnfold:
    """One LA unfold through a trimmed B-spline surface; attributes as :class:`.la.LAUnfold`
    where they share a name, so the CLI, :class:`~cardiac_unfold.mapping.locate.UnfoldMap`,
    metrics and figures take either.

    Attributes
    ----------
    mesh : Mesh
        The surface that was flattened (the input, less any trimmed sleeves, cut along the seam:
        ``n_input`` input vertices in input order, then the duplicated seam vertices and the
        copies that split a bowtie the cut left, :func:`split_fans`; ``source_id`` gives each
        row's index in the mesh passed in, also after the mesh engine's safe repairs and the
        sleeve trimming), real triangles only, point arrays ``uv``
        (n, 2) float64 mm, ``param`` (n, 2) float64 (the surface parameters (u, v) ∈ [0, 1]),
        ``fit_error_mm`` (n,) float64 mm, ``source_id`` (n,) int64 and every input array.
    uv : (n, 2) float64, mm
        Warped map: horizontal = signed arc length around the contour from the centre meridian,
        vertical = arc length from the MV along the meridian, times ``scale``.
    surface : BSplineSurface
        The fitted (rebuilt) surface.
    fit_error_mm : (n,) float64, mm
        Distance from each vertex to the fitted surface.
    trimming : mapping name → (k, 2) float64
        (u, v) of each hole's ostium loop (the trimming curves).
    mv_axis : (3,) float64
        Unit normal of the MV rim's plane, into the atrium.
    direction : (3,) float64
        Slicing direction used (unit); ``tilt_deg`` its angle from the head-to-foot default when
        the default had to be tilted (see :func:`unfold_la_bspline`).
    slicing : str
        ``"planes"`` (the paper's plane sections) or ``"harmonic"`` (curved slices).
    n_flipped : int
        Folded triangles of the final map (as ``la`` counts them:
        :func:`~cardiac_unfold.mesh.geometry.flipped_faces`); ``n_folded_projection`` before
        the local relaxation, ``n_relaxed`` the vertices it moved.
    scale : float
        Uniform factor applied to the arc-length map so 2D area = 3D area (dimensionless).
    trimmed_sleeves : tuple of :class:`~cardiac_unfold.prepare.sleeves.Sleeve`
        The vein sleeves cut off before fitting (``trim_sleeves=True``); their vertices are not
        in ``mesh`` (no row's ``source_id`` names them).
    """

    mesh: Mesh
    uv: np.ndarray
    surface: BSplineSurface
    fit_error_mm: np.ndarray
    rim: np.ndarray
    holes: tuple[Hole, ...]
    trimming: Mapping[str, np.ndarray]
    n_flipped: int
    n_degenerate: int
    n_input: int
    scale: float
    direction: np.ndarray
    seam_direction: np.ndarray
    open_end: bool
    mirrored: bool
    n_levels: int
    spacing_mm: float
    curve_control_points: int
    control_points: tuple[int, int]
    n_folded_projection: int = 0
    n_relaxed: int = 0
    tilt_deg: float = 0.0
    slicing: str = "planes"
    mv_axis: np.ndarray | None = None
    timings: Mapping[str, float] = field(default_factory=dict)
    boundary: str = "bspline"
    lam: float = 1.0
    solver: str = "scipy-bspline"
    trimmed_sleeves: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "timings", MappingProxyType(dict(self.timings)))
        object.__setattr__(self, "trimming", MappingProxyType(dict(self.trimming)))

    # the same map accessors as the mesh engine's result (one definition)
    V = LAUnfold.V
    F = LAUnfold.F
    flat_mesh = LAUnfold.flat_mesh

    def map_loops(self) -> tuple[list[np.ndarray], list[str]]:
        """Boundary loops of the cut output mesh (for drawing: the holes, and the outer boundary
        made of the seam and, when it is not capped, the MV rim) with the name of each from point
        array ``ostium`` (its most common non-zero code; "" for the outer boundary)."""
        loops = topology.boundary_loops(self.F, self.mesh.n_vertices)
        code = self.mesh.point_data.get("ostium")
        inv = {c: k for k, c in OSTIUM_CODES.items()}
        names = []
        for lp in loops:
            c = np.asarray(code)[lp] if code is not None else np.zeros(lp.size, int)
            nz = c[c > 0]
            named = nz.size > 0.8 * lp.size
            names.append(inv.get(int(np.bincount(nz).argmax()), "") if named else "")
        return loops, names

    def fold_reason(self) -> str:
        """Where and why the map folds, for the error message: the largest fit error on the
        folded triangles and the holes within 10 mm of them (named from ``ostium``, else by
        perimeter). "" when nothing is folded."""
        bad = geometry.flipped_faces(self.uv, self.F)
        if not bad.any():
            return ""
        vid = np.unique(self.F[bad])
        code = self.mesh.point_data.get("ostium")
        inv = {c: k for k, c in OSTIUM_CODES.items()}
        near = []
        for h in self.holes:
            dist = np.linalg.norm(self.V[vid][:, None] - self.V[h.vertices][None], axis=2).min()
            if dist <= 10.0:
                c = int(np.asarray(code)[h.vertices[0]]) if code is not None else 0
                near.append(inv.get(c, "") if c > 1 else f"the {h.perimeter_mm:.0f} mm hole")
        where = f" beside {', '.join(near)}" if near else ""
        return (f"the mesh is up to {float(self.fit_error_mm[vid].max()):.1f} mm off the smooth"
                f" surface where it folds{where}")

    def fit_error_summary(self) -> dict:
        """``{mean, sd, max}`` of the fit error over the input's vertices (mm)."""
        e = self.fit_error_mm[: self.n_input]
        return {"mean": float(e.mean()), "sd": float(e.std()), "max": float(e.max())}

    def to_dict(self) -> dict:
        """JSON-ready summary; lengths mm, areas mm², times s."""
        return {
            "engine": "bspline",
            "method": "Ma et al. 2012 trimmed B-spline surface",
            "n_vertices": self.mesh.n_vertices,
            "n_input_vertices": self.n_input,
            "n_seam_duplicates": self.mesh.n_vertices - self.n_input,
            "n_faces": self.mesh.n_faces,
            "area_mm2": geometry.surface_area(self.V, self.F),
            "scale": self.scale,
            "fit_error_mm": self.fit_error_summary(),
            "surface": {
                "control_points_uv": list(self.control_points),
                "curve_control_points": self.curve_control_points,
                "n_levels": self.n_levels,
                "spacing_mm": self.spacing_mm,
                "direction": self.direction.tolist(),
                "tilt_from_head_to_foot_deg": self.tilt_deg,
                "slicing": self.slicing,
                "seam_direction": self.seam_direction.tolist(),
                "mv_open_end": self.open_end,
                "library": "scipy.interpolate (BSpline.design_matrix, make_interp_spline)",
            },
            "mirrored": self.mirrored,
            "domain": {"shape": "warped (u, v) map", "extent_uv_mm": [
                [float(self.uv[:, 0].min()), float(self.uv[:, 0].max())],
                [float(self.uv[:, 1].min()), float(self.uv[:, 1].max())]]},
            "rim": {"n_vertices": int(self.rim.size),
                    "perimeter_mm": topology.loop_length(self.V, self.rim)},
            "n_holes": len(self.holes),
            "holes": [h.to_dict() for h in self.holes],
            "trimming_curves_uv": {k: np.round(v, 6).tolist() for k, v in self.trimming.items()},
            "trimmed_sleeves": [s.to_dict() for s in self.trimmed_sleeves],
            "n_flipped": self.n_flipped,
            "n_degenerate": self.n_degenerate,
            "n_folded_by_projection": self.n_folded_projection,
            "n_vertices_relaxed": self.n_relaxed,
            "timings_s": dict(self.timings),
            "units": {"xyz": "mm", "uv": "mm", "param": "1", "fit_error": "mm", "timings": "s"},
        }


# ---------------------------------------------------------------------------------------------
def _check_options(direction, spacing_mm, curve_control_points, control_points, n_samples):
    if direction is not None:
        d = np.asarray(direction, dtype=np.float64).reshape(-1)
        if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
            raise OptionError(f"direction {direction!r}: expected three finite numbers, not all 0")
        direction = d / np.linalg.norm(d)
    spacing_mm = float(spacing_mm)
    if not (np.isfinite(spacing_mm) and spacing_mm > 0):
        raise OptionError(f"slice spacing {spacing_mm:g} mm must be a positive length")
    cc = int(curve_control_points)
    if cc < 8:
        raise OptionError(f"curve_control_points={cc}: expected at least 8")
    try:
        nu, nv = (int(x) for x in control_points)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"control points {control_points!r}: expected two integers NU,NV") from exc
    if nu < 4 or nv < 4:
        raise OptionError(f"control points {nu}x{nv}: expected at least 4 along u and 4 around v")
    if int(n_samples) < 2 * cc:
        raise OptionError(f"n_samples={n_samples}: expected at least 2 x curve control points")
    return direction, spacing_mm, cc, (nu, nv), int(n_samples)


def smooth_caps(V: np.ndarray, F: np.ndarray, loops: list[np.ndarray], *, rings: int = 8):
    """Close the holes ``loops`` by smooth caps: ``rings`` concentric rings per hole, placed by a
    bi-Laplacian (uniform weights) with the surface fixed, so each cap continues the wall
    tangentially (a flat fan leaves a crease at the rim that the smooth fitted surface cuts
    across, raising the fit error and folding the closest-point map beside the ostium).

    Returns ``(Vc, Fc)``: the input vertices first, then the cap vertices; the cap triangles are
    oriented like the surface (as :func:`~cardiac_unfold.unfold.boundary.hole_fans`)."""
    n = V.shape[0]
    newV, newF = [], []
    nxt = n
    for lp in loops:
        k = lp.size
        c = loop_centroid(V, lp)
        ids = [lp]
        for r in range(1, rings):
            f = r / rings
            newV.append((1 - f) * V[lp] + f * c)
            ids.append(nxt + np.arange(k))
            nxt += k
        newV.append(c[None])
        centre = nxt
        nxt += 1
        for r in range(rings - 1):
            a, b = ids[r], ids[r + 1]
            newF += [np.stack([np.roll(a, -1), a, b], 1), np.stack([np.roll(a, -1), b, np.roll(b, -1)], 1)]
        a = ids[-1]
        newF.append(np.stack([np.roll(a, -1), a, np.full(k, centre)], 1))
    if not newV:
        return V, F
    Vc = np.concatenate([V, *newV])
    capF = np.concatenate(newF).astype(np.int64)
    Fc = np.concatenate([F, capF])
    # the bi-Laplacian equations that involve a cap vertex are the rows of the cap vertices and of
    # the rim vertices: assemble the graph Laplacian of the triangles around those only
    on_rim = np.zeros(n, dtype=bool)
    on_rim[np.concatenate(loops)] = True
    local = np.concatenate([F[on_rim[F].any(axis=1)], capF])
    ids, inv = np.unique(local, return_inverse=True)
    Fl = inv.reshape(-1, 3)
    m = ids.size
    E = topology.unique_edges(Fl)
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])),
                      shape=(m, m)).tocsr()
    A.data[:] = 1.0
    L = (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()
    is_free = ids >= n
    rows = np.flatnonzero(is_free | on_rim[np.minimum(ids, n - 1)] & (ids < n))
    Lr = L[rows]
    Af, Ax = Lr[:, np.flatnonzero(is_free)].tocsc(), Lr[:, np.flatnonzero(~is_free)]
    rhs = -(Ax @ V[ids[~is_free]])
    from cardiac_unfold.unfold import solvers

    Vc[ids[is_free]] = solvers.solve((Af.T @ Af).tocsr(), Af.T @ rhs, symmetric=True).X
    return Vc, Fc


def _head_to_foot(V, holes, names, mv_axis) -> np.ndarray:
    """Default slicing direction, foot → head: from the inferior to the superior veins' mean ostium
    centroid when the holes are named (``ostium``); else perpendicular to both the MV axis and the
    main axis of the hole centroids (the veins come in a left and a right pair, so that axis runs
    left–right). Falls back to the MV axis with fewer than two holes."""
    cen = {nm: loop_centroid(V, lp) for lp, nm in zip(holes, names) if nm}
    sup = [cen[k] for k in ("LSPV", "RSPV") if k in cen]
    inf = [cen[k] for k in ("LIPV", "RIPV") if k in cen]
    if sup and inf:
        return _unit(np.mean(sup, axis=0) - np.mean(inf, axis=0))
    if len(holes) >= 2:
        C = np.array([loop_centroid(V, lp) for lp in holes])
        lr = np.linalg.svd(C - C.mean(axis=0), full_matrices=False)[2][0]
        d = np.cross(mv_axis, lr)
        if np.linalg.norm(d) > 1e-6:
            return _unit(d)
    return mv_axis


def _tessellation_shape(surface: BSplineSurface, extent_mm: float, perimeter_mm: float):
    """Grid size for the closest-point tessellation: ≤ 0.75 mm steps along both directions,
    within [64, 1024] × [128, 2048]. The chordal deviation of a chord of length h on a curve of
    radius R is h²/(8R): 0.75 mm steps on 5 mm radii deviate by 0.014 mm."""
    gu = int(np.clip(np.ceil(extent_mm / 0.75), 64, 1024))
    gv = int(np.clip(np.ceil(perimeter_mm / 0.75), 128, 2048))
    return gu, gv


def _grid_mesh(G: np.ndarray, u: np.ndarray, v: np.ndarray, *, pole_u0: bool, pole_u1: bool):
    """Triangulate grid samples ``G (gu, gv+1, 3)`` (last column = first, v = 1) with their
    parameters; rows collapsed at a pole keep only the non-degenerate triangle of each quad."""
    gu, gw = G.shape[:2]
    idx = np.arange(gu * gw).reshape(gu, gw)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    row = np.repeat(np.arange(gu - 1), gw - 1)
    t1 = np.stack([a, b, d], axis=1)  # uses row i twice: degenerate at a pole in row 0
    t2 = np.stack([a, d, c], axis=1)  # uses row i+1 twice: degenerate at a pole in the last row
    keep1 = ~(pole_u0 & (row == 0))
    keep2 = ~(pole_u1 & (row == gu - 2))
    F = np.concatenate([t1[keep1], t2[keep2]])
    UV = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)
    return G.reshape(-1, 3), F.astype(np.int64), UV


def split_fans(F: np.ndarray, n_vertices: int):
    """Give every fan sector of a vertex its own vertex: where the seam cut leaves a vertex with
    two sectors that only touch at it (a "bowtie": the seam passing twice through its one-ring,
    e.g. beside a hole it opens), each sector but the first gets a copy.

    The corners (face, vertex) around a vertex are joined across each interior edge that holds
    that vertex; each connected set of corners is one sector. Returns ``(F_new, src)``: ``src``
    (k,) the vertex each appended copy repeats (the first sector keeps the original index)."""
    from scipy.sparse.csgraph import connected_components

    bh = topology.boundary_halfedges(F)
    if bh.size == 0 or np.bincount(bh[:, 0]).max() <= 1:  # no bowtie (the usual case): 10x cheaper
        return F, np.empty(0, np.int64)
    m = F.shape[0]
    pairs = topology.interior_halfedge_pairs(F)
    h1, h2 = pairs[:, 0], pairs[:, 1]
    f1, k1, f2, k2 = h1 // 3, h1 % 3, h2 // 3, h2 % 3
    # half-edge (f, k) runs F[f, k] → F[f, k+1]; its twin runs the other way
    a = np.r_[3 * f1 + k1, 3 * f1 + (k1 + 1) % 3]
    b = np.r_[3 * f2 + (k2 + 1) % 3, 3 * f2 + k2]
    G = sp.coo_matrix((np.ones(a.size), (a, b)), shape=(3 * m, 3 * m))
    _, comp = connected_components(G, directed=False)
    vert = F.ravel()
    # one sector per (vertex, component); the first sector of each vertex keeps its index
    key = np.unique(np.stack([vert, comp], axis=1), axis=0)
    first = np.r_[True, key[1:, 0] != key[:-1, 0]]
    extra = key[~first]
    if extra.size == 0:
        return F, np.empty(0, np.int64)
    code = vert.astype(np.int64) * (3 * m) + comp
    ecode = extra[:, 0].astype(np.int64) * (3 * m) + extra[:, 1]  # sorted (np.unique order)
    pos = np.minimum(np.searchsorted(ecode, code), ecode.size - 1)
    moved = ecode[pos] == code
    Fn = vert.copy()
    Fn[moved] = n_vertices + pos[moved]
    return Fn.reshape(-1, 3), extra[:, 0].astype(np.int64)


def _cut_seam(F: np.ndarray, param: np.ndarray, pole: np.ndarray):
    """Cut the mesh along the seam v = 0 ≡ 1.

    A triangle crosses the seam when its vertices' v, unwrapped relative to its first
    non-pole vertex, leave [0, 1). Its vertices on the low side (v < 0.5) are replaced by
    duplicates whose v is raised by 1. Vertices at a pole (``pole``: where the warp width is 0)
    take no part in the test (their v is arbitrary). Returns ``(F_new, dup_source, dup_param)``."""
    v = param[:, 1]
    vf = v[F]
    pf = pole[F]
    # reference: the first non-pole vertex of each triangle
    ref_col = np.argmax(~pf, axis=1)
    ref = vf[np.arange(F.shape[0]), ref_col]
    dv = (vf - ref[:, None] + 0.5) % 1.0 - 0.5
    unwrapped = ref[:, None] + dv
    crosses = (((unwrapped < 0) | (unwrapped >= 1)) & ~pf).any(axis=1)
    low = crosses[:, None] & (vf < 0.5) & ~pf
    if not low.any():
        return F, np.empty(0, np.int64), np.empty((0, 2))
    dup_src = np.unique(F[low])
    new_id = np.full(param.shape[0], -1, dtype=np.int64)
    new_id[dup_src] = param.shape[0] + np.arange(dup_src.size)
    F2 = F.copy()
    F2[low] = new_id[F[low]]
    dup_param = param[dup_src] + np.array([0.0, 1.0])
    return F2, dup_src, dup_param


def _warp_tables(surface: BSplineSurface):
    """Arc-length tables of the warp: ``(u, v, X, Y)`` with X (gu, gv) the signed arc length along
    the iso-line u from v = 0.5, for v ∈ [−0.5, 1.5] (periodic continuation), and Y (gu,) the arc
    length along v = 0.5 from u = 0 (mm)."""
    u = np.linspace(0.0, 1.0, _WARP_U)
    v = np.linspace(-0.5, 1.5, 2 * _WARP_V + 1)
    G = surface.grid(u, v)
    seg = np.linalg.norm(np.diff(G, axis=1), axis=2)
    X = np.concatenate([np.zeros((u.size, 1)), np.cumsum(seg, axis=1)], axis=1)
    X -= X[:, [_WARP_V]]  # v = 0.5 at column _WARP_V
    mer = surface.grid(np.linspace(0.0, 1.0, 4 * _WARP_U), [0.5])[:, 0]
    Ym = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(mer, axis=0), axis=1))]
    Y = np.interp(u, np.linspace(0.0, 1.0, 4 * _WARP_U), Ym)
    return u, v, X, Y


def warp(param: np.ndarray, tables) -> np.ndarray:
    """Warped map (mm) of surface parameters ``param (p, 2)`` (v may run slightly past [0, 1])."""
    u, v, X, Y = tables
    fu = np.clip(param[:, 0], 0, 1) * (u.size - 1)
    iu = np.minimum(fu.astype(np.int64), u.size - 2)
    au = fu - iu
    fv = (np.clip(param[:, 1], -0.5, 1.5) + 0.5) / 2.0 * (v.size - 1)
    iv = np.minimum(fv.astype(np.int64), v.size - 2)
    av = fv - iv
    x0 = X[iu, iv] * (1 - av) + X[iu, iv + 1] * av
    x1 = X[iu + 1, iv] * (1 - av) + X[iu + 1, iv + 1] * av
    x = x0 * (1 - au) + x1 * au
    y = np.interp(param[:, 0], u, Y)
    return np.stack([x, y], axis=1)


def untangle(xy: np.ndarray, F: np.ndarray, fixed: np.ndarray, *, iterations: int = 200):
    """Remove folds of a 2D map by local Laplacian smoothing of the folded spots.

    Each iteration moves the vertices of the flipped triangles and their one-ring (except
    ``fixed`` (n,) bool: boundary-loop vertices) halfway towards the average of their neighbours
    (Jacobi); it stops when no triangle is flipped or after ``iterations``. Returns
    ``(xy_new, n_moved)``: a vertex that moves keeps its 3D position and its fit error (its
    closest point on the surface); only its map position changes."""
    n = xy.shape[0]
    flipped = geometry.flipped_faces(xy, F)
    if not flipped.any():
        return xy, 0
    E = topology.unique_edges(F)
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])),
                      shape=(n, n)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(axis=1)).ravel()
    out = xy.copy()
    moved = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        spot = np.zeros(n, dtype=bool)
        spot[F[flipped].ravel()] = True
        spot = (spot | (A @ spot.astype(float) > 0)) & ~fixed
        idx = np.flatnonzero(spot)
        if idx.size == 0:
            break
        avg = (A[idx] @ out) / deg[idx, None]
        out[idx] = 0.5 * out[idx] + 0.5 * avg
        moved[idx] = True
        flipped = geometry.flipped_faces(out, F)
        if not flipped.any():
            break
    if int(flipped.sum()) >= int(geometry.flipped_faces(xy, F).sum()):
        return xy, 0
    return out, int(moved.sum())


#: ``trim_sleeves="auto"`` trims the vein sleeves when the mean fit error of the mesh as given
#: exceeds this (mm; issue 15's target), or when its map folds.
FIT_TARGET_MM = 0.5


def unfold_la_bspline(
    mesh: Mesh,
    *,
    direction=None,
    spacing_mm: float = SPACING_MM,
    curve_control_points: int = CURVE_CONTROL_POINTS,
    control_points: tuple[int, int] = CONTROL_POINTS,
    n_samples: int = N_SAMPLES,
    mv_near_xyz=None,
    slicing: str = "auto",
    keep_largest: bool = False,
    trim_sleeves: bool | str = False,
) -> BSplineUnfold:
    """Flatten an LA opened at the MV through a trimmed cubic B-spline surface (Ma et al. 2012).

    Parameters
    ----------
    mesh : Mesh
        LA surface in mm, opened at the MV and at its veins / appendage (e.g. the output of
        :func:`cardiac_unfold.prepare.cut.open_la`). The MV rim is the loop named MV in point array
        ``ostium``, else the loop nearest ``mv_near_xyz``, else the longest.
    direction : (3,) float, optional
        Slicing direction (planes only). Default: foot → head (module docstring).
    spacing_mm : float, mm
        Distance between the slicing planes (default 2 mm).
    curve_control_points : int
        Control points of each contour's periodic cubic B-spline (the paper's 100).
    control_points : (int, int)
        (n_u, n_v) control points of the rebuilt surface: along the slicing direction and around
        the contours. Default: the paper's 20 × 10, ``(10, 20)``.
    n_samples : int
        Points per contour for the curve fit (evenly spaced by arc length).
    mv_near_xyz : (3,) float, mm, optional
    slicing : {"auto", "planes", "harmonic"}
        ``"auto"``: plane slices (the default direction, then the tilted ones), and the curved
        slices of :mod:`.bspline_levels` when no plane direction gives single, fold-free contours;
        ``"planes"`` / ``"harmonic"``: only those. A given ``direction`` slices by planes only.
    keep_largest : bool
        Keep only the largest connected component (else several components are an error), as
        the mesh engine's option.
    trim_sleeves : bool or "auto"
        Cut every vein / appendage sleeve off at its ostium before fitting
        (:func:`cardiac_unfold.prepare.sleeves.trim_sleeves`): for open atria whose veins were
        left on as tubes. ``"auto"``: fit the mesh as given, and trim only when that map folds,
        its mean fit error exceeds :data:`FIT_TARGET_MM` or no slicing gives single contours;
        the trimmed map is kept unless it folds more. The sleeve vertices are not in the map;
        ``trimmed_sleeves`` lists them and ``source_id`` still indexes the mesh given.

    Returns
    -------
    BSplineUnfold

    Raises
    ------
    TopologyError
        A closed surface (open it first), several components, or (plane slices only) a slice
        giving several contours (the message names the slice and its height).
    OptionError
        Bad option values.

    References
    ----------
    Ma et al. 2012, §3 (Figs. 3–5), §4.2.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> la = phantoms.la(edge_mm=2.0).mesh
    >>> res = unfold_la_bspline(la)
    >>> res.n_flipped, res.fit_error_summary()["mean"] < 0.5
    (0, True)
    """
    if slicing not in SLICINGS:
        raise OptionError(f"slicing {slicing!r}: use one of {', '.join(SLICINGS)}")
    if not isinstance(mesh, Mesh):
        raise MeshError(f"expected a cardiac_unfold Mesh; got {type(mesh).__name__}")
    _check_options(direction, spacing_mm, curve_control_points, control_points, n_samples)
    if trim_sleeves not in (True, False, "auto"):
        raise OptionError(f"trim_sleeves={trim_sleeves!r}: use True, False or 'auto'")
    repaired, base = _repair(mesh, keep_largest)
    args = (spacing_mm, curve_control_points, control_points, n_samples, mv_near_xyz)
    res, failed, said = None, None, []
    if trim_sleeves == "auto":
        with warnings.catch_warnings(record=True) as said:  # said again if this map is kept
            warnings.simplefilter("always")
            try:
                res = _search(repaired, direction, slicing, args)
            except TopologyError as e:  # e.g. a sleeve splits every slice: trimming may cure it
                failed = e
    if trim_sleeves is True or (trim_sleeves == "auto" and (
            res is None or res.n_flipped > 0 or res.fit_error_summary()["mean"] > FIT_TARGET_MM)):
        from cardiac_unfold.prepare.sleeves import trim_sleeves as trim

        tr = trim(repaired, mv_near_xyz=mv_near_xyz)
        if tr.sleeves:
            try:
                trimmed = dataclasses.replace(_search(tr.mesh, direction, slicing, args),
                                              trimmed_sleeves=tr.sleeves)
            except TopologyError:
                if res is None and failed is None:
                    raise
                trimmed = None
            # "auto" keeps the map as given when trimming folds it more
            if trimmed is not None and (res is None or trim_sleeves is True
                                        or trimmed.n_flipped <= res.n_flipped):
                res, said = trimmed, []
                base = tr.base if base is None else base[tr.base]
    for w in said:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if res is None and failed is not None:
        raise failed
    if res is None:
        res = _search(repaired, direction, slicing, args)
    if base is None:
        return res
    pd = dict(res.mesh.point_data)
    pd["source_id"] = base[pd["source_id"]]  # indices into the mesh given, not the repaired one
    out = res.mesh.replace(point_data=pd)
    return dataclasses.replace(res, mesh=out, uv=out.point_data["uv"])


def _repair(mesh: Mesh, keep_largest: bool = False):
    """The mesh engine's safe repairs (:func:`cardiac_unfold.mesh.checks.repair`: duplicate or
    zero-area triangles, pieces hanging on a non-manifold vertex, orientation), reported with a
    warning, when the mesh needs them. Returns ``(mesh, base)``: ``base`` (n,) int64 the index of
    each kept vertex in the given mesh (None when nothing changed)."""
    from cardiac_unfold.mesh import checks

    F, n = mesh.F, mesh.n_vertices
    bh = topology.oriented_boundary(F, n)
    if bh is not None and int(topology.connected_face_components(F, n).max()) == 0:
        try:
            topology.boundary_loops(F, n, halfedges=bh)
            return mesh, None
        except TopologyError:
            pass
    pd = dict(mesh.point_data)
    sid = pd.pop("source_id", None)
    rep = checks.repair(mesh.replace(point_data=pd), keep_largest=keep_largest, orient=bh is None)
    base = np.asarray(rep.mesh.point_data["source_id"], dtype=np.int64)
    pd = dict(rep.mesh.point_data)
    if sid is None:
        pd.pop("source_id")
    else:
        pd["source_id"] = np.asarray(sid)[base]
    if rep.actions:
        warnings.warn("repaired the mesh before fitting: " + "; ".join(rep.actions),
                      CardiacUnfoldWarning, stacklevel=3)
    return rep.mesh.replace(point_data=pd), base


def _search(mesh, direction, slicing, args) -> BSplineUnfold:
    """The slicing search of :func:`unfold_la_bspline` on a mesh that needs no repair."""
    if slicing == "harmonic":
        return _unfold(mesh, direction, *args, strict_ends=False, slicing="harmonic")
    if direction is not None or slicing == "planes":
        try:
            return _unfold(mesh, direction, *args, strict_ends=False)
        except _SliceError as e:
            raise TopologyError(
                f"{e}; or leave the slicing to the engine (curved slices, docs/bspline.md)"
            ) from None

    caps: dict = {}  # smooth caps, computed once per kind of bottom end

    def attempt(d, tilt, how="planes"):
        """(result, its warnings), or the exception when a slice gives several contours."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                res = _unfold(mesh, d, *args, strict_ends=how == "planes", slicing=how, caps=caps)
            except (_EndsSplit, _SliceError) as e:
                return e
        return dataclasses.replace(res, tilt_deg=tilt), caught

    first = attempt(None, 0.0)
    if not isinstance(first, Exception) and first[0].n_flipped == 0:
        best = first
    else:
        # directions tilted by 10°, 20°, 30° from head-to-foot (towards / away from the valve,
        # then sideways): the first whose every slice is one contour and whose map has no fold,
        # else the one with the fewest folds (nearest first)
        ref = first if isinstance(first, Exception) else None
        d0 = ref.direction if ref is not None else first[0].direction
        mv = ref.mv_axis if ref is not None else first[0].mv_axis
        w1 = mv - (mv @ d0) * d0
        w1 = _unit(w1) if np.linalg.norm(w1) > 1e-6 else _unit(np.cross(d0, [1.0, 0, 0]))
        w2 = np.cross(d0, w1)
        best = None if ref is not None else first
        for ang in (10.0, 20.0, 30.0):
            for w in (w1, -w1, w2, -w2):
                a = np.radians(ang)
                got = attempt(np.cos(a) * d0 + np.sin(a) * w, ang)
                if isinstance(got, Exception):
                    continue
                if best is None or got[0].n_flipped < best[0].n_flipped:
                    best = got
                if best[0].n_flipped == 0:
                    break
            if best is not None and best[0].n_flipped == 0:
                break
        if best is None and isinstance(ref, _EndsSplit):
            # only the end slices split: the plane slices with those ends left to the poles
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                best = _unfold(mesh, d0, *args, strict_ends=False, caps=caps), caught
        if best is None or best[0].n_flipped:
            # no plane direction gives single, fold-free contours: curved slices (level sets of
            # a harmonic height between the same poles: one loop each by construction)
            got = attempt(d0, 0.0, "harmonic")
            if best is None or got[0].n_flipped < best[0].n_flipped:
                best = got
    res, caught = best
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    return res


class _SliceError(TopologyError):
    """A slice inside the LA gives several contours (carries the direction for the retries)."""

    def __init__(self, message, direction, mv_axis):
        super().__init__(message)
        self.direction, self.mv_axis = direction, mv_axis


class _EndsSplit(Exception):
    """Internal: the end slices of the default direction cut vein stumps apart (try a tilt)."""

    def __init__(self, direction, mv_axis):
        super().__init__("end slices give several contours")
        self.direction, self.mv_axis = direction, mv_axis


def _harmonic_contours(V, Vc, Fc, E, tc, rim, loops, open_end, spacing_mm):
    """Curved contours (:mod:`.bspline_levels`): the level sets of the harmonic height between
    the poles of the plane slicing — the lowest and the highest wall vertex along d (never a cap
    or an ostium vertex, so no vein sits at a pole), or the MV rim as the bottom when it is the
    first contour — at evenly spaced mean-separation heights ``spacing_mm`` apart.

    Returns ``(contours, u_levels, top, bottom_pole)`` as the plane branch of :func:`_unfold`:
    the rim first when ``open_end``, the heights (mm) of the bottom, the levels and the top."""
    from cardiac_unfold.unfold.bspline_levels import harmonic_height, height_table

    n = V.shape[0]
    wall = np.ones(n, dtype=bool)
    wall[np.concatenate(loops)] = False
    ids = np.flatnonzero(wall)
    i_top = int(ids[np.argmax(tc[ids])])
    i_bot = int(ids[np.argmin(tc[ids])])
    f = harmonic_height(Vc, Fc, rim if open_end else [i_bot], [i_top])
    f_tab, h_tab = height_table(Vc, Fc, f)
    H = float(h_tab[-1])
    h_lev = np.arange(0.5 * spacing_mm, H - 0.25 * spacing_mm, spacing_mm)
    if h_lev.size < 2:
        raise TopologyError(
            f"the LA is only {H:.1f} mm long between its poles: fewer than 2 slices at"
            f" {spacing_mm:g} mm; give a smaller spacing"
        )
    f_lev = np.interp(h_lev, h_tab, f_tab)
    eps = 1e-9
    contours = []
    for k, lev in enumerate(f_lev):
        while np.any(np.abs(f - lev) < eps):  # no vertex exactly on the level
            lev += 3 * eps
        cs = _plane_contours(Vc, Fc, E, f, lev)
        if len(cs) != 1:  # cannot happen with a harmonic f (maximum principle), but say so if it does
            raise TopologyError(
                f"curved slice {k + 1} of {f_lev.size} gives {len(cs)} contours: the harmonic height"
                " has a spurious extremum (degenerate triangles?); repair the mesh or use --engine mesh"
            )
        contours.append(cs[0])
    if open_end:
        contours.insert(0, V[rim])
    return contours, np.r_[0.0, h_lev, H], Vc[i_top], Vc[i_bot]


def _contour_axes(contours, bottom, top, d, open_end) -> np.ndarray:
    """Unit tangent of the centre line (the polyline through the bottom pole, the contours'
    centroids and the top pole) at each contour, turned to agree with d."""
    c = np.array([loop_centroid(P, np.arange(len(P))) for P in contours])
    line = np.vstack([c[:1] if open_end else bottom[None], c, top[None]])
    a = line[2:] - line[:-2]
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    a[a @ d < 0] *= -1.0
    return a



def _unfold(mesh, direction, spacing_mm, curve_control_points, control_points, n_samples,
            mv_near_xyz, *, strict_ends: bool, slicing: str = "planes",
            caps: dict | None = None) -> BSplineUnfold:
    t0 = time.perf_counter()
    if not isinstance(mesh, Mesh):
        raise MeshError(f"expected a cardiac_unfold Mesh; got {type(mesh).__name__}")
    direction, spacing_mm, cc, (nu, nv), n_samples = _check_options(
        direction, spacing_mm, curve_control_points, control_points, n_samples
    )
    V, F = mesh.V, mesh.F
    n = mesh.n_vertices
    if topology.oriented_boundary(F, n) is None:
        raise TopologyError(
            "the LA mesh is non-manifold or inconsistently oriented; repair it first (the mesh"
            " engine, --engine mesh, repairs automatically)"
        )
    if int(topology.connected_face_components(F, n).max()) != 0:
        raise TopologyError("the LA mesh has several connected components; keep the largest first")
    loops = topology.boundary_loops(F, n)
    if not loops:
        raise TopologyError(
            "the mesh is closed: open it at the MV and the veins first (give --pv / --labels, or"
            " let cardiac-unfold la open it zero-click)"
        )
    perim = np.array([topology.loop_length(V, lp) for lp in loops])
    code = np.asarray(mesh.point_data["ostium"]) if "ostium" in mesh.point_data else None
    mv = int(np.argmax(perim))
    if mv_near_xyz is not None:
        p = np.asarray(mv_near_xyz, dtype=np.float64)
        mv = int(np.argmin([np.linalg.norm(V[lp] - p, axis=1).min() for lp in loops]))
    elif code is not None:
        share = [float(np.mean(code[lp] == OSTIUM_CODES["MV"])) for lp in loops]
        if max(share) > 0.5:
            mv = int(np.argmax(share))
    rim = loops[mv]
    others = [loops[i] for i in range(len(loops)) if i != mv]
    names = []
    inv = {c: k for k, c in OSTIUM_CODES.items()}
    for lp in others:
        c = int(np.bincount(code[lp]).argmax()) if code is not None else 0
        names.append(inv.get(c, "") if c not in (0, OSTIUM_CODES["MV"]) else "")
    fa = geometry.face_areas(V, F)
    body_c = geometry.area_centroid(V, F, areas=fa)

    # --- slicing direction and ends -----------------------------------------------------------
    rim_c = loop_centroid(V, rim)
    X = V[rim] - rim_c
    nrm = np.linalg.svd(X, full_matrices=False)[2][2]
    if nrm @ (body_c - rim_c) < 0:
        nrm = -nrm
    d = _head_to_foot(V, others, names, nrm) if direction is None else direction
    t_all = V @ d
    t_rim = t_all[rim]
    extent = float(t_all.max() - t_all.min())
    open_end = bool(
        t_rim.max() - t_rim.min() <= 0.5 * spacing_mm and t_all.min() >= t_rim.min() - spacing_mm
    )
    cap_loops = others if open_end else [rim, *others]
    # the caps depend on the direction only through open_end: shared by the search's attempts
    caps = {} if caps is None else caps
    if open_end not in caps:
        caps[open_end] = smooth_caps(V, F, cap_loops)
    Vc, Fc = caps[open_end]
    tc = Vc @ d
    # seam: away from the veins (anterior); without holes, the rim's first principal axis
    pv = [lp for lp, nm in zip(others, names) if nm in ("LSPV", "LIPV", "RSPV", "RIPV")] or others
    if pv:
        s = body_c - np.mean([loop_centroid(V, lp) for lp in pv], axis=0)
    else:
        s = np.linalg.svd(X, full_matrices=False)[2][0]
    s = s - (s @ d) * d
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(d, [1.0, 0, 0]) if abs(d[0]) < 0.9 else np.cross(d, [0, 1.0, 0])
    e1 = _unit(s)

    # --- contours ---------------------------------------------------------------------------------
    E = topology.unique_edges(Fc)
    if slicing == "harmonic":
        contours, u_levels, top, bottom_pole = _harmonic_contours(
            V, Vc, Fc, E, tc, rim, loops, open_end, spacing_mm)
        t_first, t_top = float(u_levels[0]), float(u_levels[-1])
        levels = u_levels[1:-1]
    else:
        t_top = float(tc.max())
        top = Vc[int(np.argmax(tc))]
        if open_end:
            t_first = float(t_rim.mean())
            lo = float(t_rim.max()) + 0.5 * spacing_mm
        else:
            t_first = float(tc.min())
            lo = t_first + 0.5 * spacing_mm
        levels = np.arange(lo, t_top - 0.25 * spacing_mm, spacing_mm)
        if levels.size < 2:
            raise TopologyError(
                f"the LA is only {t_top - t_first:.1f} mm long along the slicing direction: fewer than"
                f" 2 slices at {spacing_mm:g} mm; give a smaller spacing"
            )
        eps = 1e-7 * max(extent, 1.0)
        found = []
        for lev in levels:
            while np.any(np.abs(tc - lev) < eps):  # no vertex exactly on the plane
                lev += 3 * eps
            found.append(_plane_contours(Vc, Fc, E, tc, lev))
        counts = np.array([len(cs) for cs in found])
        single = np.flatnonzero(counts == 1)
        if single.size < 2:
            raise _SliceError(
                f"fewer than 2 of the {levels.size} slices give one contour: give another"
                " --slice-direction or cut the veins closer to their ostia",
                d,
                nrm,
            )
        # the end slices may cut the stumps of two veins apart (several small contours): those are
        # left to the pole, at most END_SLICES_MAX of them per end; inside, several contours are an error
        k0, k1 = int(single[0]), int(single[-1])
        n_drop = (k0, levels.size - 1 - k1)
        bad = np.flatnonzero(counts[k0:k1 + 1] != 1)
        if bad.size or (not open_end and n_drop[0] > END_SLICES_MAX) or n_drop[1] > END_SLICES_MAX \
                or (open_end and n_drop[0] > 0):
            k = int(k0 + bad[0]) if bad.size else (k0 - 1 if n_drop[0] else k1 + 1)
            raise _SliceError(
                f"slice {k + 1} of {levels.size} (height {levels[k] - t_first:.1f} mm from the"
                f" {'MV' if open_end else 'lowest point'} along the slicing direction) gives"
                f" {counts[k]} contours, expected 1: cut the vein or appendage that protrudes there at"
                " its ostium (--pv/--cut) or give another --slice-direction",
                d,
                nrm,
            )
        if any(n_drop) and strict_ends:
            raise _EndsSplit(d, nrm)
        if any(n_drop):
            warnings.warn(
                f"{n_drop[0]} slice(s) at the bottom and {n_drop[1]} at the top give several contours"
                " (vein stumps side by side at the end of the atrium): that end is fitted by its pole",
                CardiacUnfoldWarning,
                stacklevel=2,
            )
        contours = [cs[0] for cs in found[k0:k1 + 1]]
        if n_drop[1]:
            beyond = tc > levels[k1]
            top = Vc[beyond].mean(axis=0) + (t_top - tc[beyond].mean()) * d
        if n_drop[0]:
            t_low = float(tc.min())
            below = tc < levels[k0]
            bottom_pole = Vc[below].mean(axis=0) + (t_low - tc[below].mean()) * d
        else:
            bottom_pole = Vc[int(np.argmin(tc))]
        levels = levels[k0:k1 + 1]
        if open_end:
            contours.insert(0, V[rim])
        u_levels = np.r_[t_first, levels, t_top]  # the rim (or bottom pole), slices, top pole
    # orientation: counter-clockwise about the local axis (d for plane slices; the centre line
    # through the contours' centroids for curved ones), the same for every contour
    axes = _contour_axes(contours, bottom_pole, top, d, open_end) if slicing == "harmonic" \
        else np.broadcast_to(d, (len(contours), 3))
    areas = [np.cross(P - P.mean(axis=0), np.roll(P, -1, axis=0) - P.mean(axis=0)).sum(axis=0) @ a
             for P, a in zip(contours, axes)]
    # plane contours are oriented one by one; level sets come out of _plane_contours consistently
    # oriented (f < level on the right), so they are flipped all or none (by the majority), which
    # no contour wrapping round a bulge can upset; the MV rim (a mesh loop) is oriented on its own
    flip = np.asarray(areas) < 0
    if slicing == "harmonic":
        flip[int(open_end):] = sum(np.sign(areas[int(open_end):])) < 0
    samples = []
    for P, a, fl in zip(contours, axes, flip):
        if fl:
            P = P[::-1]
        c = loop_centroid(P, np.arange(len(P)))
        f1 = _unit(e1 - (e1 @ a) * a)
        k, p0 = _start_on_seam(P, c, f1, np.cross(a, f1))
        samples.append(_resample_closed(P, p0, k, n_samples))
    S = np.stack(samples)  # (K, n_samples, 3)
    if not open_end:  # the bottom pole
        S = np.concatenate([np.broadcast_to(bottom_pole, (1, n_samples, 3)), S])
    S = np.concatenate([S, np.broadcast_to(top, (1, n_samples, 3))])
    u_k = (u_levels - u_levels[0]) / (u_levels[-1] - u_levels[0])
    t_contours = time.perf_counter()

    # --- curve fits (one pseudo-inverse for all contours) and the dense surface ------------------
    sv = np.arange(n_samples) / n_samples
    Bc = periodic_basis(sv, cc).toarray()
    Q = np.einsum("js,ksc->kjc", lsq_operator(Bc), S, optimize=True)  # (K, cc, 3)
    # the pole rows are exactly the pole point (partition of unity)
    Qu = make_interp_spline(u_k, Q, k=min(3, len(u_k) - 1), axis=0)
    gu = max(4 * nu, 2 * len(u_k))
    gv = max(4 * nv, 2 * cc)
    ug = np.linspace(0.0, 1.0, gu)
    vg = np.arange(gv) / gv
    Gd = np.einsum("vj,ujc->uvc", periodic_basis(vg, cc).toarray(), Qu(ug), optimize=True)
    surf = fit_surface_to_grid(Gd, ug, vg, (nu, nv))
    P = surf.ctrl.copy()
    P[-1] = top  # the roof pole: one point
    if not open_end:
        P[0] = Gd[0, 0]
    surf = BSplineSurface(P)
    t_fit = time.perf_counter()

    # --- closest points: tessellation + exact point-triangle search ------------------------------
    from cardiac_unfold.mapping.locate import SurfaceLocator

    perim_max = max(float(np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1).sum())
                    for c in contours)
    tu, tv = _tessellation_shape(surf, t_top - t_first, perim_max)
    uu = np.linspace(0.0, 1.0, tu)
    vv = np.linspace(0.0, 1.0, tv + 1)
    G = surf.grid(uu, vv)
    G[:, -1] = G[:, 0]
    TV, TF, TUV = _grid_mesh(G, uu, vv, pole_u0=not open_end, pole_u1=True)
    from cardiac_unfold.mapping.locate import bvh_available

    # the compiled BVH whatever the batch size: the queries are up to mm off the tessellation
    hit = SurfaceLocator(TV, TF, backend="bvh" if bvh_available() else "kdtree").nearest(V)
    param = np.einsum("pk,pkc->pc", hit.bary, TUV[TF[hit.face]])
    fit_err = hit.distance_mm
    t_closest = time.perf_counter()

    # --- warped map, seam cut -------------------------------------------------------------------
    tables = _warp_tables(surf)
    width = np.interp(param[:, 0], tables[0], tables[2][:, -1] - tables[2][:, 0]) / 2.0
    pole = width < 1e-6 * max(extent, 1.0) + 0.05 * spacing_mm
    F2, dup_src, dup_param = _cut_seam(F, param, pole)
    F2, fan_src = split_fans(F2, n + dup_src.size)
    if fan_src.size:  # copies of seam copies repeat the input vertex they copy
        all_src = np.r_[np.arange(n), dup_src]
        dup_param = np.concatenate([dup_param, np.r_[param, dup_param][fan_src]])
        dup_src = np.r_[dup_src, all_src[fan_src]]
    param_all = np.concatenate([param, dup_param])
    xy = warp(param_all, tables)
    # seen from outside: outward faces counter-clockwise in 2D
    vol = geometry.signed_volume(Vc, Fc)
    a2 = geometry.face_areas(xy, F2)
    outward = vol > 0
    if (a2.sum() > 0) != outward:
        xy[:, 0] = -xy[:, 0]
    mirrored = False
    if code is not None:
        left = [loop_centroid(V, lp) for lp, nm in zip(others, names) if nm in ("LSPV", "LIPV")]
        right = [loop_centroid(V, lp) for lp, nm in zip(others, names) if nm in ("RSPV", "RIPV")]
        if left and right:
            lidx = np.concatenate([lp for lp, nm in zip(others, names) if nm in ("LSPV", "LIPV")])
            ridx = np.concatenate([lp for lp, nm in zip(others, names) if nm in ("RSPV", "RIPV")])
            if xy[lidx, 0].mean() > xy[ridx, 0].mean():
                xy[:, 0] = -xy[:, 0]
                mirrored = True
    idx_all = np.r_[np.arange(n), dup_src]
    V2 = V[idx_all]
    a3 = geometry.face_areas(V2, F2)
    a2 = geometry.face_areas(xy, F2)
    tot2 = float(np.abs(a2).sum())
    scale = float(np.sqrt(a3.sum() / tot2))
    xy *= scale
    bnd = np.zeros(xy.shape[0], dtype=bool)
    be = topology.boundary_edges(F2)
    bnd[be.ravel()] = True
    n_fold0 = int(geometry.flipped_faces(xy, F2).sum())
    xy, n_moved = untangle(xy, F2, bnd)
    flipped = geometry.flipped_faces(xy, F2)
    deg = geometry.degenerate_faces_2d(xy, F2)
    n_flip, n_deg = int(flipped.sum()), int(deg.sum())
    if n_flip:
        warnings.warn(
            f"{n_flip} of {F2.shape[0]} triangles are flipped (folded) in the B-spline map: the"
            " mesh folds over the fitted surface there; try more control points or --engine mesh",
            CardiacUnfoldWarning,
            stacklevel=2,
        )

    # --- output mesh ------------------------------------------------------------------------------
    pdata = {}
    for k, a in mesh.point_data.items():
        a = np.asarray(a)
        pdata["input_source_id" if k == "source_id" else k] = a[idx_all]
    fit_all = fit_err[idx_all]
    pdata.update(
        source_id=idx_all.astype(np.int64),
        uv=np.ascontiguousarray(xy),
        param=param_all,
        fit_error_mm=fit_all,
    )
    out = Mesh(V2, F2, point_data=pdata, cell_data=dict(mesh.cell_data))
    plab = mesh.point_data.get("autolabels")
    clab = mesh.cell_data.get("autolabels")
    holes, trimming = [], {}
    for lp, nm, i in zip(others, names, range(len(others))):
        holes.append(Hole(vertices=lp.copy(), n_vertices=int(lp.size),
                          perimeter_mm=topology.loop_length(V, lp),
                          centroid_mm=tuple(float(x) for x in loop_centroid(V, lp)),
                          label=ring_label(F, lp, point_labels=plab, cell_labels=clab)))
        trimming[nm or f"HOLE{i + 1}"] = param[lp]
    if not open_end:
        trimming["MV"] = param[rim]
    order = np.argsort([-h.perimeter_mm for h in holes])
    holes = [holes[i] for i in order]
    t_end = time.perf_counter()
    timings = {
        "prepare": 0.0,
        "contours": t_contours - t0,
        "fit": t_fit - t_contours,
        "closest_points": t_closest - t_fit,
        "map": t_end - t_closest,
        "assembly": 0.0,
        "factorization": 0.0,
        "solve": t_end - t0,
        "total": t_end - t0,
    }
    return BSplineUnfold(
        mesh=out,
        uv=out.point_data["uv"],
        surface=surf,
        fit_error_mm=fit_all,
        rim=rim,
        holes=tuple(holes),
        trimming=trimming,
        n_flipped=n_flip,
        n_degenerate=n_deg,
        n_input=n,
        scale=scale,
        direction=d,
        seam_direction=e1,
        open_end=open_end,
        mirrored=mirrored,
        n_levels=int(levels.size + (1 if open_end else 0)),
        spacing_mm=spacing_mm,
        curve_control_points=cc,
        control_points=(nu, nv),
        n_folded_projection=n_fold0,
        mv_axis=nrm,
        slicing=slicing,
        n_relaxed=n_moved,
        timings=timings,
    )


__all__ = ["BSplineSurface", "BSplineUnfold", "unfold_la_bspline", "fit_surface_to_grid",
           "periodic_basis", "clamped_basis", "warp"]
