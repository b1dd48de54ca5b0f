"""Naming the holes of LAs opened by other tools, from their geometry (unfold/layout.py →
prepare/naming.py, prepare/auto.find_appendage).

Truth: tests/data/open_la_names.json (the open real LAs of ../shared/data named once by eye from
rendered views, with the reasoning in its "about"), the LASC/SUM labels of the open b002 and SUM
atlas meshes, and the phantom's construction. Skipped per case when ../shared/data is absent.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.anatomy import LASC_NAMES
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.prepare.auto import find_appendage
from cardiac_unfold.prepare.cut import Plane, open_la
from cardiac_unfold.unfold.la import unfold_la
from cardiac_unfold.unfold.layout import hole_confidences, hole_names

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / ".." / "shared" / "data"
TRUTH = json.loads((HERE.parent / "data" / "open_la_names.json").read_text())["cases"]


def _unfold(path):
    if not (DATA / path).exists():
        pytest.skip(f"real data not present: {DATA / path}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # repairs and flips are not what is tested here
        return unfold_la(read_mesh(DATA / path), keep_largest=True, method="mvc")


@pytest.mark.parametrize("path", sorted(TRUTH))
def test_open_real_la_holes_named_as_by_eye(path):
    case = TRUTH[path]
    res = _unfold(path)
    names = hole_names(res, geometry=True, mirrored_frame=case["mirrored_frame"])
    conf = hole_confidences(res, geometry=True, mirrored_frame=case["mirrored_frame"])
    truth = {tuple(lp["centroid_mm"]): lp["name"] for lp in case["loops"]}
    rim = min(truth, key=lambda k: np.linalg.norm(np.subtract(k, res.V[res.rim].mean(axis=0))))
    assert truth[rim] == "MV"
    for h, n, c in zip(res.holes, names, conf):
        key = min(truth, key=lambda k: np.linalg.norm(np.subtract(k, h.centroid_mm)))
        assert np.linalg.norm(np.subtract(key, h.centroid_mm)) < 1.0  # the loop of the truth file
        assert n == truth[key], (h.centroid_mm, n, truth[key])
        assert 0 < c <= 1


@pytest.mark.parametrize("path", [
    "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp",
    pytest.param("sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk", marks=pytest.mark.xfail(
        strict=True, reason="known limitation (docs/prepare.md): the average atlas's LAA stub sits"
        " between its left veins, 13 mm from the LIPV, farther from the MV than the LSPV; the"
        " rules name the LSPV as the LAA")),
])
def test_geometry_names_agree_with_labels(path):
    res = _unfold(path)
    stored = hole_names(res)  # from the ring labels (LASC convention)
    geo = hole_names(res, geometry=True, mirrored_frame=True)  # LASC/SUM frames are mirrored
    for s, g, h in zip(stored, geo, res.holes):
        if s in LASC_NAMES.values() and h.perimeter_mm >= 15.0:
            assert g == s, (h.centroid_mm, s, g)


def test_appendage_kept_on_an_open_phantom_is_found():
    ph = phantoms.la(closed=True, edge_mm=1.5)
    pts = {n: ph.ostia[n].center + 7.0 * ph.ostia[n].normal for n in ("LSPV", "LIPV", "RSPV", "RIPV")}
    op = open_la(ph.mesh, points=pts, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    assert "LAA" not in op.loops  # kept on the surface
    ring = find_appendage(op.mesh)
    assert ring is not None
    assert np.linalg.norm(ring.centroid - ph.ostia["LAA"].center) < 5.0
    # and the names of the four vein holes follow from it
    res = unfold_la(op.mesh.replace(point_data={}))
    assert sorted(hole_names(res)) == ["LIPV", "LSPV", "RIPV", "RSPV"]


def test_no_appendage_on_an_open_phantom_without_one():
    ph = phantoms.la(closed=False, edge_mm=2.0)  # its LAA is a hole
    assert find_appendage(ph.mesh) is None
