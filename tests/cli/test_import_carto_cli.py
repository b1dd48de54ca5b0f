"""`cardiac-unfold import-carto`: the real export and broken synthetic ones, per the interface."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.io.carto import write_carto_mesh
from cardiac_unfold.mesh import read_mesh
from helpers import one_error_line

EXPORT = (
    Path(__file__).resolve().parents[2].parent
    / "shared/data/openep_testingdata_carto/Carto/Export_Study-1-11_25_2021-15-01-32"
)


@pytest.fixture(autouse=True)
def only_import(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("import_carto", "phantom"))


def main(argv):
    return cli.main([str(a) for a in argv])


@pytest.mark.skipif(not EXPORT.is_dir(), reason=f"real CARTO export not found at {EXPORT}")
def test_real_export(tmp_path, capsys):
    out = tmp_path / "carto"
    assert main(["import-carto", EXPORT, "-o", out]) == 0
    summary = json.loads((out / "import.json").read_text())
    assert set(summary["maps"]) == {"1-Map", "1-1-ReMap", "2-Map", "3-Map"}
    assert (
        summary["maps"]["2-Map"]["n_vertices"] == 2916 and summary["maps"]["2-Map"]["n_points"] == 2
    )
    m = read_mesh(out / "2-Map.vtp")
    assert m.n_vertices == 2916 and m.n_faces == 5828  # NumVertex / NumTriangle of the raw text
    assert np.all(m.point_data["bipolar_mV"] == 0.027) and np.isnan(m.point_data["lat_ms"]).all()
    np.testing.assert_array_equal(m.point_data["source_id"], np.arange(2916))
    rows = (out / "positions.csv").read_text().splitlines()
    assert len(rows) == 1 + 1515  # header + every trace row (counted in tests/io)
    assert rows[0] == "map,point_id,kind,on_annotation,file,electrode,time_ms,x,y,z"
    pts = (out / "2-Map_points.csv").read_text().splitlines()
    assert len(pts) == 3 and pts[1].split(",")[3:6] == ["13.5681", "20.6895", "12.563"]
    assert (out / "visitag_Sites.csv").read_text().count("\n") == 23
    assert summary["study"]["distance_unit"] == "mm"


def _synthetic(folder: Path) -> Path:
    folder.mkdir()
    la = phantoms.la(closed=True, edge_mm=3.0).mesh
    write_carto_mesh(la, folder / "1-LA.mesh", colours={"Bipolar": np.ones(la.n_vertices)})
    (folder / "1-LA_car.txt").write_text("VERSION_6_0 1-LA\r\n")
    return folder


def test_broken_mesh_one_error_line_nothing_written(tmp_path, capsys):
    src = _synthetic(tmp_path / "exp")
    data = (src / "1-LA.mesh").read_bytes()
    (src / "1-LA.mesh").write_bytes(data[: data.index(b"\r\n", len(data) // 2) + 2])  # whole lines
    out = tmp_path / "out"
    assert main(["import-carto", src, "-o", out]) == 2
    line = one_error_line(capsys)
    assert line.startswith("error: 1-LA.mesh:") and "truncated" in line
    assert not out.exists()


def test_unknown_car_version(tmp_path, capsys):
    src = _synthetic(tmp_path / "exp")
    (src / "1-LA_car.txt").write_text("VERSION_9_0 1-LA\r\n")
    assert main(["import-carto", src, "-o", tmp_path / "out"]) == 2
    assert "1-LA_car.txt:1: unknown _car.txt version 9" in one_error_line(capsys)


def test_output_checks(tmp_path, capsys):
    src = _synthetic(tmp_path / "exp")
    assert main(["import-carto", src, "-o", tmp_path / "no" / "out"]) == 2
    assert "does not exist" in one_error_line(capsys)
    assert main(["import-carto", src, "-o", src]) == 2
    assert "inputs are never overwritten" in one_error_line(capsys)
    assert main(["import-carto", tmp_path / "missing", "-o", tmp_path / "o"]) == 2
    assert "not a folder" in one_error_line(capsys)


def test_console_script_help():
    r = subprocess.run(
        [sys.executable, "-m", "cardiac_unfold", "import-carto", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "example:" in r.stdout and "bipolar_mV" in r.stdout


def test_interpolate_points_nearest_matches_brute_force(tmp_path):
    from cardiac_unfold.io.carto import read_car

    src = tmp_path / "exp"
    assert main(["phantom", "carto_la", "-o", src]) == 0
    out = tmp_path / "out"
    assert (
        main(["import-carto", src, "-o", out, "--interpolate", "nearest", "--max-distance-mm", 5])
        == 0
    )
    m = read_mesh(out / "1-LA.vtp")
    t = read_car(src / "1-LA_car.txt").table
    P = np.c_[t["x"], t["y"], t["z"]]
    D = np.linalg.norm(m.V[:, None] - P[None], axis=2)  # 2524 x 400: brute force, independent
    want = np.where(D.min(axis=1) > 5, np.nan, t["bipolar_mV"][D.argmin(axis=1)])
    np.testing.assert_array_equal(m.point_data["bipolar_mV_points"], want)
    assert np.isnan(want).any() and np.isfinite(want).sum() > 2000
    assert (
        main(
            [
                "import-carto",
                src,
                "-o",
                tmp_path / "o2",
                "--interpolate",
                "idw",
                "--max-distance-mm",
                0,
            ]
        )
        == 2
    )


@pytest.mark.parametrize("cmd", ["catheter", "import-ensite", "phantom"])
def test_new_commands_help(cmd):
    r = subprocess.run(
        [sys.executable, "-m", "cardiac_unfold", cmd, "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "example" in r.stdout


def test_phantom_carto_output_checks(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert main(["phantom", "carto_la", "-o", f]) == 2
    assert "is a file" in one_error_line(capsys)
    assert main(["phantom", "carto_la", "-o", tmp_path / "no" / "dir"]) == 2
    assert "does not exist" in one_error_line(capsys)
