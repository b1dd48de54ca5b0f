"""Group maps: exact on linear fields, mirrored endo maps, holes; the synthetic cohort's scar
frequency map reproduces the patch frequencies that were put in."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tests.helpers import one_error_line

from cardiac_unfold.cli import main
from cardiac_unfold.cohort.group import group_maps
from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import Mesh, write_mesh


def _grid_mesh(n=21, hole=False):
    """Triangulated unit square (n × n vertices), optionally without the triangles around the
    centre (a hole of half-width 0.15)."""
    t = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, t)
    P = np.c_[X.ravel(), Y.ravel()]
    k = np.arange(n * n).reshape(n, n)
    a, b, c, d = k[:-1, :-1].ravel(), k[:-1, 1:].ravel(), k[1:, :-1].ravel(), k[1:, 1:].ravel()
    F = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    if hole:
        F = F[np.abs(P[F].mean(axis=1) - 0.5).max(axis=1) > 0.15]
    return P, F


def _fake_case(out, cid, values, *, pipeline="la", side_mm=50.0, view="epi", hole=False,
               layout=True, mirror=False):
    """A finished case folder as the batch writes it, around a flat map with a known array."""
    P, F = _grid_mesh(hole=hole)
    d = out / cid
    d.mkdir(parents=True)
    vals = values(P[:, 0], P[:, 1])
    if pipeline == "la":
        uv = P * side_mm
        if mirror:  # the endo view: the same surface drawn mirrored, u -> 1 - u
            uv[:, 0] = side_mm - uv[:, 0]
        pd = {"uv": uv, "f": vals}
        side = {"n_flipped": 0, "view": view, "domain": {"shape": "square", "side_mm": side_mm}}
        if layout:
            side["layout"] = {"quadrants_ok": True}
    else:
        pd = {"bullseye": 2.0 * P - 1.0, "f": vals}
        side = {"n_flipped": 0}
    write_mesh(Mesh(np.c_[P * side_mm, np.zeros(len(P))], F, point_data=pd), d / "unfold.vtp")
    (d / "unfold.json").write_text(json.dumps(side))
    (d / "case.json").write_text(json.dumps({"id": cid, "pipeline": pipeline, "status": "ok"}))


def test_linear_fields_are_reproduced(tmp_path):
    # barycentric interpolation reproduces a linear field exactly: two cases f and f + 1 give
    # mean f + 1/2 and sample SD 1/√2 at every pixel (rounding only)
    f = lambda u, v: 2.0 * u + 3.0 * v  # noqa: E731
    _fake_case(tmp_path, "a", f, side_mm=40.0)
    _fake_case(tmp_path, "b", lambda u, v: f(u, v) + 1.0, side_mm=65.0)
    gm = group_maps(tmp_path, "f", grid=50, threshold=2.5)
    X, Y = np.meshgrid(gm.x, gm.y)
    np.testing.assert_allclose(gm.mean, f(X, Y) + 0.5, atol=1e-12)
    np.testing.assert_allclose(gm.sd, np.sqrt(0.5), atol=1e-12)
    assert (gm.n == 2).all() and gm.frame == "standard" and gm.case_ids == ("a", "b")
    # frequency: 0, 1/2 or 1 of the two cases above 2.5
    expect = ((f(X, Y) > 2.5).astype(float) + (f(X, Y) + 1 > 2.5)) / 2
    np.testing.assert_array_equal(gm.frequency, expect)
    below = group_maps(tmp_path, "f", grid=50, threshold=2.5, below=True)
    np.testing.assert_array_equal(below.frequency, 1 - expect)  # no value is exactly 2.5 here


def test_endo_maps_are_mirrored_back(tmp_path):
    f = lambda u, v: np.sin(3 * u) + v**2  # noqa: E731
    _fake_case(tmp_path, "epi", f)
    _fake_case(tmp_path, "endo", f, view="endo", mirror=True)
    gm = group_maps(tmp_path, "f", grid=40)
    # the same surface and values: identical once un-mirrored (SD 0), up to interpolation error
    # of a non-linear field on the same triangles: none, the triangles coincide
    np.testing.assert_allclose(gm.sd, 0.0, atol=1e-12)


def test_holes_and_min_cases(tmp_path):
    one = lambda u, v: np.ones_like(u)  # noqa: E731
    _fake_case(tmp_path, "a", one, hole=True)
    _fake_case(tmp_path, "b", one, hole=True)
    _fake_case(tmp_path, "c", one)
    gm = group_maps(tmp_path, "f", grid=40)  # min_cases: ceil(3 / 2) = 2
    centre = gm.sample("n", [[0.5, 0.5]])[0]
    assert centre == 1 and np.isnan(gm.sample("mean", [[0.5, 0.5]])[0])
    assert gm.sample("n", [[0.1, 0.1]])[0] == 3 and gm.sample("mean", [[0.1, 0.1]])[0] == 1.0
    assert group_maps(tmp_path, "f", grid=40, min_cases=1).sample("mean", [[0.5, 0.5]])[0] == 1.0


def test_lv_cases_on_the_bullseye(tmp_path):
    _fake_case(tmp_path, "h1", lambda u, v: u, pipeline="lv")
    gm = group_maps(tmp_path, "f", grid=40, min_cases=1)
    assert gm.frame == "bullseye" and gm.domain == "disc"
    assert gm.x[0] == pytest.approx(-1 + 1 / 40) and gm.sample("n", [[0.0, 0.0]])[0] == 1
    # bullseye = 2 P - 1 and f = u = (x + 1) / 2
    X, Y = np.meshgrid(gm.x, gm.y)
    np.testing.assert_allclose(gm.mean, (X + 1) / 2, atol=1e-12)


def test_group_errors(tmp_path):
    with pytest.raises(InputFileError, match="holds no finished case"):
        group_maps(tmp_path, "f")
    _fake_case(tmp_path, "a", lambda u, v: u)
    with pytest.raises(OptionError, match=r"case a has no such point array \(it has f, uv\)"):
        group_maps(tmp_path, "scar")
    with pytest.raises(OptionError, match="--grid 3"):
        group_maps(tmp_path, "f", grid=3)
    _fake_case(tmp_path, "b", lambda u, v: u, layout=False)
    with pytest.raises(OptionError, match="case b was unfolded without --layout"):
        group_maps(tmp_path, "f")
    _fake_case(tmp_path, "h", lambda u, v: u, pipeline="lv")
    with pytest.raises(OptionError, match="holds la and lv cases; choose one with --pipeline"):
        group_maps(tmp_path, "f")
    assert group_maps(tmp_path, "f", pipeline="lv").case_ids == ("h",)
    with pytest.raises(InputFileError, match="not a folder"):
        group_maps(tmp_path / "none", "f")


# ------------------------------------------------------------------------------------------
# the synthetic cohort (tests/cohort/conftest.py)
def test_scar_frequency_map_reproduces_the_patches(cohort, local_run):
    _, out = local_run
    gm = group_maps(out, "scar")
    n = gm.n_cases
    assert n == len(cohort.cases) - len(cohort.broken) == 7
    centre, spread = cohort.patch_positions(out)
    # the patch centres land in the same place of every map: spread ≤ 0.03 of the side (2 mm),
    # far less than the patches' radii on the map (≥ 6 mm / ~65 mm ≈ 0.09): the pixel at the mean
    # centre lies inside the patch of every case that has it, and in no other patch (the centres
    # are ≥ 16 mm apart, more than any two radii)
    assert spread.max() < 0.03
    realised = cohort.frequency()
    got = gm.sample("frequency", centre)
    # so the map gives the realised frequency exactly (k of 7 cases)
    np.testing.assert_array_equal(got, realised)
    np.testing.assert_array_equal(gm.sample("n", centre), n)
    # and a disc of radius 0.02 around each centre too
    for (cu, cv), f in zip(centre, realised):
        X, Y = np.meshgrid(gm.x, gm.y)
        disc = np.hypot(X - cu, Y - cv) < 0.02
        assert (gm.frequency[disc] == f).all()
    # the realised frequency is Binomial(n, p) / n: within 3 SD, sqrt(p (1 - p) / n), of the
    # probability put in (a 0.3 % miss rate per patch for a random seed; seed 17 is fixed)
    p = np.array([q.probability for q in cohort.patches])
    assert (np.abs(realised - p) <= 3 * np.sqrt(p * (1 - p) / n)).all(), (realised, p)
    # away from every patch (the rim's corners) no case has scar
    np.testing.assert_array_equal(gm.sample("frequency", [[0.05, 0.05], [0.95, 0.95]]), 0.0)


def test_group_command(local_run, tmp_path, capsys):
    _, out = local_run
    g = tmp_path / "maps"
    assert main(["group", str(out), "--array", "scar", "-o", str(g), "--grid", "80"]) == 0
    text = capsys.readouterr().out
    assert "group maps of scar over 7 la cases (standard frame, 80 x 80 grid)" in text
    z = np.load(g / "scar_group.npz")
    assert z["frequency"].shape == (80, 80) and z["case_ids"].size == 7
    assert set(z.files) == {"x", "y", "mean", "sd", "frequency", "n", "case_ids"}
    d = json.loads((g / "scar_group.json").read_text())
    assert d["n_cases"] == 7 and d["threshold"] == 0.5 and "frequency" in d["definitions"]
    assert (g / "scar_group.png").stat().st_size > 20_000
    assert main(["group", str(out), "--array", "nope", "-o", str(g)]) == 2
    assert "no such point array" in one_error_line(capsys)
