"""``cardiac-unfold lv``: two surfaces or one labelled biventricular surface → bull's-eye."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from tests.conftest import data_path

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, read_mesh, write_mesh
from cardiac_unfold.unfold.lv import bullseye


@pytest.fixture(scope="module")
def ph():
    return phantoms.lv_rv(n_vertices=2000, seed=5)


@pytest.fixture
def files(ph, tmp_path):
    lv = ph.lv.with_point_data(wall=np.linspace(0.0, 1.0, ph.lv.n_vertices))
    write_mesh(lv, tmp_path / "lv.vtp")
    write_mesh(ph.rv, tmp_path / "rv.ply")
    return tmp_path


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_help_has_a_worked_example(capsys):
    with pytest.raises(SystemExit) as e:
        main(["lv", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert (
        "examples:" in out and "cardiac-unfold lv heart_endo_lv.ply --rv heart_endo_rv.ply" in out
    )
    assert "--segments" in out and "--labels" in out


def test_two_surfaces_with_png_and_json(files, ph, capsys):
    out = files / "bullseye.vtp"
    rc, text, err = _run(
        capsys,
        "lv",
        files / "lv.vtp",
        "--rv",
        files / "rv.ply",
        "-o",
        out,
        "--segments",
        "17",
        "--png",
        files / "be.png",
        "--json",
        files / "be.json",
    )
    assert rc == 0, err
    assert "wrote" in text and "17 segments" in text
    m = read_mesh(out)
    for name in ("aha_segment", "bullseye", "source_id", "wall"):
        assert name in m.point_data
    np.testing.assert_array_equal(m.V, ph.lv.V)
    np.testing.assert_array_equal(m.point_data["source_id"], np.arange(ph.lv.n_vertices))
    assert m.point_data["bullseye"].shape == (ph.lv.n_vertices, 2)
    ref = bullseye(ph.lv, ph.rv, segments=17)  # the library with the CLI's defaults
    np.testing.assert_array_equal(m.point_data["aha_segment"], ref.aha_segment)
    assert (files / "be.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads((files / "be.json").read_text())
    assert d["segments"] == 17 and d["mm_per_unit"] == pytest.approx(ph.length_mm, abs=2.0)
    for key in (
        "apex_mm",
        "base_center_mm",
        "axis",
        "bezier_control_points_mm",
        "sections",
        "segment_statistics",
        "input",
    ):
        assert key in d
    st = d["segment_statistics"]
    assert len(st["n_vertices"]) == 17 and sum(st["n_vertices"]) == ph.lv.n_vertices
    assert sum(st["area_share"]) == pytest.approx(1.0)


def test_color_array_gives_per_segment_means(files, ph, capsys):
    rc, _, err = _run(
        capsys,
        "lv",
        files / "lv.vtp",
        "--rv",
        files / "rv.ply",
        "-o",
        files / "o.vtp",
        "--png",
        files / "wall.png",
        "--color",
        "wall",
        "--color-label",
        "wall (a.u.)",
        "--json",
        files / "wall.json",
    )
    assert rc == 0, err
    d = json.loads((files / "wall.json").read_text())
    assert d["color"] == "wall"
    ref = bullseye(ph.lv, ph.rv).statistics(np.linspace(0.0, 1.0, ph.lv.n_vertices))
    np.testing.assert_allclose(d["segment_statistics"]["mean"], ref["mean"])
    assert (files / "wall.png").stat().st_size > 10_000


def test_labelled_biventricular_surface(ph, tmp_path, capsys):
    # one mesh: LV triangles class 3, RV triangles class 4 (disjoint vertex sets), plus a base
    # class 1 vertex that no selected triangle uses
    n = ph.lv.n_vertices
    V = np.vstack([ph.lv.V, ph.rv.V, [[0.0, 0.0, 200.0]]])
    F = np.vstack([ph.lv.F, ph.rv.F + n])
    cls = np.r_[np.full(n, 3), np.full(ph.rv.n_vertices, 4), 1].astype(np.uint8)
    write_mesh(Mesh(V, F, point_data={"class": cls}), tmp_path / "heart.vtp")
    rc, _, err = _run(
        capsys,
        "lv",
        tmp_path / "heart.vtp",
        "--labels",
        "class",
        "--lv-label",
        "3",
        "--rv-label",
        "4",
        "-o",
        tmp_path / "lv.vtp",
    )
    assert rc == 0, err
    m = read_mesh(tmp_path / "lv.vtp")
    np.testing.assert_array_equal(m.point_data["source_id"], np.arange(n))  # indexes heart.vtp
    np.testing.assert_array_equal(m.point_data["aha_segment"], bullseye(ph.lv, ph.rv).aha_segment)
    assert (m.point_data["class"] == 3).all()


@pytest.mark.parametrize(
    "extra,match",
    [
        ([], "no RV given"),
        (["--rv", "RV", "--labels", "class"], "exclude each other"),
        (["--labels", "class"], "no point array 'class'"),
        (["--labels", "wall", "--lv-label", "3", "--rv-label", "3"], "both 3"),
        (["--rv", "RV", "--color", "nope"], "no such point array"),
        (["--rv", "RV", "--segments", "17", "--apex-cap", "0.6"], "apex_cap"),
        (["--rv", "RV", "--sections", "3"], "n_sections"),
    ],
)
def test_user_errors_exit_2_with_one_line(files, capsys, extra, match):
    extra = [str(files / "rv.ply") if a == "RV" else a for a in extra]
    rc, _, err = _run(capsys, "lv", files / "lv.vtp", *extra, "-o", files / "o.vtp")
    assert rc == 2
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    assert match in err
    assert not (files / "o.vtp").exists()


def test_empty_label_selection(ph, tmp_path, capsys):
    write_mesh(ph.lv.with_point_data(cls=np.full(ph.lv.n_vertices, 3)), tmp_path / "h.vtp")
    rc, _, err = _run(capsys, "lv", tmp_path / "h.vtp", "--labels", "cls", "-o", tmp_path / "o.vtp")
    assert rc == 2 and "cls == 4 (values present: 3)" in err


def test_mesh_in_metres_suggests_units(ph, tmp_path, capsys):
    write_mesh(ph.lv.replace(V=ph.lv.V / 1000), tmp_path / "lv_m.vtp")
    write_mesh(ph.rv.replace(V=ph.rv.V / 1000), tmp_path / "rv_m.vtp")
    with warnings.catch_warnings():  # the reader warns (printed by the CLI), then we stop
        warnings.simplefilter("always", CardiacUnfoldWarning)
        rc, _, err = _run(
            capsys,
            "lv",
            tmp_path / "lv_m.vtp",
            "--rv",
            tmp_path / "rv_m.vtp",
            "-o",
            tmp_path / "o.vtp",
        )
    lines = err.strip().splitlines()
    assert rc == 2 and lines[-1].startswith("error:") and "--units m" in lines[-1]
    assert all(ln.startswith("warning:") for ln in lines[:-1])
    rc, _, err = _run(
        capsys,
        "lv",
        tmp_path / "lv_m.vtp",
        "--rv",
        tmp_path / "rv_m.vtp",
        "-o",
        tmp_path / "o.vtp",
        "--units",
        "m",
    )
    assert rc == 0, err


def test_rv_far_away_is_a_user_error(ph, tmp_path, capsys):
    write_mesh(ph.lv, tmp_path / "lv.vtp")
    write_mesh(ph.rv.replace(V=ph.rv.V + [0, 0, 300.0]), tmp_path / "rv.vtp")
    rc, _, err = _run(
        capsys, "lv", tmp_path / "lv.vtp", "--rv", tmp_path / "rv.vtp", "-o", tmp_path / "o.vtp"
    )
    assert rc == 2 and "does not touch the LV" in err


def test_missing_output_folder(files, capsys):
    rc, _, err = _run(
        capsys, "lv", files / "lv.vtp", "--rv", files / "rv.ply", "-o", files / "nowhere" / "o.vtp"
    )
    assert rc == 2 and "does not exist" in err


def test_real_labelled_mean_shape(tmp_path, capsys):
    heart = data_path("cobiveco_biv/examples/geo1/heart.vtp")
    rc, text, err = _run(
        capsys,
        "lv",
        heart,
        "--labels",
        "class",
        "-o",
        tmp_path / "lv.vtp",
        "--segments",
        "17",
        "--json",
        tmp_path / "lv.json",
    )
    assert rc == 0, err
    d = json.loads((tmp_path / "lv.json").read_text())
    assert d["input"]["lv_label"] == 3 and d["input"]["rv_label"] == 4
    assert 80 < d["mm_per_unit"] < 110
