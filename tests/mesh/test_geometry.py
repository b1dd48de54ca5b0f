"""Geometric kernels against closed-form values."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.mesh import geometry


def _octahedron(r=10.0):
    V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]) * r
    F = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    return V, F


def test_signed_volume_of_an_octahedron_is_exact_and_signed():
    V, F = _octahedron(10.0)
    # regular octahedron with vertices at distance r: volume (4/3) r³, whatever the reference point
    assert geometry.signed_volume(V, F) == pytest.approx(4000.0 / 3.0, rel=1e-12)
    assert geometry.signed_volume(V, F, [3.0, -2.0, 7.0]) == pytest.approx(4000.0 / 3.0, rel=1e-12)
    assert geometry.signed_volume(V, F[:, ::-1]) == pytest.approx(-4000.0 / 3.0, rel=1e-12)


def test_areas_and_cotangents_of_a_right_triangle():
    V = np.array([[0.0, 0, 0], [3, 0, 0], [0, 4, 0]])
    F = np.array([[0, 1, 2]])
    assert geometry.face_areas(V, F)[0] == pytest.approx(6.0)
    assert geometry.face_areas(V[:, :2], F)[0] == pytest.approx(6.0)  # signed 2D, CCW > 0
    assert geometry.face_areas(V[:, :2], F[:, ::-1])[0] == pytest.approx(-6.0)
    np.testing.assert_allclose(geometry.vertex_areas(V, F), [2.0, 2.0, 2.0])
    # angles: 90° at vertex 0, atan(4/3) at vertex 1, atan(3/4) at vertex 2
    np.testing.assert_allclose(geometry.corner_cotangents(V, F)[0], [0.0, 3 / 4, 4 / 3], atol=1e-15)
    np.testing.assert_allclose(geometry.edge_lengths(V, F)[0], [5.0, 4.0, 3.0])


def test_loop_centroid_is_length_weighted():
    # a 2 x 1 rectangle, its long bottom side sampled densely: the vertex mean is pulled down,
    # the length-weighted centroid stays at the rectangle's centre
    bottom = np.c_[np.linspace(0.0, 2.0, 21)[:-1], np.zeros(20), np.zeros(20)]
    V = np.r_[bottom, [[2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.0]]]
    loop = np.arange(V.shape[0])
    np.testing.assert_allclose(geometry.loop_centroid(V, loop), [1.0, 0.5, 0.0], atol=1e-12)
    assert V.mean(axis=0)[1] < 0.2
    np.testing.assert_array_equal(geometry.loop_centroid(np.ones((3, 3)), np.arange(3)), [1.0, 1.0, 1.0])


def test_area_centroid_weights_triangles_by_area():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0], [10, 0, 0], [11, 0, 0], [10, 1, 0]])
    F = np.array([[0, 1, 2], [3, 4, 5]])  # areas 2 and 0.5
    c = (2.0 * V[:3].mean(axis=0) + 0.5 * V[3:].mean(axis=0)) / 2.5
    np.testing.assert_allclose(geometry.area_centroid(V, F), c, atol=1e-12)
    np.testing.assert_allclose(geometry.area_centroid(V, F[:1]), [2 / 3, 2 / 3, 0], atol=1e-12)
