"""One rule names the holes of an opened LA: ``la`` (``unfold.layout.hole_names``) and the metrics
(``metrics.regions.find_openings``) give every hole the same name (before, they had two rules)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.anatomy import LASC_LABELS
from cardiac_unfold.mesh import Mesh
from cardiac_unfold.metrics.regions import find_openings
from cardiac_unfold.prepare.hole_names import stored_names
from cardiac_unfold.unfold.la import unfold_la
from cardiac_unfold.unfold.layout import hole_names


def _by_loop(op) -> dict:
    return {frozenset(h.vertices.tolist()): h.name for h in op.holes}


@pytest.fixture(scope="module")
def phantom_la():
    return phantoms.la(edge_mm=2.5)


@pytest.mark.parametrize("arrays", ["labels", "bare"])
def test_la_and_metrics_name_each_hole_alike(phantom_la, arrays):
    # "labels": the phantom's own autolabels; "bare": no arrays at all, so both must fall back on
    # the holes' geometry (the phantom is in LPS, a right-handed frame)
    ph = phantom_la
    mesh = ph.mesh if arrays == "labels" else Mesh(ph.mesh.V, ph.mesh.F)
    res = unfold_la(mesh)
    names = hole_names(res)
    got = _by_loop(find_openings(res.mesh, res.uv))
    assert [got[frozenset(h.vertices.tolist())] for h in res.holes] == names
    # and the names are the truth: the hole nearest each phantom ostium carries its name
    for h, nm in zip(res.holes, names):
        d = {k: np.linalg.norm(np.asarray(h.centroid_mm) - o.center) for k, o in ph.ostia.items()}
        assert nm == min(d, key=d.get)


def test_a_repeated_label_stays_with_the_longest_hole():
    mesh = SimpleNamespace(point_data={})
    lspv = LASC_LABELS["LSPV"]
    holes = [SimpleNamespace(vertices=np.arange(3), perimeter_mm=20.0, label=lspv),
             SimpleNamespace(vertices=np.arange(3, 6), perimeter_mm=30.0, label=lspv),
             SimpleNamespace(vertices=np.arange(6, 9), perimeter_mm=25.0, label=LASC_LABELS["body"])]
    names, source, notes = stored_names(mesh, holes)
    assert names == [None, "LSPV", None] and source == "autolabels"
    assert "hole 0 (20.0 mm) is also labelled LSPV" in notes[0]


def test_ostium_codes_take_precedence_over_labels():
    # vertex codes written by prepare (OSTIUM_CODES: 2 LSPV, 4 RSPV); 0 is "on no loop"
    mesh = SimpleNamespace(point_data={"ostium": np.array([2, 2, 0, 4, 4, 4])})
    holes = [SimpleNamespace(vertices=np.array([0, 1, 2]), perimeter_mm=20.0,
                             label=LASC_LABELS["RIPV"]),
             SimpleNamespace(vertices=np.array([3, 4, 5]), perimeter_mm=20.0, label=None)]
    names, source, _ = stored_names(mesh, holes)
    assert names == ["LSPV", "RSPV"] and source == "ostium"
