"""render.maps: the one map-drawing implementation, alone and behind plot_map."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.render.maps import draw_map, label_positions, plot_map
from cardiac_unfold.unfold.la import unfold_la
from helpers import capture_figures, close_to, pixels_at, png_rgb


@pytest.fixture(scope="module")
def unfold():
    m = phantoms.la(edge_mm=3.0).mesh
    return unfold_la(m)


def test_plot_map_draws_values_labels_and_points(unfold, tmp_path, monkeypatch):
    res = unfold
    seen = capture_figures(monkeypatch)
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
        img = png_rgb(p)
        assert img.shape[:2] == (960, 1080)  # 7.2 × 6.4 in at 150 dpi
        # the map is drawn, not a blank page: a wireframe of thin grey lines without values
        # (measured 7 % of the pixels), a filled map with them
        drawn = (img < 240).any(axis=2).mean()
        assert drawn > (0.3 if "values" in kw else 0.05), drawn
        if "points_uv" in kw:  # each tip: a red cross (matplotlib "red", (255, 0, 0)) on it
            fig, dpi, _ = seen[-1]
            px = pixels_at(img, fig.axes[0], kw["points_uv"], scale=dpi / fig.dpi)
            assert close_to(px, (255, 0, 0), tol=10).all(), px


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


def test_plot_map_shows_each_value_in_its_colour_where_the_map_puts_it(unfold, tmp_path,
                                                                       monkeypatch):
    # The written PNG (not tight: the 7.2 × 6.4 in figure at 150 dpi, 1080 × 960 pixels) shows
    # viridis of u (mm, per vertex, Gouraud: exact at a vertex) at each vertex's map position,
    # and a colour bar from viridis(0) at the bottom to viridis(1) at the top.
    from matplotlib import colormaps

    seen = capture_figures(monkeypatch)
    res = unfold
    u = res.uv[:, 0]
    p = plot_map(res.uv, res.F, tmp_path / "m.png", values=u, loops=[res.rim],
                 colorbar_label="u (mm)")
    (fig, dpi, tight), = seen
    img = png_rgb(p)
    assert img.shape[:2] == (960, 1080) and not tight
    ax, cax = fig.axes
    scale = dpi / fig.dpi
    # vertices off the loops (the rim's black outline covers its vertices, a hole's vertex pixel
    # may fall into the white hole); a pixel is up to one pixel off its vertex on the gradient:
    # measured 100 % within 8 of the exact colour (with the loop vertices: 94 %)
    on_loop = np.zeros(len(u), bool)
    on_loop[np.concatenate([res.rim, *[h.vertices for h in res.holes]])] = True
    pick = np.flatnonzero(~on_loop)[::5]
    t = (u[pick] - u.min()) / np.ptp(u)
    expect = np.round(255 * colormaps["viridis"](t)[:, :3]).astype(int)
    ok = close_to(pixels_at(img, ax, res.uv[pick], scale=scale), expect, tol=8)
    assert ok.mean() > 0.95, ok.mean()
    # the holes stay empty (white): the centroid of each hole's 2D outline (inside the hole
    # for these round ostia)
    for h in res.holes:
        c = res.uv[h.vertices].mean(axis=0)
        assert close_to(pixels_at(img, ax, c[None], scale=scale), [255, 255, 255], tol=2).all()
    x0, y0, x1, y1 = cax.get_window_extent().extents * scale
    ts = np.linspace(0.05, 0.95, 10)
    bar = img[np.floor(img.shape[0] - (y0 + ts * (y1 - y0))).astype(int), int(0.5 * (x0 + x1))]
    np.testing.assert_allclose(bar, 255 * colormaps["viridis"](ts)[:, :3], atol=8)
    assert cax.get_ylabel() == "u (mm)"
