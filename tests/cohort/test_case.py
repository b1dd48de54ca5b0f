"""One case: exactly the single-case command's code, atomic case folders, resuming, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.cohort import case as case_mod
from cardiac_unfold.cohort.case import run_case
from cardiac_unfold.cohort.manifest import Case
from cardiac_unfold.mesh import read_mesh, write_mesh


@pytest.fixture(scope="module")
def la_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("la")
    ph = phantoms.la(edge_mm=3.0, seed=2)
    write_mesh(ph.mesh.with_point_data(scar=(ph.mesh.V[:, 1] > 10).astype(np.uint8)), d / "la.vtp")
    return d / "la.vtp"


@pytest.fixture
def out(tmp_path):
    d = tmp_path / "out"
    d.mkdir()
    return d


def _la(la_file, options="--layout standard", cid="c1"):
    return Case(cid, "la", str(la_file), options)


def test_a_case_is_the_la_command(la_file, out, tmp_path, capsys):
    r = run_case(_la(la_file), out)
    assert r.status == "ok" and r.error == "" and r.n_flipped == 0
    direct = tmp_path / "direct.vtp"
    assert main(["la", str(la_file), "-o", str(direct), "--layout", "standard",
                 "--json", str(tmp_path / "direct.json")]) == 0
    capsys.readouterr()
    a, b = read_mesh(out / "c1" / "unfold.vtp"), read_mesh(direct)
    # the same code on the same input: bit-identical maps and arrays
    assert np.array_equal(a.point_data["uv"], b.point_data["uv"])
    assert np.array_equal(a.point_data["scar"], b.point_data["scar"])
    assert np.array_equal(a.F, b.F) and r.n_vertices == b.n_vertices and r.n_faces == b.n_faces
    side = json.loads((out / "c1" / "unfold.json").read_text())
    assert side["n_flipped"] == json.loads((tmp_path / "direct.json").read_text())["n_flipped"]
    rec = json.loads((out / "c1" / "case.json").read_text())
    assert rec["fingerprint"]["options"] == ["--layout", "standard"]
    assert "wrote" in (out / "c1" / "log.txt").read_text()  # what the command printed
    # distortion of the written map: σ1/σ2 ≥ 1 by definition, |log2 area ratio| ≥ 0
    assert r.conformal_mean >= 1.0 and r.conformal_p95 >= r.conformal_mean * 0.5
    assert r.area_mean_abs_log2 >= 0.0
    assert sorted(p.name for p in out.iterdir()) == ["c1"]  # nothing else left behind


def test_resume_skips_and_force_or_new_options_redo(la_file, out):
    first = run_case(_la(la_file), out)
    again = run_case(_la(la_file), out)
    assert again.status == "skipped"
    # a skipped case reports the numbers of the run that made it
    assert (again.n_vertices, again.n_flipped, again.seconds) == (
        first.n_vertices, first.n_flipped, first.seconds)
    assert run_case(_la(la_file), out, force=True).status == "ok"
    assert run_case(_la(la_file, "--layout standard --boundary disc"), out).status == "ok"
    assert json.loads((out / "c1" / "unfold.json").read_text())["boundary"] == "disc"


def test_a_changed_input_file_is_redone(la_file, out, tmp_path):
    f = tmp_path / "copy.vtp"
    f.write_bytes(la_file.read_bytes())
    c = _la(f)
    assert run_case(c, out).status == "ok"
    m = read_mesh(f)
    write_mesh(m.with_point_data(scar=np.zeros(m.n_vertices, np.uint8)), f)
    assert run_case(c, out).status == "ok"
    assert not read_mesh(out / "c1" / "unfold.vtp").point_data["scar"].any()


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ("--layout standard --bogus", "options: unrecognized arguments: --bogus"),
        ("--lambda 2", "lambda"),
        ("--layout standard -o x.vtp", "options set -o/--output"),
        ("--json x.json", "options set --json"),
        ("--png sub/map.png", "give a bare file name"),
        ("--layout 'standard", "No closing quotation"),
        ("--help", "options:"),
    ],
)
def test_bad_options_fail_the_case_only(la_file, out, options, match):
    r = run_case(_la(la_file, options), out)
    assert r.status == "failed" and match in r.error, r.error
    assert "\n" not in r.error
    assert list(out.iterdir()) == []


def test_the_error_is_the_commands_own_line(la_file, out, tmp_path, capsys):
    r = run_case(_la(la_file, "--lambda 2"), out)
    assert main(["la", str(la_file), "-o", str(tmp_path / "x.vtp"), "--lambda", "2"]) == 2
    assert capsys.readouterr().err.strip() == f"error: {r.error}"


def test_extra_outputs_go_into_the_case_folder(la_file, out):
    r = run_case(_la(la_file, "--layout standard --png map.png --flat flat.vtp"), out)
    assert r.status == "ok"
    assert (out / "c1" / "map.png").stat().st_size > 0 and (out / "c1" / "flat.vtp").is_file()


def test_missing_input_and_misplaced_rv(la_file, out, tmp_path):
    r = run_case(Case("c2", "la", str(tmp_path / "none.vtp")), out)
    assert r.status == "failed" and "does not exist" in r.error
    r = run_case(Case("c3", "la", str(la_file), rv=str(la_file)), out)
    assert r.status == "failed" and "rv column is for lv cases" in r.error


def test_a_failing_case_leaves_no_half_case(la_file, out, monkeypatch):
    ok = run_case(_la(la_file), out)
    before = (out / "c1" / "case.json").read_text()

    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(case_mod, "_measure", boom)  # fails after the command wrote its outputs
    r = run_case(_la(la_file), out, force=True)
    assert r.status == "failed" and r.error == "internal error (RuntimeError: boom)"
    # the earlier, complete case is kept as it was; no partial folder is left
    assert (out / "c1" / "case.json").read_text() == before and ok.status == "ok"
    assert sorted(p.name for p in out.iterdir()) == ["c1"]
    r = run_case(_la(la_file, cid="c9"), out)
    assert r.status == "failed" and not (out / "c9").exists()


def test_a_folder_without_its_record_is_not_done(la_file, out):
    run_case(_la(la_file), out)
    (out / "c1" / "case.json").unlink()  # as if the run had died before finishing it
    assert run_case(_la(la_file), out).status == "ok"


def test_an_lv_case_is_the_lv_command(out, tmp_path, capsys):
    ph = phantoms.lv_rv(n_vertices=1500, seed=3)
    write_mesh(ph.lv, tmp_path / "lv.vtp")
    write_mesh(ph.rv, tmp_path / "rv.vtp")
    c = Case("h1", "lv", str(tmp_path / "lv.vtp"), "--segments 17", rv=str(tmp_path / "rv.vtp"))
    r = run_case(c, out)
    assert r.status == "ok", r.error
    assert main(["lv", c.input, "--rv", c.rv, "--segments", "17", "-o", str(tmp_path / "d.vtp")]) == 0
    capsys.readouterr()
    a, b = read_mesh(out / "h1" / "unfold.vtp"), read_mesh(tmp_path / "d.vtp")
    assert np.array_equal(a.point_data["bullseye"], b.point_data["bullseye"])
    assert np.array_equal(a.point_data["aha_segment"], b.point_data["aha_segment"])
    assert r.n_flipped == json.loads((out / "h1" / "unfold.json").read_text())["n_flipped"]
    r = run_case(Case("h2", "lv", c.input, f"--rv {c.rv}", rv=c.rv), out)
    assert r.status == "failed" and "options set --rv" in r.error


def test_an_image_is_projected_first_as_project_image_does(out, tmp_path, capsys):
    pytest.importorskip("SimpleITK")
    from cardiac_unfold.mapping.deimage import write_image

    ph = phantoms.la(edge_mm=3.0, seed=4)
    de = phantoms.de_mri_la(ph, spacing_mm=(1.5, 1.5, 1.5), seed=4)
    write_mesh(ph.mesh, tmp_path / "la.vtp")
    write_image(de.image, tmp_path / "de.nii.gz")
    c = Case("d1", "la", str(tmp_path / "la.vtp"), "--layout standard",
             image=str(tmp_path / "de.nii.gz"))
    r = run_case(c, out)
    assert r.status == "ok", r.error
    # the same two commands by hand
    assert main(["project-image", c.input, c.image, "-o", str(tmp_path / "p.vtp")]) == 0
    assert main(["la", str(tmp_path / "p.vtp"), "-o", str(tmp_path / "u.vtp"), "--layout",
                 "standard"]) == 0
    capsys.readouterr()
    a, b = read_mesh(out / "d1" / "unfold.vtp"), read_mesh(tmp_path / "u.vtp")
    for name in ("uv", "de_sd", "de_scar"):
        assert np.array_equal(a.point_data[name], b.point_data[name]), name
    assert a.point_data["de_scar"].any()
    assert (out / "d1" / "projected.vtp").is_file()
