"""Local distortion: exact answers on planar meshes and linear maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError
from cardiac_unfold.metrics.distortion import (
    CELL_ARRAYS,
    POINT_ARRAYS,
    add_distortion_arrays,
    distortion,
    singular_values_2x2,
    summarize,
    weighted_quantile,
)


@pytest.fixture(scope="module")
def square():
    # an irregular Poisson-disc triangulation of [0, 40]², z = 0
    return phantoms.square(side_mm=40.0, n_vertices=600, seed=3)


def test_planar_mesh_mapped_to_itself_has_no_distortion(square):
    d = distortion(square.V, square.F, square.V[:, :2])
    # exact up to rounding: the Jacobian is the identity on every triangle
    for a in (
        d.edge_ratio,
        d.area_ratio,
        d.area_ratio_normalised,
        d.conformal,
        d.sigma_max,
        d.sigma_min,
    ):
        np.testing.assert_allclose(a, 1.0, rtol=0, atol=1e-12)
    assert d.n_flipped == 0
    assert d.area_scale == pytest.approx(1.0, abs=1e-12)
    s = d.summary()
    assert s["edge_ratio"]["mean_abs_log2"] == pytest.approx(0.0, abs=1e-12)
    assert s["conformal"]["max"] == pytest.approx(1.0, abs=1e-12)


def test_rigid_motion_of_the_surface_changes_nothing(square):
    rng = np.random.default_rng(11)  # seed 11: a random rotation and translation
    R = Rotation.random(random_state=rng).as_matrix()
    V2 = square.V @ R.T + rng.normal(size=3) * 50
    uv = np.c_[1.3 * square.V[:, 0] + 0.2 * square.V[:, 1], 0.7 * square.V[:, 1]]
    a, b = distortion(square.V, square.F, uv), distortion(V2, square.F, uv)
    for name in ("edge_ratio", "area_ratio", "conformal", "sigma_max", "sigma_min"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9)


def test_anisotropic_map_2_1(square):
    # uv = (2x, y) built directly: every triangle is stretched by 2 along x and kept along y
    uv = np.c_[2.0 * square.V[:, 0], square.V[:, 1]]
    d = distortion(square.V, square.F, uv)
    np.testing.assert_allclose(d.area_ratio, 2.0, atol=1e-12)
    np.testing.assert_allclose(d.conformal, 2.0, atol=1e-12)
    np.testing.assert_allclose(d.sigma_max, 2.0, atol=1e-12)
    np.testing.assert_allclose(d.sigma_min, 1.0, atol=1e-12)
    # the normalised area ratio divides by the global scale Σ|A2D|/ΣA3D = 2
    assert d.area_scale == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(d.area_ratio_normalised, 1.0, atol=1e-12)
    # the paper's edge ratio depends on the edge directions: between 1 and 2
    assert np.all((d.edge_ratio > 1.0) & (d.edge_ratio < 2.0))
    assert d.n_flipped == 0


def test_uniform_scaling(square):
    d = distortion(square.V, square.F, 3.0 * square.V[:, :2])
    np.testing.assert_allclose(d.edge_ratio, 3.0, atol=1e-12)
    np.testing.assert_allclose(d.area_ratio, 9.0, atol=1e-11)
    np.testing.assert_allclose(d.area_ratio_normalised, 1.0, atol=1e-12)
    np.testing.assert_allclose(d.conformal, 1.0, atol=1e-12)


def test_mirrored_map_is_not_a_fold_but_a_moved_vertex_is(square):
    uv = square.V[:, :2] * np.array([1.0, -1.0])  # the view from the other side
    d = distortion(square.V, square.F, uv)
    assert d.n_flipped == 0
    np.testing.assert_allclose(d.conformal, 1.0, atol=1e-12)
    # push one interior vertex far across its neighbours: its fan folds
    V, F = square.V, square.F
    inner = int(np.argmin(np.linalg.norm(V[:, :2] - 20.0, axis=1)))
    uv2 = V[:, :2].copy()
    uv2[inner] += [15.0, 0.0]
    d2 = distortion(V, F, uv2)
    fan = np.flatnonzero((F == inner).any(axis=1))
    assert 0 < d2.n_flipped <= fan.size
    assert set(np.flatnonzero(d2.flipped)) <= set(fan)


def test_closed_form_singular_values_match_svd():
    rng = np.random.default_rng(5)  # seed 5
    J = rng.normal(size=(500, 2, 2))
    s1, s2 = singular_values_2x2(J)
    ref = np.linalg.svd(J, compute_uv=False)
    np.testing.assert_allclose(s1, ref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(np.abs(s2), ref[:, 1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s1 * s2, np.linalg.det(J), rtol=1e-9, atol=1e-12)


def test_arrays_on_the_mesh(square):
    d = distortion(square.V, square.F, square.V[:, :2] * 2)
    m = add_distortion_arrays(square, d)
    assert set(POINT_ARRAYS) <= set(m.point_data)
    assert set(CELL_ARRAYS) <= set(m.cell_data)
    np.testing.assert_allclose(m.point_data["distortion_area_ratio"], 4.0, atol=1e-11)
    with pytest.raises(MeshError, match="belongs to a mesh of"):
        add_distortion_arrays(phantoms.square(n_vertices=100), d)


def test_weighted_statistics():
    x = np.array([1.0, 2.0, 3.0, np.nan])
    w = np.array([1.0, 1.0, 2.0, 5.0])
    # midpoint rule: cumulative positions (0.5, 1.5, 3) / 4 → the median lies a third of the
    # way from 2 (at 0.375) to 3 (at 0.75)
    assert weighted_quantile(x, w, 0.5)[0] == pytest.approx(7.0 / 3.0)
    s = summarize(x, w)
    assert s["n"] == 3
    assert s["mean"] == pytest.approx(9.0 / 4.0)
    assert summarize(np.array([np.nan]), np.ones(1))["n"] == 0


@pytest.mark.parametrize(
    ("uv", "match"),
    [
        (np.zeros((5, 2)), r"expected \(\d+, 2\)"),
        ("nan", "NaN or inf"),
        ("zero", "zero total 2D area"),
    ],
)
def test_bad_maps(square, uv, match):
    if isinstance(uv, str) and uv == "nan":
        uv = square.V[:, :2].copy()
        uv[3, 0] = np.nan
    elif isinstance(uv, str):
        uv = np.zeros((square.n_vertices, 2))
    with pytest.raises(MeshError, match=match):
        distortion(square.V, square.F, uv)
