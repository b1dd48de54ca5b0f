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


def test_plot_by_segment_writes_png(res17, tmp_path):
    res, _ = res17
    out = rb.plot_bullseye(res, tmp_path / "be.png", title="phantom")
    assert (tmp_path / "be.png").read_bytes()[:8] == PNG
    texts = {t.get_text() for t in out.axes[0].texts}
    # orientation labels and every segment number are on the figure
    assert {"Anterior", "Septal", "Inferior", "Lateral"} <= texts
    assert {str(k) for k in range(1, 18)} <= texts
    assert out.axes[0].get_title() == "phantom"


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
    assert (tmp_path / "v.png").read_bytes()[:8] == PNG
    assert img.std() > 5  # not blank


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
    assert out.read_bytes()[:8] == PNG
