"""Gap analysis on Nuñez-García et al.'s post-PVI LA (its own LGE `scalars` and `scar` on the
surface; there is no image to project, so this tests the unfold display and the gap report)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold.mesh import read_mesh


@pytest.fixture(autouse=True)
def _only_ours(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("la", "gaps"))


# Nuñez's frame is mirrored (image-like): the standard layout warns that it follows the names
@pytest.mark.filterwarnings("ignore::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_nunez_rings_and_gaps(shared_data, tmp_path):
    mesh = shared_data("la_pvi_gap_nunez/data/mesh.vtk")
    labelled = shared_data("la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp")
    a, b = read_mesh(mesh), read_mesh(labelled)
    # the labelled file is mesh.vtk itself plus Nuñez's autolabels: same vertices, triangles,
    # scar and scalars; its labels let 'la' open the veins without hand-placed points
    assert np.array_equal(a.V, b.V) and np.array_equal(a.F, b.F)
    assert np.array_equal(a.point_data["scar"], b.point_data["scar"])
    unf, js = tmp_path / "u.vtp", tmp_path / "g.json"
    assert cli.main(["la", str(labelled), "--labels", "--layout", "standard", "-o", str(unf)]) == 0
    u = read_mesh(unf)
    # the scar is carried, never changed: at every output vertex the input's value
    assert np.array_equal(u.point_data["scar"], a.point_data["scar"][u.point_data["source_id"]])
    assert cli.main(["gaps", str(unf), "--scar", "scar", "--json", str(js),
                     "--png", str(tmp_path / "g.png")]) == 0
    d = json.loads(js.read_text())
    rings = {r["name"]: r for r in d["rings"]}
    assert set(rings) == {"left", "right"}
    for r in rings.values():
        # plausible for a post-PVI atrium with incomplete lesions (the dataset's purpose): one
        # closed ring 2-12 mm around each pair, 100-150 mm long (two ~20 mm veins), mostly but
        # not fully scar, each with at least one gap shorter than the ring; measured: left 123 mm,
        # 66 % scar, 2 gaps; right 124 mm, 57 %, 3 gaps
        assert r["closed"] and 100 < r["ring_length_mm"] < 150
        assert 0.4 < r["scar_fraction"] < 0.9
        assert 1 <= r["n_gaps"] <= 4
        assert all(2.0 <= g["length_mm"] < r["ring_length_mm"] for g in r["gaps"])
        assert r["gap_length_mm"] == pytest.approx((1 - r["scar_fraction"]) * r["ring_length_mm"],
                                                   abs=3.0)
