"""Phantoms: exact geometry, clean topology, truth from the construction, determinism, errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial import cKDTree

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import edge_lengths, face_areas, face_normals, surface_area
from cardiac_unfold.mesh.topology import (
    boundary_loops,
    connected_face_components,
    edge_topology,
    face_adjacency,
    nonmanifold_edges,
    unique_edges,
)

R, DEPTH = 20.0, 30.0
A_SPH, C_SPH, CUT = 20.0, 30.0, 15.0


def paraboloid_area(radius, depth):
    # surface of revolution of z = a r², a = d / R²: A = π/(6a²)·[(1 + 4a²R²)^{3/2} − 1]
    a = depth / radius**2
    return np.pi / (6.0 * a * a) * ((1.0 + 4.0 * a * a * radius**2) ** 1.5 - 1.0)


def spheroid_cap_area(a, c, cut):
    # ∫ 2π r sqrt(1 + r'²) dz with r(z) = a sqrt(1 − z²/c²): the integrand simplifies to
    # 2π sqrt(a²(1 − z²/c²) + a⁴z²/c⁴), smooth on [−c, cut] (the module uses another
    # parameterisation, so this is an independent check)
    val, err = quad(
        lambda z: 2.0 * np.pi * np.sqrt(a * a * (1 - z * z / c**2) + a**4 * z * z / c**4),
        -c,
        cut,
        epsabs=1e-10,
        epsrel=1e-12,
    )
    assert err < 1e-8 * val
    return val


def signed_volume(V, F, ref):
    a, b, c = (V[F[:, k]] - np.asarray(ref, float) for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def min_angles_deg(V, F):
    L = edge_lengths(V, F)  # column k is opposite corner k
    a, b, c = L[:, 0], L[:, 1], L[:, 2]
    cos0 = np.clip((b * b + c * c - a * a) / (2 * b * c), -1, 1)
    cos1 = np.clip((a * a + c * c - b * b) / (2 * a * c), -1, 1)
    A0, A1 = np.degrees(np.arccos(cos0)), np.degrees(np.arccos(cos1))
    return np.minimum(np.minimum(A0, A1), 180.0 - A0 - A1)


def max_circumradius(m):
    L = edge_lengths(m.V, m.F)
    return float((L.prod(axis=1) / (4.0 * face_areas(m.V, m.F))).max())


def assert_clean_surface(m, *, n_loops, min_angle=15.0):
    """Manifold, one component, consistently oriented, no duplicate/degenerate triangles."""
    assert isinstance(m, Mesh)
    assert nonmanifold_edges(m.F).size == 0
    loops = boundary_loops(m.F, m.n_vertices)  # raises on bowtie vertices
    assert len(loops) == n_loops
    assert (connected_face_components(m.F, m.n_vertices) == 0).all()
    _, consistent = face_adjacency(m.F)
    assert consistent.all()
    assert np.unique(np.sort(m.F, axis=1), axis=0).shape[0] == m.n_faces
    assert np.unique(m.F).size == m.n_vertices  # no unreferenced vertex
    # cotangent-Laplacian friendly: no slivers (the samplers give > 20° in practice)
    assert min_angles_deg(m.V, m.F).min() > min_angle
    # Euler characteristic of a sphere with n_loops holes
    n_edges = unique_edges(m.F).shape[0]
    assert m.n_vertices - n_edges + m.n_faces == 2 - n_loops
    return loops


def assert_irregular(m):
    """Not a grid: valences vary and edge lengths spread."""
    E = unique_edges(m.F)
    valence = np.bincount(E.ravel(), minlength=m.n_vertices)
    assert np.unique(valence).size >= 4
    lengths = np.linalg.norm(m.V[E[:, 0]] - m.V[E[:, 1]], axis=1)
    assert lengths.std() / lengths.mean() > 0.12  # measured ≈ 0.22


# ---------------------------------------------------------------------------------------------
# parametric shells and planar patches
# ---------------------------------------------------------------------------------------------

SHELLS = {
    # name: (builder, exact area, max principal curvature κ (1/mm), reference point on rim plane)
    "hemisphere": (
        lambda n, s=0: phantoms.hemisphere(radius_mm=R, n_vertices=n, seed=s),
        2.0 * np.pi * R * R,
        1.0 / R,
        (0.0, 0.0, 0.0),
    ),
    "paraboloid": (
        lambda n, s=0: phantoms.paraboloid(radius_mm=R, depth_mm=DEPTH, n_vertices=n, seed=s),
        paraboloid_area(R, DEPTH),
        2.0 * DEPTH / R**2,
        (0.0, 0.0, DEPTH),
    ),
    "truncated_ellipsoid": (
        lambda n, s=0: phantoms.truncated_ellipsoid(
            semi_axes_mm=(A_SPH, A_SPH, C_SPH), cut_z_mm=CUT, n_vertices=n, seed=s
        ),
        spheroid_cap_area(A_SPH, C_SPH, CUT),
        C_SPH / A_SPH**2,
        (0.0, 0.0, CUT),
    ),
}


def test_paraboloid_closed_form_matches_quadrature():
    # the two forms in the docstring agree, and agree with direct quadrature
    a = DEPTH / R**2
    alt = np.pi * R / (6 * DEPTH**2) * ((R * R + 4 * DEPTH**2) ** 1.5 - R**3)
    num = quad(lambda r: 2 * np.pi * r * np.sqrt(1 + (2 * a * r) ** 2), 0, R)[0]
    assert paraboloid_area(R, DEPTH) == pytest.approx(alt, rel=1e-12)
    assert paraboloid_area(R, DEPTH) == pytest.approx(num, rel=1e-10)


@pytest.mark.parametrize("name", list(SHELLS))
def test_shell_area_converges_from_below(name):
    build, exact, kappa, _ = SHELLS[name]
    deficits = []
    for n in (1000, 4000):
        m = build(n)
        deficit = (exact - surface_area(m.V, m.F)) / exact
        # Inscribed flat triangles under-estimate a convex surface. For a triangle with sides
        # a, b, c on a sphere of radius 1/κ, flat/spherical area ≈ 1 − (5/24)·κ²·mean(a²)
        # (L'Huilier's excess expansion plus chord shortening), ≤ 1 − (5/8)(κρ)² with ρ the
        # circumradius. We bound it by (κ_max ρ_max)² (looser, covers non-umbilic shapes), plus
        # nothing for the rim since the rim vertices are exactly on the analytic rim.
        assert 0.0 < deficit < (kappa * max_circumradius(m)) ** 2 + 1e-9
        deficits.append(deficit)
    # measured at the default 4000 vertices: 4.5e-4 (hemisphere), 4.1e-4 (paraboloid),
    # 5.9e-4 (truncated ellipsoid); the brief asks for < 1 %, we hold 0.2 %.
    assert deficits[1] < 2e-3
    # O(h²): 4x the vertices, h/2, error /4 (sampling noise allowed)
    assert deficits[1] < deficits[0] / 2.5


@pytest.mark.parametrize("name", list(SHELLS))
def test_shell_topology_orientation_irregularity(name):
    build, _, _, ref = SHELLS[name]
    m = build(3000)
    assert abs(m.n_vertices - 3000) < 0.1 * 3000
    assert_clean_surface(m, n_loops=1)
    assert_irregular(m)
    # outward normals: the cone from the centre of the rim plane encloses positive volume
    assert signed_volume(m.V, m.F, ref) > 0


def test_hemisphere_vertices_exactly_on_sphere_and_rim():
    m = phantoms.hemisphere(radius_mm=R, n_vertices=2000)
    loop = boundary_loops(m.F, m.n_vertices)[0]
    np.testing.assert_allclose(np.linalg.norm(m.V, axis=1), R, rtol=1e-13)
    np.testing.assert_array_equal(m.V[loop, 2], 0.0)
    inner = np.setdiff1d(np.arange(m.n_vertices), loop)
    assert (m.V[inner, 2] > 0).all()
    # rim spacing matched to the interior: rim edges within the interior edge-length range
    rim = np.linalg.norm(m.V[loop] - m.V[np.roll(loop, -1)], axis=1)
    E = unique_edges(m.F)
    ell = np.linalg.norm(m.V[E[:, 0]] - m.V[E[:, 1]], axis=1)
    assert 0.7 < rim.mean() / ell.mean() < 1.3


def test_paraboloid_and_spheroid_on_their_surfaces():
    m = phantoms.paraboloid(radius_mm=R, depth_mm=DEPTH, n_vertices=2000)
    r = np.hypot(m.V[:, 0], m.V[:, 1])
    np.testing.assert_allclose(m.V[:, 2], DEPTH * (r / R) ** 2, atol=1e-10)
    loop = boundary_loops(m.F, m.n_vertices)[0]
    np.testing.assert_allclose(r[loop], R, rtol=1e-13)
    assert m.V[:, 2].max() == pytest.approx(DEPTH, abs=1e-12)

    m = phantoms.truncated_ellipsoid(
        semi_axes_mm=(A_SPH, A_SPH, C_SPH), cut_z_mm=CUT, n_vertices=2000
    )
    q = (m.V[:, 0] ** 2 + m.V[:, 1] ** 2) / A_SPH**2 + m.V[:, 2] ** 2 / C_SPH**2
    np.testing.assert_allclose(q, 1.0, atol=1e-12)
    loop = boundary_loops(m.F, m.n_vertices)[0]
    np.testing.assert_array_equal(m.V[loop, 2], CUT)
    assert m.V[:, 2].max() == CUT
    # more than half of the spheroid is kept (Karim et al. 2014)
    assert m.V[:, 2].min() == pytest.approx(-C_SPH, abs=0.5)


def test_disc_area_is_the_inscribed_polygon_and_normals_up():
    m = phantoms.disc(radius_mm=R, n_vertices=2000)
    loop = assert_clean_surface(m, n_loops=1)[0]
    assert_irregular(m)
    np.testing.assert_array_equal(m.V[:, 2], 0.0)
    np.testing.assert_allclose(np.hypot(m.V[loop, 0], m.V[loop, 1]), R, rtol=1e-13)
    assert (face_normals(m.V, m.F)[:, 2] > 0.999999).all()
    k = loop.size
    # the triangulation covers exactly the boundary polygon (exact up to rounding) ...
    polygon = 0.5 * k * R * R * np.sin(2 * np.pi / k)
    assert surface_area(m.V, m.F) == pytest.approx(polygon, rel=1e-12)
    # ... which misses (2π/k)²/6 of πR²: 5e-4 at the default resolution
    assert 0 < 1 - surface_area(m.V, m.F) / (np.pi * R * R) < 1e-3


def test_square_exact_sides_corners_area():
    side = 40.0
    m = phantoms.square(side_mm=side, n_vertices=2000)
    loop = assert_clean_surface(m, n_loops=1)[0]
    assert_irregular(m)
    assert surface_area(m.V, m.F) == pytest.approx(side * side, rel=1e-12)
    assert (face_normals(m.V, m.F)[:, 2] > 0.999999).all()
    B = m.V[loop]
    on_side = (
        np.isclose(B[:, 0], 0)
        | np.isclose(B[:, 0], side)
        | np.isclose(B[:, 1], 0)
        | (np.isclose(B[:, 1], side))
    )
    assert on_side.all()
    on_side_exact = (B[:, 0] == 0) | (B[:, 0] == side) | (B[:, 1] == 0) | (B[:, 1] == side)
    assert on_side_exact.all()
    for corner in ([0, 0], [side, 0], [side, side], [0, side]):
        assert (np.all(B[:, :2] == corner, axis=1)).sum() == 1
    assert m.V[:, :2].min() == 0 and m.V[:, :2].max() == side


@pytest.mark.parametrize(
    "name", ["hemisphere", "paraboloid", "truncated_ellipsoid", "disc", "square"]
)
def test_deterministic_under_seed(name):
    build = getattr(phantoms, name)
    a, b, c = (
        build(n_vertices=500, seed=7),
        build(n_vertices=500, seed=7),
        build(n_vertices=500, seed=8),
    )
    np.testing.assert_array_equal(a.V, b.V)
    np.testing.assert_array_equal(a.F, b.F)
    assert a.V.shape != c.V.shape or not np.array_equal(a.V, c.V)


def test_resolution_follows_n_vertices():
    for n in (300, 1200, 5000):
        m = phantoms.hemisphere(n_vertices=n)
        assert abs(m.n_vertices - n) < 0.1 * n


# ---------------------------------------------------------------------------------------------
# left atrium
# ---------------------------------------------------------------------------------------------

PV = ("LSPV", "LIPV", "RSPV", "RIPV")


@pytest.fixture(scope="module")
def la_closed():
    return phantoms.la(closed=True)


@pytest.fixture(scope="module")
def la_open():
    return phantoms.la(closed=False)


def test_la_frame_and_ostia(la_closed):
    ph = la_closed
    assert set(ph.ostia) == {"LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    for name, o in ph.ostia.items():
        assert o.name == name
        assert np.linalg.norm(o.normal) == pytest.approx(1.0)
        # the normal points out of the body: the ostium centre is outside the origin-centred body
        assert o.normal @ o.center > 0
    # LPS: left veins +x, right veins −x, all posterior (+y); superior above inferior
    for side, sign in (("L", 1), ("R", -1)):
        sup, inf = ph.ostia[f"{side}SPV"], ph.ostia[f"{side}IPV"]
        assert sign * sup.center[0] > 10 and sign * inf.center[0] > 10
        assert sup.center[1] > 5 and inf.center[1] > 5
        assert sup.center[2] > inf.center[2] + 10
        assert sign * sup.normal[0] > 0.5 and sup.normal[1] > 0.3  # outward and backwards
    for name in PV:
        assert 2 * ph.ostia[name].radius_mm == pytest.approx(12.0)
    laa = ph.ostia["LAA"]
    assert laa.center[0] > 0 and laa.center[1] < 0 and laa.center[2] > 0
    assert laa.radius_mm > ph.ostia["LSPV"].radius_mm
    assert ph.mv.normal[1] < 0 and ph.mv.normal[2] < 0 and ph.mv.normal[0] == 0
    assert 25.0 <= 2 * ph.mv.radius_mm <= 30.0
    # body about 45 x 35 x 35 mm: the extent along x without the veins
    body = ph.mesh.V[ph.mesh.point_data["autolabels"] == 36]
    assert 40 < np.ptp(body[np.abs(body[:, 1]) < 3, 0]) < 50


def test_la_closed_surface(la_closed):
    m = la_closed.mesh
    assert_clean_surface(m, n_loops=0)
    assert_irregular(m)
    assert signed_volume(m.V, m.F, (0, 0, 0)) > 0  # outward normals
    assert 2500 < m.n_vertices < 8000  # edge_mm = 1.5 over ≈ 8 000 mm²
    E = unique_edges(m.F)
    mean_edge = np.linalg.norm(m.V[E[:, 0]] - m.V[E[:, 1]], axis=1).mean()
    assert mean_edge == pytest.approx(1.5, rel=0.15)


def test_la_autolabels(la_closed):
    m = la_closed.mesh
    lab = m.point_data["autolabels"]
    assert lab.dtype == np.int64
    expected = dict(phantoms.LASC_LABELS)
    assert expected == {"body": 36, "LAA": 37, "RIPV": 76, "RSPV": 77, "LIPV": 78, "LSPV": 79}
    assert set(np.unique(lab).tolist()) == set(expected.values())
    for name, o in la_closed.ostia.items():
        sel = lab == expected[name]
        assert sel.sum() > 50
        assert ((m.V[sel] - o.center) @ o.normal > 0).all()  # beyond the ostium plane
        if name in PV:  # straight tubes: within 1.5 radii of the axis ray
            d = m.V[sel] - o.center
            radial = np.linalg.norm(d - np.outer(d @ o.normal, o.normal), axis=1)
            assert radial.max() < 1.5 * o.radius_mm
            assert np.median(radial) == pytest.approx(o.radius_mm, rel=0.05)
        # body vertices do not reach into a vein beyond its ostium
        body = m.V[lab == 36]
        d = body - o.center
        radial = np.linalg.norm(d - np.outer(d @ o.normal, o.normal), axis=1)
        assert not ((d @ o.normal > 0.5) & (radial < o.radius_mm)).any()


def test_la_open_loops_match_ostia(la_open, la_closed):
    m = la_open.mesh
    loops = assert_clean_surface(m, n_loops=6)
    assert_irregular(m)
    # MV first (loops are sorted longest first) and clearly the longest
    mv_loop = loops[0]
    assert np.linalg.norm(m.V[mv_loop].mean(axis=0) - la_open.mv.center) < 3.0
    assert np.abs((m.V[mv_loop] - la_open.mv.center) @ la_open.mv.normal).max() < 2.5
    assert mv_loop.size > 1.4 * max(lp.size for lp in loops[1:])
    matched = set()
    for lp in loops[1:]:
        c = m.V[lp].mean(axis=0)
        name, o = min(la_open.ostia.items(), key=lambda kv: np.linalg.norm(c - kv[1].center))
        assert np.linalg.norm(c - o.center) < 3.0, name
        # the cut sits on the ostium plane (one edge length on the body side)
        assert np.abs((m.V[lp] - o.center) @ o.normal).max() < 2.5
        matched.add(name)
    assert matched == set(la_open.ostia)
    # nothing beyond the MV plane, nothing labelled vein; index map back to the closed mesh
    assert ((m.V - la_open.mv.center) @ la_open.mv.normal <= 0).all()
    assert (m.point_data["autolabels"] == 36).all()
    sid = m.point_data["source_id"]
    assert sid.dtype == np.int64
    np.testing.assert_array_equal(m.V, la_closed.mesh.V[sid])
    # faces of the open mesh are faces of the closed one
    closed_faces = {tuple(f) for f in np.sort(la_closed.mesh.F, axis=1).tolist()}
    assert all(tuple(f) in closed_faces for f in np.sort(sid[m.F], axis=1).tolist())
    assert signed_volume(m.V, m.F, la_open.mv.center) > 0  # still outward


def test_la_deterministic_and_seeded():
    a = phantoms.la(closed=True, edge_mm=3.0, seed=0)
    b = phantoms.la(closed=True, edge_mm=3.0, seed=0)
    c = phantoms.la(closed=True, edge_mm=3.0, seed=1)
    np.testing.assert_array_equal(a.mesh.V, b.mesh.V)
    np.testing.assert_array_equal(a.mesh.F, b.mesh.F)
    assert a.mesh.V.shape != c.mesh.V.shape or not np.array_equal(a.mesh.V, c.mesh.V)
    for name in a.ostia:  # the geometry itself does not depend on the seed
        np.testing.assert_array_equal(a.ostia[name].center, c.ostia[name].center)
    o = phantoms.la(closed=False, edge_mm=3.0, seed=1)
    assert_clean_surface(o.mesh, n_loops=6)


def test_la_dataclasses_frozen(la_closed):
    with pytest.raises(AttributeError):
        la_closed.mv = None
    with pytest.raises(ValueError):
        la_closed.mv.center[0] = 1.0
    with pytest.raises(TypeError):
        la_closed.ostia["X"] = la_closed.mv


# ---------------------------------------------------------------------------------------------
# LV / RV
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lvrv():
    return phantoms.lv_rv()


def test_lv_rv_axes_and_surfaces(lvrv):
    ph = lvrv
    np.testing.assert_allclose(ph.long_axis, [0, 0, 1])
    np.testing.assert_allclose(ph.septum_dir, [-1, 0, 0])
    np.testing.assert_allclose(ph.anterior_dir, np.cross(ph.long_axis, ph.septum_dir))
    np.testing.assert_allclose(ph.anterior_dir, [0, -1, 0])  # z × (−x) = −y
    np.testing.assert_allclose(ph.apex, [0, 0, 0])
    np.testing.assert_allclose(ph.base_center, [0, 0, ph.length_mm])
    assert 70 <= ph.length_mm <= 80

    lv = ph.lv
    (loop,) = assert_clean_surface(lv, n_loops=1)
    assert_irregular(lv)
    assert abs(lv.n_vertices - 6000) < 600
    np.testing.assert_array_equal(lv.V[loop, 2], ph.length_mm)
    np.testing.assert_allclose(np.hypot(lv.V[loop, 0], lv.V[loop, 1]), 25.0, rtol=1e-12)
    assert lv.V[:, 2].min() == pytest.approx(0.0, abs=0.3)  # apex
    assert lv.V[:, 2].max() == ph.length_mm
    assert signed_volume(lv.V, lv.F, ph.base_center) > 0  # outward
    np.testing.assert_array_equal(lv.point_data["true_aha_16"], ph.true_segments_16)
    np.testing.assert_array_equal(lv.point_data["true_aha_17"], ph.true_segments_17)
    np.testing.assert_array_equal(ph.true_segments, ph.true_segments_17)

    rv = ph.rv
    assert_clean_surface(rv, n_loops=1)
    assert_irregular(rv)
    # on the septal (−x) side, outside the LV, shorter than the LV
    assert (rv.V[:, 0] < 0).all()
    d, _ = cKDTree(lv.V).query(rv.V)
    assert d.min() > 7.0  # 8 mm "wall" between the LV endocardium and the RV insertions
    assert rv.V[:, 2].min() == pytest.approx(0.25 * ph.length_mm)
    assert rv.V[:, 2].max() == pytest.approx(ph.length_mm)


def test_rv_insertion_angles(lvrv):
    ph = lvrv
    assert ph.anterior_insertion_deg == 60.0 and ph.inferior_insertion_deg == -60.0
    V = ph.rv.V
    alpha = np.degrees(np.arctan2(V @ ph.anterior_dir, V @ ph.septum_dir))
    ins = ph.rv.point_data["insertion"]
    assert (ins == 1).sum() > 10 and (ins == -1).sum() > 10
    np.testing.assert_allclose(alpha[ins == 1], 60.0, atol=1e-9)
    np.testing.assert_allclose(alpha[ins == -1], -60.0, atol=1e-9)
    assert alpha.max() == pytest.approx(60.0) and alpha.min() == pytest.approx(-60.0)
    # the insertion edges are where the RV meets the "epicardium": closer to the LV than the
    # middle of the free wall
    d, _ = cKDTree(ph.lv.V).query(V)
    upper = V[:, 2] > 0.6 * ph.length_mm
    assert d[(ins != 0) & upper].max() < d[(np.abs(alpha) < 20) & upper].min()


def test_true_segments_present_and_placed(lvrv):
    ph = lvrv
    s16, s17, V = ph.true_segments_16, ph.true_segments_17, ph.lv.V
    assert s16.dtype == np.int64 and s17.dtype == np.int64
    assert set(np.unique(s16).tolist()) == set(range(1, 17))
    assert set(np.unique(s17).tolist()) == set(range(1, 18))
    assert (V[s16 == 1, 1] < 0).all()  # anterior = a × s = −y
    assert (V[np.isin(s16, [4, 10, 15]), 1] > 0).all()  # inferior = +y
    assert (V[np.isin(s16, [2, 3, 8, 9, 14]), 0] < 0).all()  # septal = −x (towards the RV)
    assert (V[np.isin(s16, [5, 6, 11, 12, 16]), 0] > 0).all()  # lateral = +x
    eta = V[:, 2] / ph.length_mm
    assert (eta[s16 <= 6] >= 2 / 3).all() and (eta[s16 >= 13] < 1 / 3).all()
    assert (eta[s17 == 17] < ph.apex_cap_fraction).all()
    np.testing.assert_array_equal(s17[s17 != 17], s16[s17 != 17])
    assert 0.05 < ph.near_border.mean() < 0.35


def test_true_segments_are_stable_away_from_borders(lvrv):
    # a 2° rotation about the long axis or a 1 %·L shift does not change the truth for vertices
    # marked away from the borders (3°, 2 %·L)
    ph = lvrv
    keep = ~ph.near_border
    for deg in (-2.0, 2.0):
        t = np.radians(deg)
        Rz = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
        moved = ph.segments_at(ph.lv.V @ Rz.T)
        np.testing.assert_array_equal(moved[keep], ph.true_segments_17[keep])
    for dz in (-0.01, 0.01):
        moved = ph.segments_at(ph.lv.V + [0, 0, dz * ph.length_mm], n_segments=16)
        np.testing.assert_array_equal(moved[keep], ph.true_segments_16[keep])
    # and the border band really contains the changes
    t = np.radians(5.0)
    Rz = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    assert (ph.segments_at(ph.lv.V @ Rz.T) != ph.true_segments_17).any()


def test_aha_definition_by_hand():
    # (alpha from s, height fraction) -> segment, insertions at ±60°
    cases = [
        (90, 0.8, 1),
        (30, 0.8, 2),
        (-30, 0.8, 3),
        (-90, 0.8, 4),
        (-150, 0.8, 5),
        (150, 0.8, 6),
        (90, 0.5, 7),
        (30, 0.5, 8),
        (-30, 0.5, 9),
        (-90, 0.5, 10),
        (-150, 0.5, 11),
        (150, 0.5, 12),
        (90, 0.2, 13),
        (0, 0.2, 14),
        (-90, 0.2, 15),
        (180, 0.2, 16),
        (10, 0.05, 17),
    ]
    a, e, want = (np.array(x, dtype=float) for x in zip(*cases))
    np.testing.assert_array_equal(phantoms.aha_segments(a, e), want.astype(np.int64))
    got16 = phantoms.aha_segments(a, e, n_segments=16)
    np.testing.assert_array_equal(got16[:-1], want[:-1])
    assert got16[-1] == 14
    # h = 45°: the free wall (270°) is split into 67.5° sectors; the apical warp maps the septum
    # [−45°, 45°] onto [−60°, 60°], so apical septal 14 spans α ∈ [−33.75°, 33.75°)
    kw = dict(insertion_half_angle_deg=45.0)
    np.testing.assert_array_equal(
        phantoms.aha_segments([44, 46, 112, 113, 179, 181], [0.9] * 6, **kw), [2, 1, 1, 6, 6, 5]
    )
    np.testing.assert_array_equal(
        phantoms.aha_segments([33, 34, -33, -34, 120, -120], [0.2] * 6, **kw),
        [14, 13, 14, 15, 13, 15],
    )
    # an offset rotates everything, and the septum is split at the bisector of the insertions
    np.testing.assert_array_equal(
        phantoms.aha_segments([9, 11, 69, 71], [0.5] * 4, insertion_offset_deg=10.0), [9, 8, 8, 7]
    )


def test_lv_rv_asymmetric_insertions():
    ph = phantoms.lv_rv(n_vertices=1500, insertion_half_angle_deg=45.0, insertion_offset_deg=10.0)
    assert ph.anterior_insertion_deg == 55.0 and ph.inferior_insertion_deg == -35.0
    V = ph.rv.V
    alpha = np.degrees(np.arctan2(V @ ph.anterior_dir, V @ ph.septum_dir))
    assert alpha.max() == pytest.approx(55.0) and alpha.min() == pytest.approx(-35.0)
    a = ph.angle_deg
    s = ph.true_segments_16
    ok = ~ph.near_border & (ph.height_fraction >= 2 / 3)
    assert (s[ok & (a > 10) & (a < 55)] == 2).all()
    assert (s[ok & (a > -35) & (a < 10)] == 3).all()
    assert (s[ok & (a > 55) & (a < 55 + 67.5)] == 1).all()
    assert_clean_surface(ph.rv, n_loops=1)


def test_lv_rv_deterministic():
    a, b = phantoms.lv_rv(n_vertices=800, seed=3), phantoms.lv_rv(n_vertices=800, seed=3)
    c = phantoms.lv_rv(n_vertices=800, seed=4)
    np.testing.assert_array_equal(a.lv.V, b.lv.V)
    np.testing.assert_array_equal(a.rv.F, b.rv.F)
    assert a.lv.V.shape != c.lv.V.shape or not np.array_equal(a.lv.V, c.lv.V)


# ---------------------------------------------------------------------------------------------
# registry
# ---------------------------------------------------------------------------------------------


def test_make_phantom_every_name():
    assert set(phantoms.PHANTOM_NAMES) == {
        "hemisphere",
        "paraboloid",
        "truncated_ellipsoid",
        "disc",
        "square",
        "la_open",
        "la_closed",
        "lv",
        "rv",
    }
    arrays = {
        "la_open": {"autolabels", "source_id"},
        "la_closed": {"autolabels"},
        "lv": {"true_aha_16", "true_aha_17", "near_aha_border"},
        "rv": {"insertion"},
    }
    for name in phantoms.PHANTOM_NAMES:
        res = 3.0 if name.startswith("la_") else 400
        m = phantoms.make_phantom(name, resolution=res, seed=1)
        assert isinstance(m, Mesh) and m.n_faces > 100, name
        assert arrays.get(name, set()) <= set(m.point_data), name
        assert edge_topology(m.F).face_count.max() <= 2
    default = phantoms.make_phantom("disc")
    assert abs(default.n_vertices - 2000) < 200
    np.testing.assert_array_equal(
        phantoms.make_phantom("square", resolution=400.0, seed=1).V,
        phantoms.square(n_vertices=400, seed=1).V,
    )
    np.testing.assert_array_equal(
        phantoms.get("hemisphere", radius_mm=5.0, n_vertices=300).V,
        phantoms.hemisphere(radius_mm=5.0, n_vertices=300).V,
    )


# ---------------------------------------------------------------------------------------------
# bad parameters
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: phantoms.hemisphere(n_vertices=10), "n_vertices=10 is out of range"),
        (lambda: phantoms.hemisphere(n_vertices=100.5), "expected an integer"),
        (lambda: phantoms.hemisphere(radius_mm=-1.0), "radius_mm=-1.0; expected a positive"),
        (lambda: phantoms.disc(radius_mm=float("nan")), "radius_mm=nan"),
        (lambda: phantoms.square(side_mm=0), "side_mm=0"),
        (lambda: phantoms.paraboloid(depth_mm=-3), "depth_mm=-3"),
        (lambda: phantoms.truncated_ellipsoid(cut_z_mm=30.0), "cut_z_mm=30.0 is out of range"),
        (lambda: phantoms.truncated_ellipsoid(cut_z_mm=-31.0), "cut_z_mm=-31.0 is out of range"),
        (lambda: phantoms.truncated_ellipsoid(cut_z_mm=29.99), "too small for n_vertices"),
        (lambda: phantoms.truncated_ellipsoid(semi_axes_mm=(20, 25, 30)), "only spheroids"),
        (lambda: phantoms.truncated_ellipsoid(semi_axes_mm=(20, 20)), "three positive numbers"),
        (lambda: phantoms.hemisphere(seed=-1), "seed=-1; expected a non-negative integer"),
        (lambda: phantoms.la(edge_mm=0.1), "edge_mm=0.1 is out of range"),
        (lambda: phantoms.la(edge_mm=4.0), "edge_mm=4.0 is out of range.*carinas"),
        (lambda: phantoms.la(closed="yes"), "closed='yes'; expected True or False"),
        (lambda: phantoms.lv_rv(insertion_half_angle_deg=95.0), "insertion_half_angle_deg=95.0"),
        (lambda: phantoms.lv_rv(insertion_offset_deg=45.0), "insertion_offset_deg=45.0"),
        (lambda: phantoms.lv_rv(apex_cap_fraction=0.5), "apex_cap_fraction=0.5"),
        (lambda: phantoms.lv_rv(base_radius_mm=70.0), "base_radius_mm=70.0 is too large"),
        (lambda: phantoms.aha_segments([0], [0.5], n_segments=18), "n_segments=18"),
        (lambda: phantoms.make_phantom("atrium"), "unknown phantom 'atrium'; expected one of"),
        (lambda: phantoms.get("sphere"), "unknown phantom 'sphere'"),
        (lambda: phantoms.get("disc", edge_mm=2.0), "phantom 'disc'.*options are radius_mm"),
        (lambda: phantoms.get("la_open", closed=True), "fixes 'closed'"),
        (lambda: phantoms.make_phantom("hemisphere", resolution=2.5), "n_vertices=2.5"),
    ],
)
def test_bad_parameters(call, match):
    with pytest.raises(OptionError, match=match):
        call()


def test_open_la_names_its_loops_like_an_opened_la():
    from cardiac_unfold.anatomy import OSTIUM_CODES
    from cardiac_unfold.mesh.topology import boundary_loops

    ph = phantoms.la(closed=False, edge_mm=2.0)
    code = ph.mesh.point_data["ostium"]
    loops = boundary_loops(ph.mesh.F, ph.mesh.n_vertices)
    assert (code[loops[0]] == OSTIUM_CODES["MV"]).all()  # the longest loop is the MV rim
    names = {v: k for k, v in OSTIUM_CODES.items()}
    seen = set()
    for lp in loops[1:]:
        (c,) = np.unique(code[lp])
        name = names[int(c)]
        # each hole is named after the ostium it was cut at (centroid within 3 mm, see above)
        assert np.linalg.norm(ph.mesh.V[lp].mean(axis=0) - ph.ostia[name].center) < 3.0
        seen.add(name)
    assert seen == {"LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    on_loop = np.zeros(ph.mesh.n_vertices, bool)
    on_loop[np.concatenate(loops)] = True
    assert (code[~on_loop] == 0).all()


@pytest.mark.parametrize("edge_mm", [1.5, 3.0])
def test_open_la_is_the_analytic_cut_checked_without_the_projects_topology(edge_mm):
    # The open phantom is built with prepare.cut.prune_cut, itself under test. Independent check:
    # (1) its faces are the closed phantom's faces with no vertex labelled vein/LAA and none
    #     beyond the MV plane (the documented rule, applied here directly), minus the few
    #     triangles the cleaning drops (ears, bowtie fans): measured 2 of 3 975 (1.5 mm), 3 of
    #     926 (3 mm), asserted ≤ 1 %, each touching the rule's own cut boundary;
    # (2) its topology, counted here with plain edge counting and scipy's connected components:
    #     one piece, every boundary vertex on exactly two boundary edges (simple loops), six
    #     loops, Euler characteristic V − E + F = 2 − 6 (a sphere with six holes).
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    closed = phantoms.la(closed=True, edge_mm=edge_mm)
    open_ = phantoms.la(closed=False, edge_mm=edge_mm)
    V, F = closed.mesh.V, closed.mesh.F
    lab = closed.mesh.point_data["autolabels"]
    drop = (lab != phantoms.LASC_LABELS["body"]) | ((V - closed.mv.center) @ closed.mv.normal > 0)
    rule = ~drop[F].any(axis=1)
    key = {tuple(f): i for i, f in enumerate(np.sort(F, axis=1).tolist())}
    sid = open_.mesh.point_data["source_id"]
    kept = np.array([key[tuple(f)] for f in np.sort(sid[open_.mesh.F], axis=1).tolist()])
    assert rule[kept].all()  # nothing outside the rule
    extra = np.setdiff1d(np.flatnonzero(rule), kept)
    assert extra.size <= 0.01 * rule.sum(), extra.size
    cut_edge_vertex = np.zeros(len(V), bool)  # vertices of the rule's faces that touch a dropped one
    cut_edge_vertex[np.unique(F[~rule])] = True
    assert cut_edge_vertex[F[extra]].any(axis=1).all()

    m = open_.mesh
    E = np.sort(np.r_[m.F[:, [0, 1]], m.F[:, [1, 2]], m.F[:, [2, 0]]], axis=1)
    edges, count = np.unique(E, axis=0, return_counts=True)
    assert set(count.tolist()) == {1, 2}  # manifold: each edge in one or two triangles
    bnd = edges[count == 1]
    deg = np.bincount(bnd.ravel(), minlength=m.n_vertices)
    assert set(np.unique(deg).tolist()) == {0, 2}  # no bowtie vertex
    n = m.n_vertices
    adj = sp.coo_matrix((np.ones(len(bnd)), (bnd[:, 0], bnd[:, 1])), shape=(n, n))
    _, comp = connected_components(adj, directed=False)
    assert len(np.unique(comp[deg == 2])) == 6  # six boundary loops
    tri = sp.coo_matrix((np.ones(3 * len(m.F)), (np.repeat(np.arange(len(m.F)), 3), m.F.ravel())))
    assert connected_components(tri @ tri.T, directed=False)[0] == 1  # one piece
    assert n - len(edges) + len(m.F) == 2 - 6
