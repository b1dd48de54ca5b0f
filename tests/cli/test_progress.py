"""Stage lines on stderr: shown on a terminal (or when forced), never where stderr is captured."""

from __future__ import annotations

import time

import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.cli import _common
from cardiac_unfold.cli._common import stage
from cardiac_unfold.mesh import write_mesh


def test_captured_stderr_gets_nothing(capsys, monkeypatch):
    monkeypatch.delenv("CARDIAC_UNFOLD_PROGRESS", raising=False)
    with stage("slow step"):
        time.sleep(0.6)
    assert capsys.readouterr().err == ""  # pytest's capture is not a terminal


def test_forced_progress_shows_a_live_line_then_the_time(capsys, monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "1")
    monkeypatch.setattr(stage, "DELAY_S", 0.05)
    monkeypatch.setattr(stage, "TICK_S", 0.02)
    with stage("slow step"):
        time.sleep(0.2)
    err = capsys.readouterr().err
    assert "\rslow step … " in err  # the live line
    last = err.rsplit("\r", 1)[-1]
    assert last.startswith("slow step: 0.") and last.endswith(" s\033[K\n")


def test_a_failing_step_clears_its_line(capsys, monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "1")
    monkeypatch.setattr(stage, "DELAY_S", 0.01)
    monkeypatch.setattr(stage, "TICK_S", 0.01)
    with pytest.raises(ZeroDivisionError), stage("doomed"):
        time.sleep(0.1)
        1 / 0  # noqa: B018
    assert capsys.readouterr().err.endswith("\r\033[K")  # nothing left before the error line


def test_off_switch_wins_over_a_terminal(monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "0")
    assert not _common._progress_enabled()


def test_la_command_reports_its_stages(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "1")
    monkeypatch.setattr(stage, "DELAY_S", 0.0)
    src = write_mesh(phantoms.la(closed=False, edge_mm=3.0, seed=0).mesh, tmp_path / "la.vtp")
    assert cli.main(["la", str(src), "-o", str(tmp_path / "out.vtp")]) == 0
    err = capsys.readouterr().err
    for label in ("reading la.vtp:", "unfolding ", "writing out.vtp:"):
        assert label in err


def test_output_printed_during_a_step_clears_the_live_line_first(capsys, monkeypatch):
    monkeypatch.setenv("CARDIAC_UNFOLD_PROGRESS", "1")
    monkeypatch.setattr(stage, "DELAY_S", 0.01)
    monkeypatch.setattr(stage, "TICK_S", 0.01)
    with stage("reading a volume"):
        time.sleep(0.1)
        print("contoured it")
        time.sleep(0.05)
    out, err = capsys.readouterr()
    assert out == "contoured it\n"
    # the live line was cleared before the print and drawn again after it
    assert "\r\033[K" in err and err.rsplit("\r", 1)[-1].startswith("reading a volume: ")
