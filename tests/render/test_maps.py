"""render.maps: the one map-drawing implementation, alone and behind plot_map."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.render.maps import draw_map, label_positions, plot_map
from cardiac_unfold.unfold.la import unfold_la


@pytest.fixture(scope="module")
def unfold():
    m = phantoms.la(edge_mm=3.0).mesh
    return unfold_la(m)


def test_plot_map_draws_values_labels_and_points(unfold, tmp_path):
    res = unfold
    lps = [res.rim, *[h.vertices for h in res.holes]]
    names = ["", *[f"H{i}" for i in range(1, len(lps))]]
    rng = np.random.default_rng(0)
    for kw in (
        {},
        {"values": res.uv[:, 0], "edges": True, "points_uv": res.uv[:3], "points_label": "tips"},
        {"values": rng.integers(0, 3, res.F.shape[0]).astype(float), "categorical": True},
        {"values": rng.integers(0, 3, res.uv.shape[0]).astype(float), "categorical": True},
    ):
        p = plot_map(res.uv, res.F, tmp_path / "m.png", loops=lps, loop_names=names, **kw)
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_draw_map_returns_the_mappable(unfold):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        assert draw_map(ax, unfold.uv, unfold.F) is None
        pc = draw_map(ax, unfold.uv, unfold.F, values=np.r_[np.nan, unfold.uv[1:, 1]])
        assert pc is not None
    finally:
        plt.close(fig)


def test_small_close_holes_get_their_names_apart():
    C = np.array([[0.0, 0.0], [1.0, 0.0], [50.0, 50.0]])
    pos = label_positions(C, np.array([1.0, 1.0, 30.0]), 100.0)
    np.testing.assert_array_equal(pos[2], C[2])  # large: at its centre
    assert np.linalg.norm(pos[0] - pos[1]) >= 0.065 * 100.0 - 1e-9


def test_large_uncoloured_maps_are_filled_not_wireframed(unfold, monkeypatch):
    import matplotlib.pyplot as plt

    from cardiac_unfold.render import maps

    fig, ax = plt.subplots()
    try:
        draw_map(ax, unfold.uv, unfold.F)
        assert len(ax.collections) == 0 and len(ax.lines) >= 1  # wireframe: lines only
        monkeypatch.setattr(maps, "WIREFRAME_MAX_TRIANGLES", 10)
        ax.clear()
        draw_map(ax, unfold.uv, unfold.F)
        assert len(ax.collections) == 1  # one filled triangulation
    finally:
        plt.close(fig)


def test_compare_maps_writes_one_png_with_a_panel_per_map(unfold, tmp_path):
    from PIL import Image

    from cardiac_unfold.render.maps import compare_maps

    area = unfold_la(phantoms.la(edge_mm=3.0).mesh, lam=0.0)
    names = [f"H{i}" for i in range(len(unfold.holes))]
    p = compare_maps([("harmonic", unfold, names), ("area", area, None)], tmp_path / "c.png")
    with Image.open(p) as im:
        w, h = im.size
    assert w > 2 * h  # two square panels side by side and a colour bar
