"""3D↔2D point location: exact answers from geometry, checked against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from cardiac_unfold.errors import CardiacUnfoldError, MeshError, OptionError
from cardiac_unfold.mapping import locate as L
from cardiac_unfold.mapping.locate import (
    PlanarLocator,
    SurfaceLocator,
    UnfoldMap,
    closest_point_on_triangles,
    locate,
    locate_planar,
)
from cardiac_unfold.mapping.transfer import interpolate
from cardiac_unfold.mesh import Mesh, read_mesh

HAVE_BVH = L.bvh_available()


@pytest.fixture(params=["bvh", "kdtree"], autouse=True)
def backend(request, monkeypatch):
    """Every test here runs on both 3D search back ends (``auto`` resolves to the one under test)."""
    if request.param == "bvh" and not HAVE_BVH:
        pytest.skip("numba is not installed (extra 'fast'): no compiled BVH back end")
    monkeypatch.setattr(L, "bvh_available", lambda: request.param == "bvh")
    monkeypatch.setattr(L, "BVH_MIN_BATCH", 0 if request.param == "bvh" else 10**12)
    return request.param


# ------------------------------------------------------------------------------------------------
# meshes and an independent brute-force reference


def nonuniform_hemisphere(seed: int = 7, radius: float = 10.0):
    """A hemisphere cap (radius 10 mm) with very non-uniform triangles: a sparse uniform point set
    plus a dense cluster (triangle sizes differ by more than 10×), Delaunay in (x, y), lifted."""
    rng = np.random.default_rng(seed)
    sparse = rng.uniform(-0.9, 0.9, (400, 2))
    sparse = sparse[np.hypot(*sparse.T) < 0.85][:60]
    dense = 0.04 * rng.normal(size=(200, 2)) + [0.3, -0.2]
    t = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    P = np.r_[sparse, dense, 0.9 * np.c_[np.cos(t), np.sin(t)]]
    F = Delaunay(P).simplices.astype(np.int64)
    V = radius * np.c_[P, np.sqrt(1.0 - (P**2).sum(1))]
    return V, F


def planar_with_hole(seed: int = 3, flip_half: bool = True):
    """Jittered grid on [0, 10]², Delaunay, faces with centroid within 2 of (5, 5) removed."""
    rng = np.random.default_rng(seed)
    g = np.linspace(0, 10, 21)
    X, Y = np.meshgrid(g, g)
    P = np.c_[X.ravel(), Y.ravel()]
    inner = (P[:, 0] > 0) & (P[:, 0] < 10) & (P[:, 1] > 0) & (P[:, 1] < 10)
    P[inner] += rng.uniform(-0.15, 0.15, (inner.sum(), 2))
    F = Delaunay(P).simplices.astype(np.int64)
    cen = P[F].mean(axis=1)
    F = F[np.hypot(cen[:, 0] - 5, cen[:, 1] - 5) > 2.0]
    if flip_half:  # the locator must not care about orientation
        F[::2] = F[::2, ::-1]
    return P, F


def brute_force_distance(V, F, Q):
    """Distance from each query to the closest triangle, by a different method than the locator's:
    the plane distance when the projection falls inside the triangle, else the minimum over the
    three edges as clamped segments (degenerate triangles: edges only)."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(B - A, C - A)
    ln = np.linalg.norm(n, axis=1)
    ok = ln > 1e-14 * np.linalg.norm(B - A, axis=1) * np.linalg.norm(C - A, axis=1)
    n = n / np.where(ln > 0, ln, 1.0)[:, None]
    out = np.empty(len(Q))
    for i, x in enumerate(Q):
        h = ((x - A) * n).sum(1)
        pr = x - h[:, None] * n
        ins = ok.copy()
        for P0, P1 in ((A, B), (B, C), (C, A)):
            ins &= (np.cross(P1 - P0, pr - P0) * n).sum(1) >= 0
        d = np.where(ins, np.abs(h), np.inf)
        for P0, P1 in ((A, B), (B, C), (C, A)):
            e = P1 - P0
            ee = (e * e).sum(1)
            t = np.clip(((x - P0) * e).sum(1) / np.where(ee > 0, ee, 1.0), 0, 1)
            d = np.minimum(d, np.linalg.norm(x - P0 - t[:, None] * e, axis=1))
        out[i] = d.min()
    return out


def queries_around(V, F, rng, n_near=150, n_far=60, n_vert=60, n_edge=60):
    """Near the surface, far away, close to vertices and close to edges (where the nearest
    triangle changes and the candidate bound is tightest)."""
    f = rng.integers(0, len(F), n_near)
    S = np.einsum("kj,kjd->kd", rng.dirichlet([1, 1, 1], n_near), V[F[f]])
    near = S + rng.normal(scale=0.5, size=S.shape)
    far = rng.normal(scale=80.0, size=(n_far, 3))
    vert = V[rng.integers(0, len(V), n_vert)] + rng.normal(scale=1e-3, size=(n_vert, 3))
    fe = rng.integers(0, len(F), n_edge)
    t = rng.uniform(0, 1, (n_edge, 1))
    E = V[F[fe, 0]] * t + V[F[fe, 1]] * (1 - t)
    edge = E + rng.normal(scale=1e-2, size=E.shape)
    return np.r_[near, far, vert, edge]


def check_hit_consistent(V, F, Q, hit, atol=1e-12):
    """The returned point is the barycentric point of the returned face, at the returned
    distance."""
    P = np.einsum("kj,kjd->kd", hit.bary, V[F[hit.face]])
    np.testing.assert_allclose(P, hit.point, rtol=0, atol=atol)
    np.testing.assert_allclose(
        np.linalg.norm(Q - hit.point, axis=1), hit.distance_mm, rtol=1e-12, atol=atol
    )
    assert (hit.bary >= 0).all() and np.allclose(hit.bary.sum(1), 1.0, rtol=0, atol=1e-14)


# ------------------------------------------------------------------------------------------------
# the closest-point kernel


@pytest.mark.parametrize(
    ("p", "expect"),
    [
        ([-1.0, -1.0, 2.0], [0, 0, 0]),  # vertex region A
        ([3.0, -0.5, 0.0], [1, 0, 0]),  # vertex region B
        ([-0.5, 3.0, 1.0], [0, 1, 0]),  # vertex region C
        ([0.5, -2.0, 1.0], [0.5, 0, 0]),  # edge AB
        ([-2.0, 0.25, -1.0], [0, 0.25, 0]),  # edge AC
        ([1.0, 1.0, 3.0], [0.5, 0.5, 0]),  # edge BC
        ([0.25, 0.25, -4.0], [0.25, 0.25, 0]),  # interior
    ],
)
def test_closest_point_every_region(p, expect):
    # unit right triangle in z = 0: every Voronoi region has a closest point known by hand
    pt, d = closest_point_on_triangles([p], [[0, 0, 0.0]], [[1, 0, 0.0]], [[0, 1, 0.0]])
    np.testing.assert_allclose(pt[0], expect, atol=1e-15)
    assert d[0] == pytest.approx(np.linalg.norm(np.subtract(p, expect)), rel=1e-15)


def test_closest_point_degenerate_triangles():
    # collinear (c beyond b) and a single point: the triangle is the segment [a, c], or the point
    A = np.array([[0, 0, 0.0], [1, 1, 1.0]])
    B = np.array([[1, 0, 0.0], [1, 1, 1.0]])
    C = np.array([[3, 0, 0.0], [1, 1, 1.0]])
    P = np.array([[2.0, 1.0, 0.0], [1.0, 1.0, 3.0]])
    pt, d = closest_point_on_triangles(P, A, B, C)
    np.testing.assert_allclose(pt, [[2, 0, 0], [1, 1, 1]], atol=1e-15)
    np.testing.assert_allclose(d, [1.0, 2.0], rtol=1e-15)


# ------------------------------------------------------------------------------------------------
# SurfaceLocator: exact against brute force


@pytest.mark.parametrize("k0", [1, 8])
def test_surface_matches_brute_force_on_nonuniform_mesh(monkeypatch, k0):
    V, F = nonuniform_hemisphere()
    a = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    assert a.max() / np.median(a) > 10  # really non-uniform: one bound for all would be loose
    monkeypatch.setattr(L, "_K0", k0)  # k0 = 1 forces several rounds of the candidate search
    rng = np.random.default_rng(2024)
    Q = queries_around(V, F, rng)
    hit = SurfaceLocator(V, F).nearest(Q)
    ref = brute_force_distance(V, F, Q)
    # Both are float64 evaluations of the same exact quantity by different formulas; for a 10 mm
    # mesh their rounding differs by a few ulps of the coordinates (~1e-15 mm), far below 1e-12
    # relative for the smallest distances here (~1e-3 mm).
    np.testing.assert_allclose(hit.distance_mm, ref, rtol=1e-12, atol=1e-14)
    check_hit_consistent(V, F, Q, hit)


def test_surface_big_query_batch_uses_sorted_path():
    # > 4096 queries take the spatially sorted path; the answer must not depend on it
    V, F = nonuniform_hemisphere()
    rng = np.random.default_rng(11)
    Q = rng.normal(scale=6.0, size=(5000, 3))
    loc = SurfaceLocator(V, F)
    big = loc.nearest(Q)
    idx = rng.choice(5000, 200, replace=False)
    small = loc.nearest(Q[idx])
    np.testing.assert_array_equal(big.distance_mm[idx], small.distance_mm)
    np.testing.assert_allclose(
        big.distance_mm[idx], brute_force_distance(V, F, Q[idx]), rtol=1e-12, atol=1e-14
    )


def test_surface_points_on_the_surface():
    V, F = nonuniform_hemisphere()
    rng = np.random.default_rng(5)
    f = rng.integers(0, len(F), 500)
    b = rng.dirichlet([1, 1, 1], 500)
    S = np.einsum("kj,kjd->kd", b, V[F[f]])
    hit = locate(V, F, S)
    # on the surface: the distance is rounding only (coordinates ~10 mm → ~1e-15 mm)
    assert hit.distance_mm.max() < 1e-9
    # the returned face contains the point: its barycentric point is the query
    P = np.einsum("kj,kjd->kd", hit.bary, V[F[hit.face]])
    np.testing.assert_allclose(P, S, rtol=0, atol=1e-9)
    # away from edges the face is the one the point was drawn in
    interior = b.min(axis=1) > 1e-6
    assert (hit.face[interior] == f[interior]).all()
    np.testing.assert_allclose(hit.bary[interior], b[interior], rtol=0, atol=1e-9)


def test_surface_rigid_motion_does_not_change_answers():
    V, F = nonuniform_hemisphere()
    rng = np.random.default_rng(99)
    Q = queries_around(V, F, rng, 50, 20, 20, 20)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    t = rng.normal(scale=100.0, size=3)
    h0 = locate(V, F, Q)
    h1 = locate(V @ R.T + t, F, Q @ R.T + t)
    # translating by ~100 mm costs a few ulps of 100 mm in the coordinates (~1e-13 mm)
    np.testing.assert_allclose(h1.distance_mm, h0.distance_mm, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(h1.point, h0.point @ R.T + t, rtol=0, atol=1e-9)


def test_surface_degenerate_and_slivers_match_brute_force():
    # a strip of slivers and two collinear triangles inside a normal mesh
    V = np.array(
        [[0, 0, 0], [4, 0, 0], [8, 0, 0], [0, 4, 0], [4, 4, 0], [8, 4, 0], [4, 1e-9, 0], [2, 0, 0]],
        float,
    )
    F = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [0, 6, 1], [0, 7, 1], [7, 7, 7]])
    rng = np.random.default_rng(1)
    Q = np.r_[rng.uniform(-2, 10, (200, 3)), [[2.0, -1.0, 0.5], [4.0, -1e-3, 0.0]]]
    hit = locate(V, F, Q)
    np.testing.assert_allclose(
        hit.distance_mm, brute_force_distance(V, F, Q), rtol=1e-12, atol=1e-14
    )
    check_hit_consistent(V, F, Q, hit)


def test_surface_max_distance_gives_missing_nan():
    V, F = nonuniform_hemisphere()
    Q = np.array([[0.0, 0.0, 10.5], [0.0, 0.0, 40.0], [0.0, 0.0, 13.0]])
    full = locate(V, F, Q)
    hit = locate(V, F, Q, max_distance_mm=2.0)
    assert hit.face.tolist()[1:] == [-1, -1] and hit.face[0] == full.face[0]
    assert np.isnan(hit.distance_mm[1:]).all() and np.isnan(hit.point[1:]).all()
    assert np.isnan(hit.bary[1:]).all()
    # the facetted cap lies inside the 10 mm sphere, so (0, 0, 10.5) is ≥ 0.5 mm away
    assert hit.distance_mm[0] == full.distance_mm[0] and 0.5 <= hit.distance_mm[0] < 2.0
    assert locate(V, F, Q, max_distance_mm=0).face.tolist() == [-1, -1, -1]


def test_surface_real_atrium_matches_brute_force(shared_data):
    mesh = read_mesh(shared_data("vampy_lasc_b003/models/atrium/atrium.vtp"))
    V, F = mesh.V, mesh.F
    rng = np.random.default_rng(3)
    Q = queries_around(V, F, rng, 60, 20, 20, 20)  # subsampled: brute force is O(queries × faces)
    hit = SurfaceLocator(V, F).nearest(Q)
    # coordinates ~100 mm: rounding ~1e-14 mm; the 1e-3 mm offsets near vertices keep 1e-12 relative
    np.testing.assert_allclose(
        hit.distance_mm, brute_force_distance(V, F, Q), rtol=1e-12, atol=1e-13
    )
    check_hit_consistent(V, F, Q, hit, atol=1e-11)


@pytest.mark.parametrize(
    ("args", "exc", "match"),
    [
        ((np.zeros((3, 2)), [[0, 1, 2]]), MeshError, r"expected \(n, 3\)"),
        ((np.eye(3), [[0, 1, 5]]), MeshError, "refers to vertex 5"),
        ((np.eye(3), [[0, 1, 2, 0]]), MeshError, "triangulate"),
    ],
)
def test_surface_bad_mesh(args, exc, match):
    with pytest.raises(exc, match=match):
        SurfaceLocator(*args)


def test_surface_bad_points():
    loc = SurfaceLocator(np.eye(3), [[0, 1, 2]])
    with pytest.raises(MeshError, match="NaN or inf"):
        loc.nearest([[0, 0, np.nan]])
    with pytest.raises(MeshError, match=r"expected \(k, 3\)"):
        loc.nearest(np.zeros((4, 2)))
    with pytest.raises(MeshError, match="not numeric"):
        loc.nearest([["a", "b", "c"]])
    with pytest.raises(OptionError, match="max_distance_mm"):
        loc.nearest([[0, 0, 0]], max_distance_mm=-1)
    assert issubclass(MeshError, CardiacUnfoldError)


# ------------------------------------------------------------------------------------------------
# PlanarLocator


def test_planar_random_points_in_triangles():
    uv, F = planar_with_hole()
    rng = np.random.default_rng(8)
    f = rng.integers(0, len(F), 3000)
    b = rng.dirichlet([1, 1, 1], 3000)
    P = np.einsum("kj,kjd->kd", b, uv[F[f]])
    hit = PlanarLocator(uv, F).locate(P)
    # Dirichlet barycentrics are never within 1e-9 of an edge here, so the face is unique;
    # barycentrics from a 2×2 inverse of O(1)-conditioned triangles carry ~1e-15 error
    assert b.min() > 1e-9
    np.testing.assert_array_equal(hit.face, f)
    np.testing.assert_allclose(hit.bary, b, rtol=0, atol=1e-12)


def test_planar_outside_and_in_hole_is_minus_one():
    uv, F = planar_with_hole()
    rng = np.random.default_rng(9)
    ang = rng.uniform(0, 2 * np.pi, 200)
    rad = rng.uniform(0, 1.2, 200)  # hole: radius 2 minus the longest edge (~0.7) > 1.2
    hole = np.c_[5 + rad * np.cos(ang), 5 + rad * np.sin(ang)]
    outside = np.r_[
        rng.uniform(-5, -1e-6, (50, 2)),
        rng.uniform(10 + 1e-6, 20, (50, 2)),
        [[5.0, -1e-3], [10.5, 5.0], [-1e-9, 3.0], [np.pi, 1e6]],
    ]
    hit = locate_planar(uv, F, np.r_[hole, outside])
    assert (hit.face == -1).all()
    assert np.isnan(hit.bary).all()


def test_planar_vertices_and_edges_are_found():
    uv, F = planar_with_hole()
    used = np.unique(F)
    hit = PlanarLocator(uv, F).locate(uv[used])  # exactly on vertices, including the boundary
    assert (hit.face >= 0).all()
    np.testing.assert_allclose(
        np.einsum("kj,kjd->kd", hit.bary, uv[F[hit.face]]), uv[used], atol=1e-12
    )
    mid = 0.5 * (uv[F[:, 0]] + uv[F[:, 1]])  # exactly on edges (a boundary edge for some)
    h2 = PlanarLocator(uv, F).locate(mid)
    assert (h2.face >= 0).all()
    np.testing.assert_allclose(np.einsum("kj,kjd->kd", h2.bary, uv[F[h2.face]]), mid, atol=1e-12)


def test_planar_bad_input():
    with pytest.raises(MeshError, match=r"expected \(n, 2\)"):
        PlanarLocator(np.zeros((3, 4)), [[0, 1, 2]])
    with pytest.raises(MeshError, match="no triangle of non-zero area"):
        PlanarLocator(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(MeshError, match="NaN or inf"):
        PlanarLocator([[0, 0], [1, 0], [0, np.inf]], [[0, 1, 2]])
    loc = PlanarLocator([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    with pytest.raises(MeshError, match=r"expected \(k, 2\)"):
        loc.locate(np.zeros((2, 3)))


# ------------------------------------------------------------------------------------------------
# UnfoldMap and barycentric transfer


def test_unfold_planar_map_is_the_affine_map():
    P, F = planar_with_hole(flip_half=False)
    V = np.c_[P, np.zeros(len(P))]
    A = np.array([[0.8, -0.6], [0.5, 1.3]])
    c = np.array([-3.0, 7.0])
    um = UnfoldMap(V, F, P @ A.T + c)  # a linear map is reproduced exactly by a P1 map
    rng = np.random.default_rng(4)
    f = rng.integers(0, len(F), 400)
    S = np.einsum("kj,kjd->kd", rng.dirichlet([1, 1, 1], 400), V[F[f]])
    z = rng.uniform(-3, 3, 400)
    uv, face, dist = um.to_uv(S + np.c_[np.zeros((400, 2)), z])
    np.testing.assert_allclose(uv, S[:, :2] @ A.T + c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist, np.abs(z), rtol=1e-12, atol=1e-14)
    xyz, face2 = um.to_xyz(uv)
    np.testing.assert_allclose(xyz, S, rtol=0, atol=1e-9)


def test_unfold_round_trip_on_a_hemisphere():
    V, F = nonuniform_hemisphere()
    um = UnfoldMap(V, F, V[:, :2])  # (x, y) projection: bijective on the hemisphere
    rng = np.random.default_rng(6)
    f = rng.integers(0, len(F), 1000)
    S = np.einsum("kj,kjd->kd", rng.dirichlet([1, 1, 1], 1000), V[F[f]])
    res = um.to_uv(S)
    np.testing.assert_allclose(res.uv, S[:, :2], rtol=0, atol=1e-9)
    back = um.to_xyz(res.uv)
    # surface point → map → surface: the map is linear per triangle, so only rounding remains
    assert np.linalg.norm(back.xyz - S, axis=1).max() < 1e-6
    # off the surface: the map position is that of the closest surface point
    off = S * 1.05
    hit = um.surface.nearest(off)
    np.testing.assert_allclose(um.to_xyz(um.to_uv(off).uv).xyz, hit.point, rtol=0, atol=1e-6)


def test_linear_field_is_reproduced_by_barycentric_transfer():
    V, F = nonuniform_hemisphere()
    rng = np.random.default_rng(12)
    A = rng.normal(size=(3, 4))
    b = rng.normal(size=4)
    Q = rng.normal(scale=8.0, size=(300, 3))
    hit = SurfaceLocator(V, F).nearest(Q)
    vals = interpolate(V @ A + b, F, hit.face, hit.bary)
    # exact in real arithmetic; rounding of a few terms of size ~10 → 1e-12 absolute is generous
    np.testing.assert_allclose(vals, hit.point @ A + b, rtol=0, atol=1e-12)
    scalar = interpolate((V @ A + b)[:, 0], F, hit.face, hit.bary)
    np.testing.assert_allclose(scalar, vals[:, 0], rtol=0, atol=1e-15)
    # many components per vertex take another code path; same answer
    A12 = rng.normal(size=(3, 12))
    wide = interpolate((V @ A12).reshape(-1, 3, 4), F, hit.face, hit.bary)
    np.testing.assert_allclose(wide.reshape(-1, 12), hit.point @ A12, rtol=0, atol=1e-12)


def test_interpolate_missing_and_errors():
    F = np.array([[0, 1, 2]])
    out = interpolate(np.arange(6.0).reshape(3, 2), F, [0, -1], [[1, 0, 0], [np.nan] * 3])
    assert out[0].tolist() == [0.0, 1.0] and np.isnan(out[1]).all()
    with pytest.raises(MeshError, match="does not belong"):
        interpolate([1.0, 2.0, 3.0], F, [1], [[1, 0, 0]])
    with pytest.raises(MeshError, match=r"expected \(k,\) and \(k, 3\)"):
        interpolate([1.0, 2.0, 3.0], F, [0], [[1, 0]])
    with pytest.raises(MeshError, match="only 2 rows"):
        interpolate([1.0, 2.0], F, [0], [[1, 0, 0]])


def test_unfold_from_mesh_arrays():
    V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    F = [[0, 1, 2]]
    m = Mesh(V, F, point_data={"bullseye": V[:, :2] / 10, "uv3": np.c_[V[:, :2], np.zeros(3)]})
    um = UnfoldMap.from_mesh(m, None)  # no 'uv': falls back to 'bullseye'
    np.testing.assert_allclose(um.to_uv([[5.0, 2.5, 1.0]]).uv, [[0.5, 0.25]], atol=1e-15)
    um3 = UnfoldMap.from_mesh(m, "uv3")  # (n, 3) with a constant third column is accepted
    np.testing.assert_allclose(um3.to_xyz([[2.0, 3.0], [20.0, 0.0]]).xyz[0], [2, 3, 0], atol=1e-15)
    assert um3.to_xyz([[20.0, 0.0]]).face.tolist() == [-1]
    with pytest.raises(MeshError, match="no point array 'uv' or 'bullseye'"):
        UnfoldMap.from_mesh(Mesh(V, F), None)
    with pytest.raises(MeshError, match="no point array 'uv'"):
        UnfoldMap.from_mesh(m)
    bad = Mesh(V, F, point_data={"uv": np.c_[V[:, :2], [0.0, 1.0, 2.0]]})
    with pytest.raises(MeshError, match=r"expected \(n, 2\)"):
        UnfoldMap.from_mesh(bad)
    with pytest.raises(MeshError, match="NaN or inf"):
        UnfoldMap(V, F, [[0, 0], [1, np.nan], [0, 1]])
    with pytest.raises(MeshError, match="has 2 rows"):
        UnfoldMap(V, F, [[0, 0], [1, 0]])


def test_backend_is_the_one_under_test_and_bad_backend(backend):
    V, F = nonuniform_hemisphere()
    loc = SurfaceLocator(V, F)
    loc.nearest(V[:5])
    assert loc.used_backend == backend
    with pytest.raises(OptionError, match="unknown locator backend 'octree'"):
        SurfaceLocator(V, F, backend="octree")


def test_backends_agree_on_a_large_batch_far_and_near(backend):
    # > 4096 queries (the spatially sorted paths), from on the surface to 3 radii away: both back
    # ends evaluate the same float64 kernel on the same closest triangle, so distances agree to
    # rounding; faces may differ only where two triangles are equally close (edges, vertices)
    V, F = nonuniform_hemisphere()
    rng = np.random.default_rng(8)
    Q = np.r_[queries_around(V, F, rng, 3000, 2000, 2000, 2000), rng.normal(scale=30.0, size=(2000, 3))]
    other = "kdtree" if backend == "bvh" else "bvh"
    if other == "bvh" and not HAVE_BVH:
        pytest.skip("numba is not installed")
    a = SurfaceLocator(V, F, backend=backend).nearest(Q)
    b = SurfaceLocator(V, F, backend=other).nearest(Q)
    np.testing.assert_allclose(a.distance_mm, b.distance_mm, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a.point, b.point, rtol=0, atol=1e-9)


def test_auto_backend_switches_on_batch_size(monkeypatch):
    if not HAVE_BVH:
        pytest.skip("numba is not installed (extra 'fast')")
    monkeypatch.setattr(L, "bvh_available", lambda: True)
    monkeypatch.setattr(L, "BVH_MIN_BATCH", 100)
    V, F = nonuniform_hemisphere()
    Q = queries_around(V, F, np.random.default_rng(4))
    loc = SurfaceLocator(V, F)
    small = loc.nearest(Q[:50])
    assert loc.used_backend == "kdtree"
    big = loc.nearest(Q)
    assert loc.used_backend == "bvh"
    np.testing.assert_allclose(big.distance_mm[:50], small.distance_mm, rtol=1e-12, atol=1e-14)


def test_max_distance_zero_finds_points_exactly_on_the_surface():
    # both back ends (the fixture): a vertex and a point inside the triangle are at distance 0
    V = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0]])
    hit = SurfaceLocator(V, [[0, 1, 2]]).nearest([[0.0, 0, 0], [2.0, 3.0, 0.0], [2.0, 3.0, 1e-3]], max_distance_mm=0)
    assert hit.face.tolist() == [0, 0, -1]
    assert hit.distance_mm[:2].tolist() == [0.0, 0.0]
