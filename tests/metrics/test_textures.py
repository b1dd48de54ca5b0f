"""Textures are functions of 3D position; subdivision keeps the map exact."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.metrics import textures as tex


def test_patterns_follow_their_definitions():
    P = np.array([[0.5, 0.2, 0.3], [1.5, 0.2, 0.3], [2.5, 3.7, -0.3]])
    assert tex.stripes(P, period_mm=2.0).tolist() == [1.0, 0.0, 1.0]
    # one period along the stripe direction, anything across it: same value
    Q = P + [[2.0, 5.0, -7.0]]
    np.testing.assert_array_equal(tex.stripes(P, period_mm=2.0), tex.stripes(Q, period_mm=2.0))
    # cells of side 1 mm: (0, 0, 0) even, (1, 0, 0) odd, (2, 3, −1) even
    assert tex.checkerboard(P, period_mm=2.0).tolist() == [1.0, 0.0, 1.0]
    S = np.array([[10.0, 10.0, 10.0], [11.9, 10.0, 10.0], [15.0, 15.0, 15.0]])
    assert tex.spots(S, spacing_mm=10.0, radius_mm=2.0).tolist() == [1.0, 1.0, 0.0]


def test_texture_does_not_depend_on_the_triangulation():
    # two different samplings of the same hemisphere carry the same pattern: the area under the
    # light stripes agrees to within what one triangle row along the stripe edges can change
    fr = []
    for n, seed in ((1500, 0), (6000, 4)):
        m = phantoms.hemisphere(n_vertices=n, seed=seed)
        t = tex.face_texture(m.V, m.F, "stripes", period_mm=6.0)
        A = geometry.face_areas(m.V, m.F)
        fr.append(float((A * t).sum() / A.sum()))
    assert fr[0] == pytest.approx(fr[1], abs=0.02)


def test_subdivision_is_exact():
    m = phantoms.square(side_mm=10.0, n_vertices=100, seed=0)
    uv = np.c_[2 * m.V[:, 0], m.V[:, 1]]
    V2, F2, uv2 = tex.subdivide(m.V, m.F, uv, levels=2)
    assert F2.shape[0] == 16 * m.n_faces
    np.testing.assert_array_equal(V2[: m.n_vertices], m.V)  # the originals come first
    assert geometry.surface_area(V2, F2) == pytest.approx(geometry.surface_area(m.V, m.F))
    np.testing.assert_allclose(uv2, np.c_[2 * V2[:, 0], V2[:, 1]], atol=1e-12)  # affine map
    assert (geometry.face_areas(uv2, F2) > 0).all()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda P: tex.stripes(P, period_mm=0), "positive length"),
        (lambda P: tex.stripes(P, direction=(0, 0, 0)), "non-zero"),
        (lambda P: tex.spots(P, spacing_mm=4, radius_mm=3), "below half the spacing"),
        (lambda P: tex.texture("plaid", P), "unknown texture"),
        (lambda P: tex.checkerboard(P[:, :2]), r"expected \(k, 3\)"),
    ],
)
def test_bad_options(call, match):
    with pytest.raises(OptionError, match=match):
        call(np.zeros((2, 3)))
