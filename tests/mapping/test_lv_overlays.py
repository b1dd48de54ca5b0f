"""CRT overlays on the LV bull's-eye (issue 12; Ma et al. 2012 §2.2, §4.1): veins, scar, scalars,
leads and the navigation error, against the phantom's construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mapping.lv_overlays import (
    Navigator,
    Polylines,
    map_veins,
    read_veins,
    scar_overlay,
)
from cardiac_unfold.mesh import Mesh, write_mesh
from cardiac_unfold.mesh.geometry import nearest_on_segments
from cardiac_unfold.unfold import aha
from cardiac_unfold.unfold.lv import bullseye


@pytest.fixture(scope="module")
def case():
    ph = phantoms.lv_rv(n_vertices=6000, seed=1)
    res = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    return ph, res, Navigator(res)


def _polylines(tree) -> Polylines:
    off = np.cumsum([0] + [len(c) for c in tree.centrelines])
    lines = tuple(np.arange(off[i], off[i + 1]) for i in range(len(off) - 1))
    return Polylines(np.vstack(tree.centrelines), lines, tree.names)


def _true_phi(ph, alpha_deg):
    """Display angle (degrees) of intrinsic angle α: φ = 180° − W(α), the phantom's own warp."""
    h = 0.5 * (ph.anterior_insertion_deg - ph.inferior_insertion_deg)
    off = 0.5 * (ph.anterior_insertion_deg + ph.inferior_insertion_deg)
    return 180.0 - phantoms._warp(np.asarray(alpha_deg), h, off)


def _ribbon(ph, alpha0, alpha1, eta, *, half_width_mm=2.0, offset_mm=8.0, step_mm=0.8):
    """A flat vein surface on the "epicardium": a band along the circle of height fraction eta
    from α0 to α1 (degrees), ``half_width_mm`` up and down the wall, points ~``step_mm`` apart."""
    L = ph.length_mm
    c, rb = 0.8 * L, float(np.linalg.norm(ph.lv.V[np.argmax(ph.lv.V[:, 2]), :2]))
    b = rb / math.sqrt(1 - 0.25**2)
    z = eta * L
    rho = b * math.sqrt(max(1 - ((z - c) / c) ** 2, 0.0)) + offset_mm
    n_a = max(3, int(abs(math.radians(alpha1 - alpha0)) * rho / step_mm))
    n_z = max(3, int(2 * half_width_mm / step_mm) + 1)
    al = np.radians(np.linspace(alpha0, alpha1, n_a))
    zz = np.linspace(z - half_width_mm, z + half_width_mm, n_z)
    A, Z = np.meshgrid(al, zz, indexing="ij")
    P = (rho * np.cos(A)).ravel()[:, None] * ph.septum_dir + (rho * np.sin(A)).ravel()[
        :, None
    ] * ph.anterior_dir
    P[:, 2] = Z.ravel()
    i, j = np.meshgrid(np.arange(n_a - 1), np.arange(n_z - 1), indexing="ij")
    v0 = (i * n_z + j).ravel()
    F = np.vstack([np.c_[v0, v0 + n_z, v0 + 1], np.c_[v0 + 1, v0 + n_z, v0 + n_z + 1]])
    return Mesh(P, F)


# ---------------------------------------------------------------------------------------------
# veins and leads: the acceptance on the LV+RV phantom
def test_veins_lie_at_their_drawn_angles(case):
    ph, res, nav = case
    tree = phantoms.vein_tree(ph)
    vm = map_veins(nav, _polylines(tree))
    off = np.cumsum([0] + [len(c) for c in tree.centrelines])
    for k, name in enumerate(tree.names):
        uv = vm.uv[off[k] : off[k + 1]]
        phi = np.degrees(np.arctan2(uv[:, 1], uv[:, 0]))
        d = (phi - _true_phi(ph, tree.angle_deg[k]) + 180.0) % 360.0 - 180.0
        # the warp is rebuilt from RV insertions found to 2.5° per slab (test_lv); the veins
        # come out within 1.5° of where the construction's own warp puts them (asserted 2.5°)
        assert np.abs(d).max() < 2.5, (name, np.abs(d).max())
        r = np.hypot(uv[:, 0], uv[:, 1])
        if tree.angle_deg[k][0] == tree.angle_deg[k][-1]:  # longitudinal: apex → base
            assert (np.diff(r) > 0).all()
        # veins 8 mm off the endocardium are 8 mm from the LV surface
        np.testing.assert_allclose(vm.distance_mm[off[k] : off[k + 1]], 8.0, atol=0.1)
    assert vm.n_beyond_rim == 0


def test_leads_on_the_branches_have_sub_half_mm_navigation_error(case):
    ph, res, nav = case
    tree = phantoms.vein_tree(ph)
    vm = map_veins(nav, _polylines(tree))
    rng = np.random.default_rng(12)  # seeded: 6 positions along each branch, between vertices
    leads, ids = [], []
    for name, C in zip(tree.names, tree.centrelines):
        j = rng.integers(0, len(C) - 1, 6)
        f = rng.random(6)
        leads.append(C[j] + f[:, None] * (C[j + 1] - C[j]))
        ids += [f"{name}{i}" for i in range(6)]
    lm = nav.locate(np.vstack(leads), ids=ids, veins=vm)
    # acceptance: < 0.5 mm. A lead on a centreline segment maps, by the same transform, onto the
    # mapped segment up to the map's curvature over one 1 mm segment (measured ≤ 0.01 mm)
    assert np.nanmax(lm.error_mm) < 0.5
    ne = lm.navigation_error()
    assert ne["n"] == len(ids) and ne["mean"] < 0.05
    assert not lm.far.any()
    # each lead's segment is the truth at the wall point under it, away from segment borders
    # (the lateral branch runs along the 5|6 and 11|12 border by construction)
    alpha, eta = ph.angles_heights(lm.surface_point)
    h = 0.5 * (ph.anterior_insertion_deg - ph.inferior_insertion_deg)
    off = 0.5 * (ph.anterior_insertion_deg + ph.inferior_insertion_deg)
    clear = ~phantoms._near_border(alpha, eta, h, off, ph.apex_cap_fraction)
    assert clear.sum() >= 15
    np.testing.assert_array_equal(lm.segment[clear], ph.segments_at(lm.surface_point)[clear])
    # the nearest-surface-point mapping is what `locate` gives for the same positions
    near = Navigator(res, mapping="nearest").locate(lm.xyz, veins=vm)
    uv, face, dist = UnfoldMap(res.mesh.V, res.mesh.F, res.uv).to_uv(lm.xyz)
    np.testing.assert_allclose(near.uv, uv, atol=1e-12)
    np.testing.assert_allclose(near.distance_mm, dist, atol=1e-12)
    assert near.mapping == "nearest" and np.isfinite(near.error_mm).all()
    # ... and it is the worse choice for navigation: the wall-normal foot point of a lead 8 mm
    # out is not where the radial transform puts its vein (measured up to 0.66 mm on the CS)
    assert np.nanmax(near.error_mm) > 0.2 > 20 * np.nanmax(lm.error_mm)


def test_a_lead_far_from_the_surface_is_flagged_with_its_distance(case):
    ph, res, nav = case
    # on the axis 125 mm above the base plane: every rim point is sqrt(125² + 25²) away, the rim
    # polygon's chords a hair closer (25·cos(π/n) off the axis: < 0.05 mm here)
    top = ph.base_center + 125.0 * ph.long_axis
    lm = nav.locate([top, ph.lv.V[100] * 1.0], ids=["far", "on"])
    assert lm.far.tolist() == [True, False]
    assert lm.distance_mm[0] == pytest.approx(math.hypot(125.0, 25.0), abs=0.05)
    assert lm.distance_mm[1] == pytest.approx(0.0, abs=1e-9)
    assert lm.segment[0] == 0  # beyond the rim: no segment
    entry = lm.to_list()[0]
    assert entry["far"] and entry["segment_name"] == "beyond the basal rim"
    assert lm.navigation_error()["n"] == 0  # no veins: no error


def test_navigator_one_position_equals_the_batch(case):
    # the per-position latency is a benchmark (benchmarks/bench_navigator.py), not a unit test
    ph, res, nav = case
    P = ph.lv.V[::50] + 3.0
    one = nav.position(*P[5])
    many = nav.locate(P[5:6])
    assert one["segment"] == many.segment[0] and one["u"] == pytest.approx(many.uv[0, 0])


# ---------------------------------------------------------------------------------------------
# the 2D vein mesh: Delaunay + edge-length rule
def test_vein_mesh_across_the_septal_seam_is_kept_and_never_joins_two_veins(case):
    ph, res, nav = case
    # a band across the septal direction (α = 0 ↔ φ = 180°, where the display angle wraps) and a
    # second band 7 mm higher: both map to close bands on the map, but no triangle may join them
    a = _ribbon(ph, -35.0, 35.0, 0.5)
    b = _ribbon(ph, -35.0, 35.0, 0.5 + 7.0 / ph.length_mm)
    both = Mesh(np.vstack([a.V, b.V]), np.vstack([a.F, b.F + a.n_vertices]))
    vm = map_veins(nav, both, voxel_mm=0.8)
    tri = vm.triangles
    assert vm.threshold_mm == pytest.approx(math.sqrt(3) * 0.8)
    side = np.arange(both.n_vertices) >= a.n_vertices
    assert not (side[tri].any(axis=1) & ~side[tri].all(axis=1)).any()  # no triangle joins them
    # every kept triangle's 3D edges are within the rule, and it is small on the map too
    X, U = both.V, vm.uv
    for k in range(3):
        e3 = np.linalg.norm(X[tri[:, k]] - X[tri[:, (k + 1) % 3]], axis=1)
        e2 = np.linalg.norm(U[tri[:, k]] - U[tri[:, (k + 1) % 3]], axis=1)
        assert e3.max() <= vm.threshold_mm + 1e-12 and e2.max() < 0.05
    # the seam: triangles straddle φ = 180° (x < 0, y changing sign), so the band is unbroken
    cen = U[tri].mean(axis=1)
    ys = U[tri][:, :, 1]
    straddle = (cen[:, 0] < 0) & (ys.min(axis=1) < 0) & (ys.max(axis=1) > 0)
    assert straddle.sum() >= 4
    # the kept triangles cover the bands' own area on the map (a complete band, not a few)
    from cardiac_unfold.mesh.geometry import face_areas

    assert np.abs(face_areas(U, tri)).sum() > 0.9 * np.abs(face_areas(U, both.F)).sum()
    assert (face_areas(U, tri) > 0).all()  # counter-clockwise on the map


def test_veins_past_the_rim_keep_their_centreline_but_no_triangles(case):
    ph, res, nav = case
    tree = phantoms.vein_tree(
        ph, branches=(("AV groove", -150.0, -30.0, 1.06, 1.06), ("lateral", 180.0, 180.0, 0.3, 1.1))
    )
    vm = map_veins(nav, _polylines(tree))
    r = np.hypot(vm.uv[:, 0], vm.uv[:, 1])
    n_groove = len(tree.centrelines[0])
    assert (r[:n_groove] > 1.0).all()  # the whole groove vein lies beyond the rim
    lateral = r[n_groove:]
    assert (np.diff(lateral) > 0).all() and lateral[-1] > 1.0 > lateral[0]
    assert vm.n_beyond_rim == int((r > 1).sum())
    assert not (r[vm.triangles] > 1.0).any() if vm.triangles.size else True
    ribbon = _ribbon(ph, 150.0, 200.0, 1.04)
    vr = map_veins(nav, ribbon)
    assert vr.triangles.shape[0] == 0 and vr.n_beyond_rim == ribbon.n_vertices


def test_edge_rule_threshold_scales_with_the_voxel(case):
    ph, res, nav = case
    band = _ribbon(ph, 100.0, 160.0, 0.6, step_mm=1.0)
    coarse = map_veins(nav, band, voxel_mm=2.0)
    fine = map_veins(nav, band, voxel_mm=0.5)  # √3·0.5 < the band's 1 mm spacing: nothing left
    assert fine.triangles.shape[0] == 0
    assert coarse.triangles.shape[0] > 0.9 * band.n_faces
    assert coarse.n_delaunay == fine.n_delaunay
    with pytest.raises(OptionError, match="voxel_mm"):
        map_veins(nav, band, voxel_mm=-1.0)


def test_vein_inputs_read_and_validated(case, tmp_path):
    import pyvista as pv

    ph, res, nav = case
    tree = phantoms.vein_tree(ph)
    pl = _polylines(tree)
    lines = np.concatenate([np.r_[ln.size, ln] for ln in pl.lines])
    p = tmp_path / "cl.vtp"
    pv.PolyData(pl.points, lines=lines).save(str(p))
    got = read_veins(p)
    assert isinstance(got, Polylines) and len(got.lines) == len(pl.lines)
    np.testing.assert_allclose(got.points, pl.points)
    write_mesh(tree.tube, tmp_path / "tube.vtp")
    assert isinstance(read_veins(tmp_path / "tube.vtp"), Mesh)
    with pytest.raises(MeshError, match="needs ≥ 2"):
        Polylines(np.zeros((3, 3)), (np.array([0]),))
    with pytest.raises(MeshError, match="outside"):
        Polylines(np.zeros((3, 3)), (np.array([0, 7]),))
    with pytest.raises(MeshError, match="expected Polylines"):
        map_veins(nav, np.zeros((3, 3)))


def test_vein_map_written_as_polydata(case, tmp_path):
    import pyvista as pv

    ph, res, nav = case
    tree = phantoms.vein_tree(ph)
    vm = map_veins(nav, _polylines(tree))
    out = vm.write(tmp_path / "veins2d.vtp")
    back = pv.read(str(out))
    assert back.n_points == vm.xyz.shape[0] and back.n_lines == len(tree.names)
    np.testing.assert_allclose(np.asarray(back.points)[:, :2], vm.uv, atol=1e-6)
    np.testing.assert_allclose(back.point_data["xyz_mm"], vm.xyz, atol=1e-5)
    with pytest.raises(OptionError, match=".vtp or .vtk"):
        vm.write(tmp_path / "veins.ply")


def test_nearest_on_segments_matches_brute_force():
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(300, 2)), rng.normal(size=(300, 2))
    B[::7] = A[::7]  # some zero-length segments
    P = rng.normal(size=(200, 2)) * 2
    d, j, t = nearest_on_segments(P, A, B)
    AB = B - A
    ab2 = np.maximum((AB**2).sum(1), 1e-300)
    tt = np.clip(np.einsum("kld,ld->kl", P[:, None] - A[None], AB) / ab2, 0, 1)
    D = np.linalg.norm(P[:, None] - A[None] - tt[..., None] * AB[None], axis=2)
    np.testing.assert_allclose(d, D.min(axis=1), atol=1e-12)
    np.testing.assert_allclose(D[np.arange(200), j], d, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# scar and scalars
def test_scar_per_segment_percentages(case):
    ph, res, nav = case
    seg = res.aha_segment
    scar = seg == 12
    sc = scar_overlay(res, scar.astype(np.uint8))
    stats = res.statistics()
    # all of segment 12 is scar: 100 % there, 0 elsewhere; its area is the segment's
    assert sc.per_segment_percent[11] == pytest.approx(100.0)
    assert np.delete(sc.per_segment_percent, 11).max() == 0.0
    assert sc.area_mm2 == pytest.approx(stats["area_mm2"][11])
    assert sc.percent == pytest.approx(100 * stats["area_share"][11])
    F = res.mesh.F
    np.testing.assert_array_equal(sc.faces, scar[F].all(axis=1))
    # half of a segment (by area): ~50 %
    half = scar & (res.mesh.V @ ph.long_axis < np.median(res.mesh.V[scar] @ ph.long_axis))
    assert 30 < scar_overlay(res, half).per_segment_percent[11] < 70


def test_empty_scar_and_bad_scar(case):
    ph, res, nav = case
    sc = scar_overlay(res, np.zeros(res.mesh.n_vertices))
    assert sc.area_mm2 == 0 and not sc.faces.any() and (sc.per_segment_percent == 0).all()
    assert sc.to_dict()["n_faces"] == 0
    with pytest.raises(MeshError, match="0 or 1"):
        scar_overlay(res, np.linspace(0, 2, res.mesh.n_vertices))
    with pytest.raises(MeshError, match="one value per LV vertex"):
        scar_overlay(res, np.zeros(5))


def test_scalar_statistics_min_max_mean(case):
    ph, res, nav = case
    h = res.mesh.V @ ph.long_axis  # a linear field: height above the apex, mm
    st = res.statistics(h)
    for k in range(1, 18):
        sel = res.aha_segment == k
        assert st["min"][k - 1] == pytest.approx(h[sel].min())
        assert st["max"][k - 1] == pytest.approx(h[sel].max())
        assert st["min"][k - 1] <= st["mean"][k - 1] <= st["max"][k - 1]
    # rings are thirds of the 75 mm axis: mid-ring heights lie in [25, 50] mm, ± one edge
    for k in range(7, 13):
        assert 22.0 < st["min"][k - 1] and st["max"][k - 1] < 53.0
    x = h.copy()
    x[res.aha_segment == 3] = np.nan
    st2 = aha.segment_statistics(res.mesh.V, res.mesh.F, res.aha_segment, values=x, segments=17)
    assert st2["min"][2] is None and st2["max"][2] is None and st2["mean"][2] is None


def test_navigator_errors(case):
    ph, res, nav = case
    with pytest.raises(OptionError, match="far_mm"):
        Navigator(res, far_mm=0.0)
    with pytest.raises(OptionError, match="mapping"):
        Navigator(res, mapping="geodesic")
    with pytest.raises(MeshError, match="ids"):
        nav.locate(np.zeros((2, 3)), ids=["a"])
