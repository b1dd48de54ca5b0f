"""`cardiac-unfold project-image` and `gaps`, and `la --color de_sd --png` (INTERFACE.md)."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.mapping.deimage import write_image
from cardiac_unfold.mesh import read_mesh, write_mesh
from cardiac_unfold.prepare.volume import LabelVolume
from helpers import one_error_line


@pytest.fixture(autouse=True)
def _only_ours(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("project_image", "gaps", "la"))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("de")
    ph = phantoms.la(edge_mm=2.0)
    m = ph.mesh.with_point_data(scar=np.zeros(ph.mesh.n_vertices, np.float32))
    de = phantoms.de_mri_la(ph, spacing_mm=(0.8, 0.8, 2.0))
    return {
        "mesh": write_mesh(m, d / "la.vtp"),
        "image": write_image(de.image, d / "de.nii.gz"),
        "mask": write_image(de.mask, d / "mask.nrrd"),
        "de": de,
        "ph": ph,
        "dir": d,
    }


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_project_image_contract(files, tmp_path, capsys):
    before = _sha(files["mesh"]), _sha(files["image"])
    out, js = tmp_path / "de.vtp", tmp_path / "de.json"
    code = cli.main(
        [
            "project-image",
            str(files["mesh"]),
            str(files["image"]),
            "-o",
            str(out),
            "--json",
            str(js),
            "--mask",
            str(files["mask"]),
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert (_sha(files["mesh"]), _sha(files["image"])) == before  # inputs never modified
    m = read_mesh(out)
    pd = m.point_data
    assert pd["de_intensity"].dtype == np.float32 and pd["de_scar"].dtype == np.uint8
    assert set(np.unique(pd["de_scar"])) <= {0, 1}
    assert np.array_equal(pd["scar"], np.zeros(m.n_vertices))  # the input's scar is untouched
    assert np.array_equal(pd["source_id"], read_mesh(files["mesh"]).point_data["source_id"])
    d = json.loads(js.read_text())
    for k in ("scar_area_mm2", "scar_percent", "blood_pool_mean", "blood_pool_sd"):
        assert isinstance(d[k], float)
    assert d["blood_pool_mean"] == pytest.approx(100.5, rel=0.01)
    truth = files["de"].enhanced_at(m.V)
    s = pd["de_scar"].astype(bool)
    assert 2 * (s & truth).sum() / (s.sum() + truth.sum()) >= 0.9
    assert "wrote" in capsys.readouterr().out


def test_unfold_gaps_and_figures(files, tmp_path, capsys):
    de_mesh = tmp_path / "de.vtp"
    assert (
        cli.main(
            [
                "project-image",
                str(files["mesh"]),
                str(files["image"]),
                "-o",
                str(de_mesh),
                "--views",
                str(tmp_path / "v.png"),
            ]
        )
        == 0
    )
    unf, png = tmp_path / "u.vtp", tmp_path / "u.png"
    assert (
        cli.main(
            [
                "la",
                str(de_mesh),
                "--layout",
                "standard",
                "-o",
                str(unf),
                "--color",
                "de_sd",
                "--png",
                str(png),
            ]
        )
        == 0
    )
    js = tmp_path / "g.json"
    assert (
        cli.main(
            [
                "gaps",
                str(unf),
                "--json",
                str(js),
                "--png",
                str(tmp_path / "g.png"),
                "--views",
                str(tmp_path / "g3.png"),
            ]
        )
        == 0
    )
    for p in ("v.png", "u.png", "g.png", "g3.png"):
        assert (tmp_path / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(js.read_text())
    assert d["scar_array"] == "de_scar"
    n = {r["name"]: r["n_gaps"] for r in d["rings"]}
    assert n == {"left": 2, "right": 1}  # phantoms.DE_GAPS
    assert "left ring" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--window", "3,1"], "expected A < B"),
        (["--window", "x"], "is not A,B"),
        (["--mask", "MISSING.nrrd"], "no such file"),
        (["--mask-label", "3"], "needs --mask"),
        (["--margin-mm", "60", "--mask", "MASK"], "smaller --margin-mm"),
        (["--scar-sd", "3", "--scar-iir", "1.3"], "not allowed with"),
        (["--prefix", "a-b"], "plain name"),
    ],
)
def test_option_errors(files, tmp_path, capsys, extra, match):
    extra = [
        str(files["mask"]) if x == "MASK" else str(tmp_path / x) if x.endswith(".nrrd") else x
        for x in extra
    ]
    try:
        code = cli.main(
            [
                "project-image",
                str(files["mesh"]),
                str(files["image"]),
                "-o",
                str(tmp_path / "o.vtp"),
                *extra,
            ]
        )
    except SystemExit as exc:  # argparse's own errors (same contract: one line, exit 2)
        code = exc.code
    assert code == 2
    assert match in one_error_line(capsys)
    assert not (tmp_path / "o.vtp").exists()


def test_wrong_space_image_is_one_error(files, tmp_path, capsys):
    img = files["de"].image
    far = LabelVolume(img.labels, img.spacing, img.origin + 300.0, img.direction)
    p = write_image(far, tmp_path / "far.mha")
    assert (
        cli.main(["project-image", str(files["mesh"]), str(p), "-o", str(tmp_path / "o.vtp")]) == 2
    )
    assert "does not overlap the mesh" in one_error_line(capsys)


def test_rerun_on_output_refuses_to_overwrite(files, tmp_path, capsys):
    out = tmp_path / "de.vtp"
    assert cli.main(["project-image", str(files["mesh"]), str(files["image"]), "-o", str(out)]) == 0
    capsys.readouterr()
    assert (
        cli.main(["project-image", str(out), str(files["image"]), "-o", str(tmp_path / "de2.vtp")])
        == 2
    )
    assert "never overwritten" in one_error_line(capsys)
    assert (
        cli.main(
            [
                "project-image",
                str(out),
                str(files["image"]),
                "-o",
                str(tmp_path / "de2.vtp"),
                "--prefix",
                "de2",
            ]
        )
        == 0
    )


def test_gaps_errors(files, tmp_path, capsys):
    assert cli.main(["gaps", str(files["mesh"]), "--json", str(tmp_path / "g.json")]) == 2
    assert "no point array 'uv'" in one_error_line(capsys)
    unf = tmp_path / "u.vtp"
    assert cli.main(["la", str(files["mesh"]), "-o", str(unf)]) == 0
    capsys.readouterr()
    assert cli.main(["gaps", str(unf)]) == 2
    assert "nothing to write" in one_error_line(capsys)
    assert cli.main(["gaps", str(unf), "--scar", "nope", "--json", str(tmp_path / "g.json")]) == 2
    assert "no scar array 'nope'" in one_error_line(capsys)
    assert cli.main(["gaps", str(unf), "--band-mm", "9,2", "--json", str(tmp_path / "g.json")]) == 2
    assert "0 <= R0 < R1" in one_error_line(capsys)
