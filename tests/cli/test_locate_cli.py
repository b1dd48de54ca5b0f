"""`cardiac-unfold locate`: CSV in, CSV out, per the published interface."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, write_mesh
from helpers import one_error_line


@pytest.fixture(autouse=True)
def only_locate(monkeypatch):
    # the other commands are not under test here (and may be mid-edit by their authors)
    monkeypatch.setattr(cli, "COMMANDS", ("locate",))


def main(argv):
    return cli.main([str(a) for a in argv])


def square_unfold():
    """A 10 mm planar square (8 triangles) with a hole-free map uv = (x, y) / 2 + 1."""
    g = np.linspace(0, 10, 3)
    X, Y = np.meshgrid(g, g)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(9)]
    F = []
    for i in range(2):
        for j in range(2):
            a, b, c, d = 3 * i + j, 3 * i + j + 1, 3 * (i + 1) + j, 3 * (i + 1) + j + 1
            F += [[a, b, d], [a, d, c]]
    return V, np.array(F), V[:, :2] / 2 + 1


@pytest.fixture
def unfold(tmp_path):
    V, F, uv = square_unfold()
    return write_mesh(
        Mesh(V, F, point_data={"uv": uv, "t": np.arange(9.0)}), tmp_path / "unfold.vtp"
    )


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]



def test_xyz_to_uv(unfold, tmp_path):
    # columns in another order, spaces, an extra text column, CRLF line ends
    src = tmp_path / "tips.csv"
    src.write_bytes(b"label, z ,x, y\r\ntip1, 2.5, 1.25, 3.0\r\ntip2,-1,  12 ,5\r\n\r\n")
    out = tmp_path / "tips_uv.csv"
    assert main(["locate", unfold, "--xyz", src, "-o", out]) == 0
    header, rows = read_csv(out)
    assert header == ["label", "z", "x", "y", "u", "v", "distance_mm", "face"]
    assert [r[:4] for r in rows] == [["tip1", "2.5", "1.25", "3.0"], ["tip2", "-1", "12", "5"]]
    u, v, d, f = (np.array([float(r[k]) for r in rows]) for k in (4, 5, 6, 7))
    # planar square, uv = xy / 2 + 1: tip1 is 2.5 mm above (1.25, 3); tip2 is beyond the edge
    # x = 10, nearest point (10, 5, 0) at sqrt(2² + 1²) mm
    np.testing.assert_allclose(u, [1.25 / 2 + 1, 10 / 2 + 1], atol=1e-15)
    np.testing.assert_allclose(v, [3.0 / 2 + 1, 5 / 2 + 1], atol=1e-15)
    np.testing.assert_allclose(d, [2.5, np.sqrt(5.0)], rtol=1e-15)
    V, F, uv = square_unfold()
    ref = UnfoldMap(V, F, uv).to_uv([[1.25, 3.0, 2.5], [12, 5, -1]])
    assert f.astype(int).tolist() == ref.face.tolist()
    # full precision: the text is the shortest repr, so it parses back to the same double
    assert [float(r[6]) for r in rows] == ref.distance_mm.tolist()


def test_uv_to_xyz_with_outside_points(unfold, tmp_path):
    src = tmp_path / "picks.csv"
    src.write_text("v,u,name\n2.0,1.5,a\n0.0,0.0,outside\n3.5,6.0,corner\n")
    out = tmp_path / "picks_xyz.csv"
    assert main(["locate", unfold, "--uv", src, "-o", out]) == 0
    header, rows = read_csv(out)
    assert header == ["v", "u", "name", "x", "y", "z", "face"]
    assert rows[1] == ["0.0", "0.0", "outside", "", "", "", "-1"]
    xyz = np.array([[float(x) for x in r[3:6]] for r in (rows[0], rows[2])])
    np.testing.assert_allclose(xyz, [[1.0, 2.0, 0.0], [10.0, 5.0, 0.0]], atol=1e-14)
    assert int(rows[0][6]) >= 0 and int(rows[2][6]) >= 0


def test_bullseye_and_map_array(tmp_path):
    V, F, uv = square_unfold()
    p = write_mesh(
        Mesh(V, F, point_data={"bullseye": uv / 10, "mine": uv * 2}), tmp_path / "lv.vtp"
    )
    src = tmp_path / "q.csv"
    src.write_text("x,y,z\n5,5,1\n")
    assert main(["locate", p, "--xyz", src, "-o", tmp_path / "a.csv"]) == 0
    assert read_csv(tmp_path / "a.csv")[1][0][3:5] == ["0.35", "0.35"]
    assert main(["locate", p, "--xyz", src, "-o", tmp_path / "b.csv", "--map-array", "mine"]) == 0
    assert read_csv(tmp_path / "b.csv")[1][0][3:5] == ["7.0", "7.0"]


def test_max_distance(unfold, tmp_path):
    src = tmp_path / "q.csv"
    src.write_text("x,y,z\n5,5,1\n5,5,30\n")
    out = tmp_path / "o.csv"
    assert main(["locate", unfold, "--xyz", src, "-o", out, "--max-distance-mm", "10"]) == 0
    rows = read_csv(out)[1]
    assert rows[1][3:] == ["", "", "", "-1"] and rows[0][5] == "1.0"


def test_help_has_a_worked_example(capsys):
    with pytest.raises(SystemExit) as e:
        main(["locate", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "cardiac-unfold locate la_unfold.vtp --xyz tips.csv -o tips_uv.csv" in out
    assert "x,y,z,label,u,v,distance_mm,face" in out


@pytest.mark.parametrize(
    ("mode", "content", "match"),
    [
        ("--xyz", "x,y,q\n1,2,3\n", "header has no column 'z'"),
        ("--uv", "u,w\n1,2\n", "header has no column 'v'"),
        ("--xyz", "x,y,z\n1,2,abc\n", "line 2, column 'z': 'abc' is not a number"),
        ("--xyz", "x,y,z\n1,2,3\n1,nan,3\n", "line 3, column 'y' is 'nan'"),
        ("--uv", "u,v\n1,inf\n", "line 2, column 'v' is 'inf'"),
        ("--xyz", "", "is empty"),
        ("--xyz", "\r\n  \n", "is empty"),
        ("--xyz", "x,y,z\n", "header but no points"),
        ("--xyz", "x,y,z\n1,2\n", "line 2 has 2 fields but the header has 3"),
        ("--xyz", "x,y,z,x\n1,2,3,4\n", "column 'x' appears 2 times"),
    ],
)
def test_bad_csv_gives_one_error_line(unfold, tmp_path, capsys, mode, content, match):
    src = tmp_path / "in.csv"
    src.write_text(content)
    out = tmp_path / "out.csv"
    assert main(["locate", unfold, mode, src, "-o", out]) == 2
    assert match in one_error_line(capsys)
    assert not out.exists()  # nothing written on error
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []


def test_unfold_without_map_array(tmp_path, capsys):
    V, F, _ = square_unfold()
    p = write_mesh(Mesh(V, F, point_data={"t": np.arange(9.0)}), tmp_path / "plain.vtp")
    src = tmp_path / "q.csv"
    src.write_text("x,y,z\n1,2,3\n")
    assert main(["locate", p, "--xyz", src, "-o", tmp_path / "o.csv"]) == 2
    msg = one_error_line(capsys)
    assert "no point array 'uv' or 'bullseye'" in msg and "point arrays: t" in msg
    assert main(["locate", p, "--xyz", src, "-o", tmp_path / "o.csv", "--map-array", "t"]) == 2
    assert "expected (n, 2)" in one_error_line(capsys)


def test_option_errors(unfold, tmp_path, capsys):
    src = tmp_path / "q.csv"
    src.write_text("u,v\n1,2\n")
    assert (
        main(["locate", unfold, "--uv", src, "-o", tmp_path / "o.csv", "--max-distance-mm", "3"])
        == 2
    )
    assert "--xyz only" in one_error_line(capsys)
    assert main(["locate", unfold, "--uv", tmp_path / "missing.csv", "-o", tmp_path / "o.csv"]) == 2
    assert "no such file" in one_error_line(capsys)
    assert main(["locate", unfold, "--uv", src, "-o", tmp_path / "nodir" / "o.csv"]) == 2
    assert "does not exist" in one_error_line(capsys)
    assert main(["locate", unfold, "--uv", src, "-o", src]) == 2
    assert "is the input file" in one_error_line(capsys)
    for argv, match in (
        (["--uv", src, "--xyz", src, "-o", tmp_path / "o.csv"], "not allowed with argument"),
        (["-o", tmp_path / "o.csv"], "one of the arguments --xyz --uv is required"),
    ):
        with pytest.raises(SystemExit) as e:  # argparse errors exit 2 with one error line too
            main(["locate", unfold, *argv])
        assert e.value.code == 2
        assert match in one_error_line(capsys)


def test_replaced_columns_warn(unfold, tmp_path, capsys):
    # feeding a --xyz output back with --uv: its old x, y, z, face columns are replaced
    src = tmp_path / "q.csv"
    src.write_text("x,y,z,u,v,distance_mm,face\n0,0,0,2,2,0,0\n")
    out = tmp_path / "o.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("always", CardiacUnfoldWarning)  # printed by main(), not raised
        assert main(["locate", unfold, "--uv", src, "-o", out]) == 0
    assert "warning: input columns x, y, z, face are replaced" in capsys.readouterr().err
    header, rows = read_csv(out)
    assert header == ["u", "v", "distance_mm", "x", "y", "z", "face"]
    assert [float(x) for x in rows[0][3:6]] == [2.0, 2.0, 0.0]
