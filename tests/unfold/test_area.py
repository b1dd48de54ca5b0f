"""The area-faithful end of λ: the density-equalizing flow (known answers and the real atria)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial import Delaunay

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, geometry
from cardiac_unfold.unfold import area
from cardiac_unfold.unfold.la import unfold_la


def _unit_square(n: int = 41):
    x = np.linspace(0, 1, n)
    P = np.stack(np.meshgrid(x, x, indexing="ij"), -1).reshape(-1, 2)
    F = Delaunay(P).simplices.astype(np.int64)
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    return P, F


def test_disc_square_maps_round_trip_and_area_factor():
    rng = np.random.default_rng(0)
    q = rng.uniform(0.02, 0.98, (2000, 2))
    np.testing.assert_allclose(area.disc_to_square(area.square_to_disc(q)), q, atol=1e-12)
    # the start (angle 0 of the disc) goes to the corner (1, 1); the circle to the border
    np.testing.assert_allclose(area.disc_to_square(np.array([[1.0, 0.0]])), [[1.0, 1.0]], atol=1e-7)
    t = rng.uniform(0, 2 * np.pi, 50)
    b = area.disc_to_square(np.c_[np.cos(t), np.sin(t)])
    assert np.allclose(np.minimum(b, 1 - b).min(axis=1), 0, atol=1e-7)
    # the area factor: disc area of fine grid triangles / their square area, O(h) = 1/80 inside;
    # the map is singular at the corners
    P, F = _unit_square(81)
    a_sq = np.abs(geometry.face_areas(P, F))
    a_d = np.abs(geometry.face_areas(area.square_to_disc(P), F))
    c = P[F].mean(axis=1)
    away = np.minimum(c, 1 - c).min(axis=1) > 0.1  # not within 0.1 of the border (J varies fast there)
    J = area.square_to_disc_jacobian(c)
    np.testing.assert_allclose((a_d / a_sq)[away], J[away], rtol=0.02)
    # total: the disc has area π
    assert a_d.sum() == pytest.approx(np.pi, rel=1e-3)


def test_two_regions_end_with_their_target_areas():
    # The unit square in two halves (x < 1/2, x > 1/2) whose targets are 1 : 3: the flow moves the
    # interface to x = 1/4, the only density-equalizing place. Tolerance: a few grid cells'
    # rasterisation blur (1/128 each) on the interface position; area shares within 2 %.
    P, F = _unit_square(41)
    left = P[F].mean(axis=1)[:, 0] < 0.5
    target = np.where(left, 1.0, 3.0) * np.abs(geometry.face_areas(P, F))
    res = area.equalize(P, F, target)
    mid = np.isclose(P[:, 0], 0.5)
    assert np.abs(res.uv[mid, 0] - 0.25).max() < 0.02
    a = np.abs(geometry.face_areas(res.uv, F))
    assert abs(a[left].sum() - 0.25) < 0.02
    # the walls: the border stays the border, corners stay put, nothing folds
    corners = np.flatnonzero(((P == 0) | (P == 1)).all(axis=1))
    np.testing.assert_array_equal(res.uv[corners], P[corners])
    on_x = np.isclose(P[:, 0], 0) | np.isclose(P[:, 0], 1)
    np.testing.assert_array_equal(res.uv[on_x, 0], P[on_x, 0])
    assert res.n_folded == 0 and res.passes >= 1


def test_already_equal_areas_are_left_alone():
    P, F = _unit_square(21)
    res = area.equalize(P, F, np.abs(geometry.face_areas(P, F)))
    assert res.passes == 0
    np.testing.assert_array_equal(res.uv, P)


def test_bad_targets():
    P, F = _unit_square(5)
    with pytest.raises(OptionError, match="one finite positive area per triangle"):
        area.equalize(P, F, np.zeros(F.shape[0]))
    with pytest.raises(OptionError, match="unknown boundary"):
        area.equalize(P, F, np.ones(F.shape[0]), boundary="hexagon")


@pytest.mark.parametrize("boundary", ["square"])
def test_area_faithful_phantom(boundary):
    # the LA phantom: λ = 0 puts ≥ 90 % of the wall (by area) within [0.8, 1.25] of its 3D area,
    # where the harmonic map (λ = 1) has a small fraction there; no folds; the start stays put
    m = phantoms.la(closed=False, edge_mm=2.5).mesh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        h = unfold_la(m, boundary=boundary)
        a = unfold_la(m, boundary=boundary, lam=0.0)
    A3 = geometry.face_areas(a.V, a.F)

    def within(res):
        r = np.abs(geometry.face_areas(res.uv, res.F)) / A3
        return float(A3[(r >= 0.8) & (r <= 1.25)].sum() / A3.sum())

    assert within(a) >= 0.9 > within(h)
    assert a.n_flipped == 0
    np.testing.assert_allclose(a.uv[a.start_vertex] / a.scale, h.uv[h.start_vertex] / h.scale, atol=1e-12)
    if boundary == "disc":  # the rim stays on the circle
        np.testing.assert_allclose(np.linalg.norm(a.uv[a.rim], axis=1), a.scale, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# real data: every real atrium in ../shared/data
def _real_atrium(shared_data, case):
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.mesh.checks import repair
    from cardiac_unfold.prepare.cut import open_la
    from cardiac_unfold.prepare.mitral import read_mitral_plane

    b002 = "lasc2013_b002/data/mri/testing/b002/"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        if case == "b002":
            return open_la(
                read_mesh(shared_data(b002 + "gt_noclip_mesh.vtp")),
                labels=True,
                mv_plane=read_mitral_plane(shared_data(b002 + "mitralplane.csv")),
            ).mesh
        if case == "nunez":
            rel = "la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp"
            return open_la(read_mesh(shared_data(rel)), labels=True).mesh
        if case == "sum":
            pts = {
                "RIPV": (222.2, 182.1, 132.9),
                "RSPV": (244.3, 205.8, 134.5),
                "LSPV": (257.0, 185.2, 57.9),
                "LIPV": (239.6, 157.2, 62.8),
            }
            rel = "sum_tobon_gomez/data/lat/mock_lat.vtk"
            return open_la(read_mesh(shared_data(rel)), points=pts).mesh
        m = read_mesh(shared_data(case))
        return repair(m, keep_largest=True).mesh if case.endswith("_3.vtk") else m


REAL_ATRIA = [
    "b002",
    "nunez",
    "sum",
    "vampy_lasc_b003/models/atrium/atrium.vtp",
    "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp",
    "sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk",
    "pyansys_heart_la/la_endo.vtk",
    *[f"lsprior_la_shapes/LA_with_fibers_{i}.vtk" for i in range(1, 6)],
]


def _area_stats(res):
    A3 = geometry.face_areas(res.V, res.F)
    r = np.abs(geometry.face_areas(res.uv, res.F)) / A3
    within = float(A3[(r >= 0.8) & (r <= 1.25)].sum() / A3.sum())
    ok = r > 0  # zero-area rim ears of the square have no logarithm
    log_a = float((np.abs(np.log2(r[ok])) * A3[ok]).sum() / A3[ok].sum())
    return within, log_a


@pytest.mark.parametrize("case", REAL_ATRIA)
def test_area_faithful_map_of_every_real_atrium(shared_data, case):
    # the bar: ≥ 90 % of the wall (by 3D area) with 2D/3D area ratio in [0.8, 1.25], no
    # fold (uv is scaled so that the total 2D area of the wall equals its 3D area)
    m = _real_atrium(shared_data, case)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        res = unfold_la(m, lam=0.0)
        default = unfold_la(m)  # and the default map (λ = 1) of the same atrium folds nowhere
    within, _ = _area_stats(res)
    assert within >= 0.9, within
    assert res.n_flipped == 0 and default.n_flipped == 0


def test_lambda_trades_angles_for_areas_monotonically(shared_data):
    from cardiac_unfold.metrics.distortion import distortion

    m = _real_atrium(shared_data, "vampy_lasc_b003/models/atrium/atrium.vtp")
    area_err, angle_err = [], []
    for lam in (1.0, 0.75, 0.5, 0.25, 0.0):
        res = unfold_la(m, lam=lam)
        assert res.n_flipped == 0
        area_err.append(_area_stats(res)[1])
        d = distortion(res.V, res.F, res.uv)
        A3 = geometry.face_areas(res.V, res.F)
        angle_err.append(float((d.conformal * A3).sum() / A3.sum()))
    # as λ falls, the mean |log2 area ratio| falls and the mean σ1/σ2 rises, strictly
    assert np.all(np.diff(area_err) < 0), area_err
    assert np.all(np.diff(angle_err) > 0), angle_err
