"""B-spline LA engine (Ma et al. 2012 §3): bases, fits, warped map, contract, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError, TopologyError
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.unfold import bspline
from cardiac_unfold.unfold.bspline import unfold_la_bspline


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def test_periodic_basis_is_a_partition_of_unity_and_reproduces_its_own_splines():
    x = np.linspace(0, 1, 301, endpoint=False)
    B = bspline.periodic_basis(x, 12).toarray()
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)
    # least squares of a curve that *is* a periodic spline of the space returns it exactly
    rng = np.random.default_rng(3)
    C = rng.normal(size=(12, 3))
    P = B @ C
    C2 = np.linalg.lstsq(B, P, rcond=None)[0]
    np.testing.assert_allclose(C2, C, atol=1e-10)
    # periodicity: x and x + 1 give the same row
    np.testing.assert_allclose(bspline.periodic_basis(x + 1.0, 12).toarray(), B, atol=1e-12)


def test_grid_fit_reproduces_a_surface_of_its_space():
    rng = np.random.default_rng(5)
    s = bspline.BSplineSurface(rng.normal(size=(7, 10, 3)))
    u, v = np.linspace(0, 1, 40), np.arange(50) / 50
    G = s.grid(u, v)
    s2 = bspline.fit_surface_to_grid(G, u, v, (7, 10))
    np.testing.assert_allclose(s2.ctrl, s.ctrl, atol=1e-9)
    # pointwise evaluation agrees with the grid evaluation
    uu, vv = np.meshgrid(u[::7], v[::9], indexing="ij")
    np.testing.assert_allclose(s(uu.ravel(), vv.ravel()), G[::7, ::9].reshape(-1, 3), atol=1e-12)


@pytest.fixture(scope="module")
def hemi():
    return phantoms.hemisphere(radius_mm=20.0, n_vertices=6000, seed=0)


def test_fit_error_goes_to_zero_as_control_points_grow(hemi):
    # the vertices lie on the sphere; the error left is the spline's approximation of the sphere
    # plus the slicing of a piecewise-linear mesh (chords of ~1.4 mm edges: h²/8R ≈ 0.01 mm)
    means = [_quiet(unfold_la_bspline, hemi, control_points=cp).fit_error_summary()["mean"]
             for cp in [(4, 8), (8, 16), (16, 32)]]
    assert means[0] > means[1] > means[2]
    assert means[2] < 0.03, means


def test_warped_map_keeps_lengths_on_a_surface_of_revolution(hemi):
    r = _quiet(unfold_la_bspline, hemi)
    R = 20.0
    V, uv, s = r.V, r.uv, r.scale
    # sinusoidal projection: vertical = meridian arc from the rim, horizontal = arc along the
    # parallel from the centre meridian (both times the area scale s)
    theta = np.arccos(np.clip(V[:, 2] / R, -1, 1))  # from the pole; the rim is the equator z = 0
    meridian = R * (np.pi / 2 - theta)
    rad = R * np.sin(theta)
    # away from the pole (parallels > 5 mm in radius: the pole's cone is the fit's worst part)
    far = rad > 5.0
    np.testing.assert_allclose(uv[far, 1] / s, meridian[far], atol=0.15)  # fit + chord error
    phi = np.arctan2(V[:, 1], V[:, 0])
    ok = rad > 5.0
    phi_c = np.angle(np.mean(np.exp(1j * (phi[ok] - uv[ok, 0] / (s * rad[ok])))))
    dphi = np.angle(np.exp(1j * (phi - phi_c)))
    inner = ok & (np.abs(dphi) < np.pi - 0.2)  # off the seam (its copies sit at ±π)
    np.testing.assert_allclose(np.abs(uv[inner, 0]) / s, np.abs(rad[inner] * dphi[inner]),
                               atol=0.25)  # 1 % of 50 mm arcs: the fit's radius error ~0.1 mm × Δφ
    assert 0.9 < s < 1.1  # arc lengths already give nearly equal areas


def test_round_trip_and_contract_on_the_la_phantom():
    m = phantoms.la(edge_mm=2.0).mesh
    r = _quiet(unfold_la_bspline, m)
    out = r.mesh
    n = m.n_vertices
    np.testing.assert_array_equal(out.point_data["source_id"][:n], np.arange(n))
    np.testing.assert_array_equal(out.V[:n], m.V)
    np.testing.assert_array_equal(out.V[n:], m.V[out.point_data["source_id"][n:]])
    for k in ("uv", "param", "fit_error_mm", "ostium", "autolabels"):
        assert k in out.point_data
    assert len(r.holes) == 5 and set(r.trimming) >= {"LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    fe = r.fit_error_summary()
    assert fe["mean"] < 0.5  # the target (paper 0.8 ± 0.8 mm)
    assert r.n_flipped == 0  # the direction search picks a fold-free tilt (20° here)
    # 3D -> 2D -> 3D returns the point (exact closest points on the flattened mesh)
    um = UnfoldMap(out.V, out.F, r.uv)
    P = out.V[::7] + 0.0
    uv, face, dist = um.to_uv(P)
    back = um.to_xyz(uv).xyz
    assert np.nanmax(np.linalg.norm(back - P, axis=1)) < 1e-6
    # the standard orientation: left veins (LSPV, LIPV) left of the right veins
    code = out.point_data["ostium"]
    assert r.uv[np.isin(code, (2, 3)), 0].mean() < r.uv[np.isin(code, (4, 5)), 0].mean()
    # seen from outside: 2D triangles keep the orientation of the outward faces
    from cardiac_unfold.mesh import geometry

    assert geometry.face_areas(r.uv, out.F).sum() > 0 or r.mirrored


def _crater(hemi):
    # a dome with a crater at its pole: planes between the crater floor (z = 6 mm) and its rim
    # (z ≈ 15.5 mm) cut the crater wall and the dome: two concentric contours, over more slices
    # than the END_SLICES_MAX that may be left to the pole
    V = hemi.V.copy()
    r2 = V[:, 0] ** 2 + V[:, 1] ** 2
    V[:, 2] -= 14.0 * np.exp(-r2 / 50.0) * (V[:, 2] / 20.0)
    return hemi.replace(V=V)


def test_plane_slices_with_several_contours_are_an_error_naming_the_slice(hemi):
    with pytest.raises(TopologyError, match=r"slice \d+ of \d+ \(height \d+\.\d mm .* gives 2"
                       r" contours.*curved slices"):
        _quiet(unfold_la_bspline, _crater(hemi), slicing="planes")
    with pytest.raises(TopologyError, match="gives 2 contours"):  # a given direction: planes only
        _quiet(unfold_la_bspline, _crater(hemi), direction=(0, 0, 1))


def test_curved_slices_are_one_loop_each_where_planes_give_two(hemi):
    # the harmonic height (clamped cotangent weights) has no extremum but its two poles (the
    # discrete maximum principle), so every level set of it is one loop (module bspline_levels)
    from cardiac_unfold.mesh import topology
    from cardiac_unfold.unfold import bspline_levels

    crater = _crater(hemi)
    rim = topology.boundary_loops(crater.F, crater.n_vertices)[0]
    Vc, Fc = bspline.smooth_caps(crater.V, crater.F, [rim])
    top = int(np.argmax(crater.V[:, 2]))
    f = bspline_levels.harmonic_height(Vc, Fc, [Vc.shape[0] - 1], [top])  # the rim cap's centre
    assert set(bspline_levels.local_extrema(Fc, f, Vc.shape[0]).tolist()) <= {Vc.shape[0] - 1, top}
    E = topology.unique_edges(Fc)
    t = Vc[:, 2]
    n_plane = [len(bspline._plane_contours(Vc, Fc, E, t, z)) for z in np.linspace(7, 15, 9)]
    assert max(n_plane) == 2  # the planes through the crater wall give two
    n_level = [len(bspline._plane_contours(Vc, Fc, E, f, c)) for c in np.linspace(0.01, 0.99, 99)]
    assert n_level == [1] * 99
    # the default falls back to them (the surface is built); the pit, deeper than the smooth
    # surface can follow, folds the closest-point map: counted by the one function la uses
    from cardiac_unfold.mesh import geometry

    r = _quiet(unfold_la_bspline, crater)
    assert r.slicing == "harmonic" and r.to_dict()["surface"]["slicing"] == "harmonic"
    assert r.n_flipped == int(geometry.flipped_faces(r.uv, r.F).sum()) > 0


def test_mean_separation_height_is_the_meridian_arc_on_a_hemisphere(hemi):
    # f = 0 on the rim, 1 at the pole: by symmetry its level sets are parallels, and the height
    # h(f) (coarea: area between level sets / their length) is the arc along the meridian from the
    # rim, R·asin(z/R). Tolerance 0.6 mm: the mesh's 1.4 mm edges and the 512 f-bins
    from cardiac_unfold.mesh import topology
    from cardiac_unfold.unfold import bspline_levels

    R = 20.0
    rim = topology.boundary_loops(hemi.F, hemi.n_vertices)[0]
    top = int(np.argmax(hemi.V[:, 2]))
    f = bspline_levels.harmonic_height(hemi.V, hemi.F, rim, [top])
    f_tab, h_tab = bspline_levels.height_table(hemi.V, hemi.F, f)
    E = topology.unique_edges(hemi.F)
    for h in (4.0, 10.0, 16.0, 22.0):
        c = np.interp(h, h_tab, f_tab)
        (P,) = bspline._plane_contours(hemi.V, hemi.F, E, f, c)
        arc = R * np.arcsin(np.clip(P[:, 2] / R, -1, 1))
        assert abs(arc.mean() - h) < 0.6, (h, arc.mean())
    # the whole meridian, short by at most the pole's one-ring (edges ~1.4 mm: f jumps to 1
    # across the fan of the pole vertex, where no level set is resolved)
    assert -2.0 < h_tab[-1] - np.pi * R / 2 < 0.3, h_tab[-1]


def test_seam_bowties_are_split_into_sectors():
    # two triangles touching at vertex 0 only, and a third sharing an edge with the first: the
    # vertex has two sectors; the second gets a copy, source = 0; everything else is unchanged
    F = np.array([[0, 1, 2], [0, 3, 4], [1, 0, 5]])
    F2, src = bspline.split_fans(F, 6)
    np.testing.assert_array_equal(src, [0])
    assert (F2 == 6).sum() == 1 and F2[1, 0] in (0, 6) and F2[0, 0] in (0, 6)
    assert F2[0, 0] == F2[2, 1] and F2[1, 0] != F2[0, 0]  # the edge-sharing sector stays whole
    np.testing.assert_array_equal(np.where(F2 == 6, 0, F2), F)


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(direction=(0, 0, 0)), "not all 0"),
        (dict(direction=(1, np.nan, 0)), "three finite"),
        (dict(spacing_mm=-1), "positive length"),
        (dict(control_points=(3, 10)), "at least 4"),
        (dict(control_points="ab"), "two integers"),
        (dict(curve_control_points=4), "at least 8"),
    ],
)
def test_bad_options(kw, msg):
    m = phantoms.la(edge_mm=3.0).mesh
    with pytest.raises(OptionError, match=msg):
        unfold_la_bspline(m, **kw)


def test_closed_mesh_is_refused():
    m = phantoms.la(closed=True, edge_mm=3.0).mesh
    with pytest.raises(TopologyError, match="closed"):
        unfold_la_bspline(m)


@pytest.mark.parametrize(
    "mesh_rel, mv_rel",
    [
        ("lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp",
         "lasc2013_b002/data/mri/testing/b002/mitralplane.csv"),
        ("la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp", None),
    ],
    ids=["b002", "nunez"],
)
def test_real_atria_meet_the_fit_target_without_folds(shared_data, mesh_rel, mv_rel):
    # the "Done when": mean fit error <= 0.5 mm at the default settings (paper 0.8 mm),
    # no folded triangle; measured 0.37 / 0.34 mm (docs/bspline.md), so 0.5 mm leaves the margin
    # of a different triangulation of the same atrium
    from cardiac_unfold.mesh.io import read_mesh
    from cardiac_unfold.prepare.cut import open_la
    from cardiac_unfold.prepare.mitral import read_mitral_plane

    mesh = read_mesh(shared_data(mesh_rel))
    mv = read_mitral_plane(shared_data(mv_rel)) if mv_rel else None
    opened = _quiet(open_la, mesh, labels=True, mv_plane=mv).mesh
    r = _quiet(unfold_la_bspline, opened)
    fe = r.fit_error_summary()
    assert fe["mean"] <= 0.5, fe
    assert r.n_flipped == 0
    assert len(r.trimming) >= 5  # four PVs and the LAA trimmed
    # the map keeps the veins near their size (the mesh engine draws them at 0.16-0.55)
    from cardiac_unfold.mesh.topology import loop_length

    seam = r.mesh.point_data["source_id"][r.n_input:]  # loops cut by the seam jump across the map
    for h in r.holes:
        if np.isin(h.vertices, seam).any():
            continue
        ratio = loop_length(np.c_[r.uv, np.zeros(len(r.uv))], h.vertices) / h.perimeter_mm
        assert 0.6 < ratio < 1.8, ratio


def test_sum_mock_la_through_curved_slices(shared_data):
    # SUM's mock LA: every plane direction within 30 degrees of head-to-foot gives a slice with two
    # contours (the appendage region and the long vein stumps), so the engine slices along the
    # harmonic height; measured 0.34 ± 0.37 mm, 0 folds (docs/bspline.md); 0.5 mm is the issue's
    # target. Opened zero-click (its appendage cut), as `la` does with no option
    from cardiac_unfold.mesh.io import read_mesh
    from cardiac_unfold.prepare import gate
    from cardiac_unfold.prepare.cut import open_la

    mesh = read_mesh(shared_data("sum_tobon_gomez/data/lat/mock_lat.vtk"))
    opened = _quiet(open_la, mesh, auto=True).mesh
    with pytest.raises(TopologyError, match="gives 2 contours"):
        _quiet(unfold_la_bspline, opened, slicing="planes")
    r = _quiet(unfold_la_bspline, opened)
    assert r.slicing == "harmonic"
    assert r.fit_error_summary()["mean"] <= 0.5, r.fit_error_summary()
    assert r.n_flipped == 0 and gate.check_map(r) == []
    assert len(r.trimming) == 6  # 4 PVs, the LAA, the MV (capped: not perpendicular to d)
    # the output's boundary is manifold (seam bowties split): its loops can be drawn
    loops, _ = r.map_loops()
    assert len(loops) >= 2


def test_a_mesh_needing_repair_is_repaired_and_source_id_indexes_the_input():
    # a stray 3-vertex speck placed *before* the atrium's vertices: the mesh engine's safe repairs
    # drop it (reported), and source_id of every output row still indexes the mesh passed in
    m = phantoms.la(edge_mm=3.0).mesh
    speck = m.V[:3] + np.array([200.0, 0, 0]) + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]])
    F = np.vstack([m.F + 3, [[0, 1, 2]]])
    pd = {k: np.concatenate([np.asarray(a)[:3], a]) for k, a in m.point_data.items()}
    bad = m.replace(V=np.vstack([speck, m.V]), F=F, point_data=pd)
    with pytest.warns(Warning, match="repaired the mesh before fitting: dropped 1 stray speck"):
        r = unfold_la_bspline(bad)
    sid = r.mesh.point_data["source_id"]
    np.testing.assert_array_equal(sid[: m.n_vertices], np.arange(3, m.n_vertices + 3))
    np.testing.assert_array_equal(r.mesh.V, bad.V[sid])
    assert r.n_flipped == 0 and r.fit_error_summary()["mean"] < 0.5
