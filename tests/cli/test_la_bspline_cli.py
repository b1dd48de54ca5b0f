"""`cardiac-unfold la --engine bspline`: INTERFACE.md (fit_error_mm array and sidecar)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.mesh import read_mesh, write_mesh
from helpers import one_error_line

# the engine warns about end slices left to the pole and about folds (reported in the sidecar)
pytestmark = pytest.mark.filterwarnings("ignore::cardiac_unfold.mesh.io.CardiacUnfoldWarning")


@pytest.fixture(autouse=True)
def _only_la(monkeypatch):
    # as in test_la_cli.py: only this command, not the modules others are writing
    monkeypatch.setattr(cli, "COMMANDS", ("la",))


@pytest.fixture(scope="module")
def la_file(tmp_path_factory):
    m = phantoms.la(closed=False, edge_mm=2.0, seed=0).mesh
    return write_mesh(m, tmp_path_factory.mktemp("la_bs") / "la.vtp"), m


def test_bspline_engine_outputs(la_file, tmp_path, capsys):
    path, m = la_file
    out, js = tmp_path / "u.vtp", tmp_path / "u.json"
    rc = cli.main(["la", str(path), "-o", str(out), "--engine", "bspline", "--json", str(js)])
    assert rc == 0
    o = read_mesh(out)
    n = m.n_vertices
    np.testing.assert_array_equal(o.point_data["source_id"][:n], np.arange(n))
    assert o.point_data["uv"].shape == (o.n_vertices, 2)
    assert o.point_data["ostium"].dtype == np.int32
    fe = o.point_data["fit_error_mm"]
    d = json.loads(js.read_text())
    assert set(d["fit_error_mm"]) == {"mean", "sd", "max"}
    assert d["fit_error_mm"]["mean"] == pytest.approx(float(np.mean(fe[:n])), rel=1e-9)
    assert d["fit_error_mm"]["max"] == pytest.approx(float(np.max(fe[:n])), rel=1e-9)
    assert "fit error" in capsys.readouterr().out


def test_closed_la_is_opened_first(tmp_path):
    ph = phantoms.la(closed=True, edge_mm=2.0)
    p = write_mesh(ph.mesh, tmp_path / "closed.vtp")
    out = tmp_path / "u.vtp"
    mv = ph.mv
    rc = cli.main(["la", str(p), "-o", str(out), "--engine", "bspline", "--mv-plane",
                   f"{','.join(map(str, mv.center))}:{','.join(map(str, mv.normal))}"])
    assert rc == 0
    o = read_mesh(out)
    assert o.point_data["source_id"].max() < ph.mesh.n_vertices
    assert "fit_error_mm" in o.point_data


@pytest.mark.parametrize("opt, msg", [
    (["--control-points", "7"], "--control-points"),
    (["--control-points", "3,3"], "at least 4"),
    (["--slice-direction", "0,0,0"], "not all 0"),
    (["--boundary", "disc"], "--boundary apply to --engine mesh only"),
    (["--lambda", "0.5", "--start", "0,0,0"], "--lambda, --start apply to --engine mesh only"),
])
def test_bad_options_are_one_error_line(la_file, tmp_path, capsys, opt, msg):
    path, _ = la_file
    with pytest.raises(SystemExit) as e:
        rc = cli.main(["la", str(path), "-o", str(tmp_path / "u.vtp"), "--engine", "bspline", *opt])
        raise SystemExit(rc)
    assert e.value.code == 2
    assert msg in one_error_line(capsys)


def test_bspline_options_with_the_mesh_engine_are_an_error(la_file, tmp_path, capsys):
    path, _ = la_file
    rc = cli.main(["la", str(path), "-o", str(tmp_path / "u.vtp"), "--control-points", "10,20"])
    assert rc == 2
    assert "apply to --engine bspline only" in one_error_line(capsys)


def test_locate_round_trips_on_the_output_with_its_seam_copies(la_file, tmp_path, monkeypatch):
    # the output appends the seam copies after the input's vertices (source_id repeats the input
    # index they copy): locate treats the output as any la output. 3D -> 2D: every input vertex
    # is found at distance 0 on a triangle that holds it (or its copy) and at that vertex's uv;
    # 2D -> 3D: those u, v give the vertex back (1e-6 mm: exact barycentric interpolation)
    monkeypatch.setattr(cli, "COMMANDS", ("la", "locate"))
    path, m = la_file
    out = tmp_path / "u.vtp"
    assert cli.main(["la", str(path), "-o", str(out), "--engine", "bspline"]) == 0
    o = read_mesh(out)
    sid, uv = o.point_data["source_id"], o.point_data["uv"]
    n = m.n_vertices
    seam = np.unique(sid[n:])
    assert seam.size > 0
    pick = np.r_[seam, np.arange(0, n, 9)]
    xyz = tmp_path / "p.csv"
    np.savetxt(xyz, m.V[pick], delimiter=",", header="x,y,z", comments="")
    got = tmp_path / "p_uv.csv"
    assert cli.main(["locate", str(out), "--xyz", str(xyz), "-o", str(got)]) == 0
    t = np.genfromtxt(got, delimiter=",", names=True)
    assert np.max(t["distance_mm"]) < 1e-6
    face = t["face"].astype(int)
    # the triangle found holds the vertex (or a copy of it), and u, v is that copy's position
    holders = sid[o.F[face]] == pick[:, None]
    assert holders.any(axis=1).all()
    corner = o.F[face][np.arange(pick.size), np.argmax(holders, axis=1)]
    np.testing.assert_allclose(np.c_[t["u"], t["v"]], uv[corner], atol=1e-6)
    back_in = tmp_path / "q.csv"
    np.savetxt(back_in, np.c_[t["u"], t["v"]], delimiter=",", header="u,v", comments="")
    back = tmp_path / "q_xyz.csv"
    assert cli.main(["locate", str(out), "--uv", str(back_in), "-o", str(back)]) == 0
    b = np.genfromtxt(back, delimiter=",", names=True)
    np.testing.assert_allclose(np.c_[b["x"], b["y"], b["z"]], m.V[pick], atol=1e-6)


def test_a_folded_bspline_map_is_refused_by_the_gate(la_file, tmp_path, capsys, monkeypatch):
    # the same gate as the mesh engine (prepare.gate.check_map), with the option that avoids it
    import dataclasses

    from cardiac_unfold.unfold import bspline

    real = bspline.unfold_la_bspline
    monkeypatch.setattr(bspline, "unfold_la_bspline",
                        lambda *a, **k: dataclasses.replace(real(*a, **k), n_flipped=3))
    path, _ = la_file
    out, js = tmp_path / "u.vtp", tmp_path / "u.json"
    assert cli.main(["la", str(path), "-o", str(out), "--engine", "bspline"]) == 2
    line = one_error_line(capsys)
    assert "3 of" in line and "folded" in line and "--engine mesh" in line and "--force" in line
    assert not out.exists()
    assert cli.main(["la", str(path), "-o", str(out), "--engine", "bspline", "--force",
                     "--json", str(js)]) == 0
    assert "failed check (--force)" in capsys.readouterr().out
    fails = json.loads(js.read_text())["plausibility"]["failures"]
    assert [f["check"] for f in fails] == ["folds"]
