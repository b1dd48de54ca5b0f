"""LV bull's-eye (Ma et al. 2012 §2.1) on the LV+RV phantom with known insertions, and on real
biventricular surfaces from ../shared/data (skipped when absent)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tests.conftest import data_path

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError, MeshError, OptionError
from cardiac_unfold.mesh import Mesh, read_mesh
from cardiac_unfold.mesh.topology import boundary_loops
from cardiac_unfold.unfold import aha
from cardiac_unfold.unfold.lv import (
    Bullseye,
    bezier_points,
    bullseye,
    principal_axis,
    project_onto_bezier,
    select_label,
    warp_angle,
)

# segment of the mirror image: anterior <-> inferior, septal and lateral walls kept
MIRROR = np.array([0, 4, 3, 2, 1, 6, 5, 10, 9, 8, 7, 12, 11, 15, 14, 13, 16, 17])


@pytest.fixture(scope="module")
def phantom():
    return phantoms.lv_rv(n_vertices=3000, seed=0)


def _moved(mesh: Mesh, R, T) -> Mesh:
    return mesh.replace(V=mesh.V @ R.T + T)


def _check_insertions(res, ph, R):
    """Insertion angles per slab, converted from the result's septal direction (LV → RV
    centroid) to the phantom's frame, match the construction. Tolerance 2.5°: the angle is seen
    from the fitted centre curve, which sampling noise moves ~0.5 mm off the axis at radius ~30 mm
    in the coarsest phantom."""
    s_ph, a_ph = R @ ph.septum_dir, R @ ph.anterior_dir
    rot = np.degrees(np.arctan2(res.septal_dir @ a_ph, res.septal_dir @ s_ph))
    v = res.section_valid
    assert v.sum() >= 0.5 * v.size
    np.testing.assert_allclose(
        res.anterior_insertion_deg[v] + rot, ph.anterior_insertion_deg, atol=2.5
    )
    np.testing.assert_allclose(
        res.inferior_insertion_deg[v] + rot, ph.inferior_insertion_deg, atol=2.5
    )


def _agreement(labels, truth, near_border) -> float:
    return float((labels == truth)[~near_border].mean())


# ---------------------------------------------------------------------------------------------
# building blocks
def test_principal_axis_of_an_elongated_cloud():
    rng = np.random.default_rng(1)
    R = Rotation.random(random_state=rng).as_matrix()
    X = rng.normal(size=(4000, 3)) * [30.0, 10.0, 5.0]
    axis, mu, ev = principal_axis(X @ R.T + [1.0, 2.0, 3.0])
    assert abs(axis @ R[:, 0]) > 0.999  # first eigenvector along the 30 mm direction
    assert ev[0] > ev[1] > ev[2]
    np.testing.assert_allclose(mu, [1, 2, 3], atol=1.5)


def test_principal_axis_zero_weights():
    with pytest.raises(MeshError, match="zero total area"):
        principal_axis(np.eye(3), np.zeros(3))


def test_bezier_projection_recovers_parameters():
    P = np.array([[0, 0, 0], [2, 1, 25], [-1, 3, 50], [1, 0, 75.0]])
    t = np.linspace(0, 1, 101)
    B = bezier_points(P, t)
    np.testing.assert_allclose(B[[0, -1]], P[[0, 3]])
    # points pushed off the curve along a normal project back to the same parameter
    d1 = np.gradient(B, axis=0)
    n = np.cross(d1, [1.0, 0.0, 0.0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    X = B + 8.0 * n
    for t0 in (None, np.clip(t + 0.03, 0, 1)):
        tp = project_onto_bezier(P, X, t0=t0)
        # the normal of a finite-difference tangent is accurate to ~1e-4 of the parameter range
        np.testing.assert_allclose(tp[5:-5], t[5:-5], atol=2e-3)


def test_warp_angle_maps_insertions_and_is_monotone():
    A, I = np.radians(40.0), np.radians(-70.0)
    th = np.radians(np.linspace(-70, 290, 721))
    w = warp_angle(th, A, I)
    np.testing.assert_allclose(
        np.degrees(warp_angle(np.array([I, A, I + 2 * np.pi - 1e-12]), A, I)),
        [-60, 60, 300],
        atol=1e-6,
    )
    assert (np.diff(w[:-1]) > 0).all()
    # symmetric insertions at ±60° leave the angle unchanged
    th2 = np.radians(np.linspace(-59, 299, 50))
    np.testing.assert_allclose(warp_angle(th2, np.pi / 3, -np.pi / 3), th2, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# acceptance on the phantom
# Share of the vertices away from segment borders (``near_border``: 3° / 0.02 of the height)
# that get their true segment. Measured (seeded, both rigid motions alike): 1.5k vertices 99.75 %
# (16 segments, 3 of 1 180 wrong) and 99.83 % (17, 2 wrong); 4k and 12k 100 %. The coarse mesh's
# misses sit where its ~4 mm edges straddle the 3° border margin; finer meshes have none.
AGREEMENT = {1500: 0.997, 4000: 1.0, 12000: 1.0}


@pytest.mark.parametrize("n_vertices", [1500, 4000, 12000])
def test_phantom_segments_under_rigid_motions(n_vertices):
    ph = phantoms.lv_rv(n_vertices=n_vertices, seed=n_vertices)
    rng = np.random.default_rng(20240 + n_vertices)  # seeded rigid motions
    for _ in range(2):
        R = Rotation.random(random_state=rng).as_matrix()
        T = rng.uniform(-150, 150, 3)
        lv, rv = _moved(ph.lv, R, T), _moved(ph.rv, R, T)
        r16 = bullseye(lv, rv)
        r17 = bullseye(lv, rv, segments=17, apex_cap=ph.apex_cap_fraction)
        floor = AGREEMENT[n_vertices]
        assert _agreement(r16.aha_segment, ph.true_segments_16, ph.near_border) >= floor
        assert _agreement(r17.aha_segment, ph.true_segments_17, ph.near_border) >= floor
        # landmarks follow the motion; the sampled surface is only rotationally symmetric on
        # average, so the PCA axis tilts by < 2.5° and the lowest vertex along it lies within
        # one edge of the true apex
        edge = np.median(np.linalg.norm(lv.V[lv.F[:, 1]] - lv.V[lv.F[:, 0]], axis=1))
        assert np.linalg.norm(r16.apex - (ph.apex @ R.T + T)) < edge
        assert r16.axis @ (R @ ph.long_axis) > 0.999
        assert r16.septal_dir @ (R @ ph.septum_dir) > 0.995
        assert r16.anterior_dir @ (R @ ph.anterior_dir) > 0.995
        _check_insertions(r16, ph, R)
        assert r16.mm_per_unit == pytest.approx(ph.length_mm, abs=edge)


def test_rigid_motion_does_not_change_the_map(phantom):
    rng = np.random.default_rng(7)
    R = Rotation.random(random_state=rng).as_matrix()
    a = bullseye(phantom.lv, phantom.rv)
    b = bullseye(
        _moved(phantom.lv, R, [10.0, -20.0, 30.0]), _moved(phantom.rv, R, [10.0, -20.0, 30.0])
    )
    np.testing.assert_allclose(a.uv, b.uv, atol=1e-6)
    assert (a.aha_segment == b.aha_segment).all()


@pytest.mark.parametrize("half,offset", [(45.0, 20.0), (70.0, -25.0), (35.0, 0.0)])
def test_phantom_other_insertions(half, offset):
    ph = phantoms.lv_rv(
        n_vertices=4000, seed=3, insertion_half_angle_deg=half, insertion_offset_deg=offset
    )
    res = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    # measured 100 % for all three insertions at 4k vertices, as for the default ones
    assert _agreement(res.aha_segment, ph.true_segments_17, ph.near_border) == AGREEMENT[4000]
    _check_insertions(res, ph, np.eye(3))


def test_output_arrays_and_display_orientation(phantom):
    lv = phantom.lv.with_point_data(scar=np.arange(phantom.lv.n_vertices, dtype=float))
    res = bullseye(lv, phantom.rv, segments=17, apex_cap=phantom.apex_cap_fraction)
    assert isinstance(res, Bullseye)
    pd = res.mesh.point_data
    assert pd["aha_segment"].dtype == np.int64 and pd["aha_segment"].shape == (lv.n_vertices,)
    assert pd["bullseye"].dtype == np.float64 and pd["bullseye"].shape == (lv.n_vertices, 2)
    np.testing.assert_array_equal(pd["source_id"], np.arange(lv.n_vertices))
    np.testing.assert_array_equal(pd["scar"], lv.point_data["scar"])  # input arrays carried
    np.testing.assert_array_equal(res.mesh.V, lv.V)  # input vertex order kept
    assert set(np.unique(pd["aha_segment"]).tolist()) == set(range(1, 18))
    r = np.hypot(*res.uv.T)
    assert r.max() <= 1.0 + 1e-12
    apex = int(np.argmin(np.linalg.norm(lv.V - phantom.apex, axis=1)))
    np.testing.assert_allclose(res.uv[apex], [0, 0], atol=1e-9)
    rim = boundary_loops(lv.F, lv.n_vertices)[0]
    # the base plane is the disc's rim (to 1e-3: the fitted curve's end tangent is tilted by the
    # sampling noise (~0.2°), so a rim vertex 25 mm off the axis has its foot point up to
    # ~0.2 mm before t = 1)
    np.testing.assert_allclose(r[rim], 1.0, atol=5e-3)
    # display: a vertex on the anterior wall (a × s) is at +y, the septum at −x
    P = lv.V - phantom.apex
    for direction, expect in (
        (phantom.anterior_dir, [0, 1]),
        (phantom.septum_dir, [-1, 0]),
        (-phantom.anterior_dir, [0, -1]),
        (-phantom.septum_dir, [1, 0]),
    ):
        mid = np.abs(phantom.height_fraction - 0.8) < 0.05
        j = np.flatnonzero(mid)[np.argmax((P[mid] @ direction) / np.linalg.norm(P[mid], axis=1))]
        u = res.uv[j] / np.linalg.norm(res.uv[j])
        assert u @ expect > 0.99
    assert np.isfinite(res.insertion_points[res.section_valid]).all()


def test_mirrored_input_swaps_anterior_and_inferior(phantom):
    # a mirror image (one axis flipped, e.g. a wrong image-axis sign) cannot be detected from the
    # shapes: a × s flips with it, so anterior and inferior swap (documented chirality)
    M = np.diag([1.0, -1.0, 1.0])
    lv = phantom.lv.replace(V=phantom.lv.V @ M, F=phantom.lv.F[:, ::-1])
    rv = phantom.rv.replace(V=phantom.rv.V @ M, F=phantom.rv.F[:, ::-1])
    res = bullseye(lv, rv)
    assert (
        _agreement(res.aha_segment, MIRROR[phantom.true_segments_16], phantom.near_border) >= 0.99
    )
    assert _agreement(res.aha_segment, phantom.true_segments_16, phantom.near_border) < 0.5


def test_anterior_and_inferior_not_swapped(phantom):
    res = bullseye(phantom.lv, phantom.rv)
    P = phantom.lv.V - phantom.apex
    for k_ant, k_inf in ((1, 4), (7, 10), (13, 15)):
        assert (P[res.aha_segment == k_ant] @ phantom.anterior_dir).mean() > 5.0
        assert (P[res.aha_segment == k_inf] @ phantom.anterior_dir).mean() < -5.0


def test_bezier_t_radius_on_a_straight_axis_equals_arclength(phantom):
    a = bullseye(phantom.lv, phantom.rv)
    b = bullseye(phantom.lv, phantom.rv, radius="bezier_t")
    # the centre curve is straight up to the sampling noise of the section centres (~0.1 mm
    # over 75 mm), and on a straight, linearly parametrised curve t is the normalised arc length
    np.testing.assert_allclose(a.uv, b.uv, atol=1e-3)
    assert b.radius_mode == "bezier_t"


def test_closed_lv_uses_the_rv_side_as_base(phantom):
    # cap the base with a fan: a closed LV; the apex→base sign then comes from the RV centroid
    lv = phantom.lv
    lp = boundary_loops(lv.F, lv.n_vertices)[0]
    n = lv.n_vertices
    V = np.vstack([lv.V, lv.V[lp].mean(axis=0)])
    F = np.vstack([lv.F, np.stack([np.roll(lp, -1), lp, np.full(lp.size, n)], axis=1)])
    res = bullseye(Mesh(V, F), phantom.rv)
    assert res.axis @ phantom.long_axis > 0.999
    # the top slab's centroid sits just below the base plane: a couple of mm shorter axis
    assert res.mm_per_unit == pytest.approx(phantom.length_mm, abs=3.0)
    assert _agreement(res.aha_segment[:n], phantom.true_segments_16, phantom.near_border) >= 0.97


def test_to_dict_is_json_ready(phantom):
    import json

    d = bullseye(phantom.lv, phantom.rv, segments=17).to_dict()
    text = json.dumps(d, allow_nan=False)
    assert "NaN" not in text
    assert d["segments"] == 17 and len(d["bezier_control_points_mm"]) == 4
    assert len(d["sections"]["anterior_insertion_deg"]) == len(d["sections"]["height_mm"])
    assert sum(d["segment_statistics"]["area_share"]) == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# failure modes
def test_rv_far_from_the_lv(phantom):
    rv = phantom.rv.replace(V=phantom.rv.V + [0.0, 0.0, 0.0] + 60.0 * phantom.septum_dir)
    with pytest.raises(LandmarkError, match="does not touch the LV"):
        bullseye(phantom.lv, rv)


def test_rv_inside_the_lv(phantom):
    # a shrunken copy of the LV, shifted off the axis a little: it lies in the LV cavity
    V = (phantom.lv.V - phantom.apex) * 0.6 + phantom.apex + [0, 0, 10.0] + 4.0 * phantom.septum_dir
    with pytest.raises(LandmarkError, match="inside the LV"):
        bullseye(phantom.lv, phantom.lv.replace(V=V))


def test_rv_surrounding_the_lv(phantom):
    # an enlarged copy of the LV (an epicardium-like shell) given as RV
    V = (phantom.lv.V - phantom.base_center) * 1.3 + phantom.base_center
    with pytest.raises(LandmarkError, match="long axis|surrounds"):
        bullseye(phantom.lv, phantom.lv.replace(V=V))


def test_rv_surrounding_but_off_centre(phantom):
    V = (phantom.lv.V - phantom.base_center) * 1.4 + phantom.base_center + 9.0 * phantom.septum_dir
    with pytest.raises(LandmarkError, match="surrounds"):
        bullseye(phantom.lv, phantom.lv.replace(V=V))


def test_rv_beside_only_the_apex_has_no_insertions(phantom):
    # an RV that starts above the LV base: no cross-section holds RV vertices
    rv = phantom.rv.replace(V=phantom.rv.V + 1.05 * phantom.length_mm * phantom.long_axis)
    with pytest.raises(LandmarkError, match="does not touch|insertions cannot be found"):
        bullseye(phantom.lv, rv, max_rv_gap_mm=200.0)


def test_lv_in_metres(phantom):
    with pytest.raises(MeshError, match="--units m"):
        bullseye(
            phantom.lv.replace(V=phantom.lv.V / 1000), phantom.rv.replace(V=phantom.rv.V / 1000)
        )


def test_lv_too_short():
    # a flat annulus: its principal axis lies in its plane and the "LV" is one edge long
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    V = np.vstack(
        [
            np.stack([20 * np.cos(t), 20 * np.sin(t), 0 * t], 1),
            np.stack([22 * np.cos(t), 22 * np.sin(t), 0 * t + 0.5], 1),
        ]
    )
    i = np.arange(24)
    F = np.vstack(
        [
            np.stack([i, (i + 1) % 24, i + 24], 1),
            np.stack([(i + 1) % 24, (i + 1) % 24 + 24, i + 24], 1),
        ]
    )
    rv = Mesh(V + [40.0, 0, 0], F)
    with pytest.raises(LandmarkError, match="too short|cross-sections"):
        bullseye(Mesh(V, F), rv)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"segments": 18}, "16 or 17"),
        ({"radius": "t"}, "arclength"),
        ({"n_sections": 2}, "n_sections"),
        ({"n_sections": 12.5}, "n_sections"),
        ({"median_window": 4}, "odd"),
        ({"min_section_points": 1}, "min_section_points"),
        ({"max_rv_gap_mm": -1.0}, "max_rv_gap_mm"),
        ({"segments": 17, "apex_cap": 0.5}, "apex_cap"),
    ],
)
def test_bad_options(phantom, kw, match):
    with pytest.raises(OptionError, match=match):
        bullseye(phantom.lv, phantom.rv, **kw)


def test_not_a_mesh(phantom):
    with pytest.raises(MeshError, match="expected a cardiac_unfold Mesh"):
        bullseye(phantom.lv.V, phantom.rv)


def test_select_label_errors():
    m = Mesh(np.eye(3), [[0, 1, 2]], point_data={"class": np.array([3, 3, 4])})
    with pytest.raises(OptionError, match="no point array 'label'"):
        select_label(m, "label", 3)
    with pytest.raises(OptionError, match=r"class == 3 \(values present: 3, 4\)"):
        select_label(m, "class", 3)
    sub = select_label(m.replace(point_data={"class": np.array([4, 4, 4])}), "class", 4)
    assert sub.n_faces == 1


# ---------------------------------------------------------------------------------------------
# real data: Cobiveco biventricular surfaces
COBIVECO = "cobiveco_biv/examples"


@pytest.fixture(scope="module")
def geo2():
    lv = read_mesh(data_path(f"{COBIVECO}/geo2/heart_endo_lv.ply"))
    rv = read_mesh(data_path(f"{COBIVECO}/geo2/heart_endo_rv.ply"))
    return lv, rv


@pytest.fixture(scope="module")
def geo1():
    m = read_mesh(data_path(f"{COBIVECO}/geo1/heart.vtp"))
    return select_label(m, "class", 3), select_label(m, "class", 4)


def _area_shares_ok(res):
    share = np.array(res.statistics()["area_share"]) * 100
    # Cerqueira 2002: equal thirds of the long axis and 60° (90° apical) sectors, so a basal or mid
    # segment is ~1/6 of ~35 % (≈ 6 %) and an apical one ~1/4 of ~25–30 % (≈ 7 %). The septal
    # sectors shrink with the measured septum (≈ 100° instead of 120° between the insertions of
    # an endocardial RV: × 5/6) and the apical septum further with the narrowing RV apex, so:
    # basal/mid 3.5–9 %, apical 13/15/16 3.5–9.5 %, apical septal 14 1.5–9 %, apex cap 1–5 %.
    # The mid septal pair (8, 9) sits where the septum is both narrowest (~100°) and flattened
    # toward the RV, so less wall per degree: with the apex–mitral long axis geo2 gives 3.9 and
    # 3.3 % (3.0 % allowed there, the free-wall mid segments 7 and 12 grow to 8.2–8.6 %).
    lo = np.full(12, 3.5)
    lo[[7, 8]] = 3.0
    assert ((share[:12] > lo) & (share[:12] < 9.0)).all(), share
    # without segment 17 the apical cap's 3–5 % is shared by the four apical segments (+≈1 %)
    hi = 9.5 if res.segments == 17 else 10.5
    assert ((share[[12, 14, 15]] > 3.5) & (share[[12, 14, 15]] < hi)).all(), share
    assert 1.5 < share[13] < 9.0, share
    if res.segments == 17:
        assert 1.0 < share[16] < 5.0, share
        assert share[16] < share[[12, 14, 15]].min()  # the cap is the smallest apical region


def _segment_distance_to_rv(res, rv):
    from scipy.spatial import cKDTree

    d = cKDTree(rv.V).query(res.mesh.V)[0]
    return {k: float(d[res.aha_segment == k].mean()) for k in range(1, 17)}


@pytest.mark.parametrize("segments", [16, 17])
def test_patient_geo2_anatomy(geo2, segments):
    lv, rv = geo2
    res = bullseye(lv, rv, segments=segments)
    _area_shares_ok(res)
    d = _segment_distance_to_rv(res, rv)
    # the septal segments face the RV, the lateral ones are far from it
    assert max(d[k] for k in (2, 3, 8, 9)) < min(d[k] for k in (5, 6, 11, 12))
    # geo2 is in scanner LPS coordinates: the apex points left (+x), anterior (−y) and inferior
    # (−z); the RV lies right (−x) and anterior (−y) of the LV; the inferior wall faces down
    assert (-res.axis) @ [1, 0, 0] > 0.3 and (-res.axis) @ [0, -1, 0] > 0.3
    assert (-res.axis) @ [0, 0, -1] > 0.2
    assert res.septal_dir @ [-1, 0, 0] > 0.3 and res.septal_dir @ [0, -1, 0] > 0.3
    assert res.anterior_dir @ [0, 0, 1] > 0.5
    assert 70 < res.mm_per_unit < 110  # apex–mitral distance of an adult LV endocardium
    assert res.section_valid.sum() >= res.section_valid.size // 2


def test_patient_geo1_labelled_mean_shape(geo1):
    lv, rv = geo1
    res = bullseye(lv, rv, segments=17)
    _area_shares_ok(res)
    d = _segment_distance_to_rv(res, rv)
    assert max(d[k] for k in (2, 3, 8, 9)) < min(d[k] for k in (5, 6, 11, 12))
    # the mean shape is in RAS (+x right, +y anterior, +z superior): RV to the right, anterior +y
    assert res.septal_dir @ [1, 0, 0] > 0.8
    assert res.anterior_dir @ [0, 1, 0] > 0.8
    assert res.axis @ [0, 0, 1] > 0.9
    # source_id indexes the biventricular mesh
    m = read_mesh(data_path(f"{COBIVECO}/geo1/heart.vtp"))
    sid = res.mesh.point_data["source_id"]
    np.testing.assert_array_equal(m.V[sid], res.mesh.V)
    assert (m.point_data["class"][sid] == 3).all()


def _decimated(mesh: Mesh, fraction=0.5) -> Mesh:
    from cardiac_unfold.mesh.io import to_pyvista

    p = to_pyvista(mesh.replace(point_data={}, cell_data={})).decimate(fraction).triangulate()
    return Mesh(np.asarray(p.points), np.asarray(p.faces).reshape(-1, 4)[:, 1:])


@pytest.mark.parametrize("case", ["geo2", "geo1"])
def test_stable_under_remeshing(case, request):
    from cardiac_unfold.mapping.locate import locate
    from cardiac_unfold.mapping.transfer import interpolate

    lv, rv = request.getfixturevalue(case)
    ref = bullseye(lv, rv, segments=17)
    lv2, rv2 = _decimated(lv), _decimated(rv)
    assert lv2.n_vertices < 0.55 * lv.n_vertices
    res = bullseye(lv2, rv2, segments=17)
    # compare at the original vertices: locate each on the decimated surface, interpolate its
    # bull's-eye position barycentrically and label it there. (Plain nearest-vertex transfer
    # alone already disagrees on ~3 % of these meshes: the decimated vertices moved off the
    # borders, so it would measure the transfer, not the method.) Measured: 98.4 % / 99.8 %.
    hit = locate(lv2.V, lv2.F, lv.V)
    xy = interpolate(res.uv, lv2.F, hit.face, hit.bary)
    lab = aha.segments_from_bullseye(xy, segments=17, apex_cap=res.apex_cap)
    assert (lab == ref.aha_segment).mean() >= 0.97
