"""Vein sleeves of an open LA trimmed at their ostia (prepare/sleeves.py) before the B-spline fit."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from cardiac_unfold import cli, phantoms
from cardiac_unfold.anatomy import LASC_LABELS
from cardiac_unfold.prepare.cut import prune_cut
from cardiac_unfold.prepare.sleeves import trim_sleeves
from cardiac_unfold.unfold.bspline import unfold_la_bspline
from helpers import one_error_line

PVS = ("LSPV", "LIPV", "RSPV", "RIPV")


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def sleeved_la(sleeve_mm: float, edge_mm: float = 1.5):
    """The closed LA phantom with veins (sleeve_mm + 4) mm long, opened at the MV plane, the
    appendage at its label border (its ostium) and each vein sleeve_mm beyond its ostium plane
    (the vein's end cap cut off): an open LA with known sleeve lengths and known ostia."""
    ph = phantoms.la(closed=True, edge_mm=edge_mm,
                     variant=phantoms.LAVariant("sleeves", vein_length_mm=sleeve_mm + 4.0))
    V, F = ph.mesh.V, ph.mesh.F
    lab = ph.mesh.point_data["autolabels"]
    gone = ((V - ph.mv.center) @ ph.mv.normal > 0) | (lab == LASC_LABELS["LAA"])
    for nm in PVS:
        o = ph.ostia[nm]
        gone |= (lab == LASC_LABELS[nm]) & ((V - o.center) @ o.normal > sleeve_mm)
    keep = prune_cut(F, ~gone[F].any(axis=1), ph.mesh.n_vertices)
    return ph, ph.mesh.submesh(keep).replace(point_data={})


@pytest.fixture(scope="module")
def sleeved():
    return sleeved_la(12.0)


def test_sleeves_are_cut_at_the_known_ostia(sleeved):
    ph, mesh = sleeved
    tr = _quiet(trim_sleeves, mesh)
    # four 12 mm sleeves trimmed; the appendage, cut at its ostium already, is kept
    assert len(tr.sleeves) == 4, (tr.sleeves, tr.kept)
    assert len(tr.kept) == 1 and "slope" in tr.kept[0]
    found = {}
    for s in tr.sleeves:
        d = {nm: float(np.linalg.norm(s.centroid - ph.ostia[nm].center)) for nm in PVS}
        nm = min(d, key=d.get)
        found[nm] = (d[nm], s)
    assert sorted(found) == sorted(PVS)  # one ring per vein
    for nm, (dist, s) in found.items():
        # the phantom's ostium plane sits just past its 4 mm blend fillet; the ring is where the
        # tube opens into the body, inside that fillet: measured 2.1-2.7 mm from the ostium centre
        assert dist <= 3.0, (nm, dist)
        # the sleeve is as long as it was made, give or take that fillet (measured 12.8-13.6 mm)
        assert abs(s.length_mm - 12.0) <= 3.0, (nm, s.length_mm)
        # its rim is about the vein's girth (37.7 mm) widened by the fillet (measured 43-46 mm)
        assert 2 * np.pi * ph.ostia[nm].radius_mm <= s.perimeter_mm <= 1.4 * 2 * np.pi * 6.0
    # the trimmed atrium keeps the input's remaining vertices, in order
    assert np.array_equal(tr.mesh.V, mesh.V[tr.base])
    assert np.all(np.diff(tr.base) > 0)
    assert mesh.n_vertices - tr.mesh.n_vertices == sum(s.n_vertices for s in tr.sleeves)
    assert "source_id" not in tr.mesh.point_data  # the input had none: base maps back


def test_bspline_trims_sleeves_when_the_map_as_given_misses_the_target(sleeved):
    _, mesh = sleeved
    given = _quiet(unfold_la_bspline, mesh)
    # the smooth 20 x 10 surface cannot follow 12 mm tubes: measured 1.19 mm mean fit error
    assert given.fit_error_summary()["mean"] > 0.5 and given.trimmed_sleeves == ()
    r = _quiet(unfold_la_bspline, mesh, trim_sleeves="auto")
    assert len(r.trimmed_sleeves) == 4
    assert r.fit_error_summary()["mean"] <= 0.5 and r.n_flipped == 0
    # source_id indexes the mesh given; no sleeve vertex is in the map
    sid = r.mesh.point_data["source_id"]
    assert np.allclose(r.mesh.V, mesh.V[sid])
    tr = _quiet(trim_sleeves, mesh)
    assert np.isin(sid, tr.base).all()
    d = r.to_dict()
    assert [s["name"] for s in d["trimmed_sleeves"]] == [s.name for s in r.trimmed_sleeves]


def test_stub_veins_at_their_ostia_are_left_as_given():
    # the open phantom with 2 mm stubs is cut at its ostia: its map as given meets the target
    # (measured 0.39 mm, 0 folds), so "auto" fits it unchanged
    ph = phantoms.la(edge_mm=1.5, variant=phantoms.LA_VARIANTS[1])
    assert ph.mesh.n_vertices > 0 and phantoms.LA_VARIANTS[1].vein_length_mm == 2.0
    given = _quiet(unfold_la_bspline, ph.mesh)
    auto = _quiet(unfold_la_bspline, ph.mesh, trim_sleeves="auto")
    assert auto.trimmed_sleeves == ()
    assert np.array_equal(auto.uv, given.uv)


def test_trim_sleeves_option_is_checked(sleeved):
    from cardiac_unfold.errors import OptionError

    with pytest.raises(OptionError, match="trim_sleeves"):
        unfold_la_bspline(sleeved[1], trim_sleeves="yes")


def test_keep_sleeves_is_a_bspline_option(tmp_path, capsys):
    ph = phantoms.la(edge_mm=2.5)
    src = tmp_path / "la.vtp"
    from cardiac_unfold.mesh.io import write_mesh

    write_mesh(ph.mesh, src)
    rc = cli.main(["la", str(src), "-o", str(tmp_path / "o.vtp"), "--keep-sleeves"])
    assert rc == 2
    assert "--engine bspline only" in one_error_line(capsys)


def test_b003_through_the_cli(shared_data, tmp_path, capsys):
    # b003 is open with its four vein sleeves left on (10-16 mm): as given the map folds (511
    # triangles, docs/bspline.md); trimmed, measured 0.35 mm mean fit error and no fold; the
    # 0.5 mm bound is the target
    src = shared_data("vampy_lasc_b003/models/atrium/atrium.vtp")
    out, js = tmp_path / "b003.vtp", tmp_path / "b003.json"
    rc = _quiet(cli.main, ["la", str(src), "-o", str(out), "--engine", "bspline",
                           "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(js.read_text())
    assert len(d["trimmed_sleeves"]) == 4
    assert all(5.0 <= s["length_mm"] <= 20.0 for s in d["trimmed_sleeves"])
    assert d["n_flipped"] == 0 and d["plausibility"]["ok"]
    assert d["fit_error_mm"]["mean"] <= 0.5
    # --keep-sleeves fits the sleeves as given: the gate refuses the folded map
    rc = _quiet(cli.main, ["la", str(src), "-o", str(out), "--engine", "bspline",
                           "--keep-sleeves"])
    assert rc == 2
    assert "folded" in capsys.readouterr().err
