"""`cardiac-unfold metrics` and `cardiac-unfold validate-shapes`: outputs and error contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import write_mesh


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: ")
    return err[0]


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("metrics")
    ph = phantoms.la(edge_mm=2.5)
    write_mesh(ph.mesh, d / "la.vtp")
    assert main(["la", str(d / "la.vtp"), "-o", str(d / "la_unfold.vtp")]) == 0
    (d / "ostia.json").write_text(json.dumps({k: o.center.tolist() for k, o in ph.ostia.items()}))
    rows = "\n".join(
        f"{x},{y},{z},{g}"
        for (x, y, z), g in zip([o.center for o in ph.ostia.values()], ["a", "a", "b", "b", "b"])
    )
    (d / "lm.csv").write_text("x,y,z,group\n" + rows + "\n")
    return d


def test_metrics_writes_json_figures_html_and_mesh(case, capsys):
    out = case / "report"
    code = main(
        [
            "metrics",
            str(case / "la_unfold.vtp"),
            "-o",
            str(out),
            "--ostia",
            str(case / "ostia.json"),
            "--landmarks",
            str(case / "lm.csv"),
            "--ring-mm",
            "4",
            "--ring-points",
            "12",
            "--region-landmarks",
            "5",
            "--title",
            "phantom",
            "--tradeoff",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "antrum share (map / 3D, 5/10/15 mm)" in text and "(monotone)" in text
    assert "holes named by sidecar" in text and "paper 1.032 ± 0.034" in text
    d = json.loads((out / "metrics.json").read_text())
    assert d["lesion_rings"]["ring_mm"] == 4.0
    assert set(d["landmarks"]["groups"]) == {"a", "b"}
    assert d["distortion"]["n_flipped"] == 0
    assert set(d["antrum_share"]["veins"]) == {"LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    assert d["antrum_share"]["veins"]["LSPV"]["10mm"]["ratio"] > 0
    assert d["tradeoff"]["lambda"] == [1.0, 0.75, 0.5, 0.25, 0.0] and d["tradeoff"]["monotone"]
    for png in (
        "distortion_map",
        "area_map",
        "regions",
        "scatter_distances",
        "scatter_areas",
        "lesion_rings",
        "textures",
        "landmarks_a",
    ):
        p = out / f"{png}.png"
        assert p.stat().st_size > 20_000, png
    page = (out / "index.html").read_text()
    assert "distortion_map.png" in page and "Lesion rings" in page and "0.964" in page
    assert "Antrum share" in page and "trade-off" in page
    assert (out / "unfold_metrics.vtp").stat().st_size > 0


def test_metrics_default_folder_and_no_names(tmp_path, capsys):
    write_mesh(phantoms.hemisphere(n_vertices=400), tmp_path / "hemi.vtp")
    assert main(["la", str(tmp_path / "hemi.vtp"), "-o", str(tmp_path / "hemi_unfold.vtp")]) == 0
    assert main(["metrics", str(tmp_path / "hemi_unfold.vtp"), "--no-figures"]) == 0
    out = tmp_path / "hemi_unfold_metrics"
    assert (out / "metrics.json").exists() and not (out / "textures.png").exists()
    assert "regions and lesion rings skipped" in capsys.readouterr().out


def test_input_without_uv(case, capsys):
    assert main(["metrics", str(case / "la.vtp"), "-o", str(case / "x")]) == 2
    assert "run 'cardiac-unfold la MESH -o UNFOLD.vtp' first" in _one_error_line(capsys)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--ring-mm", "0"], "--ring-mm 0 must be a positive"),
        (["--left-dir=1,0,0"], "go together"),
        (["--left-dir=1,0", "--superior-dir=0,0,1"], "is not X,Y,Z"),
        (["--ostia", "missing.json"], "does not exist"),
        (["--landmarks", "missing.csv"], "does not exist"),
        (["--ring-points", "2"], "--ring-points 2 is out of range"),
        (["-o", "/nonexistent/dir/out"], "does not exist"),
    ],
)
def test_bad_options(case, capsys, extra, match):
    args = ["metrics", str(case / "la_unfold.vtp"), "--no-figures", *extra]
    if "-o" not in extra:
        args += ["-o", str(case / "bad")]
    assert main(args) == 2
    assert match in _one_error_line(capsys)


def test_far_sidecar_is_a_user_error(case, capsys):
    bad = case / "far.json"
    bad.write_text(json.dumps({"LSPV": [500.0, 0.0, 0.0]}))
    assert (
        main(
            [
                "metrics",
                str(case / "la_unfold.vtp"),
                "--ostia",
                str(bad),
                "--no-figures",
                "-o",
                str(case / "far"),
            ]
        )
        == 2
    )
    assert "from the nearest free hole" in _one_error_line(capsys)


def test_validate_shapes(tmp_path, capsys):
    out = tmp_path / "shapes"
    assert main(["validate-shapes", "-o", str(out), "--n-vertices", "700"]) == 0
    text = capsys.readouterr().out
    assert "trend increasing: True" in text
    d = json.loads((out / "shapes.json").read_text())
    assert d["trend"]["increasing"] and d["trend"]["corners_most_stretched"]
    assert [s["name"] for s in d["shapes"]] == ["hemisphere", "paraboloid", "truncated_ellipsoid"]
    assert (out / "shapes.png").stat().st_size > 100_000
    assert "| hemisphere |" in (out / "shapes.md").read_text()
    assert np.isfinite(d["shapes"][0]["distortion"]["edge_ratio"]["mean"])
    assert main(["validate-shapes", "-o", str(tmp_path / "s2"), "--period-mm", "-1"]) == 2
    assert "--period-mm -1 must be a positive" in _one_error_line(capsys)
