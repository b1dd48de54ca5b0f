"""Bull's-eye plot (matplotlib, Agg) and 3D segment view (pyvista off-screen)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError, MissingDependencyError, OptionError
from cardiac_unfold.render import bullseye as rb
from cardiac_unfold.unfold import aha
from cardiac_unfold.unfold.lv import bullseye
from helpers import aha_paper, canvas_rgb, close_to, pixels_at, png_rgb, rgb255

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def res17():
    ph = phantoms.lv_rv(n_vertices=1500, seed=2)
    return bullseye(ph.lv, ph.rv, segments=17), ph


def test_palette_has_17_distinct_colours():
    cols = [rb.SEGMENT_COLORS[k] for k in range(1, 18)]
    assert len(set(cols)) == 17
    assert all(0.0 <= c <= 1.0 for rgb in cols for c in rgb)


@pytest.mark.parametrize("segments,n_paths", [(16, 3 + 6 + 4), (17, 4 + 6 + 4)])
def test_outline_paths(segments, n_paths):
    paths = rb.segment_outline_paths(segments=segments)
    assert len(paths) == n_paths
    # every outline point lies on a ring circle or on a sector ray inside the disc
    for p in paths:
        assert (np.hypot(p[:, 0], p[:, 1]) <= 1.0 + 1e-12).all()


def _inside_segments(segments, n=60, seed=4):
    """Per segment, n points of the AHA model (helpers.aha_paper, the paper's table) at least
    a fifth of the ring width and of the sector from its borders, away from the number drawn at
    the segment's middle (outside 0.09 of the radius around it) and off the mesh's coarse apex."""
    rng = np.random.default_rng(seed)
    centres = aha.segment_centres(segments=segments, apex_cap=res_cap(segments))
    out = {}
    for k, (r0, r1, p0, p1) in aha_paper(segments).items():
        if k == 17:
            continue  # the apex cap is a few triangles at 1.5k vertices
        dr, dp = 0.2 * (r1 - r0), 0.2 * (p1 - p0)
        r = rng.uniform(r0 + dr, r1 - dr, 20 * n)
        phi = np.radians(rng.uniform(p0 + dp, p1 - dp, 20 * n))
        xy = np.c_[r * np.cos(phi), r * np.sin(phi)]
        xy = xy[np.linalg.norm(xy - centres[k], axis=1) > 0.09][:n]
        assert len(xy) == n
        out[k] = xy
    return out


def res_cap(segments):
    return aha.DEFAULT_APEX_CAP if segments == 17 else 0.0


def test_plot_by_segment_writes_png(res17, tmp_path):
    res, _ = res17
    out = rb.plot_bullseye(res, tmp_path / "be.png", title="phantom")
    img = png_rgb(tmp_path / "be.png")
    # the written file: the 6.4 × 6.0 in figure at 150 dpi, cropped to its content (tight)
    assert 700 < img.shape[1] <= 960 and 600 < img.shape[0] <= 900
    # every segment's colour fills a visible part of the file: ≥ 0.5 % of the pixels each (the
    # smallest, apical, segments are (1/9 − 1/256)/4 of the disc, ~1.5 % of this image), the
    # apex cap (1/256 of the disc, mostly under its number) ≥ 0.02 %
    for k in range(1, 18):
        share = close_to(img, rgb255(rb.SEGMENT_COLORS[k]), tol=2).mean()
        assert share > (0.005 if k < 17 else 0.0002), (k, share)
    texts = {t.get_text() for t in out.axes[0].texts}
    # orientation labels and every segment number are on the figure
    assert {"Anterior", "Septal", "Inferior", "Lateral"} <= texts
    assert {str(k) for k in range(1, 18)} <= texts
    assert out.axes[0].get_title() == "phantom"


def test_each_segment_is_drawn_in_its_colour_where_the_model_puts_it(res17):
    # Truth: the AHA table of the paper (helpers.aha_paper). At points well inside segment k the
    # figure shows SEGMENT_COLORS[k]; a triangle straddling a border takes the segment of its
    # centroid, so a few points near the coarse mesh's borders may show the neighbour:
    # measured 100 % for every segment at 1.5k vertices; asserted 90 %, and at most two others.
    import matplotlib.pyplot as plt

    res, _ = res17
    fig = rb.plot_bullseye(res)
    img = canvas_rgb(fig)
    ax = fig.axes[0]
    for k, xy in _inside_segments(17).items():
        px = pixels_at(img, ax, xy)
        own = close_to(px, rgb255(rb.SEGMENT_COLORS[k]), tol=2)
        assert own.mean() >= 0.9, (k, own.mean())
        neighbours = {j for j in range(1, 18) if close_to(px, rgb255(rb.SEGMENT_COLORS[j]), 2).any()}
        assert len(neighbours - {k}) <= 2, (k, neighbours)
    plt.close(fig)


def test_scar_is_drawn_translucent_white_over_its_segment(res17):
    # A scar of exactly segment 11's vertices: over it the pale segment colour is blended with
    # white at alpha 0.62 (the documented overlay); segment 5 (no scar) keeps its pale colour.
    import matplotlib.pyplot as plt

    from cardiac_unfold.mapping.lv_overlays import scar_overlay

    res, _ = res17
    fig = rb.plot_bullseye(res, scar=scar_overlay(res, res.aha_segment == 11))
    img = canvas_rgb(fig)
    ax = fig.axes[0]
    pts = _inside_segments(17)
    pale = {k: 0.55 + 0.45 * np.asarray(rb.SEGMENT_COLORS[k]) for k in (5, 11)}
    scarred = 255 * (0.62 * 1.0 + 0.38 * pale[11])
    px = pixels_at(img, ax, pts[11])
    # the seams between the translucent scar triangles are antialiased (a little less white):
    # every pixel is nearer the blend than the bare pale colour, most within 3 of the blend
    d_scar = np.abs(px - scarred).max(axis=1)
    d_bare = np.abs(px - 255 * pale[11]).max(axis=1)
    assert (d_scar < d_bare).all() and (d_scar <= 3).mean() >= 0.6
    assert close_to(pixels_at(img, ax, pts[5]), np.round(255 * pale[5]).astype(int), tol=2).mean() >= 0.9
    plt.close(fig)


def test_values_are_shaded_with_the_colour_map_and_a_colour_bar(res17):
    # The map's colour at a vertex is viridis of its value (Gouraud shading is exact at the
    # vertices); the colour bar runs from viridis(0) at the bottom to viridis(1) at the top.
    import matplotlib.pyplot as plt
    from matplotlib import colormaps

    res, ph = res17
    vals = ph.height_fraction[res.mesh.point_data["source_id"]]  # per bull's-eye vertex
    fig = rb.plot_bullseye(res, values=vals, values_label="height fraction")
    img = canvas_rgb(fig)
    ax, cax = fig.axes
    xy = res.mesh.point_data["bullseye"]
    r = np.hypot(*xy.T)
    pick = np.flatnonzero((r > 0.1) & (r < 0.95))[::7]
    t = (vals[pick] - vals.min()) / np.ptp(vals)
    expect = np.round(255 * colormaps["viridis"](t)[:, :3]).astype(int)
    # segment outlines and numbers cover some vertices, and a pixel is up to one pixel off its
    # vertex on a gradient: measured 82 % within 8 of the exact colour; asserted 75 %
    ok = close_to(pixels_at(img, ax, xy[pick]), expect, tol=8)
    assert ok.mean() > 0.75, ok.mean()
    x0, y0, x1, y1 = cax.get_window_extent().extents
    h = img.shape[0]
    ts = np.linspace(0.05, 0.95, 10)
    col = int(0.5 * (x0 + x1))
    bar = img[np.floor(h - (y0 + ts * (y1 - y0))).astype(int), col]
    np.testing.assert_allclose(bar, 255 * colormaps["viridis"](ts)[:, :3], atol=8)
    assert cax.get_ylabel() == "height fraction"
    plt.close(fig)


def test_plot_returns_figure_and_shades_values(res17):
    import matplotlib.pyplot as plt

    res, ph = res17
    vals = ph.height_fraction.copy()
    vals[:10] = np.nan  # NaN vertices leave their triangles blank
    fig = rb.plot_bullseye(res, values=vals, values_label="height fraction")
    assert len(fig.axes) == 2  # the map and its colour bar
    assert fig.axes[1].get_ylabel() == "height fraction"
    plt.close(fig)


def test_plot_value_errors(res17):
    res, _ = res17
    with pytest.raises(MeshError, match="one per LV vertex"):
        rb.plot_bullseye(res, values=np.ones(3))
    with pytest.raises(OptionError, match="no finite entry"):
        rb.plot_bullseye(res, values=np.full(res.mesh.n_vertices, np.nan))


def test_missing_matplotlib(res17, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)  # import fails
    with pytest.raises(MissingDependencyError, match=r"cardiac-unfold\[render\]"):
        rb.plot_bullseye(res17[0])


def test_segment_fill_matches_labels(res17):
    # the plot colours a triangle by the segment at its 2D centroid; on this mesh that equals the
    # per-vertex label of all three corners for almost all triangles (borders excepted)
    res, _ = res17
    xy, F = res.uv, res.mesh.F
    fseg = aha.segments_from_bullseye(xy[F].mean(axis=1), segments=17, apex_cap=res.apex_cap)
    same = (res.aha_segment[F] == fseg[:, None]).all(axis=1)
    assert same.mean() > 0.8


def test_render_3d_offscreen(res17, tmp_path):
    pv = pytest.importorskip("pyvista")
    pv.OFF_SCREEN = True
    res, ph = res17
    img = rb.render_3d(res, ph.rv, tmp_path / "v.png", window_size=(480, 180))
    assert img.shape[1] == 480 and 60 < img.shape[0] <= 180  # blank rows are cropped
    png = png_rgb(tmp_path / "v.png")
    assert png.shape[:2] == img.shape[:2]  # the file holds the returned image
    np.testing.assert_array_equal(png, np.asarray(img)[..., :3])
    # not blank: the surface covers a good part of the frame, in many colours (segments, shaded)
    background = close_to(png, png[0, 0], tol=3)
    assert 0.15 < (~background).mean() < 0.95
    assert len(np.unique(png[~background] // 16, axis=0)) > 30


def test_plot_with_overlays_legend_and_colour_bar(res17, tmp_path):
    from cardiac_unfold.mapping.lv_overlays import Navigator, Polylines, map_veins, scar_overlay

    res, ph = res17
    nav = Navigator(res)
    tree = phantoms.vein_tree(ph)
    off = np.cumsum([0] + [len(c) for c in tree.centrelines])
    pl = Polylines(
        np.vstack(tree.centrelines), tuple(np.arange(off[i], off[i + 1]) for i in range(4))
    )
    vm = map_veins(nav, pl)
    sc = scar_overlay(res, res.aha_segment == 11)
    leads = nav.locate(
        [tree.centrelines[1][20], ph.base_center + 300 * ph.long_axis], ids=["LV1", "far"]
    )
    fig = rb.plot_bullseye(
        res, values=res.mesh.V[:, 2], values_label="h (mm)", veins=vm, scar=sc, leads=leads
    )
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("scar (") for t in labels) and "coronary veins" in labels
    assert "lead electrode" in labels
    assert any("not drawn: far" in t for t in labels)  # flagged, named, not snapped on the map
    assert len(fig.axes) == 2  # the colour bar
    texts = [t.get_text() for t in ax.texts]
    assert "LV1" in texts and "far" not in texts
    empty = rb.plot_bullseye(res, scar=scar_overlay(res, np.zeros(res.mesh.n_vertices)))
    assert "scar: none" in [t.get_text() for t in empty.axes[0].get_legend().get_texts()]
    out = tmp_path / "overlays.png"
    rb.plot_bullseye(res, out, veins=vm, scar=sc, leads=leads)
    img = png_rgb(out)
    # the veins in their blue (#1f4fd8 centrelines, or the 0.8-opaque fill over the pale map)
    assert close_to(img, rgb255("#1f4fd8"), tol=30).sum() > 200
    # segment 11 under the translucent white scar: lighter than its bare pale colour
    pale11 = 255 * (0.55 + 0.45 * np.asarray(rb.SEGMENT_COLORS[11]))
    assert close_to(img, np.round(255 * 0.62 + 0.38 * pale11), tol=3).sum() > 500
