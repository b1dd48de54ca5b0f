"""The LV bull's-eye is one-to-one at the base (issue 12): tilted rims, bent axes, closed LVs.

Truth from the phantoms' construction (:func:`cardiac_unfold.phantoms.lv_rv_deformed`): every
vertex's intrinsic angle and height, the AHA segments from them (rings cut by planes at L/3, 2L/3,
the basal ring running up to the rim at each angle), and the bull's-eye radius it should get.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.conftest import data_path

from cardiac_unfold import phantoms
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, read_mesh
from cardiac_unfold.mesh.geometry import face_areas, flipped_faces
from cardiac_unfold.mesh.topology import boundary_edges, boundary_loops
from cardiac_unfold.unfold.lv import bullseye, cut_valve_cap, select_label


def _rim_mask(mesh: Mesh) -> np.ndarray:
    m = np.zeros(mesh.n_vertices, dtype=bool)
    m[np.unique(boundary_edges(mesh.F))] = True
    return m


def _check_one_to_one(res):
    """0 folds, the rim exactly on r = 1, every other vertex strictly inside, and the disc
    covered once: Σ|A2D| equals the area of the rim polygon (a fold would add the overlap)."""
    F, uv = res.mesh.F, res.uv
    assert res.n_flipped == 0
    assert not flipped_faces(uv, F).any()
    assert not res.mesh.cell_data["bullseye_flipped"].any()
    r = np.hypot(*uv.T)
    rim = _rim_mask(res.mesh)
    np.testing.assert_allclose(r[rim], 1.0, atol=1e-12)
    assert r[~rim].max() < 1.0 - 1e-6
    loop = boundary_loops(F, res.mesh.n_vertices)[0]
    P = uv[loop]
    polygon = 0.5 * abs(
        np.dot(P[:, 0], np.roll(P[:, 1], -1)) - np.dot(P[:, 1], np.roll(P[:, 0], -1))
    )
    # the signed areas add up to the polygon exactly when nothing overlaps; |A| sums more if a
    # triangle folds over another
    assert np.abs(face_areas(uv, F)).sum() == pytest.approx(polygon, rel=1e-9)


CASES = [
    {"rim_tilt_deg": 10.0},
    {"rim_tilt_deg": 20.0},
    {"rim_tilt_deg": 30.0, "rim_tilt_toward_deg": -40.0},
    {"bend_deg": 20.0},
    {"bend_deg": 30.0, "bend_toward_deg": 90.0},
    {"closed": True},
    {"closed": True, "rim_tilt_deg": 20.0},
    {"rim_tilt_deg": 20.0, "bend_deg": 25.0, "bend_toward_deg": 0.0},
]


@pytest.mark.parametrize("kw", CASES, ids=lambda kw: "-".join(f"{k}={v}" for k, v in kw.items()))
def test_deformed_phantoms_are_one_to_one_and_segmented(kw):
    ph = phantoms.lv_rv_deformed(n_vertices=4000, seed=5, **kw)
    res = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    _check_one_to_one(res)
    sid = res.mesh.point_data["source_id"]
    ok = ~ph.near_border[sid]
    # acceptance (issue 12): AHA accuracy off the borders unchanged, ≥ 99 % (measured 99.85-100 %)
    assert (res.aha_segment == ph.true_segments_17[sid])[ok].mean() >= 0.99
    # the radius itself: the truth is the AHA plane height (basal ring stretched to the rim).
    # 0.04 of the radius is 3 mm on L = 75 mm, about one edge (2.4 mm at 4k vertices) plus the
    # Bézier's shortfall on a bent axis (the section-centre control points keep 2/3 of an arc's
    # sagitta, ≈ 1.5 mm at 30°); measured ≤ 0.030.
    r = np.hypot(*res.uv.T)
    assert np.abs(r - ph.true_radius()[sid])[ok].max() < 0.04


def test_closed_lv_is_cut_at_its_valve():
    ph = phantoms.lv_rv_deformed(n_vertices=4000, closed=True, rim_tilt_deg=20.0)
    n_wall = ph.lv.n_vertices - ph.n_cap_vertices
    assert not boundary_edges(ph.lv.F).size  # closed input
    res = bullseye(ph.lv, ph.rv)
    sid = res.mesh.point_data["source_id"]
    # every cap vertex is gone, every wall vertex kept in input order
    np.testing.assert_array_equal(sid, np.arange(n_wall))
    cap_faces = (ph.lv.F >= n_wall).any(axis=1)
    assert res.valve_cap_faces == int(cap_faces.sum())
    assert res.valve_cap_area_mm2 == pytest.approx(face_areas(ph.lv.V, ph.lv.F)[cap_faces].sum())
    d = res.to_dict()
    assert d["valve_cap"]["n_faces"] == res.valve_cap_faces and d["n_flipped"] == 0
    # the symptom was Σ|A2D| ≈ 2π (the cap folded over the disc): now π to the rim
    # polygon's deficit, 2π³/(3n²) for n rim vertices (< 0.005 here)
    n_rim = int(_rim_mask(res.mesh).sum())
    assert np.abs(face_areas(res.uv, res.mesh.F)).sum() == pytest.approx(
        math.pi - 2 * math.pi**3 / (3 * n_rim**2), abs=2e-3
    )


def test_closed_lv_with_a_domed_base_is_cut_above_the_wall():
    # a closed LV whose base is a shallow dome (a fitted valve surface, not a plane): rings of the
    # rim raised 2.5 mm each and shrunk, then a tip 10 mm above the rim. The cap is where the
    # outward normal is within 60° of the axis in the basal half: the dome, and none of the wall
    # below the old rim plane.
    ph = phantoms.lv_rv(n_vertices=3000)
    lp = boundary_loops(ph.lv.F, ph.lv.n_vertices)[0]
    n, m, L = ph.lv.n_vertices, lp.size, ph.length_mm
    rings, newV = [lp], []
    for k, f in enumerate((0.85, 0.6, 0.3)):
        newV.append(np.c_[ph.lv.V[lp, :2] * f, np.full(m, L + 2.5 * (k + 1))])
        rings.append(np.arange(n + k * m, n + (k + 1) * m))
    j, jn = np.arange(m), (np.arange(m) + 1) % m
    Fc = [np.c_[rings[-1][j], rings[-1][jn], np.full(m, n + 3 * m)]]
    for r0, r1 in zip(rings[:-1], rings[1:]):
        Fc += [np.c_[r0[j], r0[jn], r1[j]], np.c_[r0[jn], r1[jn], r1[j]]]
    Fc = np.vstack(Fc)
    V = np.vstack([ph.lv.V, *newV, [[0.0, 0.0, L + 10.0]]])
    F = np.vstack([ph.lv.F, Fc])
    if not _consistent(F):
        F = np.vstack([ph.lv.F, Fc[:, ::-1]])
    assert _consistent(F) and not boundary_edges(F).size
    opened, n_faces, area = cut_valve_cap(Mesh(V, F), ph.rv)
    gone = np.setdiff1d(np.arange(V.shape[0]), opened.point_data["source_id"])
    assert n_faces > 0 and area > 0
    assert (V[gone, 2] > L - 1e-9).all()  # nothing below the old rim plane
    assert np.isin(np.arange(n, V.shape[0]), gone).all()  # the dome's rings and tip
    res = bullseye(Mesh(V, F), ph.rv)
    _check_one_to_one(res)


def _consistent(F):
    from cardiac_unfold.mesh.topology import face_adjacency

    return bool(face_adjacency(F)[1].all())


def test_bezier_t_and_arclength_differ_on_a_bent_axis():
    # On a circular-arc centre line turning by θ, a wall point at arc-length fraction e has its
    # foot point at chord-height fraction h(e) = (sin(θe − θ/2) + sin(θ/2)) / (2 sin(θ/2)):
    # arclength mode gives ≈ e, bezier_t (height-linear in t) ≈ h(e). The section-centre control
    # points keep 2/3 of the arc's sagitta, and the speed difference scales with its square, so
    # the measured gap is ≈ (2/3)² ≈ 0.44 of the arc's: measured 0.47-0.49 in the apical band
    # (asserted 0.3-0.7). In the basal ring both radii are stretched to r = 1 at the rim at every
    # angle, which takes up part of the gap there: measured 0.23-0.26 (asserted 0.1-0.6), with
    # the arc's sign (positive toward the apex, negative toward the base). A straight LV gives
    # no difference at all.
    theta = math.radians(40.0)
    ph = phantoms.lv_rv_deformed(n_vertices=6000, bend_deg=40.0)
    a = bullseye(ph.lv, ph.rv)
    b = bullseye(ph.lv, ph.rv, radius="bezier_t")
    diff = np.hypot(*a.uv.T) - np.hypot(*b.uv.T)
    e = ph.height_fraction
    h = (np.sin(theta * e - theta / 2) + np.sin(theta / 2)) / (2 * np.sin(theta / 2))
    for lo, hi, rmin, rmax in ((0.1, 0.3, 0.3, 0.7), (0.7, 0.9, 0.1, 0.6)):
        band = (~ph.near_border) & (e > lo) & (e < hi)
        ratio = diff[band].mean() / (e - h)[band].mean()
        assert rmin < ratio < rmax, (lo, ratio)
    assert diff[(e > 0.1) & (e < 0.3)].mean() > 1e-3
    assert diff[(e > 0.7) & (e < 0.9)].mean() < -5e-4
    straight = phantoms.lv_rv_deformed(n_vertices=6000)
    a0 = bullseye(straight.lv, straight.rv)
    b0 = bullseye(straight.lv, straight.rv, radius="bezier_t")
    assert np.abs(np.hypot(*a0.uv.T) - np.hypot(*b0.uv.T)).max() < 2e-4


def test_deformed_phantom_intrinsic_coordinates_invert_the_construction():
    # the analytic inverse of the bending returns every vertex's construction angle and height
    ph = phantoms.lv_rv_deformed(
        n_vertices=2000, bend_deg=35.0, bend_toward_deg=60.0, rim_tilt_deg=15.0
    )
    alpha, eta = ph.angles_heights(ph.lv.V)
    np.testing.assert_allclose(eta, ph.height_fraction, atol=1e-9)
    d = (alpha - ph.angle_deg + 180.0) % 360.0 - 180.0
    assert np.abs(d[eta > 0.01]).max() < 1e-6
    np.testing.assert_array_equal(ph.segments_at(ph.lv.V), ph.true_segments_17)
    # the rim lies on one plane tilted by 15°
    rim = boundary_loops(ph.lv.F, ph.lv.n_vertices)[0]
    straight = phantoms.lv_rv_deformed(n_vertices=2000, rim_tilt_deg=15.0)
    P = straight.lv.V[boundary_loops(straight.lv.F, straight.lv.n_vertices)[0]]
    n = np.linalg.svd(P - P.mean(axis=0))[2][2]
    assert np.degrees(np.arccos(abs(n[2]))) == pytest.approx(15.0, abs=1e-6)
    assert rim.size == P.shape[0]
    with pytest.raises(Exception, match="rim_tilt_deg"):
        phantoms.lv_rv_deformed(rim_tilt_deg=50.0)
    with pytest.raises(Exception, match="bend_deg"):
        phantoms.lv_rv_deformed(bend_deg=-5.0)


def _overhanging_lv():
    """The phantom with its top 15 % curled back down inside (an overhang at the base): the wall
    above 0.85 L folds down and in, so it cannot be a radial graph about the centre curve."""
    ph = phantoms.lv_rv(n_vertices=4000, seed=2)
    V = ph.lv.V.copy()
    L = ph.length_mm
    z0 = 0.85 * L
    up = V[:, 2] > z0
    over = V[up, 2] - z0
    V[up, 2] = z0 - 0.6 * over
    V[up, :2] *= (1.0 - 0.5 * over / (0.15 * L))[:, None]
    return ph, ph.lv.replace(V=V)


def test_a_folding_lv_warns_counts_and_locate_refuses_the_fold(tmp_path):
    ph, lv = _overhanging_lv()
    with pytest.warns(CardiacUnfoldWarning, match=r"folded triangles.*at the base"):
        res = bullseye(lv, ph.rv)
    assert res.n_flipped > 0
    fl = res.mesh.cell_data["bullseye_flipped"].astype(bool)
    assert fl.sum() == res.n_flipped == int(flipped_faces(res.uv, res.mesh.F).sum())
    assert res.to_dict()["n_flipped"] == res.n_flipped
    um = UnfoldMap.from_mesh(res.mesh, "bullseye")
    F, uv = res.mesh.F, res.uv
    on_fold = uv[F[fl]].mean(axis=1)  # centroids of folded triangles
    hit = um.to_xyz(on_fold)
    assert (hit.face == -1).all() and np.isnan(hit.xyz).all() and hit.on_fold.all()
    # away from the fold the map still answers, and returns the surface point (round trip)
    good = np.flatnonzero(np.hypot(*uv[F].mean(axis=1).T) < 0.5)[:50]
    X = res.mesh.V[F[good]].mean(axis=1)
    back = um.to_xyz(um.to_uv(X).uv)
    assert (back.face >= 0).all()
    np.testing.assert_allclose(back.xyz, X, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# real data
COBIVECO = "cobiveco_biv/examples"


@pytest.mark.parametrize("case", ["geo2", "geo1"])
def test_patient_maps_are_one_to_one(case):
    if case == "geo2":
        lv = read_mesh(data_path(f"{COBIVECO}/geo2/heart_endo_lv.ply"))
        rv = read_mesh(data_path(f"{COBIVECO}/geo2/heart_endo_rv.ply"))
    else:
        m = read_mesh(data_path(f"{COBIVECO}/geo1/heart.vtp"))
        lv, rv = select_label(m, "class", 3), select_label(m, "class", 4)
    # before issue 12: 92 (geo2) and 46 (geo1) folded triangles, 91 / 44 wall vertices on r = 1
    for segments in (16, 17):
        _check_one_to_one(bullseye(lv, rv, segments=segments))


def test_the_transform_object_is_the_map():
    # BullseyeTransform maps any 3D point; on the LV's own vertices it is the bullseye array
    # (rim vertices, set to exactly 1 in the array, agree to rounding), and a rigid motion of
    # the points together with the meshes leaves the map unchanged
    ph = phantoms.lv_rv_deformed(n_vertices=3000, rim_tilt_deg=20.0, bend_deg=20.0)
    res = bullseye(ph.lv, ph.rv)
    np.testing.assert_allclose(res.transform(res.mesh.V), res.uv, atol=1e-9)
    r, phi = res.transform.polar(res.mesh.V)
    np.testing.assert_allclose(r * np.cos(phi), res.uv[:, 0], atol=1e-9)
    # a point pushed away from the centre curve along its own normal (an epicardial vein over
    # the wall) keeps its place on the map: the transform is radial about the curve. Newton
    # starts from the moved point's height, so its foot point is found again to ~1e-6.
    from cardiac_unfold.unfold.lv import bezier_points, project_onto_bezier

    tr = res.transform
    Q = (res.mesh.V - tr.origin) @ tr.frame
    t = project_onto_bezier(tr.curve, Q)
    inner = (t > 0.05) & (t < 0.95)
    B = bezier_points(tr.curve, t[inner])
    P2 = tr.origin + (B + 1.4 * (Q[inner] - B)) @ tr.frame.T  # 40 % farther out
    assert np.linalg.norm(P2 - res.mesh.V[inner], axis=1).min() > 3.0
    np.testing.assert_allclose(tr(P2), res.uv[inner], atol=1e-5)


def test_locate_cli_refuses_points_on_a_fold(tmp_path, capsys):
    import warnings

    from cardiac_unfold.cli import main
    from cardiac_unfold.mesh import write_mesh

    ph, lv = _overhanging_lv()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        res = bullseye(lv, ph.rv)
    write_mesh(res.mesh, tmp_path / "be.vtp")
    fl = res.mesh.cell_data["bullseye_flipped"].astype(bool)
    on_fold = res.uv[res.mesh.F[fl][0]].mean(axis=0)
    (tmp_path / "picks.csv").write_text(
        f"u,v\n{float(on_fold[0])!r},{float(on_fold[1])!r}\n0.05,0.02\n"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # the CLI prints a warning as one "warning:" line
        rc = main(
            [
                "locate",
                str(tmp_path / "be.vtp"),
                "--uv",
                str(tmp_path / "picks.csv"),
                "-o",
                str(tmp_path / "xyz.csv"),
            ]
        )
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "folded triangles" in err and "refused" in err  # the CLI's one warning line
    rows = (tmp_path / "xyz.csv").read_text().splitlines()
    assert rows[1].endswith(",,,-1")  # refused: empty x,y,z, face -1
    assert not rows[2].endswith(",-1") and ",," not in rows[2]  # the good point is answered
