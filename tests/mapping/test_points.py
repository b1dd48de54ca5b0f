"""Sparse points → surface: exact answers (linear fields, constants, Voronoi by brute force)."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mapping.points import interpolate_points


@pytest.fixture(scope="module")
def la():
    return phantoms.la(closed=True, edge_mm=3.0).mesh


def _samples(la, n, seed):
    rng = np.random.default_rng(seed)
    return la.V[rng.choice(la.n_vertices, n, replace=False)] + rng.normal(0, 0.5, (n, 3))


def test_rbf_reproduces_a_linear_field(la):
    P = _samples(la, 300, 1)  # seed 1
    A, b = np.array([0.02, -0.01, 0.03]), 1.0
    r = interpolate_points(la.V, P, P @ A + b, method="rbf", max_distance_mm=np.inf, k=30)
    # a degree-1 polynomial term makes the RBF exact for linear fields; the residual is the
    # conditioning of the local 30-point solves (values ~1, so 1e-8 is many digits)
    np.testing.assert_allclose(r.values, la.V @ A + b, atol=1e-8)


def test_idw_constant_bounds_and_exact_at_points(la):
    P = _samples(la, 200, 2)
    f = np.random.default_rng(3).uniform(0.1, 5.0, 200)
    r = interpolate_points(la.V, P, np.full(200, 0.7), method="idw", max_distance_mm=np.inf)
    np.testing.assert_allclose(r.values, 0.7, rtol=1e-14)  # weights sum to one
    r = interpolate_points(la.V, P, f, method="idw", max_distance_mm=np.inf)
    assert r.values.min() >= f.min() and r.values.max() <= f.max()  # convex combination
    at = interpolate_points(P[:10], P, f, method="idw")
    np.testing.assert_array_equal(at.values, f[:10])  # a vertex on a point takes its value


def test_nearest_matches_brute_force_and_max_distance(la):
    P = _samples(la, 50, 4)
    f = np.arange(50.0)
    r = interpolate_points(la.V, P, f, method="nearest", max_distance_mm=6.0)
    D = np.linalg.norm(la.V[:, None] - P[None], axis=2)  # small on purpose: 50 points
    want = np.where(D.min(axis=1) > 6.0, np.nan, f[D.argmin(axis=1)])
    np.testing.assert_array_equal(r.values, want)
    np.testing.assert_allclose(r.distance_mm, D.min(axis=1), rtol=1e-12)
    assert np.isnan(r.values).any() and np.isfinite(r.values).any()


def test_nan_values_ignored_per_column_and_rigid_motion(la):
    P = _samples(la, 100, 5)
    f = np.c_[np.linspace(0, 1, 100), np.linspace(5, 6, 100)]
    f[:50, 1] = np.nan
    r = interpolate_points(la.V, P, f, method="idw", max_distance_mm=8)
    alone = interpolate_points(la.V, P[50:], f[50:, 1], method="idw", max_distance_mm=8)
    np.testing.assert_array_equal(r.values[:, 1], alone.values)
    # a rigid motion of everything does not change the result (seed 6)
    Q, _ = np.linalg.qr(np.random.default_rng(6).normal(size=(3, 3)))
    t = np.array([10.0, -4.0, 2.0])
    moved = interpolate_points(la.V @ Q.T + t, P @ Q.T + t, f, method="idw", max_distance_mm=8)
    np.testing.assert_allclose(moved.values, r.values, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        (dict(method="kriging"), OptionError, "method 'kriging' is unknown"),
        (dict(max_distance_mm=0), OptionError, "max_distance_mm=0"),
        (dict(k=0), OptionError, "k=0"),
        (dict(power=-1), OptionError, "power=-1"),
        (dict(values=[1.0, 2.0]), MeshError, r"values has shape \(2,\); expected \(3,\)"),
        (dict(method="rbf"), OptionError, "rbf needs at least 4 valid points"),
    ],
)
def test_errors(kw, exc, match):
    args = dict(values=[1.0, 2.0, 3.0])
    args.update(kw)
    vals = args.pop("values")
    with pytest.raises(exc, match=match):
        interpolate_points(np.zeros((2, 3)), np.eye(3), vals, **args)
