"""The angle/area trade-off curve: exact errors of known maps, monotone on the LA phantom."""

from __future__ import annotations

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.metrics.tradeoff import map_errors, tradeoff_curve


def test_errors_of_known_maps():
    m = phantoms.disc(radius_mm=20.0, n_vertices=500, seed=0)
    xy = m.V[:, :2]
    # the surface itself: no area error, σ1/σ2 = 1 (rounding only)
    a, g = map_errors(m.V, m.F, xy)
    assert abs(a) < 1e-12 and abs(g - 1) < 1e-9
    # (2x, y): areas all doubled, which the normalisation takes out; angles σ1/σ2 = 2 everywhere
    a, g = map_errors(m.V, m.F, xy * [2.0, 1.0])
    assert abs(a) < 1e-12 and abs(g - 2) < 1e-9
    # (x, y) on half the disc, (2x, y) on the other: not needed; a radial r ↦ r²/R map has
    # area ratio 4 r²/R² before normalisation, so the error is positive and angles σ1/σ2 = 2
    r = np.linalg.norm(xy, axis=1)
    a, g = map_errors(m.V, m.F, xy * (r / 20.0)[:, None])
    assert a > 0.5 and abs(g - 2) < 0.1  # PL approximation of a smooth map: 5 % at 500 vertices


def test_curve_is_monotone_on_the_phantom():
    m = phantoms.la(closed=False, edge_mm=3.0).mesh
    c = tradeoff_curve(m, lams=(1.0, 0.5, 0.0))
    assert c.monotone, c.to_dict()
    assert (c.n_flipped == 0).all()
    assert c.to_dict()["lambda"] == [1.0, 0.5, 0.0]
