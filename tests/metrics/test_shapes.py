"""The regular-shape reproduction shows the paper's trend (Karim et al. 2014, §3.1, Fig. 8)."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import OptionError
from cardiac_unfold.metrics import shapes


@pytest.fixture(scope="module")
def results():
    return shapes.validate_shapes(n_vertices=3000, texture_levels=0)


def test_stretching_grows_from_hemisphere_to_ellipsoid(results):
    tr = shapes.trend(results)
    assert tr["order"] == ["hemisphere", "paraboloid", "truncated_ellipsoid"]
    # measured at 6000 vertices (lambda 1): mean |log2 edge ratio| 0.258 < 0.459 < 0.826, mean
    # |log2 area ratio| 0.470 < 0.873 < 1.628; the gaps are far larger than the resolution effect
    assert tr["increasing"]
    e = tr["edge_ratio_mean_abs_log2"]
    assert e[1] > 1.4 * e[0] and e[2] > 1.4 * e[1]


def test_corners_are_stretched_most(results):
    for r in results:
        # measured: corners 1.71 / 1.83 / 2.79 against centre 0.78 / 0.65 / 0.53
        assert r.corner_edge_ratio > 1.5
        assert r.centre_edge_ratio < 1.0
        assert r.corner_abs_log2 > r.centre_abs_log2
        assert r.n_flipped == 0
    assert shapes.trend(results)["corners_most_stretched"]


def test_outputs(results):
    r = results[0]
    assert "distortion_edge_ratio" in r.mesh.point_data and "texture" in r.mesh.cell_data
    d = r.to_dict()
    assert d["zones"]["corner_edge_ratio_mean"] == pytest.approx(r.corner_edge_ratio)
    md = shapes.markdown_table(results)
    assert md.count("\n") == 5 and "truncated_ellipsoid" in md
    assert np.isclose(r.side_mm**2, r.distortion.face_area_mm2.sum(), rtol=1e-9)
    with pytest.raises(OptionError, match="unknown shape"):
        shapes.validate_shape("cube")
