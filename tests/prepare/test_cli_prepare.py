"""``cardiac-unfold prepare``: the worked paths, the sidecar, and one-line errors with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import read_mesh, write_mesh
from helpers import one_error_line

B002 = "lasc2013_b002/data/mri/testing/b002/"


def _fmt(v):
    return ",".join(f"{x:.6f}" for x in v)


@pytest.fixture(scope="module")
def ph():
    return phantoms.la(closed=True, edge_mm=2.5)


@pytest.fixture
def closed_path(ph, tmp_path):
    p = tmp_path / "la_closed.vtp"
    write_mesh(ph.mesh, p)
    return p


def _mv(ph):
    return f"{_fmt(ph.mv.center)}:{_fmt(ph.mv.normal)}"



def test_help_has_worked_examples(capsys):
    with pytest.raises(SystemExit) as e:
        main(["prepare", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "../shared/data/lasc2013_b002" in out and "--pv RIPV:" in out


def test_labels_with_mv_plane_and_json_sidecar(ph, closed_path, tmp_path, capsys):
    out, side = tmp_path / "open.vtp", tmp_path / "open.json"
    rc = main(["prepare", str(closed_path), "-o", str(out), "--mv-plane", _mv(ph),
               "--json", str(side)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "6 loops" in text and "LSPV" in text
    m = read_mesh(out)
    assert {"source_id", "ostium", "autolabels"} <= set(m.point_data)
    d = json.loads(side.read_text())
    assert set(d["loops"]) == {"MV", "LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    lspv = d["loops"]["LSPV"]
    assert np.linalg.norm(np.asarray(lspv["centroid_mm"]) - ph.ostia["LSPV"].center) < 2.5
    assert (m.point_data["ostium"][lspv["vertices"]] == lspv["code"]).all()


def test_points_and_planes(ph, closed_path, tmp_path, capsys):
    o = ph.ostia
    args = ["prepare", str(closed_path), "-o", str(tmp_path / "p.vtp"), "--mv-plane", _mv(ph)]
    for n in ("LSPV", "LIPV", "RSPV", "RIPV"):
        args += ["--pv", f"{n}:{_fmt(o[n].center + 8 * o[n].normal)}"]
    args += ["--cut", f"LAA:{_fmt(o['LAA'].center)}:{_fmt(o['LAA'].normal)}"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "[point]" in text and "[plane]" in text


def test_mv_near_for_the_automatic_valve(ph, closed_path, tmp_path, capsys):
    rc = main(["prepare", str(closed_path), "-o", str(tmp_path / "a.vtp"), "--labels",
               "--mv-near", _fmt(ph.mv.center)])
    assert rc == 0 and "[mv-auto]" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--pv", "XPV:1,2,3"], "unknown vein name 'XPV'"),
        (["--pv", "LSPV:300,0,0"], "from the surface"),
        (["--pv", "LSPV:1,2"], "not X,Y,Z"),
        (["--mv-plane", "1,2:3"], "not X,Y,Z"),
        (["--mv-plane", "missing.csv"], "neither PX,PY,PZ:NX,NY,NZ nor an existing file"),
        (["--labels", "--pv", "LSPV:0,0,0"], "do not combine"),
        (["--mv-near", "0,0"], "--mv-near"),
    ],
)
def test_errors_are_one_line_exit_2(ph, closed_path, tmp_path, capsys, extra, message):
    args = ["prepare", str(closed_path), "-o", str(tmp_path / "x.vtp")]
    if "--mv-plane" not in extra:
        args += ["--mv-plane", _mv(ph)]
    assert main(args + extra) == 2
    assert message in one_error_line(capsys)
    assert not (tmp_path / "x.vtp").exists()


def test_open_mesh_says_use_la_directly(tmp_path, capsys):
    p = tmp_path / "open.vtp"
    write_mesh(phantoms.la(closed=False, edge_mm=3.0).mesh, p)
    assert main(["prepare", str(p), "-o", str(tmp_path / "x.vtp"), "--labels"]) == 2
    assert "already open" in (e := one_error_line(capsys)) and "cardiac-unfold la" in e


def test_mesh_without_labels_is_opened_zero_click(ph, tmp_path, capsys):
    p, side = tmp_path / "plain.vtp", tmp_path / "plain.json"
    write_mesh(ph.mesh.replace(point_data={}), p)
    rc = main(["prepare", str(p), "-o", str(tmp_path / "x.vtp"), "--mv-plane", _mv(ph),
               "--json", str(side)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(side.read_text())
    assert set(d["loops"]) == {"MV", "LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    for nm in ("LSPV", "LIPV", "RSPV", "RIPV", "LAA"):
        assert d["loops"][nm]["method"].startswith("auto")
        assert 0 < d["loops"][nm]["confidence"] <= 1
    assert d["plausibility"]["ok"]


def test_bad_cut_is_stopped_by_the_gate_unless_forced(ph, tmp_path, capsys):
    # a LAA "plane" through the middle of the body: a loop far longer than any ostium
    p = tmp_path / "la.vtp"
    write_mesh(ph.mesh, p)
    bad = "--cut=LAA:0,0,2:0.5,-0.6,0.6"
    args = ["prepare", str(p), "-o", str(tmp_path / "x.vtp"), "--pv", "LSPV:20.4,15.4,17.8",
            bad, "--mv-plane", _mv(ph)]
    assert main(args) == 2
    e = one_error_line(capsys)
    assert "implausible result" in e and "LAA" in e and "--force" in e
    assert not (tmp_path / "x.vtp").exists()
    assert main([*args, "--force", "--json", str(tmp_path / "x.json")]) == 0
    d = json.loads((tmp_path / "x.json").read_text())
    assert not d["plausibility"]["ok"]
    assert d["plausibility"]["failures"][0]["loop"] == "LAA"


def test_volume_without_the_la_labels(tmp_path, capsys):
    sitk = pytest.importorskip("SimpleITK")
    lab = np.zeros((20, 20, 20), np.uint8)
    lab[5:15, 5:15, 5:15] = 1
    p = tmp_path / "mask.nii.gz"
    sitk.WriteImage(sitk.GetImageFromArray(lab), str(p))
    assert main(["prepare", str(p), "-o", str(tmp_path / "x.vtp"), "--labels"]) == 2
    assert "none of the vein/appendage labels" in one_error_line(capsys)


def test_lasc_b002_volume_to_opened_la(shared_data, tmp_path, capsys):
    out, side = tmp_path / "b002.vtp", tmp_path / "b002.json"
    rc = main(["prepare", str(shared_data(B002 + "gt_noclip.mhd")), "-o", str(out),
               "--mv-plane", str(shared_data(B002 + "mitralplane.csv")), "--json", str(side)])
    assert rc == 0
    d = json.loads(side.read_text())
    assert set(d["loops"]) == {"MV", "LSPV", "LIPV", "RSPV", "RIPV", "LAA"} and d["mv_is_longest"]
    m = read_mesh(out)
    assert m.n_vertices == d["n_vertices"]
