"""Batches: a broken case is reported and the rest finish; local processes and Dask agree; a
second run skips everything; the command line."""

from __future__ import annotations

import csv
import sys

import pytest
from tests.helpers import one_error_line

from cardiac_unfold.cli import main
from cardiac_unfold.cohort import read_manifest, run_batch
from cardiac_unfold.cohort.batch import COLUMNS, EXTRA_COLUMNS, default_jobs, read_summary


def _rows(path):
    return read_summary(path)


def _comparable(rows):
    """Everything but the timings and the status (ok the first time, skipped later)."""
    return [{k: v for k, v in r.items() if k not in ("seconds", "cpu_seconds", "status")}
            for r in rows]


def test_a_broken_case_is_reported_and_the_rest_finish(cohort, local_run):
    res, out = local_run
    assert res.where == "processes" and res.workers == 2
    rows = _rows(out / "summary.csv")
    with open(out / "summary.csv", newline="") as fh:
        assert tuple(next(csv.reader(fh))) == COLUMNS + EXTRA_COLUMNS  # published columns first
    assert [r["id"] for r in rows] == [c.id for c in cohort.cases]  # manifest order
    status = {r["id"]: r["status"] for r in rows}
    assert status.pop("case_003") == "failed"
    assert set(status.values()) == {"ok"}
    bad = next(r for r in rows if r["id"] == "case_003")
    assert "case_003.vtp" in bad["error"] and "could not read" in bad["error"]
    for r in rows:
        if r["status"] == "ok":
            assert int(r["n_vertices"]) > 400 and int(r["n_flipped"]) == 0 and float(r["seconds"]) > 0
            assert (out / r["id"] / "unfold.vtp").is_file() and (out / r["id"] / "unfold.json").is_file()
    assert not (out / "case_003").exists()
    assert not list(out.glob(".*"))  # no partial case left


def test_a_second_run_skips_all_and_force_redoes(cohort, local_run):
    res, out = local_run
    cases = read_manifest(cohort.manifest)
    before = _rows(out / "summary.csv")
    again = run_batch(cases, out, jobs=1)
    status = [r.status for r in again.results]
    # every finished case is skipped; the broken one is tried again (and fails again)
    assert status == ["failed" if c.id in cohort.broken else "skipped" for c in cases]
    after = _rows(out / "summary.csv")
    assert _comparable(after) == _comparable(before)  # the same numbers, from the records
    # ... including the times of the run that made each case
    for k in ("seconds", "cpu_seconds"):
        assert [r[k] for r in after if r["status"] == "skipped"] == [
            r[k] for r in before if r["status"] == "ok"]
    forced = run_batch(cases[:2], out, jobs=1, force=True)
    assert [r.status for r in forced.results] == ["ok", "ok"]
    assert len(_rows(out / "summary.csv")) == 2  # the summary of this batch


def test_dask_gives_the_same_summary(cohort, local_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, out = local_run
    # the first two rows may have been redone by --force above: compare everything the run
    # computes (counts, flips, distortion, errors), not timings
    local = _comparable(_rows(out / "summary.csv"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        res = run_batch(read_manifest(cohort.manifest), tmp_path / "dask",
                        scheduler=cluster.scheduler_address)
    assert res.workers == 2 and res.where == cluster.scheduler_address
    dask_rows = _comparable(_rows(tmp_path / "dask" / "summary.csv"))
    by_id = {r["id"]: r for r in dask_rows}
    for r in local:
        assert by_id[r["id"]] == r


def test_scheduler_without_dask_names_the_extra(cohort, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    rc = main(["batch", str(cohort.manifest), "-o", str(tmp_path / "o"), "--scheduler",
               "tcp://127.0.0.1:1"])
    assert rc == 2
    assert "pip install 'cardiac-unfold[cohort]'" in one_error_line(capsys)


def test_unreachable_scheduler_is_an_error(cohort, tmp_path, capsys):
    pytest.importorskip("distributed")
    rc = main(["batch", str(cohort.manifest), "-o", str(tmp_path / "o"), "--scheduler",
               "localhost:8786"])
    assert rc == 2 and "expected an address such as tcp://" in one_error_line(capsys)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--jobs", "0"], "--jobs 0: expected 1 or more"),
        (["--jobs", "2", "--scheduler", "tcp://h:1"], "exclude each other"),
    ],
)
def test_bad_batch_options(cohort, tmp_path, capsys, extra, match):
    assert main(["batch", str(cohort.manifest), "-o", str(tmp_path / "o"), *extra]) == 2
    assert match in one_error_line(capsys)


def test_the_command_line(cohort, local_run, tmp_path, capsys):
    # a manifest of one finished case and the broken one: exit 0, one line per case, a summary
    src = read_manifest(cohort.manifest)
    m = tmp_path / "m.csv"
    m.write_text("id,pipeline,input,options\n"
                 + "".join(f"{c.id},la,{c.input},{c.options}\n" for c in (src[0], src[3])))
    rc = main(["batch", str(m), "-o", str(tmp_path / "o"), "--jobs", "1"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "case_000: ok (" in out and "case_003: failed: " in out
    assert "batch of 2 cases: 1 ok, 1 failed, 0 skipped" in out
    assert (tmp_path / "o" / "summary.csv").is_file()
    missing = main(["batch", str(tmp_path / "none.csv"), "-o", str(tmp_path / "o")])
    assert missing == 2 and "does not exist" in one_error_line(capsys)


def test_default_jobs():
    assert default_jobs(1) == 1 and 1 <= default_jobs(1000) <= 1000


def test_an_interrupted_case_never_counts_as_done(cohort, tmp_path):
    c = read_manifest(cohort.manifest)[0]
    out = tmp_path / "o"
    out.mkdir()
    half = out / f".{c.id}.x1y2.partial"  # what a killed worker leaves: outputs, no rename
    half.mkdir()
    (half / "unfold.vtp").write_text("half")
    res = run_batch([c], out, jobs=1)
    assert res.results[0].status == "ok"
    assert sorted(p.name for p in out.iterdir()) == [c.id, "summary.csv"]


def test_progress_bar_on_request(cohort, local_run, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "1")  # as on a terminal
    _, out = local_run
    m = tmp_path / "m.csv"
    c = read_manifest(cohort.manifest)[1]
    m.write_text(f"id,pipeline,input,options\n{c.id},la,{c.input},{c.options}\n")
    assert main(["batch", str(m), "-o", str(out)]) == 0  # done before: skipped
    cap = capsys.readouterr()
    assert f"{c.id}: skipped" in cap.out
    assert "1/1" in cap.err and "skipped=1" in cap.err
