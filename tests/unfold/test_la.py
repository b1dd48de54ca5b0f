"""LA unfold (Karim et al. 2014 §2.1): exact and convergent truths, invariances, holes, errors."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError, MissingDependencyError, OptionError, TopologyError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, geometry, read_mesh, topology
from cardiac_unfold.unfold import la as la_mod
from cardiac_unfold.unfold import solvers, weights
from cardiac_unfold.unfold.boundary import boundary_positions, hole_fans
from cardiac_unfold.unfold.la import LAUnfold, parameterize, unfold_la

R_OUT, R_HOLE = 20.0, 5.0


def _annulus(seed: int, n_inner: int = 400, hole: bool = True):
    """Flat irregular mesh (mm): regular 64-gon rim of radius 20, optional regular 16-gon hole of
    radius 5 at the centre (convex, so its fan filling does not overlap), jittered interior
    points in between; Delaunay, CCW faces. Returns P (n, 2), F, rim indices, hole indices."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(64) / 64
    rim = np.c_[np.cos(t), np.sin(t)] * R_OUT
    th = 2 * np.pi * (np.arange(16) + 0.5) / 16
    ring = np.c_[np.cos(th), np.sin(th)] * R_HOLE
    pts = rng.uniform(-R_OUT, R_OUT, (6 * n_inner, 2))
    r = np.linalg.norm(pts, axis=1)
    pts = pts[(r < R_OUT - 1.0) & (r > (R_HOLE + 1.0 if hole else 0.0))][:n_inner]
    P = np.r_[rim, ring, pts] if hole else np.r_[rim, pts]
    F = Delaunay(P).simplices.astype(np.int64)
    if hole:  # drop the triangles inside the hole (all three vertices on the hole ring)
        on_ring = np.zeros(len(P), dtype=bool)
        on_ring[64:80] = True
        F = F[~on_ring[F].all(axis=1)]
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    return P, F, np.arange(64), (np.arange(64, 80) if hole else None)


def _rigid(seed: int):
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=seed).as_matrix(), rng.uniform(-150, 150, 3)


def _to3d(P, seed):
    R, t = _rigid(seed)
    return np.c_[P, np.zeros(len(P))] @ R.T + t


# ---------------------------------------------------------------------------------------------
# exact: linear precision
@pytest.mark.parametrize(
    ("method", "lam"),
    [("desbrun", 0.0), ("desbrun", 0.5), ("desbrun", 1.0), ("mvc", 1.0), ("harmonic", 1.0)],
)
def test_planar_mesh_with_boundary_on_itself_is_reproduced(method, lam):
    # Flat irregular mesh moved into 3D by a random rigid motion (seed 7); its boundary is fixed
    # at its own 2D coordinates, so linear precision says the solution is the mesh itself. A direct
    # solve of a system with condition ~1e4 on coordinates of 20 mm gives ~1e-16·1e4·20 ≈ 1e-11 mm.
    P, F, _, _ = _annulus(11, hole=False)
    V = _to3d(P, 7)
    b = np.concatenate(topology.boundary_loops(F, len(P)))
    uv = parameterize(V, F, b, P[b], lam=lam, method=method)
    assert np.abs(uv - P).max() < 1e-9


@pytest.mark.parametrize("lam", [0.0, 0.5, 1.0])
def test_planar_mesh_with_a_filled_hole_is_reproduced(lam):
    # The temporary fan filling of a convex hole is flat and non-overlapping: still exact.
    P, F, rim, hole = _annulus(12)
    V = _to3d(P, 8)
    loops = topology.boundary_loops(F, len(P))
    hole_loop = [lp for lp in loops if set(lp.tolist()) == set(hole.tolist())][0]
    C, fans = hole_fans(V, [hole_loop])
    uv = parameterize(np.r_[V, C], np.r_[F, fans], rim, P[rim], lam=lam)
    assert np.abs(uv[: len(P)] - P).max() < 1e-9


@pytest.mark.parametrize("lam", [0.0, 0.5, 1.0])
def test_unfold_of_a_flat_disc_with_a_hole_is_the_mesh_itself(lam):
    # End to end: a flat disc (regular 64-gon rim) onto the disc boundary. Arc-length spacing of a
    # regular polygon puts each rim vertex at its own angle, the area scaling restores mm, and the
    # start (rim vertex 0 at angle 0) fixes the rotation: uv equals the input's 2D coordinates.
    P, F, rim, hole = _annulus(13)
    V = _to3d(P, 9)
    method = "harmonic" if lam == 1.0 else "desbrun"  # the area flow is on the square only
    res = unfold_la(Mesh(V, F), boundary="disc", lam=lam, start_xyz=V[0], method=method)
    # scale = sqrt(area of 64-gon / area of the 64-gon inscribed in the unit circle) = 20 exactly
    assert res.scale == pytest.approx(R_OUT, rel=1e-12)
    assert np.abs(res.uv - P).max() < 1e-9
    assert res.n_flipped == 0 and res.orientation == "flat"
    assert len(res.holes) == 1 and res.holes[0].n_vertices == 16


def test_tutte_has_no_linear_precision_but_does_not_fold():
    P, F, _, _ = _annulus(14, hole=False)
    V = _to3d(P, 10)
    b = np.concatenate(topology.boundary_loops(F, len(P)))
    uv = parameterize(V, F, b, P[b], method="tutte")
    assert np.abs(uv - P).max() > 1e-2  # uniform weights move an irregular mesh
    assert (geometry.face_areas(uv, F) > 0).all()


# ---------------------------------------------------------------------------------------------
# convergent: hemisphere → stereographic projection
def _stereo_error(n_vertices, seed=0):
    """Mean spacing h (mm) and the RMS and max distance of the disc map to the exact one (unit
    disc units) on the hemisphere of radius 20 mm with about ``n_vertices`` vertices."""
    m = phantoms.hemisphere(radius_mm=20.0, n_vertices=n_vertices, seed=seed)
    res = unfold_la(m, boundary="disc", start_xyz=(20.0, 0.0, 0.0))
    V = m.V
    # Stereographic projection from the south pole (0, 0, −R) onto z = 0, scaled so the equator
    # is the unit circle: (x, y) / (R + z). It is conformal, and the conformal map of the
    # hemisphere onto the disc that fixes the equator's arc-length (= angle) parametrisation is
    # unique, so the discrete harmonic (λ = 1) map converges to it, rotated by the start angle.
    ref = V[:, :2] / (20.0 + V[:, 2:3])
    a = np.arctan2(V[res.start_vertex, 1], V[res.start_vertex, 0])
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    d = np.linalg.norm(res.uv / res.scale - ref @ rot.T, axis=1)
    h = np.sqrt(2 * np.pi * 20.0**2 / len(V))  # spacing of n points spread over the area 2πR²
    return h, float(np.sqrt(np.mean(d**2))), float(d.max())


def test_hemisphere_converges_to_stereographic_projection():
    # The order of convergence is the slope of log(error) against log(h) over four halvings of
    # the area per vertex (1k → 16k vertices, seed 0). Cotangent weights on a Delaunay mesh of a
    # smooth surface converge as O(h²) at the vertices; an O(h) error would give slopes near 1.
    # Measured on seeds 0–4: RMS slope 1.96–2.00 (seed 0: 1.96; RMS 2.5e-4 → 1.6e-5), max slope
    # 1.60–1.92 (seed 0: 1.92; 1.05e-3 → 7.8e-5; the worst vertex depends on the sampler's local
    # irregularity, hence the spread). Asserted: RMS slope within 0.2 of 2, max slope ≥ 1.5 —
    # both exclude O(h) by a wide margin — and the absolute error at 16k below 2e-5 / 1.5e-4.
    r = np.array([_stereo_error(n) for n in (1000, 2000, 4000, 8000, 16000)])
    log_h = np.log(r[:, 0])
    rms_order = np.polyfit(log_h, np.log(r[:, 1]), 1)[0]
    max_order = np.polyfit(log_h, np.log(r[:, 2]), 1)[0]
    assert abs(rms_order - 2.0) < 0.2, rms_order
    assert max_order >= 1.5, max_order
    assert r[-1, 1] < 2e-5 and r[-1, 2] < 1.5e-4


def test_hemisphere_scale_and_orientation():
    m = phantoms.hemisphere(radius_mm=20.0, n_vertices=1500, seed=1)
    res = unfold_la(m, boundary="square")
    assert res.orientation == "outward"
    a2 = geometry.face_areas(res.uv, res.F)
    assert (a2 > 0).all()  # epi view of outward faces keeps their orientation
    # total 2D area equals total 3D area; both sums round at ~1e-16·m
    assert np.abs(a2).sum() == pytest.approx(geometry.surface_area(m.V, m.F), rel=1e-9)
    np.testing.assert_allclose(res.uv[res.start_vertex], [0.0, 0.0], atol=1e-12)
    assert res.uv.min() >= -1e-9 and res.uv.max() <= res.scale + 1e-9


# ---------------------------------------------------------------------------------------------
# invariances
@pytest.fixture(scope="module")
def la_open():
    return phantoms.la(closed=False, edge_mm=2.0, seed=0)


@pytest.mark.parametrize("boundary", ["square", "disc"])
def test_rigid_motion_does_not_change_uv(la_open, boundary):
    # Weights and the default start are intrinsic; a rigid motion (seed 21) leaves uv equal up to
    # round-off amplified by the solve (~1e-12 · scale).
    m = la_open.mesh
    R, t = _rigid(21)
    moved = m.replace(V=m.V @ R.T + t)
    a = unfold_la(m, boundary=boundary)
    b = unfold_la(moved, boundary=boundary)
    assert a.start_vertex == b.start_vertex
    np.testing.assert_allclose(b.uv, a.uv, atol=1e-9 * a.scale)
    s = a.rim[5]
    # λ = 0.5: the area flow on the square, the paper's mix on the disc
    kw = {"lam": 0.5, "method": "harmonic" if boundary == "square" else "desbrun"}
    c = unfold_la(m, boundary=boundary, start_xyz=m.V[s], **kw)
    d = unfold_la(moved, boundary=boundary, start_xyz=moved.V[s], **kw)
    assert c.start_vertex == s == d.start_vertex
    np.testing.assert_allclose(d.uv, c.uv, atol=1e-9 * c.scale)


def test_uniform_scaling_scales_uv(la_open):
    m = la_open.mesh
    a = unfold_la(m, lam=0.5)
    b = unfold_la(m.replace(V=2.5 * m.V), lam=0.5)
    assert b.scale == pytest.approx(2.5 * a.scale, rel=1e-12)
    np.testing.assert_allclose(b.uv, 2.5 * a.uv, atol=1e-9 * b.scale)


def test_inward_faces_give_the_same_epi_map(la_open):
    m = la_open.mesh
    a = unfold_la(m)
    b = unfold_la(m.replace(F=m.F[:, ::-1]))
    assert (a.orientation, b.orientation) == ("outward", "inward")
    assert a.start_vertex == b.start_vertex
    np.testing.assert_allclose(b.uv, a.uv, atol=1e-9 * a.scale)


@pytest.mark.parametrize("boundary", ["square", "disc"])
def test_endo_view_mirrors_and_keeps_the_start(la_open, boundary):
    m = la_open.mesh
    epi = unfold_la(m, boundary=boundary)
    endo = unfold_la(m, boundary=boundary, view="endo")
    assert (geometry.face_areas(endo.uv, m.F) < 0).all()
    np.testing.assert_allclose(endo.uv[endo.start_vertex], epi.uv[epi.start_vertex], atol=1e-12)
    mirrored = epi.uv[:, ::-1] if boundary == "square" else epi.uv * [1, -1]
    np.testing.assert_allclose(endo.uv, mirrored, atol=1e-9 * epi.scale)


def test_square_boundary_corners_and_arc_length():
    t = np.linspace(0, 1, 20, endpoint=False)
    B = boundary_positions(t, "square")
    for c, corner in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]):
        assert np.abs(B - corner).sum(axis=1).min() < 1e-15, c
    assert ((B >= 0) & (B <= 1)).all()
    d = np.linalg.norm(np.diff(np.r_[B, B[:1]], axis=0), axis=1)
    np.testing.assert_allclose(d, 0.2)  # 20 evenly spaced vertices: 5 per side, 0.2 apart


# ---------------------------------------------------------------------------------------------
# holes, output
def test_holes_stay_holes_and_are_reported(la_open):
    m = la_open.mesh
    res = unfold_la(m)
    assert isinstance(res, LAUnfold)
    np.testing.assert_array_equal(res.F, m.F)  # real triangles only, input order
    np.testing.assert_array_equal(res.mesh.point_data["source_id"], np.arange(m.n_vertices))
    np.testing.assert_array_equal(res.mesh.point_data["input_source_id"], m.point_data["source_id"])
    np.testing.assert_array_equal(res.mesh.point_data["autolabels"], m.point_data["autolabels"])
    loops_in = topology.boundary_loops(m.F, m.n_vertices)
    loops_out = topology.boundary_loops(res.F, res.mesh.n_vertices)
    assert [lp.tolist() for lp in loops_in] == [lp.tolist() for lp in loops_out]
    assert len(res.holes) == 5 and res.defects == ()
    perims = sorted((topology.loop_length(m.V, lp) for lp in loops_in), reverse=True)
    assert [h.perimeter_mm for h in res.holes] == pytest.approx(perims[1:], rel=1e-12)
    assert sorted(res.rim.tolist()) == sorted(
        loops_in[int(np.argmax([topology.loop_length(m.V, lp) for lp in loops_in]))].tolist()
    )
    d = json.loads(json.dumps(res.to_dict()))
    assert (
        d["n_holes"] == 5
        and d["units"]["uv"] == "mm"
        and set(d["timings_s"]) >= {"assembly", "factorization", "solve", "total"}
    )
    assert res.mesh.point_data["uv"].dtype == np.float64


def test_mv_near_picks_another_loop(la_open):
    m = la_open.mesh
    loops = topology.boundary_loops(m.F, m.n_vertices)
    lengths = [topology.loop_length(m.V, lp) for lp in loops]
    other = loops[int(np.argsort(lengths)[-2])]
    res = unfold_la(m, mv_near_xyz=m.V[other[0]] + 0.5)
    assert sorted(res.rim.tolist()) == sorted(other.tolist())
    assert len(res.holes) == 5


def _spiky_disc():
    # Spiky random heights over a flat disc (seed 0) make obtuse triangles with negative cotangent
    # weights: the mesh's own cotangent (desbrun, λ = 1) map folds.
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    P = np.r_[np.c_[np.cos(t), np.sin(t)] * 10, rng.uniform(-7, 7, (60, 2))]
    F = Delaunay(P).simplices
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    return Mesh(np.c_[P, np.r_[np.zeros(24), rng.uniform(0, 15, 60)]], F)


def test_flip_warning_names_the_fold_free_methods():
    m = _spiky_disc()
    with pytest.warns(CardiacUnfoldWarning, match="--method harmonic repairs folds; --method mvc"):
        res = unfold_la(m, boundary="disc", method="desbrun")
    assert res.n_flipped > 0
    assert unfold_la(m, boundary="disc", method="mvc").n_flipped == 0


@pytest.mark.parametrize(("lam", "boundary"), [(1.0, "disc"), (1.0, "square"), (0.0, "square")])
def test_default_harmonic_map_does_not_fold_where_cotangent_weights_do(lam, boundary):
    # the same mesh: intrinsic Delaunay weights + the local repair leave no fold, at both ends of λ
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)  # zero-area rim ears on the square
        res = unfold_la(_spiky_disc(), boundary=boundary, lam=lam)
    assert res.n_flipped == 0 and res.method == "harmonic"


def test_area_flow_is_on_the_square_only(la_open):
    with pytest.raises(OptionError, match="on the square only"):
        unfold_la(la_open.mesh, boundary="disc", lam=0.5)


def test_degenerate_ear_on_the_square_is_counted():
    # A triangle made of three consecutive rim vertices on one side of the square has zero area.
    k = 12
    t = 2 * np.pi * np.arange(k) / k
    V = np.r_[np.c_[10 * np.cos(t), 10 * np.sin(t), np.zeros(k)], [[0, 0, 3.0]]]
    F = [[0, 1, 2]] + [[i, (i + 1) % k, k] for i in range(2, k)] + [[0, 2, k]]
    with pytest.warns(CardiacUnfoldWarning, match="zero area"):
        res = unfold_la(Mesh(V, F), start_xyz=V[0])
    assert res.n_degenerate == 1
    assert unfold_la(Mesh(V, F), boundary="disc").n_degenerate == 0


def test_solvers_agree():
    m = phantoms.hemisphere(radius_mm=20.0, n_vertices=1500, seed=2)
    a = unfold_la(m, solver="superlu", lam=0.5, method="desbrun")
    assert a.solver.startswith("superlu")
    if not solvers.pardiso_available():
        pytest.skip("pypardiso not installed (extra 'fast')")
    b = unfold_la(m, solver="pardiso", lam=0.5, method="desbrun")
    assert b.solver == "pardiso-lu"
    np.testing.assert_allclose(b.uv, a.uv, atol=1e-9 * a.scale)
    c = unfold_la(m, solver="pardiso")
    assert c.solver == "pardiso-cholesky"


# ---------------------------------------------------------------------------------------------
# real data
REAL = [
    "vampy_lasc_b003/models/atrium/atrium.vtp",
    "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp",
]


@pytest.mark.parametrize("rel", REAL)
@pytest.mark.parametrize("kw", [{"lam": 1.0}, {"lam": 0.5}, {"method": "mvc"}])
def test_real_open_las_unfold_without_flips(rel, kw, shared_data):
    m = read_mesh(shared_data(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = unfold_la(m, **kw)
    assert res.n_flipped == 0 and res.n_degenerate == 0
    assert res.orientation == "outward"
    n_loops = len(topology.boundary_loops(m.F, m.n_vertices))
    assert len(res.holes) == n_loops - 1


def test_lasc_hole_labels_and_small_defect(shared_data):
    m = read_mesh(shared_data("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp"))
    res = unfold_la(m, defects_below_mm=15.0)
    # the four pulmonary veins (LASC labels 76-79) and the 11-vertex defect of the challenge mesh
    assert sorted(h.label for h in res.holes) == [76, 77, 78, 79]
    assert [h.n_vertices for h in res.defects] == [11]
    assert res.mesh.n_faces == m.n_faces  # the defect stays open in the output


# ---------------------------------------------------------------------------------------------
# errors
def test_closed_mesh_is_a_topology_error():
    m = phantoms.la(closed=True, edge_mm=3.0).mesh
    with pytest.raises(TopologyError, match="closed.*opened at the mitral valve"):
        unfold_la(m)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"lam": 1.5}, "lambda 1.5 is out of range"),
        ({"lam": float("nan")}, "out of range"),
        ({"lam": "x"}, "not a number"),
        ({"boundary": "circle"}, "unknown boundary 'circle'"),
        ({"method": "lscm"}, "unknown method"),
        ({"view": "side"}, "unknown view"),
        ({"solver": "cholmod"}, "unknown solver"),
        ({"method": "mvc", "lam": 0.5}, "desbrun only"),
        ({"start_xyz": (1.0, 2.0)}, "three finite coordinates"),
        ({"start_xyz": (500.0, 0.0, 0.0)}, "mm from the nearest MV-rim vertex"),
        ({"mv_near_xyz": (500.0, 0.0, 0.0)}, "near the mitral-valve rim"),
        ({"defects_below_mm": -1.0}, "finite length"),
        ({"defects_below_mm": "x"}, "not a number"),
    ],
)
def test_bad_options(la_open, kw, match):
    with pytest.raises(OptionError, match=match):
        unfold_la(la_open.mesh, **kw)


def test_several_components_suggest_keep_largest():
    a = phantoms.hemisphere(radius_mm=20.0, n_vertices=400, seed=0)
    b = phantoms.hemisphere(radius_mm=5.0, n_vertices=100, seed=1)
    both = Mesh(np.r_[a.V, b.V + 100.0], np.r_[a.F, b.F + a.n_vertices])
    with pytest.raises(TopologyError, match="--keep-largest"):
        unfold_la(both)
    with pytest.warns(CardiacUnfoldWarning, match="kept the largest"):
        res = unfold_la(both, keep_largest=True)
    assert res.mesh.n_vertices == a.n_vertices
    np.testing.assert_array_equal(res.mesh.point_data["source_id"], np.arange(a.n_vertices))


def test_inconsistent_faces_are_reoriented_with_a_warning(la_open):
    m = la_open.mesh
    F = m.F.copy()
    F[[3, 50, 700]] = F[[3, 50, 700]][:, ::-1]
    with pytest.warns(CardiacUnfoldWarning, match="flipped 3 triangles"):
        res = unfold_la(m.replace(F=F))
    np.testing.assert_array_equal(res.F, m.F)
    np.testing.assert_allclose(res.uv, unfold_la(m).uv, atol=1e-12 * res.scale)


def test_non_manifold_edge():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(TopologyError, match="non-manifold"):
        unfold_la(Mesh(V, F))


def test_surface_with_a_handle():
    # a torus (12 × 8 grid) with one quad removed: one boundary loop but genus 1
    nu, nv = 12, 8
    u, v = np.meshgrid(
        2 * np.pi * np.arange(nu) / nu, 2 * np.pi * np.arange(nv) / nv, indexing="ij"
    )
    V = np.c_[
        ((20 + 5 * np.cos(v)) * np.cos(u)).ravel(),
        ((20 + 5 * np.cos(v)) * np.sin(u)).ravel(),
        (5 * np.sin(v)).ravel(),
    ]
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx, np.roll(idx, -1, axis=0)
    c, d = np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)
    F = np.r_[np.c_[a.ravel(), b.ravel(), c.ravel()], np.c_[a.ravel(), c.ravel(), d.ravel()]]
    F = np.delete(F, [0, nu * nv], axis=0)  # the two triangles of quad 0
    with pytest.raises(TopologyError, match="1 handle"):
        unfold_la(Mesh(V, F))


def test_parameterize_validation():
    P, F, rim, _ = _annulus(15, n_inner=50, hole=False)
    with pytest.raises(MeshError, match="boundary_uv has shape"):
        parameterize(P, F, rim, P[rim[:-1]])
    with pytest.raises(MeshError, match="repeated"):
        parameterize(P, F, np.r_[rim, rim[:1]], np.r_[P[rim], P[rim[:1]]])
    with pytest.raises(MeshError, match="in \\[0, "):
        parameterize(P, F, np.r_[rim[:-1], len(P) + 3], P[rim])
    with pytest.raises(MeshError, match="not used by any triangle"):
        parameterize(np.r_[P, [[0.0, 0.0]]], F, rim, P[rim])
    with pytest.raises(OptionError, match="out of range"):
        parameterize(P, F, rim, P[rim], lam=-0.1)


# ---------------------------------------------------------------------------------------------
# solvers
def _spd_system(seed=0):
    P, F, rim, _ = _annulus(seed, n_inner=150, hole=False)
    w = weights.cotangent_weights(np.c_[P, np.zeros(len(P))], F)
    return la_mod._assemble(len(P), F, w, rim, P[rim]), la_mod._assemble(
        len(P), F, w, rim, P[rim], upper=True
    )


@pytest.mark.parametrize("solver", ["superlu", "pardiso"])
def test_upper_and_full_storage_agree(solver):
    if solver == "pardiso" and not solvers.pardiso_available():
        pytest.skip("pypardiso not installed (extra 'fast')")
    (A, b, _), (U, bu, _) = _spd_system()
    assert U.nnz < A.nnz
    x = solvers.solve(A, b, symmetric=True, solver=solver)
    y = solvers.solve(U, bu, symmetric=True, solver=solver, storage="upper")
    assert x.residual < 1e-12 and y.residual < 1e-12
    np.testing.assert_allclose(y.X, x.X, atol=1e-10)


@pytest.mark.parametrize("storage", ["full", "upper"])
def test_reused_factorization_solves_other_right_hand_sides(storage):
    # inside reuse_factorizations() a second solve of the same matrix uses the kept factor (no
    # factorization time) and gives what a fresh factorization gives; another matrix, and any
    # solve after the block, factorize again
    if not solvers.pardiso_available():
        pytest.skip("pypardiso not installed (extra 'fast')")
    (A, b, _), (U, bu, _) = _spd_system()
    M, rhs = (A, b) if storage == "full" else (U, bu)
    rhs2 = np.random.default_rng(1).normal(size=rhs.shape)
    fresh = [solvers.solve(M, r, symmetric=True, solver="pardiso", storage=storage) for r in (rhs, rhs2)]
    with solvers.reuse_factorizations():
        first = solvers.solve(M, rhs, symmetric=True, solver="pardiso", storage=storage)
        again = solvers.solve(M, rhs2, symmetric=True, solver="pardiso", storage=storage)
        other = solvers.solve(2.0 * M, rhs, symmetric=True, solver="pardiso", storage=storage)
    after = solvers.solve(M, rhs2, symmetric=True, solver="pardiso", storage=storage)
    assert first.factorization_s > 0 and other.factorization_s > 0 and after.factorization_s > 0
    assert again.factorization_s == 0.0 and again.solver == fresh[1].solver
    np.testing.assert_allclose(again.X, fresh[1].X, atol=1e-12)
    np.testing.assert_allclose(other.X, 0.5 * fresh[0].X, atol=1e-12)
    assert solvers._KEPT is None  # freed on leaving the block


def test_singular_system_is_a_topology_error():
    # a second triangle not connected to any fixed vertex: its rows have no anchor
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 0], [6, 5, 0], [5, 6, 0.0]])
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 5, 6]])
    with pytest.raises(TopologyError, match="is singular") as err:
        parameterize(V, F, [0, 1, 2, 3], V[:4, :2], solver="superlu")
    assert "ill-conditioned" not in str(err.value)


def test_ill_conditioned_system_is_called_so_not_singular():
    # SPD with condition number 1e16 (eigenvalues 1 ... 1e-16, a random orthogonal basis, seed 0):
    # invertible, and a backward-stable factorization leaves a residual ~ eps * cond >> 1e-8, so
    # the solver must report an ill-conditioned system with the residual it reached
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.normal(size=(40, 40)))
    A = sp.csr_matrix((Q * np.geomspace(1.0, 1e-16, 40)) @ Q.T)
    with pytest.raises(TopologyError, match=r"ill-conditioned.*residual reached is \S+ \(> 1e-08\)"):
        solvers.solve(A, rng.normal(size=40), symmetric=True, solver="superlu")


def test_bad_storage_and_missing_pardiso(monkeypatch):
    (A, b, _), _ = _spd_system()
    with pytest.raises(OptionError, match="storage"):
        solvers.solve(A, b, storage="upper")

    def missing():
        raise MissingDependencyError(
            "the PARDISO solver needs pypardiso: pip install 'cardiac-unfold[fast]'"
        )

    monkeypatch.setattr(solvers, "_pypardiso", missing)
    with pytest.raises(MissingDependencyError, match="fast"):
        solvers.solve(A, b, symmetric=True, solver="pardiso")


@pytest.mark.parametrize("method", ["desbrun", "tutte"])
def test_symmetric_assembly_equals_the_full_one_even_with_repeated_indices(method):
    # The symmetric (upper-triangle) assembly keeps one entry per triangle edge; it must give the
    # same system as the full six-entry assembly, also when fixed vertices are unsorted, a triangle
    # has two or three fixed vertices, and a triangle repeats an index (w (u_i - u_i) adds nothing).
    m = phantoms.la(closed=False, edge_mm=3.0).mesh
    # (cotangent weights of a repeated-index triangle are clipped at 1e8, and the full assembly's
    # +1e8 - 1e8 on the diagonal loses digits: that case is checked with Tutte's weights only)
    V, F = m.V, (np.r_[m.F, [[4, 4, 5]]] if method == "tutte" else m.F)
    rng = np.random.default_rng(0)
    fixed = rng.permutation(m.n_vertices)[: m.n_vertices // 3]
    fuv = rng.normal(size=(fixed.size, 2))
    w, spd = la_mod._directed_weights(V, F, 1.0, method)
    assert spd and w.size == 3 * F.shape[0]  # the symmetric half: blocks 0-2
    Au, bu, fu = la_mod._assemble(m.n_vertices, F, w, fixed, fuv, upper=True)
    # the full six-entry set: blocks 3-5 (pairs (j, i)) repeat blocks 0-2 for symmetric weights
    Af, bf, ff = la_mod._assemble(m.n_vertices, F, np.r_[w, w], fixed, fuv, upper=False)
    np.testing.assert_array_equal(fu, ff)
    full_from_upper = (Au + Au.T).toarray() - np.diag(Au.diagonal())
    # the two assemblies add the same numbers in another order: rounding only (entries ~1-10)
    np.testing.assert_allclose(full_from_upper, Af.toarray(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(bu, bf, rtol=0, atol=1e-12)


def test_a_piece_touching_at_one_vertex_is_reported_as_such():
    # a disc plus a separate closed tetrahedron glued at one vertex: Euler characteristic gives a
    # negative "genus"; the message must not talk about handles
    P, F, _, _ = _annulus(1, n_inner=100, hole=False)
    V = np.c_[P, np.zeros(len(P))]
    n = V.shape[0]
    tip = int(F[0, 0])
    T = np.array([[0, 0, 5.0], [1, 0, 5], [0, 1, 5]]) + V[tip]
    V2 = np.r_[V, T]
    a, b, c = n, n + 1, n + 2
    tet = np.array([[tip, b, a], [tip, c, b], [tip, a, c], [a, b, c]])
    with pytest.raises(TopologyError, match="touches the rest at a single vertex"):
        unfold_la(Mesh(V2, np.r_[F, tet]), boundary="disc")


def test_defects_below_only_reports_small_holes_and_the_old_name_is_deprecated(la_open):
    # unfold_la never fills a hole (that is prepare --fill-holes-below): holes shorter than the
    # bound move from `holes` to `defects`, the output keeps every input triangle and nothing else
    m = la_open.mesh
    every = unfold_la(m)
    perims = sorted(h.perimeter_mm for h in every.holes)
    cut = 0.5 * (perims[0] + perims[1])  # between the two shortest holes: exactly one defect
    res = unfold_la(m, defects_below_mm=cut)
    assert [h.perimeter_mm for h in res.defects] == [perims[0]]
    assert len(res.holes) == len(every.holes) - 1
    assert res.mesh.n_faces == m.n_faces
    np.testing.assert_array_equal(res.uv, every.uv)  # the solve is the same: only the report moves
    with pytest.warns(DeprecationWarning, match="never filled holes.*defects_below_mm"):
        old = unfold_la(m, fill_holes_below_mm=cut)
    assert [h.perimeter_mm for h in old.defects] == [perims[0]]
    with pytest.raises(OptionError, match="defects_below_mm only"):
        unfold_la(m, defects_below_mm=cut, fill_holes_below_mm=cut)


def test_the_row_normalised_mix_is_not_the_gradient_of_the_mixed_energy():
    # What the docs say: for 0 < lam < 1 `desbrun` mixes the cotangent and chi systems after
    # normalising each row, which is not the gradient equation lam*grad E_A + (1-lam)*grad E_chi = 0
    # (the two raw systems added with one factor). On a curved mesh the two solutions differ;
    # at lam = 1 the row normalisation changes nothing (same solution as the raw cotangent system).
    from cardiac_unfold.unfold import harmonic

    m = phantoms.hemisphere(radius_mm=20.0, n_vertices=600, seed=0)
    V, F = m.V, m.F
    rim = topology.boundary_loops(F, m.n_vertices)[0]
    buv = boundary_positions(np.linspace(0, 1, rim.size, endpoint=False), "disc")
    lam = 0.5
    mixed = parameterize(V, F, rim, buv, lam=lam, method="desbrun")
    La = weights.laplacian(m.n_vertices, F, weights.cotangent_weights(V, F))
    Lx = weights.laplacian(m.n_vertices, F, weights.authalic_weights(V, F))
    grad, _ = harmonic.solve_fixed(lam * La + (1 - lam) * Lx, rim, buv, symmetric=False)
    # maps of the unit disc; measured difference 4.2e-3, the solves are accurate to ~1e-12
    assert np.abs(mixed - grad).max() > 1e-3
    harm, _ = harmonic.solve_fixed(La, rim, buv, symmetric=False)
    np.testing.assert_allclose(parameterize(V, F, rim, buv, lam=1.0, method="desbrun"), harm, atol=1e-9)
