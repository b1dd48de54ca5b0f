"""The manifest: header, ids, pipelines, paths relative to the manifest's folder."""

from __future__ import annotations

import pytest

from cardiac_unfold.cohort.manifest import Case, read_manifest, write_manifest
from cardiac_unfold.errors import InputFileError, OptionError


def _write(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text)
    return p


def test_columns_and_relative_paths(tmp_path):
    p = _write(
        tmp_path,
        "options,id,input,pipeline,rv,extra\n"
        '"--layout template --start=1,2,3",a1,meshes/a.vtp,LA,,x\n'
        "\n"
        "b-2,lv,/abs/lv.vtp,lv,rv.ply,y\n",
    )
    a, b = read_manifest(p)
    assert (a.id, a.pipeline, a.options, a.rv, a.image) == (
        "a1", "la", "--layout template --start=1,2,3", None, None)
    assert a.input == str((tmp_path / "meshes" / "a.vtp").resolve()) and a.line == 2
    assert b.input == "/abs/lv.vtp" and b.rv == str((tmp_path / "rv.ply").resolve()) and b.line == 4


def test_round_trip(tmp_path):
    cases = [Case("c1", "la", str(tmp_path / "c1.vtp"), "--layout standard"),
             Case("c2", "lv", str(tmp_path / "c2.vtp"), rv=str(tmp_path / "rv.vtp"))]
    assert read_manifest(write_manifest(tmp_path / "m.csv", cases)) == [
        Case(c.id, c.pipeline, c.input, c.options, c.rv, c.image, line=k)
        for k, c in enumerate(cases, start=2)
    ]


@pytest.mark.parametrize(
    ("text", "exc", "match"),
    [
        ("id,input\nc1,a.vtp\n", InputFileError, "no column pipeline"),
        ("", InputFileError, "is empty"),
        ("id,pipeline,input\n", InputFileError, "lists no cases"),
        ("id,pipeline,input\nc1,la,a.vtp\nc1,la,b.vtp\n", OptionError, "repeats line 2"),
        ("id,pipeline,input\n../up,la,a.vtp\n", OptionError, "not a folder name"),
        ("id,pipeline,input\n,la,a.vtp\n", OptionError, "not a folder name"),
        ("id,pipeline,input\nc1,ra,a.vtp\n", OptionError, "pipeline 'ra'; expected one of la, lv"),
        ("id,pipeline,input\nc1,la,\n", OptionError, "input column is empty"),
    ],
)
def test_malformed_manifests_are_errors(tmp_path, text, exc, match):
    with pytest.raises(exc, match=match):
        read_manifest(_write(tmp_path, text))


def test_missing_manifest(tmp_path):
    with pytest.raises(InputFileError, match="does not exist"):
        read_manifest(tmp_path / "nope.csv")
