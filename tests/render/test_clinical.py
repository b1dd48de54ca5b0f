"""Clinical colour conventions on the unfold: thresholds, colours, grey for no data, isochrones."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError
from cardiac_unfold.render.clinical import (
    NO_DATA_GREY,
    _rainbow,
    clinical_scale,
    draw_clinical_map,
    plot_clinical_map,
)
from cardiac_unfold.unfold.la import unfold_la
from helpers import capture_figures, close_to, pixels_at, png_rgb, rgb255


@pytest.fixture(scope="module")
def res():
    return unfold_la(phantoms.la(edge_mm=3.0).mesh)


def test_scales():
    s = clinical_scale("bipolar_mV", [0.1, 5.0])
    assert (s.vmin, s.vmax, s.kind) == (0.5, 1.5, "bipolar")  # fixed, whatever the data
    cm = _rainbow()
    r, g, b, _ = cm(0.0)
    assert r == 1.0 and g < 0.05 and b < 0.2  # low end red
    r, g, b, _ = cm(1.0)
    assert b > 0.9 and r > 0.4 and g < 0.05  # high end purple (red + blue)
    assert cm.get_bad()[:3] == pytest.approx((0.62, 0.62, 0.62))
    lat = clinical_scale("lat_ms", [np.nan, 10.0, 70.0])
    assert (lat.vmin, lat.vmax, lat.isochrone_ms) == (10.0, 70.0, 10.0)
    with pytest.raises(OptionError, match="no clinical colour scale for 'scar'"):
        clinical_scale("scar", [1.0])
    with pytest.raises(OptionError, match="bipolar thresholds 2/1 mV"):
        clinical_scale("bipolar_mV", [1.0], low_mV=2, high_mV=1)


def test_no_data_is_grey_and_isochrones_drawn(res, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lat = res.uv[:, 0] * 2.0  # ms: a planar wave on the map, isochrones are vertical lines
    lat[: lat.size // 4] = np.nan
    fig, ax = plt.subplots()
    draw_clinical_map(ax, res.uv, res.F, lat, clinical_scale("lat_ms", lat), loops=[res.rim])
    grey = [
        c for c in ax.collections if list(getattr(c.get_cmap(), "colors", [])) == [NO_DATA_GREY]
    ]
    n_nan_tri = int((~np.isfinite(lat[res.F]).all(axis=1)).sum())
    # every triangle touching a vertex without data is grey, and only those
    assert len(grey) == 1 and len(grey[0].get_array()) == n_nan_tri > 0
    from matplotlib.contour import ContourSet

    cs = [c for c in ax.get_children() if isinstance(c, ContourSet)]
    assert cs and np.all(np.diff(cs[0].levels) == 10.0)
    plt.close(fig)
    p = plot_clinical_map(
        res.uv,
        res.F,
        tmp_path / "lat.png",
        values=lat,
        name="lat_ms",
        traces=[(res.uv[:5], np.array([1, 0, 1, 0, 1], bool))],
    )
    img = png_rgb(p)
    assert img.shape[:2] == (960, 1140)  # 7.6 × 6.4 in at 150 dpi
    assert close_to(img, rgb255(NO_DATA_GREY), tol=2).sum() > 1000  # the no-data triangles
    p = plot_clinical_map(res.uv, res.F, tmp_path / "grey.png", values=None, name=None)
    # no scale: the whole map light grey 0.88 (224), no colour
    g = png_rgb(p)
    assert close_to(g, (224, 224, 224), tol=2).mean() > 0.3
    assert NO_DATA_GREY == "0.62"


def test_bipolar_map_shows_scar_healthy_and_no_data_where_they_are(res, tmp_path, monkeypatch):
    # Truth by construction: 0.2 mV (dense scar, below the 0.5 mV threshold: red) on u < 20 mm,
    # no data (NaN: grey 0.62) on 20 ≤ u < 40, 3 mV (healthy, above 1.5 mV: purple) beyond.
    # In the written PNG (7.6 × 6.4 in at 150 dpi), vertices whose whole one-ring has one of
    # these show its colour: measured 100 % for each (61, 204 and 55 vertices); asserted 90 %
    # (the legend box in the upper right may cover a few), and never red on the healthy side.
    u = res.uv[:, 0]
    v = np.where(u < 20.0, 0.2, np.where(u < 40.0, np.nan, 3.0))
    seen = capture_figures(monkeypatch)
    p = plot_clinical_map(res.uv, res.F, tmp_path / "bip.png", values=v, name="bipolar_mV",
                          loops=[res.rim, *[h.vertices for h in res.holes]])
    ((fig, dpi, _),) = seen
    img = png_rgb(p)
    assert img.shape[:2] == (round(6.4 * dpi), round(7.6 * dpi))
    ax = fig.axes[0]
    on_loop = np.zeros(len(u), bool)
    on_loop[np.concatenate([res.rim, *[h.vertices for h in res.holes]])] = True
    cm = _rainbow()
    red = np.round(255 * np.asarray(cm(0.0)[:3])).astype(int)
    purple = np.round(255 * np.asarray(cm(1.0)[:3])).astype(int)
    for want, colour in ((0.2, red), (np.nan, rgb255(NO_DATA_GREY)), (3.0, purple)):
        same = np.isnan(v) if np.isnan(want) else (v == want)
        whole = same & ~on_loop
        whole[res.F[~same[res.F].all(axis=1)]] = False  # a one-ring triangle of another kind
        assert whole.sum() > 20
        px = pixels_at(img, ax, res.uv[whole], scale=dpi / fig.dpi)
        assert close_to(px, colour, tol=3).mean() > 0.9, (want, close_to(px, colour, 3).mean())
        if want == 3.0:
            assert not close_to(px, red, tol=30).any()
