"""Import → prepare → unfold → figure, the documented sequence (docs/mapping_systems.md), on the
synthetic CARTO export (smooth and rough) and catheter traces of the real export on its map."""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold.io import synthetic
from cardiac_unfold.mesh import read_mesh

EXPORT = (
    Path(__file__).resolve().parents[2].parent
    / "shared/data/openep_testingdata_carto/Carto/Export_Study-1-11_25_2021-15-01-32"
)


def main(argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture(autouse=True)
def commands(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("phantom", "import_carto", "la", "prepare", "catheter"))


@pytest.mark.parametrize("name", ["carto_la", "carto_la_rough"])
def test_import_unfold_voltage_map(tmp_path, name, capsys):
    exp, out = tmp_path / "export", tmp_path / "carto"
    assert main(["phantom", name, "-o", exp]) == 0
    assert main(["import-carto", exp, "-o", out]) == 0
    imported = read_mesh(out / "1-LA.vtp")
    png = tmp_path / "bip.png"
    js = tmp_path / "la.json"
    assert (
        main(
            [
                "la",
                out / "1-LA.vtp",
                "--layout",
                "standard",
                "-o",
                tmp_path / "un.vtp",
                "--color",
                "bipolar_mV",
                "--png",
                png,
                "--json",
                js,
            ]
        )
        == 0
    )
    cap = capsys.readouterr()
    notes = cap.out + cap.err
    side = json.loads(js.read_text())
    assert side["n_flipped"] == 0
    names = sorted(lp["name"] for lp in side["loops"])
    assert names == ["LAA", "LIPV", "LSPV", "MV", "RIPV", "RSPV"]
    un = read_mesh(tmp_path / "un.vtp")
    sid = un.point_data["source_id"]
    for k in ("bipolar_mV", "unipolar_mV", "lat_ms", "scar_tag", "eml_tag", "normal"):
        np.testing.assert_array_equal(un.point_data[k], imported.point_data[k][sid])  # carried
    # the low-voltage patch: vertices < 0.5 mV are exactly those within 8.9 mm of its centre
    # (0.2 + 2.8 (d - 8) / 8 = 0.5 at d = 8.857 mm; 5-decimal rounding in the .mesh moves nothing
    # across, no vertex lies within 1e-3 mm of that radius on this mesh)
    study = synthetic.mapping_la(rough=name.endswith("rough"))
    d = np.linalg.norm(un.V - study.patch_centre, axis=1)
    np.testing.assert_array_equal(un.point_data["bipolar_mV"] < 0.5, d < 8 + 8 * 0.3 / 2.8)
    assert (un.point_data["bipolar_mV"] < 0.5).sum() > 10
    assert png.stat().st_size > 20_000
    if name.endswith("rough"):  # repaired without a hand: the faults are reported
        assert "1 duplicate triangles" in notes and "hanging on a non-manifold vertex" in notes
        # the three zero-area crack triangles are slivers after the .mesh's 3-decimal rounding
        # (area ~1e-4 of the mean): kept, and the unfold has no flip all the same
        from cardiac_unfold.mesh.geometry import face_areas

        A = face_areas(imported.V, imported.F)
        assert (A < 1e-3 * A.mean()).sum() == 3


def test_catheter_trace_on_synthetic_map(tmp_path):
    exp, out = tmp_path / "export", tmp_path / "carto"
    assert main(["phantom", "carto_la", "-o", exp]) == 0
    assert main(["import-carto", exp, "-o", out]) == 0
    assert main(["la", out / "1-LA.vtp", "--layout", "standard", "-o", tmp_path / "un.vtp"]) == 0
    assert (
        main(
            [
                "catheter",
                tmp_path / "un.vtp",
                "--positions",
                out / "positions.csv",
                "-o",
                tmp_path / "tips.csv",
                "--png",
                tmp_path / "tips.png",
                "--color",
                "bipolar_mV",
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "tips.csv").read_text().splitlines()))
    assert len(rows) == 40
    d = np.array([float(r["distance_mm"]) for r in rows])
    contact = np.array([int(r["in_contact"]) for r in rows])
    # the trace alternates pairs 0.5 mm and 6 mm off the wall along a vertex normal: the wall is
    # at most that far (the closest point of the triangles can only be nearer)
    want = np.where(np.arange(40) % 4 < 2, 0.5, 6.0)
    assert np.all(d <= want + 1e-3) and np.all(d >= want - 0.5)
    np.testing.assert_array_equal(contact, (want < 3).astype(int))
    # the trace sweeps the posterior wall (+y in the phantom's LPS frame)
    assert {r["side"] for r in rows} == {"posterior"}
    # points off the roof (+z), the anterior wall (-y) and the left / right walls (+-x)
    probe = tmp_path / "probe.csv"
    probe.write_text("x,y,z\n0,0,40\n0,-40,0\n40,0,0\n-40,0,0\n")
    assert (
        main(["catheter", tmp_path / "un.vtp", "--positions", probe, "-o", tmp_path / "pr.csv"])
        == 0
    )
    sides = [r["side"] for r in csv.DictReader((tmp_path / "pr.csv").read_text().splitlines())]
    assert sides == ["roof", "anterior", "left", "right"]


@pytest.mark.skipif(not EXPORT.is_dir(), reason=f"real CARTO export not found at {EXPORT}")
def test_real_traces_on_real_map(tmp_path):
    """The export's 1515 electrode/sensor positions on the unfold of its map 2-Map (a bench
    geometry: opened by two planes across its long axis, documented in docs/mapping_systems.md)."""
    out = tmp_path / "carto"
    assert main(["import-carto", EXPORT, "-o", out]) == 0
    assert (
        main(
            [
                "prepare",
                out / "2-Map.vtp",
                "-o",
                tmp_path / "open.vtp",
                "--cut",
                "LSPV:42.1,91.7,15.8:0.303,0.953,-0.003",
                "--mv-plane",
                "11.9,-3.6,16.1:-0.303,-0.953,0.003",
            ]
        )
        == 0
    )
    with warnings.catch_warnings():  # the bench mesh has 9 sliver triangles: warned, not an error
        warnings.simplefilter("default")
        assert (
            main(["la", tmp_path / "open.vtp", "-o", tmp_path / "un.vtp", "--boundary", "disc"])
            == 0
        )
    assert (
        main(
            [
                "catheter",
                tmp_path / "un.vtp",
                "--positions",
                out / "positions.csv",
                "-o",
                tmp_path / "tips.csv",
                "--png",
                tmp_path / "tips.png",
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "tips.csv").read_text().splitlines()))
    assert len(rows) == 1515 and all(int(r["face"]) >= 0 for r in rows)
    from scipy.spatial import cKDTree

    un = read_mesh(tmp_path / "un.vtp")
    X = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    d = np.array([float(r["distance_mm"]) for r in rows])
    dv, _ = cKDTree(un.V).query(X)
    assert np.all(d <= dv + 1e-9) and np.all(d > 0.5 * dv)  # closest point on triangles vs vertices
    uv = np.array([[float(r["u"]), float(r["v"])] for r in rows])
    r = np.linalg.norm(uv - un.point_data["uv"].mean(axis=0), axis=1)
    assert np.all(
        r
        <= np.linalg.norm(un.point_data["uv"] - un.point_data["uv"].mean(axis=0), axis=1).max()
        + 1e-9
    )
