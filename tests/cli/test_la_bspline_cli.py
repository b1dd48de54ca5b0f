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
