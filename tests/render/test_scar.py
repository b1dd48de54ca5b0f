"""render.scar: the DE colour scale, the gap map and the 3D views."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.metrics.gaps import ring_gaps
from cardiac_unfold.metrics.regions import atrial_frame, find_openings
from cardiac_unfold.render.scar import array_style, gap_table, plot_scar_map, render_scar_views
from cardiac_unfold.unfold.la import unfold_la
from helpers import capture_figures, close_to, pixels_at, png_rgb


def test_array_style_scale():
    st = array_style("de_sd")
    # default threshold 3.3 SD: 0 to 8 SD (threshold + 4, rounded up to an even number)
    assert (st.vmin, st.vmax) == (0.0, 8.0)
    assert 3.3 in st.ticks and "SD" in st.label
    r, g, b, _ = st.cmap(3.3 / 8.0)
    assert r > 0.95 and g > 0.8 and b < 0.2  # yellow at the threshold
    r, g, b, _ = st.cmap(0.1)
    assert abs(r - g) < 0.05 and abs(g - b) < 0.1  # grey below it
    r, g, b, _ = st.cmap(1.0)
    assert r > 0.5 and g < 0.1 and b < 0.1  # dark red at the top
    assert array_style("de_sd", threshold=2.0).vmax == 6.0
    assert array_style("de_iir").vmin == 0.5
    assert array_style("scar").ticks == (0.0, 1.0)
    assert array_style("de_scar").ticks == (0.0, 1.0)
    assert array_style("voltage") is None


@pytest.fixture(scope="module")
def rings_case():
    ph = phantoms.la(edge_mm=2.0)
    res = unfold_la(ph.mesh)
    m = res.mesh
    de = phantoms.de_mri_la(ph, spacing_mm=(1.5, 1.5, 1.5), noise_sd=0.0)
    scar = de.enhanced_at(m.V).astype(float)
    op = find_openings(m, res.uv)
    return m, res.uv, scar, op, ring_gaps(m, scar, op, uv=res.uv)


@pytest.mark.parametrize("zoom", [None, True])
def test_plot_scar_map_writes_png(rings_case, tmp_path, zoom):
    m, uv, scar, op, rings = rings_case
    p = plot_scar_map(uv, m.F, tmp_path / "g.png", values=scar, style=array_style("scar"),
                      loops=[op.rim, *[h.vertices for h in op.holes]],
                      loop_names=["", *[h.name or "" for h in op.holes]], rings=rings, zoom=zoom)
    img = png_rgb(p)
    # one panel 8.6 × 7.0 in, or with the enlarged rings 15.5 × 7.2 in, at 150 dpi
    assert img.shape[:2] == ((1080, 2325) if zoom else (1050, 1290))
    top = np.round(255 * np.asarray(array_style("scar").cmap(1.0)[:3])).astype(int)
    assert close_to(img, top, tol=3).mean() > 0.02  # the scar is drawn in the scar colour
    assert [q.name for q in tmp_path.iterdir()] == ["g.png"]
    lines = gap_table(rings)
    assert len(lines) == sum(len(r.gaps) for r in rings) and lines[0].startswith("G1")


@pytest.mark.parametrize("mirror", [False, True])
def test_render_scar_views_writes_png(rings_case, tmp_path, mirror):
    m, uv, scar, op, rings = rings_case
    fr = atrial_frame(m.V, m.F, op)
    p = render_scar_views(m.with_point_data(s=scar), tmp_path / "v.png", scalars="s",
                          style=array_style("scar"), rings=rings, mirror=mirror,
                          axes={"posterior": fr.posterior, "left": fr.left,
                                "superior": fr.superior},
                          labels={h.name: h.centroid_mm for h in op.holes if h.name})
    from PIL import Image

    im = np.asarray(Image.open(p).convert("RGB"))
    assert im.shape[:2] == (560, 1500)
    # the surface is drawn in each of the three panels: non-white pixels in every third
    nonwhite = (im < 240).any(axis=2)
    for k in range(3):
        assert nonwhite[:, k * 500 : (k + 1) * 500].mean() > 0.05


def test_scar_map_shows_scar_in_the_scar_colour_where_it_is(rings_case, tmp_path, monkeypatch):
    # Truth: the phantom's enhanced wall (de.enhanced_at, binary). On the written PNG (the
    # 8.6 × 7.0 in single panel at 150 dpi) a vertex whose whole one-ring is scar shows the top
    # of the scar scale (dark red), one whose one-ring has no scar the bottom (grey).
    m, uv, scar, op, _ = rings_case
    seen = capture_figures(monkeypatch)
    st = array_style("scar")
    p = plot_scar_map(uv, m.F, tmp_path / "s.png", values=scar, style=st,
                      loops=[op.rim, *[h.vertices for h in op.holes]])
    (fig, dpi, _), = seen
    img = png_rgb(p)
    assert img.shape[:2] == (round(7.0 * dpi), round(8.6 * dpi))
    ax = fig.axes[0]
    ring_min = np.full(m.n_vertices, np.inf)
    ring_max = np.full(m.n_vertices, -np.inf)
    for k in range(3):
        np.minimum.at(ring_min, m.F[:, k], scar[m.F].min(axis=1))
        np.maximum.at(ring_max, m.F[:, k], scar[m.F].max(axis=1))
    on_loop = np.zeros(m.n_vertices, bool)
    on_loop[np.concatenate([op.rim, *[h.vertices for h in op.holes]])] = True
    inside, outside = (ring_min == 1) & ~on_loop, (ring_max == 0) & ~on_loop
    assert inside.sum() > 20 and outside.sum() > 200
    top = np.round(255 * np.asarray(st.cmap(1.0)[:3])).astype(int)
    bottom = np.round(255 * np.asarray(st.cmap(0.0)[:3])).astype(int)
    px_in = pixels_at(img, ax, uv[inside], scale=dpi / fig.dpi)
    px_out = pixels_at(img, ax, uv[outside], scale=dpi / fig.dpi)
    # measured: 100 % / 100 % (the hole names can cover a few vertices: asserted 90 %)
    assert close_to(px_in, top, tol=3).mean() > 0.9
    assert close_to(px_out, bottom, tol=3).mean() > 0.9
    assert not close_to(px_out, top, tol=20).any()  # no scar colour where there is no scar
