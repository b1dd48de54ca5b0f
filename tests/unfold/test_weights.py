"""Edge weights: the properties the theory promises, checked exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.unfold import weights


def _planar_mesh(seed: int, n: int = 300):
    """Irregular Delaunay mesh of jittered points in a disc of radius 20 mm, CCW faces."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(-20, 20, (4 * n, 2))
    P = P[np.linalg.norm(P, axis=1) < 20][:n]
    F = Delaunay(P).simplices.astype(np.int64)
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    return P, F


def _rigid(seed: int):
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=seed).as_matrix(), rng.uniform(-100, 100, 3)


def _interior(F, n):
    b = np.zeros(n, dtype=bool)
    b[np.concatenate(topology.boundary_loops(F, n))] = True
    return ~b


@pytest.mark.parametrize("name", ["cotangent", "authalic", "mvc"])
def test_linear_precision_in_3d(name):
    # A flat irregular mesh placed in 3D by a rigid motion (seed 3): Σ_j w_ij (x_j − x_i) = 0 at
    # every interior vertex. The sums cancel terms of size |w|·|x| ≈ 1e2·1e2 (χ: 1/mm² · mm), so
    # round-off is ~1e4 · 1e-16; 1e-9 mm (relative to the weight scale) is a wide margin.
    P, F = _planar_mesh(1)
    R, t = _rigid(3)
    V = np.c_[P, np.zeros(len(P))] @ R.T + t
    w = weights.WEIGHTS[name](V, F)
    L = weights.laplacian(len(V), F, w)
    inner = _interior(F, len(V))
    resid = (L @ V)[inner]
    scale = np.abs(L).sum(axis=1).A.ravel()[inner][:, None]  # Σ|w| per row
    assert np.abs(resid / scale).max() < 1e-9


def test_authalic_weights_use_the_angles_at_the_neighbour():
    # The other reading of Karim eq. (5)/(6), angles at x_i, has no linear precision: document why
    # the χ-weights take cot of the angle at x_j.
    P, F = _planar_mesh(2)
    V = np.c_[P, np.zeros(len(P))]
    cot = geometry.corner_cotangents(V, F)
    L = geometry.edge_lengths(V, F)
    wrong = weights._blocks(cot, weights._ROW) / weights._blocks(L, weights._THIRD) ** 2
    inner = _interior(F, len(V))
    assert np.abs((weights.laplacian(len(V), F, wrong) @ V)[inner]).max() > 1e-2


def _angle_sum(x, ring):
    """Total angle at x over the fan (x, ring[k], ring[k+1])."""
    a = ring - x
    b = np.roll(ring, -1, axis=0) - x
    cos = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.arccos(np.clip(cos, -1, 1)).sum()


def test_authalic_weights_are_the_gradient_of_the_angle_sum():
    # Karim eq. (5): ∇θ_i = Σ_j χ_ij (x_j − x_i) on a non-flat 1-ring; central differences with
    # step 1e-6 mm have error O(h²)·θ''' ≈ 1e-12 plus round-off 1e-16/1e-6 = 1e-10: tolerance 1e-7.
    rng = np.random.default_rng(5)
    k = 7
    t = np.sort(rng.uniform(0, 2 * np.pi, k))
    ring = np.c_[10 * np.cos(t), 10 * np.sin(t), rng.uniform(-3, 3, k)]
    x = np.array([0.5, -0.3, 2.0])
    V = np.r_[x[None], ring]
    F = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    L = weights.laplacian(len(V), F, weights.authalic_weights(V, F))
    grad = -(L @ V)[0]  # Σ_j χ_0j (x_j − x_0)
    h = 1e-6
    num = np.array(
        [(_angle_sum(x + h * e, ring) - _angle_sum(x - h * e, ring)) / (2 * h) for e in np.eye(3)]
    )
    np.testing.assert_allclose(grad, num, atol=1e-7)


def test_weight_signs_and_symmetry():
    P, F = _planar_mesh(4)
    V = np.c_[P, 0.1 * np.sin(P[:, 0])]
    n = len(V)
    Wc = weights.weight_matrix(n, F, weights.cotangent_weights(V, F))
    assert abs(Wc - Wc.T).max() < 1e-12
    assert (weights.mean_value_weights(V, F) > 0).all()
    Wu = weights.weight_matrix(n, F, weights.uniform_weights(F))
    inner = _interior(F, n)
    vals = Wu[inner].data
    assert np.allclose(vals, 1.0)  # one per interior edge


def test_tan_half_is_accurate_at_both_ends():
    th = np.array([1e-9, 1e-3, 0.5, np.pi / 2, 3.0, np.pi - 1e-6])
    np.testing.assert_allclose(weights._tan_half(1 / np.tan(th)), np.tan(th / 2), rtol=1e-9)
