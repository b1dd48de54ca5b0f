"""`cardiac-unfold info` and the CLI error contract: one `error:` line, exit 2, no traceback."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cardiac_unfold.cli import main
from cardiac_unfold.mesh import Mesh, write_mesh
from helpers import one_error_line


@pytest.fixture
def small_mesh(tmp_path):
    V = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0], [10, 10, 0]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    return write_mesh(Mesh(V, F, point_data={"t": np.arange(4.0)}), tmp_path / "sq.vtp")


def test_info_text(small_mesh, capsys):
    assert main(["info", str(small_mesh)]) == 0
    out = capsys.readouterr().out
    assert "vertices      4" in out and "triangles     2" in out
    assert "area          100.0 mm²" in out
    assert "loop 0: 4 vertices, 40.0 mm" in out
    assert "point array   t float64 4 [0, 3]" in out


def test_info_json(small_mesh, capsys):
    assert main(["info", str(small_mesh), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_vertices"] == 4 and d["n_faces"] == 2
    assert d["area_mm2"] == pytest.approx(100.0)
    assert d["loops"][0]["length_mm"] == pytest.approx(40.0)


@pytest.mark.parametrize(
    ("content", "name", "match"),
    [
        (b"garbage", "bad.vtp", "VTK could not read"),
        (b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "nan.obj", "NaN"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "oor.obj", "refers to vertex 6"),
        (b"hello", "notamesh.txt", "unsupported mesh format"),
    ],
)
def test_bad_inputs_give_one_error_line(tmp_path, capsys, content, name, match):
    p = tmp_path / name
    p.write_bytes(content)
    assert main(["info", str(p)]) == 2
    assert match in one_error_line(capsys)


def test_truncated_file(tmp_path, small_mesh, capsys):
    data = small_mesh.read_bytes()
    p = tmp_path / "trunc.vtp"
    p.write_bytes(data[: len(data) // 2])
    assert main(["info", str(p)]) == 2
    one_error_line(capsys)


def test_bad_option_is_exit_2(capsys, small_mesh):
    with pytest.raises(SystemExit) as e:
        main(["info", str(small_mesh), "--units", "inch"])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().startswith("error:")


def test_console_entry_points(small_mesh):
    r = subprocess.run(
        [sys.executable, "-m", "cardiac_unfold", "--help"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "examples:" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "cardiac_unfold", "info", str(small_mesh) + ".missing"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stderr.startswith("error:") and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "rel",
    [
        "vampy_lasc_b003/models/atrium/atrium.vtp",
        "la_pvi_gap_nunez/data/mesh.vtk",
        "cobiveco_biv/examples/geo2/heart_endo_lv.ply",
        "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp",
    ],
)
def test_info_on_real_data(shared_data, capsys, rel):
    assert main(["info", str(shared_data(rel)), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_vertices"] > 1000 and d["n_nonmanifold_edges"] == 0


def test_output_problems_are_user_errors_and_leave_nothing(tmp_path, small_mesh, capsys):
    """A folder as output, a bad suffix, the input as output, an unwritable folder: one error
    line, exit 2, and no output written (all outputs are checked before any work)."""
    (tmp_path / "dir.vtp").mkdir()
    cases = [
        (["phantom", "disc", "-o", str(tmp_path / "dir.vtp")], "is a folder"),
        (
            [
                "la",
                str(small_mesh),
                "-o",
                str(tmp_path / "ok.vtp"),
                "--flat",
                str(tmp_path / "f.xyz"),
            ],
            "unsupported suffix",
        ),
        (["la", str(small_mesh), "-o", str(small_mesh)], "is the input file"),
        (
            [
                "la",
                str(small_mesh),
                "-o",
                str(tmp_path / "ok.vtp"),
                "--png",
                str(tmp_path / "p.jpg"),
            ],
            "unsupported suffix",
        ),
    ]
    for argv, match in cases:
        assert main(argv) == 2
        assert match in one_error_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.vtp", "sq.vtp"]


@pytest.mark.filterwarnings("default::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_warnings_are_held_back_when_the_run_fails(tmp_path, capsys):
    # a mesh in metres warns on reading; the failing run must still print one line only
    V = np.array([[0.0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]])
    path = write_mesh(Mesh(V, np.array([[0, 1, 2]])), tmp_path / "tiny.vtp")
    assert main(["la", str(path), "-o", str(tmp_path / "o.vtp"), "--lambda", "3"]) == 2
    assert "lambda" in one_error_line(capsys)


def test_only_the_asked_command_is_built_and_help_lists_them_all(capsys):
    """``main`` imports the module of the command it runs, not every command's library; the top
    ``--help`` (and an unknown command's error) still name every command."""
    from cardiac_unfold import cli

    assert cli._requested_command(["project-image", "m.vtp", "i.nii"]) == "project_image"
    assert cli._requested_command(["--help", "la"]) is None
    assert cli._requested_command(["bogus"]) is None
    one = cli.build_parser(only=("info",))
    assert set(one._subparsers._group_actions[0].choices) == {"info"}
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name.replace("_", "-") in out
    with pytest.raises(SystemExit) as exc:
        cli.main(["bogus"])
    assert exc.value.code == 2 and "invalid choice: 'bogus'" in capsys.readouterr().err
