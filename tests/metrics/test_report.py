"""The per-case report, on the LA phantom and on real LAs from ../shared/data."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from tests.conftest import data_path

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError
from cardiac_unfold.mesh import Mesh, read_mesh
from cardiac_unfold.metrics import regions as reg
from cardiac_unfold.metrics.geodesic import Landmarks
from cardiac_unfold.metrics.report import metrics_report
from cardiac_unfold.render.report import write_report
from cardiac_unfold.unfold.la import unfold_la


@pytest.fixture(scope="module")
def phantom_report():
    ph = phantoms.la(edge_mm=2.0)
    res = unfold_la(ph.mesh)
    lm = Landmarks(
        points=np.array([o.center for o in ph.ostia.values()]),
        vertices=None,
        groups=np.array(["ostia"] * 5, dtype=object),
    )
    return metrics_report(
        res.mesh,
        ostia={k: o.center for k, o in ph.ostia.items()},
        landmarks=lm,
        region_landmarks=5,
        ring_points=12,
    )


def test_report_holds_every_number(phantom_report, tmp_path):
    rep = phantom_report
    d = rep.to_dict()
    json.dumps(d)  # JSON-ready
    assert d["openings"]["naming"] == "sidecar"
    assert [r["name"] for r in d["regions"]["stats"]] == list(reg.REGIONS)
    s = d["lesion_rings"]["summary"]
    assert s["left"]["n"] == 24 and s["right"]["n"] == 24
    assert s["paper"]["left"]["mean"] == 1.032
    assert d["landmarks"]["groups"]["ostia"]["n_pairs"] == 10
    assert d["frame"]["handedness"] == "right"
    m = rep.mesh
    assert "distortion_edge_ratio" in m.point_data and "region" in m.point_data
    assert "texture_spots" in m.cell_data
    files = write_report(rep, tmp_path / "out", figures=False)
    names = {p.name for p in files.values()}
    assert {"metrics.json", "unfold_metrics.vtp", "index.html"} <= names
    back = read_mesh(tmp_path / "out" / "unfold_metrics.vtp")
    np.testing.assert_allclose(
        back.point_data["distortion_edge_ratio"], m.point_data["distortion_edge_ratio"]
    )


def test_input_without_uv_says_what_to_do():
    with pytest.raises(MeshError, match="run 'cardiac-unfold la"):
        metrics_report(phantoms.hemisphere(n_vertices=200))


def test_without_vein_names_regions_are_skipped():
    res = unfold_la(phantoms.hemisphere(n_vertices=400))
    rep = metrics_report(res.mesh)
    assert rep.regions is None and rep.rings is None
    assert any("skipped" in n for n in rep.notes)


def _unfold(rel):
    m = read_mesh(data_path(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return unfold_la(m)


def test_real_b002_autolabels():
    res = _unfold("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp")
    rep = metrics_report(res.mesh, region_landmarks=6, ring_points=12)
    assert rep.openings.naming == "autolabels"
    assert not rep.openings.missing_veins()
    assert rep.frame.handedness == "left"  # LASC's image-index frame is mirrored
    s = reg.lesion_summary(rep.rings)
    # measured (λ = 1, 24 points): left 0.21 ± 0.06, right 0.11 ± 0.01: the veins sit in the
    # shrunk middle of the square. Divided by each vein's local map scale: ≈ 1 ± 0.1
    assert 0.05 < s["left"]["mean"] < 0.5 and 0.05 < s["right"]["mean"] < 0.5
    for side in ("left", "right"):
        assert 0.8 < s[side + "_over_local_scale"]["mean"] < 1.25
    post = next(r for r in rep.regions if r.name == "posterior")
    assert post.distances.fit.r > 0.9  # as in the paper: R > 0.9 on the posterior wall


def test_real_b003_named_by_position():
    res = _unfold("vampy_lasc_b003/models/atrium/atrium.vtp")
    rep = metrics_report(
        Mesh(res.mesh.V, res.mesh.F, point_data={"uv": res.uv}),
        left_dir=(0, 0, -1),
        superior_dir=(1, 1, 0),
        region_landmarks=5,
        ring_points=8,
    )
    assert rep.openings.naming == "position"
    assert sorted(rep.openings.named()) == sorted(reg.PV_NAMES)
    assert rep.rings is not None and len(rep.rings) == 4
