"""`cardiac-unfold la`: the published contract (INTERFACE.md, `la` section)."""

from __future__ import annotations

import hashlib
import json
import warnings

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.mesh import geometry, read_mesh, topology, write_mesh
from helpers import one_error_line


@pytest.fixture(autouse=True)
def _only_la(monkeypatch):
    # Test this command through the real main() without depending on the other command modules,
    # which other engineers are writing at the same time.
    monkeypatch.setattr(cli, "COMMANDS", ("la",))


@pytest.fixture(scope="module")
def la_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("la")
    m = phantoms.la(closed=False, edge_mm=2.0, seed=0).mesh
    m = m.with_cell_data(region=np.arange(m.n_faces, dtype=np.int32))
    return write_mesh(m, d / "la.vtp"), m


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_la_outputs_follow_the_contract(la_file, tmp_path, capsys):
    path, m = la_file
    before = _sha(path)
    out, flat, js = tmp_path / "u.vtp", tmp_path / "flat.vtp", tmp_path / "u.json"
    code = cli.main(
        [
            "la",
            str(path),
            "-o",
            str(out),
            "--flat",
            str(flat),
            "--json",
            str(js),
            "--lambda",
            "0.5",
            "--boundary",
            "disc",
            "--method",
            "desbrun",
        ]
    )
    assert code == 0
    assert _sha(path) == before  # the input is never modified
    assert "wrote" in capsys.readouterr().out
    u = read_mesh(out)
    uv = u.point_data["uv"]
    assert uv.dtype == np.float64 and uv.shape == (m.n_vertices, 2)
    sid = u.point_data["source_id"]
    assert sid.dtype == np.int64
    np.testing.assert_array_equal(sid, np.arange(m.n_vertices))
    np.testing.assert_array_equal(u.point_data["autolabels"], m.point_data["autolabels"])
    np.testing.assert_array_equal(u.point_data["input_source_id"], m.point_data["source_id"])
    np.testing.assert_array_equal(u.cell_data["region"], m.cell_data["region"])
    np.testing.assert_array_equal(u.F, m.F)  # real triangles only
    np.testing.assert_allclose(u.V, m.V)
    # uv in mm: total 2D area of the triangles equals the 3D area (float32-free: uv is float64)
    assert np.abs(geometry.face_areas(uv, u.F)).sum() == pytest.approx(
        geometry.surface_area(u.V, u.F), rel=1e-9
    )
    f = read_mesh(flat)
    np.testing.assert_allclose(f.V[:, :2], uv)
    assert np.all(f.V[:, 2] == 0)
    np.testing.assert_allclose(f.point_data["xyz"], m.V)
    d = json.loads(js.read_text())
    assert d["lambda"] == 0.5 and d["boundary"] == "disc" and d["method"] == "desbrun"
    assert d["n_holes"] == 5 and len(d["holes"]) == 5 and d["n_flipped"] == 0
    assert {"perimeter_mm", "centroid_mm", "n_vertices", "label"} <= set(d["holes"][0])
    assert {"assembly", "factorization", "solve", "total"} <= set(d["timings_s"])
    assert d["solver"] and d["units"]["uv"] == "mm"
    assert d["domain"]["radius_mm"] == pytest.approx(d["scale_mm"])


def test_start_goes_to_the_corner(la_file, tmp_path):
    path, m = la_file
    loops = topology.boundary_loops(m.F, m.n_vertices)
    rim = max(loops, key=lambda lp: topology.loop_length(m.V, lp))
    p = m.V[rim[7]]
    out = tmp_path / "u.vtp"
    assert cli.main(["la", str(path), "-o", str(out), f"--start={p[0]},{p[1]},{p[2]}"]) == 0
    uv = read_mesh(out).point_data["uv"]
    np.testing.assert_allclose(uv[rim[7]], [0.0, 0.0], atol=1e-9)


def _run(argv) -> int:
    """Exit code of the command, whether main() returns it or argparse exits with it."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return int(exc.code)



@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--lambda", "2"], "lambda 2 is out of range"),
        (["--lambda", "abc"], "invalid float value"),
        (["--start", "1,2"], "--start '1,2' is not X,Y,Z"),
        (["--start", "1,2,x"], "is not X,Y,Z"),
        (["--start", "900,0,0"], "mm from the nearest MV-rim vertex"),
        (["--boundary", "triangle"], "invalid choice: 'triangle'"),
        (["--method", "mvc", "--lambda", "0.3"], "desbrun only"),
    ],
)
def test_bad_options_give_one_error_line(la_file, tmp_path, capsys, args, match):
    path, _ = la_file
    out = tmp_path / "u.vtp"
    assert _run(["la", str(path), "-o", str(out), *args]) == 2
    assert match in one_error_line(capsys)
    assert not out.exists()


def test_closed_mesh_gives_one_error_line(tmp_path, capsys):
    closed = write_mesh(phantoms.la(closed=True, edge_mm=3.0).mesh, tmp_path / "closed.vtp")
    assert cli.main(["la", str(closed), "-o", str(tmp_path / "u.vtp")]) == 2
    msg = one_error_line(capsys)
    # a closed LA is opened first (here by its autolabels); the phantom's valve is not opposite
    # its veins, so the automatic MV fails and the message names the option that fixes it
    assert "mitral valve" in msg and "--mv-plane" in msg


def test_missing_input_gives_one_error_line(tmp_path, capsys):
    assert cli.main(["la", str(tmp_path / "nope.vtp"), "-o", str(tmp_path / "u.vtp")]) == 2
    assert "no such file" in one_error_line(capsys)


def test_folded_map_is_an_error_unless_forced(tmp_path, capsys):
    from scipy.spatial import Delaunay

    from cardiac_unfold.mesh import Mesh

    rng = np.random.default_rng(0)  # spiky heights: cotangent weights fold (see test_la.py)
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    P = np.r_[np.c_[np.cos(t), np.sin(t)] * 10, rng.uniform(-7, 7, (60, 2))]
    F = Delaunay(P).simplices
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    V = np.c_[P, np.r_[np.zeros(24), rng.uniform(0, 15, 60)]]
    path = write_mesh(Mesh(V, F), tmp_path / "spiky.vtp")
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # the pytest config turns warnings into errors
        args = ["la", str(path), "-o", str(tmp_path / "u.vtp"), "--boundary", "disc"]
        # a folded map fails its own check: an error naming the fold-free default ...
        assert cli.main([*args, "--method", "desbrun"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "folded" in err[0] and "--method harmonic" in err[0]
        assert not (tmp_path / "u.vtp").exists()
        # ... unless forced: then written, with the warning and the failed check reported
        assert cli.main([*args, "--method", "desbrun", "--force"]) == 0
        out = capsys.readouterr()
        assert "warning:" in out.err and "--method harmonic repairs folds" in out.err
        assert "failed check (--force)" in out.out
        assert cli.main(args) == 0  # the default repairs them: no warning
    assert "warning:" not in capsys.readouterr().err


def test_help_has_a_worked_example(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["la", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "cardiac-unfold la la.vtp -o la_unfold.vtp" in out
    for opt in ("--boundary", "--lambda", "--start", "--mv-near", "--flat", "--json", "--method", "--layout", "--pv", "--mv-plane"):
        assert opt in out


@pytest.mark.parametrize("flag", ["--defects-below", "--fill-holes-below"])
def test_defects_below_reports_small_holes_and_fills_nothing(la_file, tmp_path, flag):
    # la's option only moves short holes from "holes" to "defects" (its old name said "fill");
    # the output keeps exactly the input's triangles
    path, m = la_file
    out, js = tmp_path / "u.vtp", tmp_path / "u.json"
    assert cli.main(["la", str(path), "-o", str(out), "--json", str(js)]) == 0
    perims = sorted(h["perimeter_mm"] for h in json.loads(js.read_text())["holes"])
    cut = 0.5 * (perims[0] + perims[1])
    assert cli.main(["la", str(path), "-o", str(out), "--json", str(js), f"{flag}={cut}"]) == 0
    d = json.loads(js.read_text())
    assert d["n_defects"] == 1 and d["n_holes"] == len(perims) - 1
    np.testing.assert_array_equal(read_mesh(out).F, m.F)
