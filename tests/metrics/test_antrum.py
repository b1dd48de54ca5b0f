"""Antrum share: exact answers on a flat disc, and the real atria's harmonic vs area-faithful maps."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, topology
from cardiac_unfold.metrics.antrum import antrum_shares


def _disc():
    m = phantoms.disc(radius_mm=20.0, n_vertices=6000, seed=1)
    rim = topology.boundary_loops(m.F, m.n_vertices)[0]
    return m, rim


def test_identity_and_scaled_maps_give_ratio_one():
    m, rim = _disc()
    for k in (1.0, 3.7):  # shares are scale-free
        (s,) = antrum_shares(m.V, m.F, k * m.V[:, :2], [rim], ["rim"])
        np.testing.assert_allclose(s.ratio, 1.0, rtol=1e-12)
    # 3D share of the ring within d of the rim: 1 − ((R − d)/R)², to the resolution of the mesh
    # (triangles count whole, by their mean distance: ~1 edge length of 0.5 mm on 5 mm → 5 %)
    q = (20.0 - s.radius_mm) / 20.0
    np.testing.assert_allclose(s.share_3d, 1 - q**2, rtol=0.05)


def test_radial_map_has_the_known_share_ratio():
    # r ↦ R (r/R)² maps the disc onto itself; the ring within d of the rim, r ≥ q R, goes onto
    # r ≥ q² R: its 2D share is 1 − q⁴ against 1 − q² in 3D, ratio 1 + q² (q = 0.75, 0.5, 0.25 for
    # d = 5, 10, 15 mm). Tolerance 3 %: the ring's edge is resolved to one triangle (0.5 mm).
    m, rim = _disc()
    r = np.linalg.norm(m.V[:, :2], axis=1)
    uv = m.V[:, :2] * (r / 20.0)[:, None]
    (s,) = antrum_shares(m.V, m.F, uv, [rim], ["rim"])
    q = (20.0 - s.radius_mm) / 20.0
    np.testing.assert_allclose(s.ratio, 1 + q**2, rtol=0.03)


def test_bad_radii():
    m, rim = _disc()
    with pytest.raises(OptionError, match="positive distances in mm"):
        antrum_shares(m.V, m.F, m.V[:, :2], [rim], ["rim"], radii_mm=[0.0])
    with pytest.raises(OptionError, match="1 loops but 2 names"):
        antrum_shares(m.V, m.F, m.V[:, :2], [rim], ["a", "b"])


@pytest.mark.parametrize(
    "rel", ["la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp"]
)
def test_area_faithful_map_gives_every_antrum_its_share(shared_data, rel):
    # The measurement: the harmonic map crushes the antra (share ratio well below 1), the
    # area-faithful map gives each vein's 10-mm antrum its share (within 10 %: the flow stops at
    # 97 % of the area within [0.8, 1.25], and antra are averages over hundreds of triangles)
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.prepare.cut import open_la
    from cardiac_unfold.unfold.la import unfold_la
    from cardiac_unfold.unfold.layout import hole_names

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        op = open_la(read_mesh(shared_data(rel)), labels=True)
    for lam, lo, hi in ((1.0, 0.0, 0.5), (0.0, 0.9, 1.1)):
        res = unfold_la(op.mesh, lam=lam)
        names = hole_names(res)
        veins = [(h.vertices, n) for h, n in zip(res.holes, names) if n and n != "LAA"]
        assert len(veins) == 4
        shares = antrum_shares(res.V, res.F, res.uv, *zip(*veins), radii_mm=[10.0])
        for s in shares:
            assert lo <= s.ratio[0] <= hi, (lam, s.name, s.ratio)
