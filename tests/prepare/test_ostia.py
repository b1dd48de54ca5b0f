"""Ostium finding by geodesic rings: exact ring geometry, the LA phantom, real veins, errors."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError, MissingDependencyError, OptionError
from cardiac_unfold.mesh import Mesh, read_mesh
from cardiac_unfold.mesh.topology import unique_edges
from cardiac_unfold.prepare.ostia import (
    OstiumFinder,
    _ring_at,
    _superlevel_forest,
    find_ostium,
    profile_slope,
    ring_profile,
)

VEINS = ("LSPV", "LIPV", "RSPV", "RIPV")


@pytest.fixture(scope="module")
def phantom():
    return phantoms.la(closed=True, edge_mm=1.5)


@pytest.fixture(scope="module")
def finder(phantom):
    return OstiumFinder(phantom.mesh)


def _tube(n_around=24, n_along=30, radius=5.0, length=30.0):
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, length, n_along)
    A, Z = np.meshgrid(a, z)
    V = np.c_[radius * np.cos(A.ravel()), radius * np.sin(A.ravel()), Z.ravel()]
    F = []
    for i in range(n_along - 1):
        for j in range(n_around):
            p, q = i * n_around + j, i * n_around + (j + 1) % n_around
            F += [[p, q, p + n_around], [q, q + n_around, p + n_around]]
    return Mesh(V, np.asarray(F))


def test_ring_profile_of_a_tube_is_its_polygon_radius():
    # d = height along a tube: every level set is the 24-gon section, whose perimeter is
    # 2 n R sin(π/n); the profile must return exactly that / 2π (linear interpolation is exact
    # for a linear field).
    m = _tube()
    d = m.V[:, 2].copy()
    levels = np.array([3.3, 10.0, 17.77, 25.1])
    r = ring_profile(m.V, m.F, d, levels)
    n, R = 24, 5.0
    np.testing.assert_allclose(r, n * R * np.sin(np.pi / n) / np.pi, rtol=1e-12)
    # the cached-edges call gives the same
    np.testing.assert_allclose(ring_profile(m.V, m.F, d, levels, edges=unique_edges(m.F)), r)


def test_ring_profile_takes_the_largest_part_when_the_level_set_falls_apart():
    # two separate tubes along z with d = height: every level cuts both, {d > t} is two parts and
    # the body is the larger one (the 24-gon tube of radius 5, listed second so that the
    # lowest-vertex tie rule cannot pick it by accident), not the 12-gon tube of radius 3
    small, big = _tube(n_around=12, radius=3.0), _tube()
    m = Mesh(np.r_[small.V + [20.0, 0, 0], big.V], np.r_[small.F, big.F + small.V.shape[0]])
    levels = np.array([3.3, 10.0, 17.77, 25.1])
    r = ring_profile(m.V, m.F, m.V[:, 2].copy(), levels)
    np.testing.assert_allclose(r, 24 * 5.0 * np.sin(np.pi / 24) / np.pi, rtol=1e-12)


def test_ring_profile_is_the_per_level_ring_bit_for_bit(phantom, finder):
    # all levels at once give exactly (array_equal) the per-level body-side ring, on a distance
    # from a vein's far end whose far levels fall apart into the other protrusions' ends; the
    # levels are given shuffled
    o = phantom.ostia["RIPV"]
    d = finder.distance(finder.nearest_vertex(o.center + 14.0 * o.normal)[0])
    levels = np.arange(finder.step_mm, d.max(), finder.step_mm)
    levels = levels[np.random.default_rng(0).permutation(levels.size)]
    ref = np.array([np.linalg.norm(np.diff(_ring_at(finder.V, finder.F, finder.E, d, t)[1],
                                           axis=1)[:, 0], axis=1).sum() / (2 * np.pi)
                    for t in levels])
    assert np.array_equal(ring_profile(finder.V, finder.F, d, levels, edges=finder.E), ref)
    # the parts of {d > t}, counted from the spanning forest, against connected components
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, w = _superlevel_forest(d, finder.E)
    E, n, multi = finder.E, d.size, 0
    for t in levels:
        above = d > t
        Es = E[above[E[:, 0]] & above[E[:, 1]]]
        lab = connected_components(coo_matrix((np.ones(len(Es)), Es.T), shape=(n, n)))[1]
        parts = np.unique(lab[above]).size
        assert above.sum() - (w > t).sum() == parts
        multi += parts > 1
    assert multi > 0  # the per-part branch was exercised


def test_profile_slope_is_the_ndimage_gaussian_derivative():
    # profile_slope writes out gaussian_filter1d(mode="nearest") + np.gradient: the same numbers,
    # short profiles (kernel wider than the profile) included
    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(3)
    for n in (3, 5, 40, 300):
        for dt, sigma in ((0.75, 1.0), (1.3, 1.0), (0.5, 2.5)):
            r = np.cumsum(rng.uniform(-1, 2, n))
            ref = np.gradient(gaussian_filter1d(r, sigma / dt, mode="nearest"), dt)
            assert np.array_equal(profile_slope(r, dt, sigma), ref)


@pytest.mark.parametrize("name", VEINS)
@pytest.mark.parametrize("where", ["lumen", "wall", "tip"])
def test_phantom_vein_ostia_are_found_from_any_point_on_the_vein(phantom, finder, name, where):
    o = phantom.ostia[name]
    e1 = np.cross(o.normal, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    point = {
        "lumen": o.center + 8.0 * o.normal,  # on the axis, 8 mm into the vein
        "wall": o.center + 4.0 * o.normal + o.radius_mm * e1,  # on the wall near the ostium
        "tip": o.center + (14.0 + o.radius_mm) * o.normal,  # the far end of the cap
    }[where]
    ring = finder.find(point, name=name)
    # Measured 1.4–2.5 mm: the detected ring sits on the blend fillet, on the body side of the
    # phantom's ostium plane (which is just past the fillet, 4 mm blend), ~2 mm along the normal.
    assert np.linalg.norm(ring.centroid - o.center) < 3.0
    assert np.degrees(np.arccos(ring.normal @ o.normal)) < 10.0  # points into the vein
    assert abs(ring.radius_mm - o.radius_mm) < 0.15 * o.radius_mm
    assert 0.0 < ring.distance_mm < 40.0 and ring.profile_r.size == ring.profile_t.size
    # the vein side holds the seed and is a small part of the surface
    assert ring.vein_faces[np.any(phantom.mesh.F == ring.seed_vertex, axis=1)].all()
    assert ring.vein_faces.mean() < 0.15


def test_phantom_appendage_from_its_tip(phantom, finder):
    o = phantom.ostia["LAA"]
    ring = finder.find(o.center + 12.0 * o.normal, name="LAA")
    # The LAA is a short bent lobe: measured 1.4 mm, normal 24° off (the ring follows the bend).
    assert np.linalg.norm(ring.centroid - o.center) < 3.0
    assert ring.normal @ o.normal > np.cos(np.radians(35))


def test_finder_is_reusable_and_the_one_off_agrees(phantom, finder):
    o = phantom.ostia["RSPV"]
    p = o.center + 8.0 * o.normal
    a = finder.find(p, name="RSPV")
    b = finder.find(p, name="RSPV")
    np.testing.assert_allclose(a.centroid, b.centroid)
    c = find_ostium(phantom.mesh, p, name="RSPV")
    np.testing.assert_allclose(a.centroid, c.centroid, atol=1e-9)


def test_rigid_motion_does_not_change_the_ostium(phantom):
    rng = np.random.default_rng(11)  # seeded random rigid transform
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = rng.normal(scale=50.0, size=3)
    moved = phantom.mesh.replace(V=phantom.mesh.V @ q.T + t)
    o = phantom.ostia["LIPV"]
    p = o.center + 8.0 * o.normal
    a = find_ostium(phantom.mesh, p, name="LIPV")
    b = find_ostium(moved, p @ q.T + t, name="LIPV")
    np.testing.assert_allclose(b.centroid, a.centroid @ q.T + t, atol=0.05)
    assert abs(a.radius_mm - b.radius_mm) < 0.05


def test_errors(phantom, finder):
    with pytest.raises(LandmarkError, match=r"mm from the surface \(limit 15 mm\)"):
        finder.find([200.0, 0.0, 0.0], name="LSPV")
    with pytest.raises(LandmarkError, match="on the LA body, not on a vein|never narrow"):
        finder.find(phantom.mv.center + 5.0 * phantom.mv.normal, name="LSPV")
    with pytest.raises(LandmarkError, match="never narrow to a vein"):
        finder.find([0.0, 0.0, 17.5], name="RSPV")  # the roof between the superior veins
    with pytest.raises(OptionError, match="three finite coordinates"):
        finder.find([np.nan, 0, 0], name="LSPV")
    with pytest.raises(OptionError, match="tube_slope"):
        OstiumFinder(phantom.mesh, tube_slope=0.9, flare_slope=0.5)
    with pytest.raises(OptionError, match="step_mm"):
        OstiumFinder(phantom.mesh, step_mm=-1.0)


def test_missing_potpourri3d_names_the_extra(phantom, monkeypatch):
    monkeypatch.setitem(sys.modules, "potpourri3d", None)
    with pytest.raises(MissingDependencyError, match=r"cardiac-unfold\[geodesic\]"):
        OstiumFinder(phantom.mesh)


NAMES = {79: "LSPV", 78: "LIPV", 77: "RSPV", 76: "RIPV", 37: "LAA"}


@pytest.mark.parametrize(
    ("rel", "tol"),
    [("lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp", 5.0),
     ("la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp", 5.0)],
)
def test_real_ostia_agree_with_the_label_borders(shared_data, rel, tol):
    """Seeds inside each labelled vein (the mean of its vertices): the ring found must lie near
    the border of its label. Measured (mm) — b002: LSPV 3.4, LIPV 2.7, RSPV 4.1, RIPV 1.9,
    LAA 3.4; Nuñez: 2.3, 1.7, 2.0, 2.7, LAA 1.6."""
    m = read_mesh(shared_data(rel))
    lab = np.rint(m.point_data["autolabels"]).astype(int)
    E = unique_edges(m.F)
    f = OstiumFinder(m)
    for code, name in NAMES.items():
        a, b = lab[E[:, 0]], lab[E[:, 1]]
        border = ((a == code) & (b == 36)) | ((b == code) & (a == 36))
        ref = m.V[E[border]].mean(axis=(0, 1))
        ring = f.find(m.V[lab == code].mean(axis=0), name=name)
        assert np.linalg.norm(ring.centroid - ref) < tol, name
