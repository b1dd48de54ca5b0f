"""Synthetic shapes with known geometry, shared by tests, docs and the demo.

Every phantom is an irregular triangle mesh in millimetres whose exact answer is known from its
construction: the area of a hemisphere, the ostia of a left atrium, the true AHA segment of every
vertex of a left ventricle. All builders are deterministic functions of their keyword-only options
and ``seed``.

How the meshes are made
-----------------------
* Parametric shapes (:func:`hemisphere`, :func:`paraboloid`, :func:`truncated_ellipsoid`,
  :func:`disc`, the LV of :func:`lv_rv`) are surfaces of revolution. Candidate points are drawn
  uniformly *by 3D area* (seeded), thinned to a Poisson-disc set with a fixed 3D radius (a random
  maximal independent set, i.e. random sequential adsorption), joined to evenly spaced boundary
  points and triangulated by :class:`scipy.spatial.Delaunay` in the *conformal* parameter disc of
  the surface (log-polar coordinate :math:`\\rho = \\exp(-\\int_s^S ds'/r(s'))`). Because the map is
  conformal, the planar Delaunay triangulation is close to the 3D one and triangles stay
  well-shaped (minimum angle typically > 20°). Interior vertices lie exactly on the analytic
  surface and boundary vertices exactly on the analytic rim.
* :func:`square` and the RV sheet use the same sampler in a rectangular parameter domain.
* :func:`la` is an implicit surface (smooth union of an ellipsoid and capsules) contoured with VTK
  flying edges, smoothed with a windowed-sinc filter (which fixes the marching-cubes slivers) and
  projected back onto the implicit surface with Newton steps.
* :func:`de_mri_la` is a synthetic DE-MRI (LGE) volume around that implicit surface: blood pool
  inside, a wall outside with known enhanced rings (and gaps) around the PV pairs and two
  patches, partial volume along the thick voxel axis and Rician noise, on an oblique anisotropic
  grid; :class:`DEPhantom` answers which surface points are enhanced.

Examples
--------
>>> from cardiac_unfold import phantoms
>>> m = phantoms.hemisphere(radius_mm=20.0, n_vertices=500, seed=0)
>>> m.n_vertices > 400
True
>>> sorted(phantoms.PHANTOM_NAMES)[:3]
['disc', 'hemisphere', 'la_closed']
"""

from __future__ import annotations

import inspect
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.spatial import Delaunay, cKDTree

from cardiac_unfold.anatomy import LASC_LABELS, OSTIUM_CODES
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import face_areas, signed_volume
from cardiac_unfold.mesh.geometry import unit as _unit
from cardiac_unfold.mesh.topology import (
    boundary_loops,
    connected_face_components,
    nonmanifold_edges,
)
from cardiac_unfold.prepare.cut import prune_cut

__all__ = [
    "PHANTOM_NAMES",
    "LASC_LABELS",
    "Ostium",
    "LAPhantom",
    "LAVariant",
    "LA_VARIANTS",
    "LVRVPhantom",
    "hemisphere",
    "paraboloid",
    "truncated_ellipsoid",
    "disc",
    "square",
    "la",
    "lv_rv",
    "lv_rv_deformed",
    "DeformedLVRVPhantom",
    "vein_tree",
    "VeinTree",
    "DEFAULT_VEINS",
    "aha_segments",
    "make_phantom",
    "get",
    "DEPhantom",
    "de_mri_la",
]

#: Names accepted by :func:`make_phantom` (and the ``cardiac-unfold phantom NAME`` command).
PHANTOM_NAMES: tuple[str, ...] = (
    "hemisphere",
    "paraboloid",
    "truncated_ellipsoid",
    "disc",
    "square",
    "la_open",
    "la_closed",
    "lv",
    "rv",
)


# Poisson-disc sampling constants, measured on this sampler (random maximal independent set of
# 8x oversampled uniform candidates): interior density ~ _PACKING / r^2 vertices per mm^2, and
# boundary points spaced _BOUNDARY_SPACING * r give the best boundary triangles.
_PACKING = 0.53
_BOUNDARY_SPACING = 1.3
_OVERSAMPLING = 8
_MIN_VERTICES = 50
_MAX_VERTICES = 1_000_000


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------


def _positive(name: str, value, *, unit: str = "mm") -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise OptionError(f"{name}={value!r}; expected a positive number ({unit})")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise OptionError(f"{name}={value!r}; expected a positive finite number ({unit})")
    return v


def _n_vertices(value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise OptionError(f"n_vertices={value!r}; expected an integer >= {_MIN_VERTICES}")
    n = int(value)
    if n < _MIN_VERTICES:
        raise OptionError(
            f"n_vertices={n} is out of range; expected at least {_MIN_VERTICES} (a coarser mesh"
            " cannot represent the shape)"
        )
    if n > _MAX_VERTICES:
        raise OptionError(
            f"n_vertices={n} is out of range; expected at most {_MAX_VERTICES} (phantoms are"
            " meant for tests and demos)"
        )
    return n


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise OptionError(f"seed={seed!r}; expected a non-negative integer")
    return np.random.default_rng(int(seed))


def _frozen(a, dtype=np.float64) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# sampling kernels
# --------------------------------------------------------------------------------------------


def _poisson_select(fixed: np.ndarray, cand: np.ndarray, radius: float, rng) -> np.ndarray:
    """Indices of candidates forming a Poisson-disc set with the fixed points (3D radius, mm).

    A random maximal independent set of the "closer than ``radius``" graph (Luby's algorithm with
    fixed random priorities, i.e. random sequential adsorption restricted to the candidates).
    Fixed points are always kept. Vectorised; O(log n) passes.
    """
    P = np.vstack([fixed, cand])
    nf, n = fixed.shape[0], P.shape[0]
    pairs = cKDTree(P).query_pairs(radius, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    state = np.zeros(n, dtype=np.int8)  # 0 undecided, 1 selected, -1 rejected
    state[:nf] = 1
    prio = rng.random(n)
    while True:
        for a, b in ((i, j), (j, i)):
            hit = (state[a] == 1) & (state[b] == 0)
            state[b[hit]] = -1
        und = state == 0
        if not und.any():
            break
        live = und[i] & und[j]
        i, j = i[live], j[live]
        best = np.full(n, -1.0)
        np.maximum.at(best, i, prio[j])
        np.maximum.at(best, j, prio[i])
        state[und & (prio > best)] = 1
    return np.flatnonzero(state[nf:] == 1)


def _poisson_radius(area_mm2: float, perimeter_mm: float, n_vertices: int) -> float:
    """Poisson radius r (mm) giving about ``n_vertices`` vertices on a patch of that area/perimeter.

    Solves ``_PACKING * A / r^2 + P / (_BOUNDARY_SPACING * r) = n`` for r.
    """
    a, b = _PACKING * area_mm2, perimeter_mm / _BOUNDARY_SPACING
    x = (-b + math.sqrt(b * b + 4.0 * a * n_vertices)) / (2.0 * a)  # x = 1 / r
    return 1.0 / x


def _delaunay(uv: np.ndarray) -> np.ndarray:
    """Delaunay triangles of parameter points ``(n, 2)``, counter-clockwise, no zero-area ones."""
    tri = Delaunay(uv)
    if tri.coplanar.size:  # pragma: no cover - would be a construction bug
        raise RuntimeError("Delaunay dropped parameter points; the phantom sampler is broken")
    F = tri.simplices.astype(np.int64)
    A = face_areas(uv, F)
    F[A < 0] = F[A < 0][:, ::-1]
    keep = np.abs(A) > 1e-12 * float(np.mean(np.abs(A)))
    return np.ascontiguousarray(F[keep])


def _orient_outward(V: np.ndarray, F: np.ndarray, ref) -> np.ndarray:
    return F if signed_volume(V, F, ref) > 0 else np.ascontiguousarray(F[:, ::-1])


# A meridian profile t in [0, 1] -> (r, z, dr/dt, dz/dt); r(0) = 0 is a pole, t = 1 the rim.
_Profile = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _revolution(profile: _Profile, n_vertices: int, rng, *, n_grid: int = 8001):
    """Irregular mesh of the surface of revolution ``(r(t) cos φ, r(t) sin φ, z(t))``, open at t=1.

    Returns ``V (n, 3)``, ``F (m, 3)`` (counter-clockwise seen from +z in the parameter disc) and
    the number of boundary vertices (they come first, ordered by angle).
    """
    t = np.linspace(0.0, 1.0, n_grid)
    r, _, dr, dz = profile(t)
    speed = np.hypot(dr, dz)
    area_cdf = cumulative_trapezoid(2.0 * np.pi * r * speed, t, initial=0.0)
    area = float(area_cdf[-1])
    # conformal radial coordinate: log rho(t) = -int_t^1 speed / r, written as log t minus the
    # integral of the regular part g = speed / r - 1 / t (the meridian leaves the pole at right
    # angles to the axis, so speed(0) = dr(0) and g is bounded at t = 0).
    g = np.empty_like(t)
    g[1:] = speed[1:] / r[1:] - 1.0 / t[1:]
    g[0] = 2.0 * g[1] - g[2]
    G = cumulative_trapezoid(g, t, initial=0.0)
    rho = t * np.exp(-(G[-1] - G))

    radius = _poisson_radius(area, 2.0 * np.pi * float(r[-1]), n_vertices)
    n_b = max(8, int(round(2.0 * np.pi * float(r[-1]) / (_BOUNDARY_SPACING * radius))))
    n_c = int(_OVERSAMPLING * _PACKING * area / radius**2) + 16

    phi_b = rng.uniform(0.0, 2.0 * np.pi) + 2.0 * np.pi * np.arange(n_b) / n_b
    t_c = np.interp(rng.uniform(0.0, area, n_c), area_cdf, t)
    phi_c = rng.uniform(0.0, 2.0 * np.pi, n_c)
    t_all = np.r_[np.ones(n_b), t_c]
    phi_all = np.r_[phi_b, phi_c]
    rr, zz, _, _ = profile(t_all)
    xyz = np.column_stack([rr * np.cos(phi_all), rr * np.sin(phi_all), zz])
    keep = _poisson_select(xyz[:n_b], xyz[n_b:], radius, rng) + n_b
    idx = np.r_[np.arange(n_b), keep]
    rho_all = np.interp(t_all[idx], t, rho)
    uv = np.column_stack([rho_all * np.cos(phi_all[idx]), rho_all * np.sin(phi_all[idx])])
    V = xyz[idx]
    V[:n_b, 2] = zz[0]  # the rim: exactly z(1)
    return V, _delaunay(uv), n_b


# --------------------------------------------------------------------------------------------
# simple shapes
# --------------------------------------------------------------------------------------------


def hemisphere(*, radius_mm: float = 20.0, n_vertices: int = 4000, seed: int = 0) -> Mesh:
    """Upper half (z ≥ 0) of the sphere of radius R centred at the origin, open at the equator.

    Parameters
    ----------
    radius_mm : float, mm
        Sphere radius R.
    n_vertices : int
        Approximate number of vertices (the result is within a few per cent).
    seed : int
        Seed of the point sampler; equal seeds give identical meshes.

    Returns
    -------
    Mesh
        Interior vertices exactly on the sphere, boundary vertices exactly on the circle of radius R
        in z = 0; one boundary loop; outward normals. Exact area 2πR² (mm²).

    Examples
    --------
    >>> m = hemisphere(radius_mm=10.0, n_vertices=300)
    >>> bool(abs(m.V[:, 2].max() - 10.0) < 0.5)
    True
    """
    R = _positive("radius_mm", radius_mm)
    n = _n_vertices(n_vertices)
    rng = _rng(seed)
    h = 0.5 * np.pi

    def profile(t):
        th = h * t
        return R * np.sin(th), R * np.cos(th), R * h * np.cos(th), -R * h * np.sin(th)

    V, F, n_b = _revolution(profile, n, rng)
    V[n_b:] *= R / np.linalg.norm(V[n_b:], axis=1, keepdims=True)  # exact to the last bit
    V[:n_b, :2] *= R / np.linalg.norm(V[:n_b, :2], axis=1, keepdims=True)
    V[:n_b, 2] = 0.0
    return Mesh(V, _orient_outward(V, F, (0.0, 0.0, 0.0)))


def paraboloid(
    *, radius_mm: float = 20.0, depth_mm: float = 30.0, n_vertices: int = 4000, seed: int = 0
) -> Mesh:
    """Paraboloid cup z = d·(r/R)² for r ≤ R, closed at the bottom, open at the rim z = d.

    Parameters
    ----------
    radius_mm : float, mm
        Rim radius R.
    depth_mm : float, mm
        Depth d (rim height above the bottom vertex at the origin).
    n_vertices : int
        Approximate number of vertices.
    seed : int
        Sampler seed.

    Returns
    -------
    Mesh
        One boundary loop (the rim, exactly on the circle r = R, z = d); normals point out of the
        cup (away from the axis, downwards at the bottom). Exact area, with a = d/R²:
        A = π/(6a²)·[(1 + 4a²R²)^{3/2} − 1] = πR/(6d²)·[(R² + 4d²)^{3/2} − R³] mm².
    """
    R = _positive("radius_mm", radius_mm)
    d = _positive("depth_mm", depth_mm)
    n = _n_vertices(n_vertices)
    rng = _rng(seed)

    def profile(t):
        return R * t, d * t * t, np.full_like(t, R), 2.0 * d * t

    V, F, n_b = _revolution(profile, n, rng)
    V[:n_b, :2] *= R / np.linalg.norm(V[:n_b, :2], axis=1, keepdims=True)
    V[:n_b, 2] = d
    return Mesh(V, _orient_outward(V, F, (0.0, 0.0, d)))


def truncated_ellipsoid(
    *,
    semi_axes_mm: Sequence[float] = (20.0, 20.0, 30.0),
    cut_z_mm: float = 15.0,
    n_vertices: int = 4000,
    seed: int = 0,
) -> Mesh:
    """Spheroid x²/a² + y²/a² + z²/c² = 1 with the cap z > cut_z removed (open at z = cut_z).

    The part below the cut is kept, so for ``cut_z_mm > 0`` it encloses more than a half
    ellipsoid, like the LA model of Karim et al. (2014, §2.2.1).

    Parameters
    ----------
    semi_axes_mm : (3,) float, mm
        Semi-axes (a, b, c). Only spheroids (a == b) are supported.
    cut_z_mm : float, mm
        Height of the cutting plane; must satisfy −c < cut_z < c and leave a rim of at least
        8 sampling distances.
    n_vertices : int
        Approximate number of vertices.
    seed : int
        Sampler seed.

    Returns
    -------
    Mesh
        One boundary loop (the circle z = cut_z, r = a·sqrt(1 − cut_z²/c²)), outward normals.
        Its area is ∫ 2π·sqrt(a²(1 − z²/c²) + a⁴z²/c⁴) dz over −c ≤ z ≤ cut_z (mm²).

    Raises
    ------
    OptionError
        Non-positive axes, a ≠ b, or the cut outside (−c, c).

    References
    ----------
    Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
    applications. Comput Med Imaging Graph 2014;38(4):251-266.
    """
    try:
        axes = np.asarray(semi_axes_mm, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise OptionError(
            f"semi_axes_mm={semi_axes_mm!r}; expected three positive numbers (mm)"
        ) from exc
    if axes.shape != (3,) or not np.all(np.isfinite(axes)) or np.any(axes <= 0):
        raise OptionError(f"semi_axes_mm={semi_axes_mm!r}; expected three positive numbers (mm)")
    a, b, c = (float(x) for x in axes)
    if abs(a - b) > 1e-12 * max(a, b):
        raise OptionError(
            f"semi_axes_mm={semi_axes_mm!r}: only spheroids are supported; pass a == b (got a={a},"
            f" b={b})"
        )
    if isinstance(cut_z_mm, bool) or not isinstance(cut_z_mm, numbers.Real):
        raise OptionError(f"cut_z_mm={cut_z_mm!r}; expected a number in (-c, c) = ({-c}, {c}) mm")
    zc = float(cut_z_mm)
    if not (-c < zc < c):
        raise OptionError(f"cut_z_mm={zc} is out of range; expected -c < cut_z_mm < c = {c} mm")
    n = _n_vertices(n_vertices)
    rng = _rng(seed)
    psi_c = math.acos(-zc / c)
    r_rim = a * math.sin(psi_c)
    if 2.0 * np.pi * r_rim < 8.0 * _BOUNDARY_SPACING * _poisson_radius(
        2.0 * np.pi * a * c, 2.0 * np.pi * r_rim, n
    ):
        raise OptionError(
            f"cut_z_mm={zc} leaves a rim of radius {r_rim:.3g} mm, too small for n_vertices={n};"
            " lower the cut or raise n_vertices"
        )

    def profile(t):
        p = psi_c * t
        return a * np.sin(p), -c * np.cos(p), a * psi_c * np.cos(p), c * psi_c * np.sin(p)

    V, F, n_b = _revolution(profile, n, rng)
    V[:n_b, :2] *= r_rim / np.linalg.norm(V[:n_b, :2], axis=1, keepdims=True)
    V[:n_b, 2] = zc
    return Mesh(V, _orient_outward(V, F, (0.0, 0.0, zc)))


def disc(*, radius_mm: float = 20.0, n_vertices: int = 2000, seed: int = 0) -> Mesh:
    """Flat disc of radius R in the plane z = 0, normals +z.

    Returns
    -------
    Mesh
        Boundary vertices exactly on the circle of radius R; one boundary loop. Its area is that of
        the inscribed boundary polygon, (k/2)·R²·sin(2π/k) for k boundary vertices (→ πR² mm²).
    """
    R = _positive("radius_mm", radius_mm)
    n = _n_vertices(n_vertices)
    rng = _rng(seed)

    def profile(t):
        return R * t, np.zeros_like(t), np.full_like(t, R), np.zeros_like(t)

    V, F, n_b = _revolution(profile, n, rng)
    V[:n_b, :2] *= R / np.linalg.norm(V[:n_b, :2], axis=1, keepdims=True)
    V[:, 2] = 0.0
    return Mesh(V, F)  # counter-clockwise in the (x, y) parameter plane: normals +z


def _rectangle(
    lift: Callable[[np.ndarray, np.ndarray], np.ndarray],
    density: Callable[[np.ndarray, np.ndarray], np.ndarray],
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    n_vertices: int,
    rng,
    *,
    to_param: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    n_grid: int = 801,
):
    """Irregular mesh of a surface patch over a parameter rectangle.

    ``lift(u, v) -> (k, 3)`` mm; ``density(u, v)`` the area element |X_u × X_v| (mm² per unit
    parameter area); ``to_param(u, v) -> (k, 2)`` the (convex, rectangle-preserving) coordinates in
    which to triangulate (default (u, v)). Returns ``V, F`` (counter-clockwise in those
    coordinates) and a per-vertex side code (0 interior, 1..4 bottom, right, top, left).
    """
    (u0, u1), (v0, v1) = u_range, v_range
    gu, gv = np.meshgrid(np.linspace(u0, u1, 201), np.linspace(v0, v1, 201), indexing="ij")
    J = density(gu.ravel(), gv.ravel())
    area = float(J.mean() * (u1 - u0) * (v1 - v0))
    j_max = float(J.max()) * 1.05

    # the four sides, corners shared, points evenly spaced in 3D arc length
    s = np.linspace(0.0, 1.0, n_grid)
    sides = [
        (u0 + (u1 - u0) * s, np.full_like(s, v0)),
        (np.full_like(s, u1), v0 + (v1 - v0) * s),
        (u1 - (u1 - u0) * s, np.full_like(s, v1)),
        (np.full_like(s, u0), v1 - (v1 - v0) * s),
    ]
    lengths = []
    for su, sv in sides:
        X = lift(su, sv)
        lengths.append(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    perimeter = float(sum(L[-1] for L in lengths))
    radius = _poisson_radius(area, perimeter, n_vertices)
    bu, bv, bside = [], [], []
    for k, ((su, sv), L) in enumerate(zip(sides, lengths)):
        m = max(2, int(round(L[-1] / (_BOUNDARY_SPACING * radius))))
        q = np.interp(np.linspace(0.0, L[-1], m + 1)[:-1], L, s)
        bu.append(np.interp(q, s, su))
        bv.append(np.interp(q, s, sv))
        bside.append(np.full(m, k + 1))
    bu, bv, bside = np.concatenate(bu), np.concatenate(bv), np.concatenate(bside)
    # exact corners and sides (interpolation can be off by rounding)
    bu[bside == 2], bu[bside == 4] = u1, u0
    bv[bside == 1], bv[bside == 3] = v0, v1

    n_c = int(_OVERSAMPLING * _PACKING * area / radius**2) + 16
    cu = rng.uniform(u0, u1, int(n_c * j_max / max(float(J.mean()), 1e-300)) + 16)
    cv = rng.uniform(v0, v1, cu.size)
    accept = rng.random(cu.size) * j_max < density(cu, cv)
    cu, cv = cu[accept], cv[accept]
    fixed = lift(bu, bv)
    keep = _poisson_select(fixed, lift(cu, cv), radius, rng)
    U, W = np.r_[bu, cu[keep]], np.r_[bv, cv[keep]]
    uv = np.column_stack([U, W]) if to_param is None else to_param(U, W)
    code = np.r_[bside, np.zeros(keep.size, dtype=np.int64)]
    return lift(U, W), _delaunay(uv), code


def square(*, side_mm: float = 40.0, n_vertices: int = 2000, seed: int = 0) -> Mesh:
    """Flat square [0, side]² in the plane z = 0, normals +z.

    Returns
    -------
    Mesh
        Boundary vertices exactly on the four sides, including the four corners; one boundary loop;
        area exactly side² (mm²).
    """
    L = _positive("side_mm", side_mm)
    n = _n_vertices(n_vertices)
    rng = _rng(seed)

    def lift(u, v):
        return np.column_stack([u, v, np.zeros_like(u)])

    V, F, _ = _rectangle(lift, lambda u, v: np.ones_like(u), (0.0, L), (0.0, L), n, rng)
    return Mesh(V, F)


# --------------------------------------------------------------------------------------------
# left atrium
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Ostium:
    """A vein, appendage or valve opening of a phantom, as constructed.

    Attributes
    ----------
    name : str
        ``"LSPV"``, ``"LIPV"``, ``"RSPV"``, ``"RIPV"``, ``"LAA"`` or ``"MV"``.
    center : (3,) float64, mm
        Centre of the opening (on the ostium plane).
    normal : (3,) float64, unit
        Normal of the ostium plane pointing out of the LA body (into the vein, away from the body).
    radius_mm : float, mm
        Radius of the tube (veins, LAA) or the equivalent-area radius of the valve section (MV).
    """

    name: str
    center: np.ndarray
    normal: np.ndarray
    radius_mm: float

    def __post_init__(self):
        object.__setattr__(self, "center", _frozen(self.center))
        object.__setattr__(self, "normal", _frozen(self.normal))
        object.__setattr__(self, "radius_mm", float(self.radius_mm))


@dataclass(frozen=True, eq=False)
class LAPhantom:
    """Left-atrium phantom in a patient LPS frame (x Left, y Posterior, z Superior), mm.

    Attributes
    ----------
    mesh : Mesh
        The surface; point array ``autolabels`` (int64, :data:`LASC_LABELS`), and for the open
        variant ``source_id`` (int64, vertex index in the closed mesh).
    ostia : mapping of str to Ostium
        ``"LSPV"``, ``"LIPV"``, ``"RSPV"``, ``"RIPV"``, ``"LAA"``.
    mv : Ostium
        The mitral-valve plane (the open variant is cut there).
    closed : bool
        Whether ``mesh`` is the closed surface.
    """

    mesh: Mesh
    ostia: Mapping[str, Ostium]
    mv: Ostium
    closed: bool

    def __post_init__(self):
        object.__setattr__(self, "ostia", MappingProxyType(dict(self.ostia)))


# LA body semi-axes (mm): 45 left-right x 35 anterior-posterior x 35 superior-inferior.
_LA_AXES = np.array([22.5, 17.5, 17.5])
_LA_BLEND_MM = 4.0
# name: (direction of the tube's foot on the body (before scaling by the axes), tube direction,
#        radius_mm, cylinder length beyond the ostium in mm, bend of a second segment or None)
_LA_TUBES = {
    "LSPV": ((0.50, 0.50, 0.70), (0.75, 0.55, 0.45), 6.0, 14.0, None),
    "LIPV": ((0.55, 0.60, -0.55), (0.80, 0.55, -0.40), 6.0, 14.0, None),
    "RSPV": ((-0.50, 0.50, 0.70), (-0.75, 0.55, 0.45), 6.0, 14.0, None),
    "RIPV": ((-0.55, 0.60, -0.55), (-0.80, 0.55, -0.40), 6.0, 14.0, None),
    "LAA": ((0.55, -0.55, 0.65), (0.50, -0.60, 0.65), 7.5, 4.0, (0.0, -0.45, -0.45)),
}
_LA_MV_DIR = (0.0, -0.6, -0.8)
_LA_MV_RADIUS = 14.0
_NEIGHBOURHOOD = 1.5  # a vein's tube neighbourhood: within 1.5 tube radii of its axis


def _ellipsoid_sdf(P: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Approximate signed distance (mm) to an origin-centred ellipsoid (exact on the surface)."""
    k0 = np.linalg.norm(P / axes, axis=1)
    k1 = np.linalg.norm(P / axes**2, axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _polyline_distance(P: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Distance (mm) from points to a polyline given by its knots ``(k, 3)``."""
    d = np.full(P.shape[0], np.inf)
    for a, b in zip(knots[:-1], knots[1:]):
        ba = b - a
        h = np.clip((P - a) @ ba / (ba @ ba), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(P - a - h[:, None] * ba, axis=1))
    return d


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (blend radius k, mm); C¹, equal to min(a, b) when |a−b| ≥ k."""
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k / 4.0


@dataclass(frozen=True)
class _Tube:
    name: str
    knots: np.ndarray  # axis polyline, from inside the body to the end of the cylinder
    radius: float
    center: np.ndarray  # ostium centre
    normal: np.ndarray
    hard: bool = False  # joined by a plain union (a branch sharing another tube's trunk)


def _la_field(P: np.ndarray, tubes) -> np.ndarray:
    f = _ellipsoid_sdf(P, _LA_AXES)
    for tb in tubes:
        g = _polyline_distance(P, tb.knots) - tb.radius
        # a branch on another tube's trunk: a smooth union would inflate the shared trunk
        f = np.minimum(f, g) if tb.hard else _smin(f, g, _LA_BLEND_MM)
    return f


def _la_tubes(spec=None) -> list[_Tube]:
    """Tube axes and their ostia: the ostium is where the tube meets the body.

    ``spec``: name → (foot, direction, radius_mm, length_mm, bend or None), default
    :data:`_LA_TUBES` (a :class:`LAVariant` makes others).

    Walking out along the tube axis from its foot on the ellipsoid, the ostium plane is the first
    plane (perpendicular to the axis, 0.25 mm steps) such that for the next 5 mm the annulus
    1.15·r ≤ ρ ≤ 1.5·r + 1 mm around the axis holds no surface (field > 0.5 mm): past the blend
    fillet, the surface within the tube neighbourhood is the tube alone.
    """
    provisional = []
    for name, (foot, dirn, radius, length, bend) in (spec or _LA_TUBES).items():
        n = _unit(dirn)
        foot = _LA_AXES * _unit(foot)
        knots = [foot - 10.0 * n, foot + 40.0 * n]
        provisional.append((name, foot, n, radius, length, bend, np.asarray(knots)))
    seen = []
    hard = []
    for p in provisional:  # a tube leaving from the same foot in the same direction is a branch
        hard.append(any(np.allclose(p[1], q[1]) and np.allclose(p[2], q[2]) for q in seen))
        seen.append(p)
    scaffold = [_Tube(p[0], p[6], p[3], p[1], p[2], h) for p, h in zip(provisional, hard)]

    ang = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    tubes = []
    for (name, foot, n, radius, length, bend, _), is_branch in zip(provisional, hard):
        e1 = _unit(np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0]))
        e2 = np.cross(n, e1)
        rad = np.linspace(1.15 * radius, _NEIGHBOURHOOD * radius + 1.0, 6)
        ring = (
            rad[:, None, None] * (np.cos(ang)[None, :, None] * e1 + np.sin(ang)[None, :, None] * e2)
        ).reshape(-1, 3)
        steps = np.arange(0.0, 25.0, 0.25)
        probes = foot + steps[:, None, None] * n + ring[None, :, :]  # (steps, ring, 3)
        field_min = _la_field(probes.reshape(-1, 3), scaffold).reshape(steps.size, -1).min(axis=1)
        window = 20  # 5 mm
        ok = np.lib.stride_tricks.sliding_window_view(field_min > 0.5, window).all(axis=1)
        if not ok.any():  # pragma: no cover - construction constants are fixed
            raise RuntimeError(f"no clean ostium plane for {name}")
        center = foot + steps[int(np.argmax(ok))] * n
        end = center + length * n
        knots = [foot - 10.0 * n, end]
        if bend is not None:
            n2 = _unit(n + np.asarray(bend))
            knots.append(end + length * n2)
        tubes.append(_Tube(name, np.asarray(knots), radius, center, n, is_branch))
    return tubes


def _project_to_field(V: np.ndarray, tubes, *, n_iter: int = 4, eps: float = 1e-4) -> np.ndarray:
    """Newton steps p ← p − f ∇f / |∇f|² onto the zero level set (central-difference gradient)."""
    for _ in range(n_iter):
        f = _la_field(V, tubes)
        g = np.empty_like(V)
        for k in range(3):
            d = np.zeros(3)
            d[k] = eps
            g[:, k] = (_la_field(V + d, tubes) - _la_field(V - d, tubes)) / (2.0 * eps)
        V = V - (f / np.maximum(np.einsum("ij,ij->i", g, g), 1e-12))[:, None] * g
    return V


@dataclass(frozen=True)
class LAVariant:
    """A variation of the LA phantom's anatomy (the family the LA preparation is tested on).

    Attributes
    ----------
    name : str
    vein_length_mm : float or None
        Length of every pulmonary vein's cylinder beyond its ostium (default 14 mm; 2 mm is a
        stub, 25 mm a long vein).
    laa_scale : float
        Radius and length factor of the appendage (default 1; 0.7 small, 1.4 big).
    common_left_trunk : bool
        The left veins leave the body through one wide (6.5 mm radius) trunk that divides 10 mm
        out: one left ostium (both ``LSPV`` and ``LIPV`` ostia are the trunk's).
    right_middle_vein : bool
        A fifth, thinner (4.5 mm) vein between RSPV and RIPV (``RMPV``, labelled as body).
    mv_tilt_deg, mv_tilt_axis : float, (3,) float
        The valve plane's normal turned by this angle (degrees, right-hand rule) about this axis
        from the default antero-inferior (0, −0.6, −0.8). The closed surface does not change (its
        valve is closed wall); the open variant and ``mv`` do. The body is small (45 × 35 × 35
        mm): a 14 mm valve tilted more than ~25° anteriorly or ~35° sideways runs into the
        appendage or the inferior veins.
    """

    name: str = "standard"
    vein_length_mm: float | None = None
    laa_scale: float = 1.0
    common_left_trunk: bool = False
    right_middle_vein: bool = False
    mv_tilt_deg: float = 0.0
    mv_tilt_axis: tuple = (1.0, 0.0, 0.0)

    def tubes(self) -> dict:
        spec = dict(_LA_TUBES)
        if self.vein_length_mm is not None:
            L = _positive("vein_length_mm", self.vein_length_mm)
            for nm in ("LSPV", "LIPV", "RSPV", "RIPV"):
                foot, d, r, _, bend = spec[nm]
                spec[nm] = (foot, d, r, L, bend)
        foot, d, r, L, bend = spec["LAA"]
        k = _positive("laa_scale", self.laa_scale, unit="")
        spec["LAA"] = (foot, d, r * k, L * k, tuple(np.asarray(bend) * 1.0))
        if self.common_left_trunk:
            fs, ds = np.asarray(spec["LSPV"][0]), np.asarray(spec["LSPV"][1])
            fi, di = np.asarray(spec["LIPV"][0]), np.asarray(spec["LIPV"][1])
            foot, d = tuple((fs + fi) / 2), tuple(_unit(ds + di))
            spec["LSPV"] = (foot, d, 6.5, 10.0, (0.0, 0.0, 0.9))
            spec["LIPV"] = (foot, d, 6.5, 10.0, (0.0, 0.0, -0.9))
        if self.right_middle_vein:
            fs, ds = np.asarray(spec["RSPV"][0]), np.asarray(spec["RSPV"][1])
            fi, di = np.asarray(spec["RIPV"][0]), np.asarray(spec["RIPV"][1])
            spec["RMPV"] = (tuple((fs + fi) / 2 + [-0.1, 0.05, 0.0]), tuple(_unit(ds + di)), 4.5,
                            12.0, None)
        return spec

    def mv_direction(self) -> np.ndarray:
        a = np.radians(float(self.mv_tilt_deg))
        if not 0.0 <= self.mv_tilt_deg <= 60.0:
            raise OptionError(f"mv_tilt_deg={self.mv_tilt_deg}; expected 0 to 60 degrees")
        d = _unit(_LA_MV_DIR)
        axis = _unit(self.mv_tilt_axis)
        # Rodrigues: turn d about the axis by a
        return _unit(d * math.cos(a) + np.cross(axis, d) * math.sin(a)
                     + axis * (axis @ d) * (1 - math.cos(a)))


#: The family of LA phantoms the preparation is checked on (tests/prepare/test_family.py).
LA_VARIANTS = (
    LAVariant("standard"),
    LAVariant("stub veins (2 mm)", vein_length_mm=2.0),
    LAVariant("short veins (5 mm)", vein_length_mm=5.0),
    LAVariant("long veins (25 mm)", vein_length_mm=25.0),
    LAVariant("small LAA", laa_scale=0.7),
    LAVariant("big LAA", laa_scale=1.4),
    LAVariant("common left trunk", common_left_trunk=True),
    LAVariant("right middle vein", right_middle_vein=True),
    LAVariant("MV tilted 25 deg anterior", mv_tilt_deg=25.0, mv_tilt_axis=(-1.0, 0.0, 0.0)),
    LAVariant("MV tilted 35 deg left", mv_tilt_deg=35.0, mv_tilt_axis=(0.0, -1.0, 0.0)),
)


def la(*, closed: bool = False, edge_mm: float = 1.5, seed: int = 0,
       variant: LAVariant | None = None) -> LAPhantom:
    """Left-atrium phantom: ellipsoidal body, four pulmonary veins, appendage and mitral valve.

    Patient LPS frame (x = Left, y = Posterior, z = Superior), mm. The body is an ellipsoid of
    45 × 35 × 35 mm centred at the origin. Four pulmonary-vein tubes of 12 mm diameter run 14 mm
    beyond their ostia (then a hemispherical cap): the left veins (LSPV, LIPV) on the +x side, the
    right veins (RSPV, RIPV) on the −x side, all posterior (+y), the superior ones above (+z) and
    the inferior ones below; they point outward and backwards. The LAA is a wider (15 mm), short,
    bent lobe anterior-left-superior (+x, −y, +z). The mitral valve is the plane
    ``mv.normal · (p − mv.center) = 0`` anterior-inferior (−y, −z), equivalent diameter 28 mm.

    The closed variant is one smooth implicit surface (polynomial smooth-min, 4 mm blend, of the
    ellipsoid and capsules), contoured by VTK flying edges on a grid of spacing ≈ edge_mm / 0.9,
    smoothed with a windowed-sinc filter and projected back onto the implicit surface. The mitral
    valve is closed wall in this variant.

    Labels (point array ``autolabels``, LASC convention): 36 body, 37 LAA, 76 RIPV, 77 RSPV,
    78 LIPV, 79 LSPV. A vertex belongs to a vein (or the LAA) if it is beyond that vein's ostium
    plane (signed distance along the ostium normal > 0) and within 1.5 tube radii of its axis.
    Each ostium plane sits where the tube meets the body (just past the blend fillet).

    The open variant (``closed=False``) removes every triangle with a vein/LAA vertex and every
    triangle with a vertex beyond the MV plane, then drops ears and bowtie fans so that exactly six
    simple boundary loops remain (the MV rim is the longest). It keeps ``autolabels`` (all 36)
    and adds ``source_id`` (int64), the index of each vertex in the closed mesh.

    Parameters
    ----------
    closed : bool
        Return the closed surface instead of the one cut at the ostia and the valve.
    edge_mm : float, mm
        Target mean edge length, 0.5 to 3 mm. The default gives about 4 500 vertices (closed)
        and 2 100 (open).
    seed : int
        The construction is deterministic; ``seed`` sub-voxel shifts the contouring grid, so other
        seeds give a different (equally valid) triangulation of the same surface.
    variant : LAVariant, optional
        Another anatomy of the family (:data:`LA_VARIANTS`): vein lengths, appendage size, a
        common left trunk, a right middle vein, the valve's tilt.

    Returns
    -------
    LAPhantom
        Orientation: outward normals (positive enclosed volume). Manifold, one component.

    Examples
    --------
    >>> ph = la(closed=True, edge_mm=3.0)
    >>> sorted(set(ph.mesh.point_data["autolabels"].tolist()))
    [36, 37, 76, 77, 78, 79]
    """
    import pyvista as pv

    if not isinstance(closed, bool | np.bool_):
        raise OptionError(f"closed={closed!r}; expected True or False")
    h = _positive("edge_mm", edge_mm)
    if not 0.5 <= h <= 3.0:
        raise OptionError(
            f"edge_mm={h} is out of range; expected 0.5 <= edge_mm <= 3 mm (coarser meshes cannot"
            " keep the carinas between the ostia)"
        )
    rng = _rng(seed)
    variant = variant if variant is not None else LAVariant()
    if not isinstance(variant, LAVariant):
        raise OptionError(f"variant={variant!r}; expected an LAVariant")

    tubes = _la_tubes(variant.tubes())
    spacing = h / 0.9  # windowed-sinc-smoothed flying edges have mean edge ≈ 0.9 grid spacings
    lo = -_LA_AXES.copy()
    hi = _LA_AXES.copy()
    for tb in tubes:
        lo = np.minimum(lo, tb.knots.min(axis=0) - tb.radius)
        hi = np.maximum(hi, tb.knots.max(axis=0) + tb.radius)
    lo = lo - 2.0 * spacing - rng.uniform(0.0, spacing, 3)
    dims = np.ceil((hi + 2.0 * spacing - lo) / spacing).astype(int) + 1
    grid = pv.ImageData(dimensions=dims, spacing=(spacing,) * 3, origin=lo)
    f = _la_field(np.asarray(grid.points, dtype=np.float64), tubes)
    f[np.abs(f) < 1e-6 * spacing] = 1e-6 * spacing  # no grid node exactly on the surface
    grid.point_data["f"] = f
    surf = grid.contour([0.0], scalars="f", method="flying_edges")
    surf = surf.smooth_taubin(n_iter=50, pass_band=0.02)
    V = _project_to_field(np.asarray(surf.points, dtype=np.float64), tubes)
    F = np.asarray(surf.regular_faces, dtype=np.int64)
    F = _orient_outward(V, F, (0.0, 0.0, 0.0))

    labels = np.full(V.shape[0], LASC_LABELS["body"], dtype=np.int64)
    for tb in tubes:
        if tb.name not in LASC_LABELS:  # e.g. a right middle vein: no LASC label, left as body
            continue
        beyond = (V - tb.center) @ tb.normal > 0.0
        near = (
            _polyline_distance(V, np.vstack([tb.center, tb.knots[1:]])) < _NEIGHBOURHOOD * tb.radius
        )
        labels[beyond & near] = LASC_LABELS[tb.name]

    m_dir = variant.mv_direction()
    support = float(np.sqrt(np.sum((_LA_AXES * m_dir) ** 2)))  # distance of the tangent plane
    central = float(np.prod(_LA_AXES)) / support  # central section area / π
    t_mv = support * math.sqrt(1.0 - _LA_MV_RADIUS**2 / central)
    mv_center = t_mv * _LA_AXES**2 * m_dir / support**2  # centre of the plane section
    mv = Ostium("MV", mv_center, m_dir, _LA_MV_RADIUS)
    ostia = {tb.name: Ostium(tb.name, tb.center, tb.normal, tb.radius) for tb in tubes}

    mesh = Mesh(V, F, point_data={"autolabels": labels})
    _check_surface(mesh, n_loops=0, what="closed LA phantom")
    if closed:
        return LAPhantom(mesh=mesh, ostia=ostia, mv=mv, closed=True)

    drop_v = (labels != LASC_LABELS["body"]) | ((V - mv_center) @ m_dir > 0.0)
    keep = prune_cut(F, ~drop_v[F].any(axis=1), V.shape[0])
    cut = mesh.submesh(keep)
    _check_surface(cut, n_loops=5 if variant.common_left_trunk else 6, what="open LA phantom")
    # name every loop as an opened LA does (point array 'ostium', anatomy.OSTIUM_CODES): the
    # longest is the MV, each other one the vein/LAA whose ostium centre is nearest
    code = np.zeros(cut.n_vertices, dtype=np.int32)
    loops = boundary_loops(cut.F, cut.n_vertices)
    code[loops[0]] = OSTIUM_CODES["MV"]
    for lp in loops[1:]:
        c = cut.V[lp].mean(axis=0)
        name = min(ostia, key=lambda k: float(np.linalg.norm(ostia[k].center - c)))
        code[lp] = OSTIUM_CODES[name]
    cut = cut.with_point_data(ostium=code)
    return LAPhantom(mesh=cut, ostia=ostia, mv=mv, closed=False)


def _check_surface(mesh: Mesh, *, n_loops: int, what: str) -> None:
    """Construction invariants (a failure is a bug here, not a user error)."""
    F = mesh.F
    if nonmanifold_edges(F).size:  # pragma: no cover
        raise RuntimeError(f"{what}: non-manifold edges")
    loops = boundary_loops(F, mesh.n_vertices)
    if len(loops) != n_loops:  # pragma: no cover
        raise RuntimeError(f"{what}: {len(loops)} boundary loops, expected {n_loops}")
    if (connected_face_components(F, mesh.n_vertices) != 0).any():  # pragma: no cover
        raise RuntimeError(f"{what}: more than one component")


# --------------------------------------------------------------------------------------------
# left and right ventricle
# --------------------------------------------------------------------------------------------


def _wrap180(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, dtype=np.float64) + 180.0) % 360.0 - 180.0


def _warp(alpha_deg: np.ndarray, half: float, offset: float) -> np.ndarray:
    """The apical warp W (degrees): septum [−h, h] → [−60, 60], free wall → [60, 300], linearly."""
    d = _wrap180(np.asarray(alpha_deg) - offset)
    free = np.mod(d, 360.0)
    beta = np.where(
        np.abs(d) <= half, d * 60.0 / half, 60.0 + (free - half) * 240.0 / (360.0 - 2.0 * half)
    )
    return np.mod(beta, 360.0)


def _unwarp(beta_deg: np.ndarray, half: float, offset: float) -> np.ndarray:
    """Inverse of :func:`_warp` (degrees, in [0, 360))."""
    b = np.mod(np.asarray(beta_deg, dtype=np.float64), 360.0)
    sept = (b <= 60.0) | (b >= 300.0)
    d = np.where(sept, _wrap180(b) * half / 60.0, half + (b - 60.0) * (360.0 - 2.0 * half) / 240.0)
    return np.mod(d + offset, 360.0)


_RING6 = np.array([3, 2, 1, 6, 5, 4])  # warped sectors [-60,0), [0,60), ..., [240,300)
_APICAL4 = np.array([14, 13, 16, 15])  # warped sectors [-45,45), [45,135), [135,225), [225,315)


def aha_segments(
    alpha_deg,
    height_fraction,
    *,
    insertion_half_angle_deg: float = 60.0,
    insertion_offset_deg: float = 0.0,
    apex_cap_fraction: float = 1.0 / 16.0,
    n_segments: int = 17,
) -> np.ndarray:
    """True AHA segment from the construction's angle and axial height (no bull's-eye code).

    Parameters
    ----------
    alpha_deg : (n,) float, degrees
        Angle about the apex→base axis a, measured right-handedly from the septal direction s.
    height_fraction : (n,) float
        Axial height above the apex divided by the apex–base distance (0 apex, 1 base plane).
    insertion_half_angle_deg, insertion_offset_deg : float, degrees
        The insertions are at θ_ant = offset + h and θ_inf = offset − h.
    apex_cap_fraction : float
        For 17 segments, vertices with height fraction < this value form the apical cap (17).
    n_segments : {16, 17}

    Returns
    -------
    (n,) int64
        Segment 1–16 or 1–17. Rings by height: apical [0, 1/3), mid [1/3, 2/3), basal [2/3, 1].
        Basal/mid: the septum between the insertions is halved at its bisector (anteroseptal 2/8
        toward the anterior insertion, inferoseptal 3/9), the free wall is split into four equal
        sectors from the anterior insertion around the lateral wall: anterior 1/7, anterolateral
        6/12, inferolateral 5/11, inferior 4/10. Apical ring: with the warp
        W(α) = 60°·δ/h for |δ| ≤ h and W(α) = 60° + 240°·(δ mod 360° − h)/(360° − 2h) otherwise
        (δ = α − offset wrapped to (−180°, 180°]), 90° sectors of W: septal 14 on [−45°, 45°),
        anterior 13 on [45°, 135°), lateral 16 on [135°, 225°), inferior 15 on [225°, 315°).
    """
    if n_segments not in (16, 17):
        raise OptionError(f"n_segments={n_segments!r}; expected 16 or 17")
    beta = _warp(alpha_deg, float(insertion_half_angle_deg), float(insertion_offset_deg))
    eta = np.asarray(height_fraction, dtype=np.float64)
    ring = _RING6[(np.floor(np.mod(beta + 60.0, 360.0) / 60.0).astype(np.int64)) % 6]
    apical = _APICAL4[(np.floor(np.mod(beta + 45.0, 360.0) / 90.0).astype(np.int64)) % 4]
    seg = np.where(eta >= 2.0 / 3.0, ring, np.where(eta >= 1.0 / 3.0, ring + 6, apical))
    if n_segments == 17:
        seg = np.where(eta < apex_cap_fraction, 17, seg)
    return seg.astype(np.int64)


@dataclass(frozen=True, eq=False)
class LVRVPhantom:
    """LV endocardium and RV sheet with known axes, insertions and AHA segments (mm, degrees).

    Attributes
    ----------
    lv : Mesh
        Truncated prolate spheroid, apex at the origin, open at the base plane z = length_mm (one
        boundary loop), outward normals. Point arrays ``true_aha_16``, ``true_aha_17`` (int64),
        ``near_aha_border`` (bool).
    rv : Mesh
        Open RV sheet over the septum (one boundary loop), normals away from the LV axis. Point
        array ``insertion`` (int64): +1 on the anterior insertion edge, −1 on the inferior one.
    apex, base_center : (3,) float64, mm
    long_axis : (3,) float64, unit, apex → base (a).
    septum_dir : (3,) float64, unit, from the LV axis toward the RV (s, the zero of all angles).
    anterior_dir : (3,) float64, unit, a × s.
    anterior_insertion_deg, inferior_insertion_deg : float, degrees
        Angles of the RV insertion lines about a from s, right-handed (+h + offset, −h + offset).
    length_mm : float, mm
        Apex–base distance L.
    apex_cap_fraction : float
        Height fraction below which the 17-segment model assigns the apical cap.
    angle_deg : (n_lv,) float64, degrees, in (−180, 180]
        Angle of each LV vertex about a from s.
    height_fraction : (n_lv,) float64
        Axial height of each LV vertex above the apex divided by L.
    true_segments_16, true_segments_17 : (n_lv,) int64
        The AHA segments from :func:`aha_segments` (``true_segments`` is the 17-segment one).
    near_border : (n_lv,) bool
        Vertices within 3° (angle about a) of a segment border of their ring, within 0.02·L of a
        ring border (1/3, 2/3 or the apical cap), or below 0.02·L (apex): exclude them when
        comparing segmentations.
    """

    lv: Mesh
    rv: Mesh
    apex: np.ndarray
    base_center: np.ndarray
    long_axis: np.ndarray
    septum_dir: np.ndarray
    anterior_dir: np.ndarray
    anterior_insertion_deg: float
    inferior_insertion_deg: float
    length_mm: float
    apex_cap_fraction: float
    angle_deg: np.ndarray = field(repr=False)
    height_fraction: np.ndarray = field(repr=False)
    true_segments_16: np.ndarray = field(repr=False)
    true_segments_17: np.ndarray = field(repr=False)
    near_border: np.ndarray = field(repr=False)

    def __post_init__(self):
        for name in (
            "apex",
            "base_center",
            "long_axis",
            "septum_dir",
            "anterior_dir",
            "angle_deg",
            "height_fraction",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        for name in ("true_segments_16", "true_segments_17"):
            object.__setattr__(self, name, _frozen(getattr(self, name), np.int64))
        object.__setattr__(self, "near_border", _frozen(self.near_border, bool))

    @property
    def true_segments(self) -> np.ndarray:
        """The 17-segment truth ``(n_lv,) int64``."""
        return self.true_segments_17

    def angles_heights(self, P) -> tuple[np.ndarray, np.ndarray]:
        """Angle about a from s (degrees, (−180, 180]) and height fraction of points ``(k, 3)``."""
        P = np.asarray(P, dtype=np.float64) - self.apex
        alpha = np.degrees(np.arctan2(P @ self.anterior_dir, P @ self.septum_dir))
        return alpha, (P @ self.long_axis) / self.length_mm

    def segments_at(self, P, *, n_segments: int = 17) -> np.ndarray:
        """True AHA segment of arbitrary points ``(k, 3)`` mm (e.g. mapped data), ``(k,) int64``."""
        alpha, eta = self.angles_heights(P)
        half = 0.5 * (self.anterior_insertion_deg - self.inferior_insertion_deg)
        off = 0.5 * (self.anterior_insertion_deg + self.inferior_insertion_deg)
        return aha_segments(
            alpha,
            eta,
            insertion_half_angle_deg=half,
            insertion_offset_deg=off,
            apex_cap_fraction=self.apex_cap_fraction,
            n_segments=n_segments,
        )


def _near_border(alpha, eta, half, off, cap, *, angle_tol=3.0, height_tol=0.02) -> np.ndarray:
    ring_borders = _unwarp(np.arange(0.0, 360.0, 60.0), half, off)
    apical_borders = _unwarp(np.arange(45.0, 360.0, 90.0), half, off)
    da_ring = np.abs(_wrap180(alpha[:, None] - ring_borders[None, :])).min(axis=1)
    da_apex = np.abs(_wrap180(alpha[:, None] - apical_borders[None, :])).min(axis=1)
    da = np.where(eta >= 1.0 / 3.0, da_ring, da_apex)
    dh = np.min(np.abs(eta[:, None] - np.array([1.0 / 3.0, 2.0 / 3.0, cap])[None, :]), axis=1)
    return (da < angle_tol) | (dh < height_tol) | (eta < height_tol)


def lv_rv(
    *,
    n_vertices: int = 6000,
    length_mm: float = 75.0,
    base_radius_mm: float = 25.0,
    insertion_half_angle_deg: float = 60.0,
    insertion_offset_deg: float = 0.0,
    apex_cap_fraction: float = 1.0 / 16.0,
    seed: int = 0,
) -> LVRVPhantom:
    """LV endocardium (truncated prolate spheroid) and an RV sheet with insertions at known angles.

    Frame: apex at the origin, long axis a = +z (apex → base), base plane z = L. The LV is the
    spheroid r²/b² + (z − c)²/c² = 1 (apex at z = 0) with c = 0.8·L, cut at z = L where its radius
    is ``base_radius_mm`` (so b = base_radius / sqrt(1 − 0.25²)). The septal direction is s = −x,
    so the anterior direction is a × s = −y.

    The RV is an open sheet for angles α ∈ [θ_inf, θ_ant] about a (measured from s, right-handed;
    θ_ant = offset + h, θ_inf = offset − h) and heights z ∈ [0.25·L, L], at distance
    r_LV(z) + 8 mm + B(z)·sin(π(α − θ_inf)/(θ_ant − θ_inf)) from the axis, with the bulge
    B(z) = 15 mm·(1 − (1 − u)²), u = (z − 0.25 L)/(0.75 L). Its two angular edges lie on the
    "epicardium" r_LV + 8 mm at exactly θ_ant and θ_inf: these are the RV insertion lines (the
    bottom edge also touches the epicardium, at z = 0.25 L).

    Parameters
    ----------
    n_vertices : int
        Approximate LV vertex count; the RV gets the same sampling density.
    length_mm, base_radius_mm : float, mm
        Apex–base distance L and radius of the base opening.
    insertion_half_angle_deg : float, degrees, in [20, 80]
        h: the septum spans 2h between the insertions.
    insertion_offset_deg : float, degrees, in [−30, 30]
        Rotates both insertions (and the RV) about a away from s; the AHA truth then splits the
        septum at the bisector of the insertions, not at s.
    apex_cap_fraction : float, in [0.02, 0.3]
        Height fraction of the 17-segment apical cap.
    seed : int
        Sampler seed.

    Returns
    -------
    LVRVPhantom
        See :func:`aha_segments` for the segment definition.

    Examples
    --------
    >>> ph = lv_rv(n_vertices=1500)
    >>> sorted(set(ph.true_segments_16.tolist())) == list(range(1, 17))
    True
    """
    n = _n_vertices(n_vertices)
    L = _positive("length_mm", length_mm)
    rb = _positive("base_radius_mm", base_radius_mm)
    if rb > 0.8 * L:
        raise OptionError(f"base_radius_mm={rb} is too large for length_mm={L}; expected <= 0.8·L")
    h = _positive("insertion_half_angle_deg", insertion_half_angle_deg, unit="degrees")
    if not 20.0 <= h <= 80.0:
        raise OptionError(
            f"insertion_half_angle_deg={h} is out of range; expected 20 to 80 degrees"
        )
    if isinstance(insertion_offset_deg, bool) or not isinstance(insertion_offset_deg, numbers.Real):
        raise OptionError(
            f"insertion_offset_deg={insertion_offset_deg!r}; expected a number (degrees)"
        )
    off = float(insertion_offset_deg)
    if not -30.0 <= off <= 30.0:
        raise OptionError(f"insertion_offset_deg={off} is out of range; expected -30 to 30 degrees")
    cap = _positive("apex_cap_fraction", apex_cap_fraction, unit="fraction of the long axis")
    if not 0.02 <= cap <= 0.3:
        raise OptionError(f"apex_cap_fraction={cap} is out of range; expected 0.02 to 0.3")
    rng = _rng(seed)

    c = 0.8 * L
    b = rb / math.sqrt(1.0 - 0.25**2)
    psi_b = math.acos(1.0 - L / c)

    def profile(t):
        p = psi_b * t
        return b * np.sin(p), c * (1.0 - np.cos(p)), b * psi_b * np.cos(p), c * psi_b * np.sin(p)

    V, F, n_b = _revolution(profile, n, rng)
    V[:n_b, 2] = L
    V[:n_b, :2] *= rb / np.linalg.norm(V[:n_b, :2], axis=1, keepdims=True)
    a_dir = np.array([0.0, 0.0, 1.0])
    s_dir = np.array([-1.0, 0.0, 0.0])
    ant = np.cross(a_dir, s_dir)
    apex = np.zeros(3)
    base_center = L * a_dir
    F = _orient_outward(V, F, base_center)

    alpha = np.degrees(np.arctan2(V @ ant, V @ s_dir))
    eta = (V @ a_dir) / L
    eta[:n_b] = 1.0
    seg16 = aha_segments(
        alpha,
        eta,
        insertion_half_angle_deg=h,
        insertion_offset_deg=off,
        apex_cap_fraction=cap,
        n_segments=16,
    )
    seg17 = aha_segments(
        alpha,
        eta,
        insertion_half_angle_deg=h,
        insertion_offset_deg=off,
        apex_cap_fraction=cap,
        n_segments=17,
    )
    near = _near_border(alpha, eta, h, off, cap)
    lv = Mesh(
        V, F, point_data={"true_aha_16": seg16, "true_aha_17": seg17, "near_aha_border": near}
    )

    # the RV sheet over (alpha, z)
    th_inf, th_ant = math.radians(off - h), math.radians(off + h)
    z0, wall, bulge = 0.25 * L, 8.0, 15.0

    def r_lv(z):
        return b * np.sqrt(np.clip(1.0 - ((z - c) / c) ** 2, 0.0, None))

    def dr_lv(z):
        return -(b * b) * (z - c) / (c * c * np.maximum(r_lv(z), 1e-9))

    def rho(al, z):
        u = (z - z0) / (L - z0)
        return (
            r_lv(z)
            + wall
            + bulge * (1.0 - (1.0 - u) ** 2) * np.sin(np.pi * (al - th_inf) / (th_ant - th_inf))
        )

    def rho_derivs(al, z):
        u = (z - z0) / (L - z0)
        sn = np.sin(np.pi * (al - th_inf) / (th_ant - th_inf))
        cs = np.cos(np.pi * (al - th_inf) / (th_ant - th_inf))
        d_al = bulge * (1.0 - (1.0 - u) ** 2) * cs * np.pi / (th_ant - th_inf)
        d_z = dr_lv(z) + bulge * 2.0 * (1.0 - u) / (L - z0) * sn
        return d_al, d_z

    def lift(al, z):
        rr = rho(al, z)
        return np.column_stack([-rr * np.cos(al), -rr * np.sin(al), z])  # s = −x, a × s = −y

    def density(al, z):
        rr = rho(al, z)
        d_al, d_z = rho_derivs(al, z)
        return np.sqrt(rr * rr + d_al**2 + (rr * d_z) ** 2)

    # triangulate in (alpha, w(z)), w = ∫ sqrt(1 + ρ_m'²)/ρ_m dz along the mid meridian (nearly
    # conformal, and the rectangle stays a rectangle)
    zg = np.linspace(z0, L, 2001)
    mid = 0.5 * (th_inf + th_ant)
    rho_m = 0.5 * (rho(np.full_like(zg, mid), zg) + rho(np.full_like(zg, th_inf), zg))
    w = cumulative_trapezoid(np.sqrt(1.0 + np.gradient(rho_m, zg) ** 2) / rho_m, zg, initial=0.0)

    def to_param(al, z):
        return np.column_stack([al, np.interp(z, zg, w)])

    lv_area = float(face_areas(V, F).sum())
    al_g, z_g = np.meshgrid(np.linspace(th_inf, th_ant, 101), zg[::20], indexing="ij")
    rv_area = float(density(al_g.ravel(), z_g.ravel()).mean() * (th_ant - th_inf) * (L - z0))
    n_rv = max(_MIN_VERTICES, int(round(n * rv_area / lv_area)))
    Vr, Fr, side = _rectangle(
        lift, density, (th_inf, th_ant), (z0, L), n_rv, rng, to_param=to_param
    )
    Fr = Fr if _radial_flux(Vr, Fr) > 0 else np.ascontiguousarray(Fr[:, ::-1])
    insertion = np.where(side == 2, 1, np.where(side == 4, -1, 0)).astype(np.int64)
    # corners belong to the insertion edges too
    al_r = np.arctan2(Vr @ ant, Vr @ s_dir)
    insertion[np.isclose(al_r, th_ant, atol=1e-9)] = 1
    insertion[np.isclose(al_r, th_inf, atol=1e-9)] = -1
    rv = Mesh(Vr, Fr, point_data={"insertion": insertion})

    return LVRVPhantom(
        lv=lv,
        rv=rv,
        apex=apex,
        base_center=base_center,
        long_axis=a_dir,
        septum_dir=s_dir,
        anterior_dir=ant,
        anterior_insertion_deg=off + h,
        inferior_insertion_deg=off - h,
        length_mm=L,
        apex_cap_fraction=cap,
        angle_deg=alpha,
        height_fraction=eta,
        true_segments_16=seg16,
        true_segments_17=seg17,
        near_border=near,
    )


@dataclass(frozen=True, eq=False)
class DeformedLVRVPhantom(LVRVPhantom):
    """An :class:`LVRVPhantom` with a tilted basal rim, a bent long axis and/or a valve cap.

    The truth arrays (``angle_deg``, ``height_fraction``, the segments, ``near_border``) are
    intrinsic coordinates: the angle about the centre curve in its normal plane from the
    (parallel-transported) septal direction, and the height along the centre curve (its arc
    length; for a straight LV the height along the axis) divided by L, the apex-to-mitral-centre
    length. As in the AHA model, the rings are cut by planes perpendicular to the axis at L/3 and
    2L/3; on the high side of a tilted rim the basal ring reaches heights above L
    (``height_fraction`` > 1, up to ``rim_height_fraction`` at that angle). Cap vertices
    (``closed``) have segment 0 and ``near_border`` True: they are not on the bull's-eye.

    Extra attributes
    ----------------
    rim_tilt_deg, rim_tilt_toward_deg : float, degrees
        The rim plane is tilted by ``rim_tilt_deg`` about the axis perpendicular to the direction
        ``rim_tilt_toward_deg`` (angle about a from s), rising toward that direction.
    bend_deg, bend_toward_deg : float, degrees
        The centre line is a circular arc of length L turning by ``bend_deg`` toward the
        direction ``bend_toward_deg`` (angle about a from s at the apex).
    closed : bool
        A flat valve cap (rings of vertices in the rim plane) closes the base.
    n_cap_vertices : int
        Cap vertices (the last ones of ``lv``).
    rim_height_fraction : (n_lv,) float64
        Height of the rim at each vertex's angle, divided by L (1 for a flat rim).
    centre_curve : (k, 3) float64, mm
        The true centre line, apex → base, sampled evenly by arc length.
    """

    rim_tilt_deg: float = 0.0
    rim_tilt_toward_deg: float = 0.0
    bend_deg: float = 0.0
    bend_toward_deg: float = 0.0
    closed: bool = False
    n_cap_vertices: int = 0
    rim_height_fraction: np.ndarray = field(default=None, repr=False)
    centre_curve: np.ndarray = field(default=None, repr=False)
    _b: float = field(default=0.0, repr=False)
    _c: float = field(default=0.0, repr=False)

    def _unbend(self, P: np.ndarray) -> np.ndarray:
        """Straight-phantom coordinates (apex origin, a = +z) of points of the bent shape."""
        a, d, dp = _bend_frame(self.bend_toward_deg)
        if self.bend_deg == 0.0:
            return P
        kappa = math.radians(self.bend_deg) / self.length_mm
        X, Z, W = P @ d, P @ a, P @ dp
        z = np.arctan2(Z, 1.0 / kappa - X) / kappa
        u = 1.0 / kappa - np.hypot(1.0 / kappa - X, Z)
        return z[:, None] * a + u[:, None] * d + W[:, None] * dp

    def angles_heights(self, P) -> tuple[np.ndarray, np.ndarray]:
        """Intrinsic angle (degrees, about the centre curve from the septal direction) and height
        fraction (arc length along the centre curve / L) of points ``(k, 3)`` mm."""
        Q = self._unbend(np.asarray(P, dtype=np.float64) - self.apex)
        s_dir, ant = np.array([-1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
        alpha = np.degrees(np.arctan2(Q @ ant, Q @ s_dir))
        return alpha, Q[:, 2] / self.length_mm

    def true_radius(self) -> np.ndarray:
        """The bull's-eye radius each LV vertex should get (AHA planes, rim at 1): the height
        fraction up to 2/3, then the basal ring stretched per angle onto [2/3, 1]."""
        e, er = self.height_fraction, self.rim_height_fraction
        k = 2.0 / 3.0
        return np.where(e <= k, e, k + (1.0 - k) * (e - k) / (er - k))


def _bend_frame(toward_deg: float):
    """a = +z, d = the bending direction (angle about a from s = −x; a × s = −y), d⊥ = a × d."""
    a = np.array([0.0, 0.0, 1.0])
    b = math.radians(toward_deg)
    d = math.cos(b) * np.array([-1.0, 0.0, 0.0]) + math.sin(b) * np.array([0.0, -1.0, 0.0])
    return a, d, np.cross(a, d)


def _tilted_rim_height(alpha, L, b, c, tilt_deg, toward_deg):
    """Height z_rim(α) where the plane z = L + tan(τ)·ρ·cos(α − α_t) meets the spheroid
    r(z) = b·sqrt(1 − ((z − c)/c)²); α about a from s. Fixed-point iteration (contraction:
    tan τ · |dr/dz| < 0.1 near the base for τ ≤ 30°)."""
    alpha = np.asarray(alpha, dtype=np.float64)
    if tilt_deg == 0.0:
        return np.full(alpha.shape, float(L))
    k = math.tan(math.radians(tilt_deg)) * np.cos(alpha - math.radians(toward_deg))
    z = np.full(alpha.shape, float(L))
    for _ in range(60):
        z = L + k * b * np.sqrt(np.clip(1.0 - ((z - c) / c) ** 2, 0.0, None))
    return z


def lv_rv_deformed(
    *,
    rim_tilt_deg: float = 0.0,
    rim_tilt_toward_deg: float = 150.0,
    bend_deg: float = 0.0,
    bend_toward_deg: float = 180.0,
    closed: bool = False,
    n_vertices: int = 6000,
    seed: int = 0,
    **kw,
) -> DeformedLVRVPhantom:
    """The LV+RV phantom of :func:`lv_rv` with a tilted basal rim, a bent axis, a valve cap.

    * **Tilt** (``rim_tilt_deg`` in [0, 35]): every LV vertex slides along its meridian on the
      same spheroid, height z → z · z_rim(α) / L, so the rim lands exactly on the plane
      z = L + tan(τ)·ρ·cos(α − α_t) (a mitral annulus tilted by τ, higher toward α_t, meeting
      the axis at height L). The RV is unchanged. The true rings are the AHA planes z = L/3,
      2L/3 (the basal ring runs up to the rim at each angle).
    * **Bend** (``bend_deg`` in [0, 40]): the straight centre line becomes a circular arc of the
      same length L, turning by ``bend_deg`` toward ``bend_toward_deg``; every point keeps its
      offset in the normal plane (bending, an isometry of the centre line and the normal planes).
      LV and RV are bent together. Arc length along the centre curve is the old height.
    * **Closed** (``closed``): a flat cap in the rim plane, rings of vertices every ~one edge,
      closes the base (the LV is then a closed surface, as contoured from a label volume).

    Other keywords go to :func:`lv_rv`. Apex at the origin; ``long_axis`` is the unit chord
    apex → rim centroid, ``septum_dir`` the septal direction at the apex made perpendicular to it.

    Examples
    --------
    >>> ph = lv_rv_deformed(rim_tilt_deg=20.0, n_vertices=1500)
    >>> float(np.ptp(ph.lv.V[ph.lv.V[:, 2] > 60, 2])) > 15  # the rim is no longer flat
    True
    """
    tilt = float(rim_tilt_deg)
    bend = float(bend_deg)
    if not 0.0 <= tilt <= 35.0:
        raise OptionError(f"rim_tilt_deg={rim_tilt_deg!r}; expected 0 to 35 degrees")
    if not 0.0 <= bend <= 40.0:
        raise OptionError(f"bend_deg={bend_deg!r}; expected 0 to 40 degrees")
    base = lv_rv(n_vertices=n_vertices, seed=seed, **kw)
    L = base.length_mm
    rb = float(np.linalg.norm(base.lv.V[np.argmax(base.lv.V[:, 2]), :2]))
    c = 0.8 * L
    b = rb / math.sqrt(1.0 - 0.25**2)
    V = base.lv.V.copy()
    F = base.lv.F.copy()
    al = np.radians(base.angle_deg)
    eta = base.height_fraction.copy()
    rim = boundary_loops(F, V.shape[0])[0]
    # tilt: slide along the meridian, z -> z * z_rim(alpha) / L (rim vertices exactly on it)
    rim_eta = _tilted_rim_height(al, L, b, c, tilt, rim_tilt_toward_deg) / L
    z_new = eta * rim_eta * L
    eta = z_new / L
    h = 0.5 * (base.anterior_insertion_deg - base.inferior_insertion_deg)
    off = 0.5 * (base.anterior_insertion_deg + base.inferior_insertion_deg)
    cap_f = base.apex_cap_fraction
    seg16, seg17 = (
        aha_segments(
            base.angle_deg,
            eta,
            insertion_half_angle_deg=h,
            insertion_offset_deg=off,
            apex_cap_fraction=cap_f,
            n_segments=n,
        )
        for n in (16, 17)
    )
    near = _near_border(base.angle_deg, eta, h, off, cap_f)
    r_new = b * np.sqrt(np.clip(1.0 - ((z_new - c) / c) ** 2, 0.0, None))
    sdir, ant = np.array([-1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    V = (r_new * np.cos(al))[:, None] * sdir + (r_new * np.sin(al))[:, None] * ant
    V[:, 2] = z_new
    n_cap = 0
    if closed:
        P = V[rim]
        ctr = P.mean(axis=0)
        edge = float(np.median(np.linalg.norm(np.diff(P, axis=0), axis=1)))
        n_rings = max(2, int(np.ceil(float(np.linalg.norm(P - ctr, axis=1).mean()) / edge)))
        m = rim.size
        rings = [rim]
        newV = []
        nxt = V.shape[0]
        for k in range(n_rings - 1, 0, -1):  # inner rings, same number of vertices, shrinking
            f = k / n_rings
            newV.append(ctr + f * (P - ctr))
            rings.append(np.arange(nxt, nxt + m))
            nxt += m
        newV.append(ctr[None])
        centre = nxt
        Fc = []
        for r0, r1 in zip(rings[:-1], rings[1:]):
            j = np.arange(m)
            Fc += [
                np.stack([r0[j], r0[(j + 1) % m], r1[j]], 1),
                np.stack([r0[(j + 1) % m], r1[(j + 1) % m], r1[j]], 1),
            ]
        last = rings[-1]
        j = np.arange(m)
        Fc.append(np.stack([last[j], last[(j + 1) % m], np.full(m, centre)], 1))
        Fc = np.vstack(Fc)
        V = np.vstack([V, *newV])
        n_cap = V.shape[0] - base.lv.n_vertices
        # the cap's orientation: consistent with the wall across the rim edges
        F = np.vstack([F, Fc])
        if signed_volume(V, F) < 0 or not _consistent(F):
            F = np.vstack([base.lv.F, Fc[:, ::-1]])
        seg16 = np.r_[seg16, np.zeros(n_cap, dtype=np.int64)]
        seg17 = np.r_[seg17, np.zeros(n_cap, dtype=np.int64)]
        near = np.r_[near, np.ones(n_cap, dtype=bool)]
        al = np.r_[al, np.zeros(n_cap)]
        eta = np.r_[eta, np.ones(n_cap)]
        rim_eta = np.r_[rim_eta, np.ones(n_cap)]
    Vr = base.rv.V.copy()
    a, d, dp = _bend_frame(bend_toward_deg)
    if bend > 0.0:
        kappa = math.radians(bend) / L

        def bent(P):
            z, u, w = P @ a, P @ d, P @ dp
            c_ = ((1 - np.cos(kappa * z)) / kappa)[:, None] * d + (np.sin(kappa * z) / kappa)[
                :, None
            ] * a
            N = np.cos(kappa * z)[:, None] * d - np.sin(kappa * z)[:, None] * a
            return c_ + u[:, None] * N + w[:, None] * dp

        V, Vr = bent(V), bent(Vr)
        zs = np.linspace(0.0, L, 201)
        curve = bent(zs[:, None] * a)
    else:
        curve = np.linspace(0.0, L, 201)[:, None] * a
    pd = {"true_aha_16": seg16, "true_aha_17": seg17, "near_aha_border": near}
    lv = Mesh(V, F, point_data=pd)
    rv = base.rv.replace(V=Vr)
    rim_c = V[rim].mean(axis=0)
    chord = _unit(rim_c)
    s_perp = _unit(sdir - (sdir @ chord) * chord)
    return DeformedLVRVPhantom(
        lv=lv,
        rv=rv,
        apex=np.zeros(3),
        base_center=rim_c,
        long_axis=chord,
        septum_dir=s_perp,
        anterior_dir=np.cross(chord, s_perp),
        anterior_insertion_deg=base.anterior_insertion_deg,
        inferior_insertion_deg=base.inferior_insertion_deg,
        length_mm=L,
        apex_cap_fraction=base.apex_cap_fraction,
        angle_deg=np.degrees(al),
        height_fraction=eta,
        true_segments_16=seg16,
        true_segments_17=seg17,
        near_border=near,
        rim_tilt_deg=tilt,
        rim_tilt_toward_deg=float(rim_tilt_toward_deg),
        bend_deg=bend,
        bend_toward_deg=float(bend_toward_deg),
        closed=bool(closed),
        n_cap_vertices=n_cap,
        rim_height_fraction=_frozen(rim_eta),
        centre_curve=_frozen(curve),
        _b=b,
        _c=c,
    )


def _consistent(F: np.ndarray) -> bool:
    return bool(nonmanifold_edges(F).size == 0 and _orientation_ok(F))


def _orientation_ok(F: np.ndarray) -> bool:
    from cardiac_unfold.mesh.topology import face_adjacency

    return bool(face_adjacency(F)[1].all())


@dataclass(frozen=True, eq=False)
class VeinTree:
    """Synthetic coronary veins on the epicardium of :func:`lv_rv`, with known angles.

    Attributes
    ----------
    centrelines : tuple of (k_i, 3) float64, mm
        One polyline per branch, apex side first, points ``spacing_mm`` apart.
    names : tuple of str
    angle_deg : tuple of (k_i,) float64, degrees
        Intrinsic angle about the long axis from the septal direction of every point (constant
        along a longitudinal branch).
    height_fraction : tuple of (k_i,) float64
        Height of the endocardial point under each vein point, divided by L.
    tube : Mesh
        A closed-ended tube of radius ``tube_radius_mm`` round every centreline (a vein surface).
    offset_mm : float, mm
        Distance of the centrelines from the LV endocardium along its outward normal (the wall).
    """

    centrelines: tuple
    names: tuple
    angle_deg: tuple
    height_fraction: tuple
    tube: Mesh
    offset_mm: float


#: branches of :func:`vein_tree`: (name, angle from the septum in degrees at the start and end,
#: height fraction at the start and end). Longitudinal branches keep their angle; the CS arc runs
#: round the base across the inferior insertion.
DEFAULT_VEINS = (
    ("anterior", 100.0, 100.0, 0.25, 0.95),
    ("lateral", 180.0, 180.0, 0.2, 0.95),
    ("inferolateral", -130.0, -130.0, 0.25, 0.95),
    ("CS", -150.0, -40.0, 0.93, 0.93),
)


def vein_tree(
    ph: LVRVPhantom,
    *,
    branches=DEFAULT_VEINS,
    offset_mm: float = 8.0,
    spacing_mm: float = 1.0,
    tube_radius_mm: float = 1.5,
) -> VeinTree:
    """Veins drawn on the "epicardium" of the :func:`lv_rv` phantom: every point is the LV
    endocardial point at (angle, height) moved ``offset_mm`` along the spheroid's outward normal
    (which lies in the meridian plane, so the angle about the axis is kept). Angles are measured
    about a from s, right-handed, as in the phantom; a branch interpolates angle and height
    linearly between its ends, sampled every ``spacing_mm`` (3D, ±5 %).

    Examples
    --------
    >>> t = vein_tree(lv_rv(n_vertices=1500))
    >>> t.names[:2], round(float(t.angle_deg[1][0]), 6)
    (('anterior', 'lateral'), 180.0)
    """
    offset = _positive("offset_mm", offset_mm)
    step = _positive("spacing_mm", spacing_mm)
    rad = _positive("tube_radius_mm", tube_radius_mm)
    L = ph.length_mm
    c = 0.8 * L
    rb = float(np.linalg.norm(ph.lv.V[np.argmax(ph.lv.V[:, 2]), :2]))
    b = rb / math.sqrt(1.0 - 0.25**2)
    s_dir, ant = ph.septum_dir, ph.anterior_dir

    def place(al_deg, eta):
        al = np.radians(al_deg)
        z = eta * L
        rho = b * np.sqrt(np.clip(1.0 - ((z - c) / c) ** 2, 0.0, None))
        n = np.stack([rho / b**2, (z - c) / c**2], axis=1)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        rr, zz = rho + offset * n[:, 0], z + offset * n[:, 1]
        return (
            (rr * np.cos(al))[:, None] * s_dir
            + (rr * np.sin(al))[:, None] * ant
            + zz[:, None] * ph.long_axis
        )

    lines, names, angs, etas = [], [], [], []
    for name, a0, a1, e0, e1 in branches:
        u = np.linspace(0.0, 1.0, 4001)
        P = place(a0 + (a1 - a0) * u, e0 + (e1 - e0) * u)
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
        k = max(2, int(round(arc[-1] / step)) + 1)
        uk = np.interp(np.linspace(0.0, arc[-1], k), arc, u)
        al, et = a0 + (a1 - a0) * uk, e0 + (e1 - e0) * uk
        lines.append(_frozen(place(al, et)))
        names.append(str(name))
        angs.append(_frozen(al))
        etas.append(_frozen(et))
    # tube: rings of 8 round each centreline, joined in strips, ends closed by fans
    Vt, Ft, base = [], [], 0
    m = 8
    ang = 2 * np.pi * np.arange(m) / m
    for C in lines:
        T = np.gradient(C, axis=0)
        T /= np.linalg.norm(T, axis=1, keepdims=True)
        ref = np.where(np.abs(T @ ph.long_axis)[:, None] > 0.9, s_dir, ph.long_axis)
        N1 = np.cross(T, ref)
        N1 /= np.linalg.norm(N1, axis=1, keepdims=True)
        N2 = np.cross(T, N1)
        ring = C[:, None, :] + rad * (
            np.cos(ang)[None, :, None] * N1[:, None] + np.sin(ang)[None, :, None] * N2[:, None]
        )
        k = C.shape[0]
        idx = base + np.arange(k * m).reshape(k, m)
        j, jn = np.arange(m), (np.arange(m) + 1) % m
        a0, a1 = idx[:-1][:, j], idx[:-1][:, jn]  # ring i, corners j and j + 1
        b0, b1 = idx[1:][:, j], idx[1:][:, jn]  # ring i + 1
        Ft.append(np.stack([a0, b0, a1], axis=-1).reshape(-1, 3))
        Ft.append(np.stack([a1, b0, b1], axis=-1).reshape(-1, 3))
        caps = base + k * m + np.array([0, 1])
        Ft.append(np.c_[np.full(m, caps[0]), idx[0, jn], idx[0, j]])
        Ft.append(np.c_[np.full(m, caps[1]), idx[-1, j], idx[-1, jn]])
        Vt += [ring.reshape(-1, 3), C[[0, -1]]]
        base += k * m + 2
    tube = Mesh(np.vstack(Vt), np.vstack(Ft))
    return VeinTree(
        centrelines=tuple(lines),
        names=tuple(names),
        angle_deg=tuple(angs),
        height_fraction=tuple(etas),
        tube=tube,
        offset_mm=offset,
    )


def _radial_flux(V: np.ndarray, F: np.ndarray) -> float:
    """Σ over faces of (area-weighted normal) · (horizontal direction away from the z axis)."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    N = np.cross(b - a, c - a)
    C = (a + b + c) / 3.0
    C[:, 2] = 0.0
    return float(np.einsum("ij,ij->", N, C))


# --------------------------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------------------------


def get(name: str, **kw) -> Mesh:
    """The mesh of phantom ``name`` (one of :data:`PHANTOM_NAMES`), builder options passed through.

    ``"la_open"``/``"la_closed"`` call :func:`la` (``closed`` fixed), ``"lv"``/``"rv"`` return the
    respective surface of :func:`lv_rv`; the others call the function of the same name.

    Raises
    ------
    OptionError
        Unknown name or option.

    Examples
    --------
    >>> get("disc", radius_mm=5.0, n_vertices=100).n_vertices > 50
    True
    """
    builders = {
        "hemisphere": hemisphere,
        "paraboloid": paraboloid,
        "truncated_ellipsoid": truncated_ellipsoid,
        "disc": disc,
        "square": square,
        "la_open": la,
        "la_closed": la,
        "lv": lv_rv,
        "rv": lv_rv,
    }
    if name not in builders:
        raise OptionError(f"unknown phantom {name!r}; expected one of {', '.join(PHANTOM_NAMES)}")
    builder = builders[name]
    if name.startswith("la_"):
        if "closed" in kw:
            raise OptionError(f"phantom {name!r} fixes 'closed'; do not pass it")
        kw = {**kw, "closed": name == "la_closed"}
    try:
        inspect.signature(builder).bind(**kw)
    except TypeError as exc:
        allowed = [p for p in inspect.signature(builder).parameters if p != "closed"]
        raise OptionError(f"phantom {name!r}: {exc}; its options are {', '.join(allowed)}") from exc
    result = builder(**kw)
    if name.startswith("la_"):
        return result.mesh
    if name in ("lv", "rv"):
        return result.lv if name == "lv" else result.rv
    return result


def make_phantom(name: str, *, resolution: float | None = None, seed: int = 0) -> Mesh:
    """Build phantom ``name`` at a given resolution (for the ``cardiac-unfold phantom`` command).

    Parameters
    ----------
    name : str
        One of :data:`PHANTOM_NAMES`.
    resolution : int or float, optional
        Approximate vertex count (``n_vertices``) for the parametric shapes and the LV/RV, or the
        mean edge length ``edge_mm`` (mm) for ``la_open``/``la_closed``. None: the builder's
        default.
    seed : int
        Sampler seed.

    Returns
    -------
    Mesh
        With point arrays: ``autolabels`` (LA), ``source_id`` (open LA), ``true_aha_16``,
        ``true_aha_17`` and ``near_aha_border`` (LV), ``insertion`` (RV).

    Examples
    --------
    >>> make_phantom("square", resolution=200).n_vertices > 150
    True
    """
    if name not in PHANTOM_NAMES:
        raise OptionError(f"unknown phantom {name!r}; expected one of {', '.join(PHANTOM_NAMES)}")
    kw: dict = {"seed": seed}
    if resolution is not None:
        if name.startswith("la_"):
            kw["edge_mm"] = resolution
        else:
            if isinstance(resolution, float) and resolution.is_integer():
                resolution = int(resolution)
            kw["n_vertices"] = resolution
    return get(name, **kw)


# --------------------------------------------------------------------------------------------
# synthetic DE-MRI around the LA phantom
# --------------------------------------------------------------------------------------------

#: blood pool, healthy wall, enhanced (scar) wall and surrounding tissue (arbitrary units)
DE_INTENSITIES = {"blood": 100.0, "wall": 40.0, "scar": 260.0, "background": 30.0}
#: ablation rings around each PV pair (distance from the pair's ostium circles, mm) and the gaps
#: left in them: (pair, angle about the pair's axis in degrees from superior, width in degrees)
DE_RING_MM = (3.0, 8.0)
DE_GAPS = (("left", 0.0, 30.0), ("left", 180.0, 30.0), ("right", 180.0, 30.0))
#: isolated enhanced patches: (name, direction from the LA centre, radius mm)
DE_PATCHES = (("posterior", (0.0, 1.0, -0.5), 6.0), ("anterior", (-0.4, -1.0, 0.45), 5.0))
DE_PAIRS = {"left": ("LSPV", "LIPV"), "right": ("RSPV", "RIPV")}


def _rotation(axis, angle_deg: float) -> np.ndarray:
    k = _unit(axis)
    a = math.radians(angle_deg)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * (K @ K)


def _circle_distance(P: np.ndarray, o: Ostium) -> np.ndarray:
    w = P - o.center
    h = w @ o.normal
    rho = np.linalg.norm(w - h[:, None] * o.normal, axis=1)
    return np.hypot(h, rho - o.radius_mm)


@dataclass(frozen=True, eq=False)
class DEPhantom:
    """A synthetic DE-MRI volume around the LA phantom's wall, with its known answers.

    The endocardial surface is the LA phantom's implicit surface. Blood pool inside it, a wall of
    ``wall_mm`` outside it (enhanced where :meth:`enhanced_at` says so, transmurally), surrounding
    tissue beyond; each voxel is the mean of ``supersample`` sub-samples along its thickest axis
    (partial volume), plus Rician noise of ``noise_sd``.

    Attributes
    ----------
    image : LabelVolume
        The DE-MRI (float32 intensities in ``labels``), spacing mm, origin mm, direction.
    mask : LabelVolume
        Blood-pool segmentation on the same grid (uint8 1 inside the surface).
    ostia : mapping of str to Ostium
    wall_mm, noise_sd : float
    intensities : mapping of str to float
        :data:`DE_INTENSITIES`.
    ring_mm : (float, float), mm
    gaps : tuple of (pair, angle_deg, width_deg)
    patches : tuple of (name, centre (3,) mm on the surface, radius_mm)
    """

    image: object
    mask: object
    ostia: Mapping[str, Ostium]
    wall_mm: float
    noise_sd: float
    intensities: Mapping[str, float]
    ring_mm: tuple[float, float]
    gaps: tuple
    patches: tuple

    def pair_frame(self, pair: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Centre (mm), axis, and the reference directions e1 (superior), e2 of a PV pair: the
        angle of a point about the pair is atan2((p − c)·e2, (p − c)·e1)."""
        a, b = (self.ostia[n] for n in DE_PAIRS[pair])
        c = 0.5 * (a.center + b.center)
        ax = _unit(a.normal + b.normal)
        e1 = _unit(np.array([0.0, 0.0, 1.0]) - ax[2] * ax)
        e2 = np.cross(ax, e1)
        return c, ax, e1, e2

    def angle_deg(self, pair: str, P) -> np.ndarray:
        c, _, e1, e2 = self.pair_frame(pair)
        D = np.asarray(P, dtype=np.float64) - c
        return np.degrees(np.arctan2(D @ e2, D @ e1))

    def ring_at(self, pair: str, P) -> np.ndarray:
        """Whether surface points ``(k, 3)`` lie in the (gap-free) ring band of ``pair``."""
        P = np.asarray(P, dtype=np.float64)
        d = np.minimum(*(_circle_distance(P, self.ostia[n]) for n in DE_PAIRS[pair]))
        return (d >= self.ring_mm[0]) & (d <= self.ring_mm[1])

    def in_gap(self, pair: str, P, *, which=None) -> np.ndarray:
        """Whether points lie in the angular sector of one of the pair's gaps (``which``: index
        into :attr:`gaps`, default any of the pair's)."""
        th = self.angle_deg(pair, P)
        out = np.zeros(th.shape, dtype=bool)
        for g, (pr, ang, width) in enumerate(self.gaps):
            if pr == pair and (which is None or which == g):
                out |= np.abs(_wrap180(th - ang)) <= 0.5 * width
        return out

    def enhanced_at(self, P) -> np.ndarray:
        """The truth: whether surface points ``(k, 3)`` mm are enhanced (scar)."""
        P = np.asarray(P, dtype=np.float64)
        out = np.zeros(P.shape[0], dtype=bool)
        for pair in DE_PAIRS:
            out |= self.ring_at(pair, P) & ~self.in_gap(pair, P)
        for _, c, r in self.patches:
            out |= np.linalg.norm(P - c, axis=1) <= r
        return out


def de_mri_la(
    ph: LAPhantom | None = None,
    *,
    spacing_mm=(0.6, 0.6, 2.0),
    direction=None,
    wall_mm: float = 2.5,
    noise_sd: float = 10.0,
    fov_mm=None,
    pad_mm: float = 8.0,
    supersample: int = 3,
    seed: int = 0,
) -> DEPhantom:
    """A DE-MRI volume built around the LA phantom's wall, with PV-pair ablation rings that have
    known gaps (:data:`DE_GAPS`) and isolated enhanced patches (:data:`DE_PATCHES`).

    Parameters
    ----------
    ph : LAPhantom, optional
        Its ostia define the rings (default: :func:`la`'s; the surface is the same implicit one
        at every resolution).
    spacing_mm : (3,) float, mm
        Voxel size along the image's i, j, k axes (default 0.6 × 0.6 × 2 mm, a typical 3D LGE).
    direction : (3, 3) float, optional
        Columns are the image axes in patient (LPS) space; default a rotation by 25° about
        (1, 2, 3) (non-identity on purpose).
    wall_mm : float, mm
        Wall thickness outside the endocardial surface.
    noise_sd : float
        σ of the Rician noise (Gaussian on the real and imaginary parts of the magnitude).
    fov_mm : ((3,), (3,)), mm, optional
        A patient-space box the image must cover (default: the phantom's bounding box + pad_mm);
        a smaller or shifted box gives a different field of view.
    supersample : int
        Sub-samples per voxel along its thickest axis (partial volume).
    seed : int
        Noise seed.

    Examples
    --------
    >>> de = de_mri_la(spacing_mm=(1.5, 1.5, 1.5), noise_sd=0.0)
    >>> de.image.labels.dtype.name, de.image.spacing.tolist()
    ('float32', [1.5, 1.5, 1.5])
    """
    from cardiac_unfold.prepare.volume import LabelVolume

    ph = la(edge_mm=3.0) if ph is None else ph
    sp_ = np.asarray(spacing_mm, dtype=np.float64).reshape(3)
    if not (np.isfinite(sp_).all() and (sp_ > 0).all()):
        raise OptionError(f"spacing_mm={spacing_mm!r}; expected three positive numbers of mm")
    R = _rotation((1.0, 2.0, 3.0), 25.0) if direction is None else np.asarray(direction, float)
    if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        raise OptionError("direction must be an orthonormal 3 × 3 matrix (columns: image axes)")
    wall = _positive("wall_mm", wall_mm)
    if not (np.isfinite(noise_sd) and noise_sd >= 0):
        raise OptionError(f"noise_sd={noise_sd!r}; expected a number >= 0")
    ss = int(supersample)
    if ss < 1:
        raise OptionError(f"supersample={supersample!r}; expected an integer >= 1")
    rng = _rng(seed)
    tubes = _la_tubes()
    if fov_mm is None:
        lo, hi = ph.mesh.V.min(axis=0) - pad_mm, ph.mesh.V.max(axis=0) + pad_mm
    else:
        lo, hi = (np.asarray(x, dtype=np.float64).reshape(3) for x in fov_mm)
    box = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
    local = box @ R  # coordinates along the image axes
    l0, l1 = local.min(axis=0), local.max(axis=0)
    dims = np.ceil((l1 - l0) / sp_).astype(int) + 1
    origin = R @ l0
    thick = int(np.argmax(sp_))
    offs = (np.arange(ss) + 0.5) / ss - 0.5  # sub-sample offsets in voxels along the thick axis
    # the patches' centres: the surface point in each direction from the centre
    patches = []
    for name, d, r in DE_PATCHES:
        p = _project_to_field(np.asarray([_unit(d) * 30.0]), tubes, n_iter=12)[0]
        patches.append((name, p, float(r)))
    truth = DEPhantom(
        image=None, mask=None, ostia=ph.ostia, wall_mm=wall, noise_sd=float(noise_sd),
        intensities=MappingProxyType(dict(DE_INTENSITIES)), ring_mm=DE_RING_MM, gaps=DE_GAPS,
        patches=tuple(patches),
    )
    I_ = DE_INTENSITIES
    ijk = np.stack(np.meshgrid(*(np.arange(n) for n in dims), indexing="ij"), axis=-1).reshape(-1, 3)
    X = origin + (ijk * sp_) @ R.T
    acc = np.zeros(X.shape[0])
    inside = np.zeros(X.shape[0])
    for o in offs:
        Xs = X + o * sp_[thick] * R[:, thick]
        f = _la_field(Xs, tubes)
        val = np.where(f < 0.0, I_["blood"], I_["background"])
        w = np.flatnonzero((f >= 0.0) & (f < wall))
        if w.size:
            foot = _project_to_field(Xs[w], tubes)  # the wall voxel's endocardial point
            val[w] = np.where(truth.enhanced_at(foot), I_["scar"], I_["wall"])
        acc += val
        inside += f < 0.0
    img = acc / ss
    if noise_sd > 0:
        img = np.hypot(img + rng.normal(0.0, noise_sd, img.size), rng.normal(0.0, noise_sd, img.size))
    image = LabelVolume(
        labels=img.reshape(dims).astype(np.float32), spacing=sp_, origin=origin, direction=R
    )
    mask = LabelVolume(
        labels=(inside.reshape(dims) >= 0.5 * ss).astype(np.uint8), spacing=sp_, origin=origin,
        direction=R,
    )
    return DEPhantom(
        image=image, mask=mask, ostia=truth.ostia, wall_mm=wall, noise_sd=float(noise_sd),
        intensities=truth.intensities, ring_mm=DE_RING_MM, gaps=DE_GAPS, patches=truth.patches,
    )
