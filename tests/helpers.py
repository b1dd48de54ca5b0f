"""Assertions shared by the CLI tests (importable: pytest puts ``tests/`` on the path)."""

from __future__ import annotations


def one_error_line(capsys) -> str:
    """The CLI contract for user errors: exactly one stderr line, starting ``error: ``."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: "), err
    return err[0]
