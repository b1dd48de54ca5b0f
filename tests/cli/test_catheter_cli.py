"""`cardiac-unfold catheter`: columns carried, contact and distances exact on a plane, errors."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold.mesh import Mesh, write_mesh
from helpers import one_error_line


@pytest.fixture(autouse=True)
def only_catheter(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("catheter",))


def main(argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture
def unfold(tmp_path):
    g = np.linspace(0, 10, 3)
    X, Y = np.meshgrid(g, g)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(9)]
    F = []
    for i in range(2):
        for j in range(2):
            a, b, c, d = 3 * i + j, 3 * i + j + 1, 3 * (i + 1) + j, 3 * (i + 1) + j + 1
            F += [[a, b, d], [a, d, c]]
    return write_mesh(Mesh(V, F, point_data={"uv": V[:, :2] + 1}), tmp_path / "u.vtp")


def test_plane(tmp_path, unfold, capsys):
    pos = tmp_path / "p.csv"
    pos.write_text("x,y,z,file,electrode\n2,3,1,a,1\n4,4,5,a,1\n6,2,-2.5,b,2\n")
    assert (
        main(
            [
                "catheter",
                unfold,
                "--positions",
                pos,
                "-o",
                tmp_path / "o.csv",
                "--png",
                tmp_path / "o.png",
                "--contact-mm",
                2.5,
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "o.csv").read_text().splitlines()))
    assert [r["file"] for r in rows] == ["a", "a", "b"]
    assert [float(r["distance_mm"]) for r in rows] == pytest.approx([1, 5, 2.5], abs=1e-12)
    assert [r["in_contact"] for r in rows] == ["1", "0", "1"]
    uv = [float(r[k]) for r in rows for k in ("u", "v")]
    assert uv == pytest.approx([3, 4, 5, 5, 7, 3], abs=1e-12)  # uv = (x, y) + 1 on the plane
    assert (tmp_path / "o.png").stat().st_size > 5000
    assert [r["side"] for r in rows] == ["", "", ""]  # a plane has no named veins
    assert "side: not labelled" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("text", "extra", "match"),
    [
        ("a,b\n1,2\n", [], "no column x, y, z"),
        ("x,y,z\n1,2\n", [], r"p.csv:2: 2 fields; the header has 3"),
        ("x,y,z\n1,2,q\n", [], "x,y,z must be numbers"),
        ("x,y,z\n1,2,3\n", ["--where", "kind=sensor"], "--where kind=sensor: expected COL=VALUE"),
        ("x,y,z,k\n1,2,3,a\n", ["--where", "k=b"], "no position rows match --where"),
        ("x,y,z\n1,2,3\n", ["--trace-by", "file"], "--trace-by file: no column file"),
        ("x,y,z\n1,2,3\n", ["--contact-mm", "0"], "contact_mm=0"),
    ],
)
def test_errors(tmp_path, unfold, capsys, text, extra, match):
    pos = tmp_path / "p.csv"
    pos.write_text(text)
    assert main(["catheter", unfold, "--positions", pos, "-o", tmp_path / "o.csv", *extra]) == 2
    assert re.search(match, one_error_line(capsys))
