"""``cardiac-unfold lv --veins --leads --scar --color --json --png`` (issue 12): the published
JSON keys, the figure, and one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import write_mesh

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def ph():
    return phantoms.lv_rv(n_vertices=3000, seed=4)


@pytest.fixture
def files(ph, tmp_path):
    scar = ((np.abs(ph.angle_deg - 150) < 30) & (np.abs(ph.height_fraction - 0.55) < 0.15)).astype(
        np.uint8
    )
    lv = ph.lv.with_point_data(scar=scar, thickness=8.0 + 4.0 * ph.height_fraction)
    write_mesh(lv, tmp_path / "lv.vtp")
    write_mesh(ph.rv, tmp_path / "rv.vtp")
    tree = phantoms.vein_tree(ph)
    rows = ["x,y,z,branch"] + [
        f"{p[0]:.9f},{p[1]:.9f},{p[2]:.9f},{n}"
        for n, C in zip(tree.names, tree.centrelines)
        for p in C
    ]
    (tmp_path / "veins.csv").write_text("\n".join(rows) + "\n")
    lat, cs = tree.centrelines[1], tree.centrelines[3]
    leads = [
        ("LV1", 0.5 * (lat[30] + lat[31]), 0.0),
        ("LV2", 0.5 * (lat[45] + lat[46]), 0.1),
        ("CS1", cs[40], 0.2),
        ("stray", ph.base_center + 60.0 * ph.long_axis, 0.3),
    ]
    (tmp_path / "leads.csv").write_text(
        "id,x,y,z,t\n" + "".join(f"{i},{p[0]:.9f},{p[1]:.9f},{p[2]:.9f},{t}\n" for i, p, t in leads)
    )
    return tmp_path


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _lv(capsys, f, *extra):
    """``cardiac-unfold lv`` on the fixture's LV and RV, output be.vtp, with ``extra`` options."""
    return _run(capsys, "lv", f / "lv.vtp", "--rv", f / "rv.vtp", "-o", f / "be.vtp", *extra)


def test_overlays_end_to_end(files, capsys):
    f = files
    rc, out, err = _lv(
        capsys,
        f,
        "--segments",
        "17",
        "--veins",
        f / "veins.csv",
        "--leads",
        f / "leads.csv",
        "--scar",
        "scar",
        "--color",
        "thickness",
        "--json",
        f / "be.json",
        "--png",
        f / "be.png",
        "--veins-out",
        f / "veins2d.vtp",
    )
    assert rc == 0, err
    assert "0 flipped triangles" in out
    assert "lead stray is" in out and "flagged" in out
    d = json.loads((f / "be.json").read_text())
    assert d["n_flipped"] == 0
    leads = {e["id"]: e for e in d["leads"]}
    assert list(leads) == ["LV1", "LV2", "CS1", "stray"]
    for e in leads.values():  # the published keys
        assert {"id", "u", "v", "segment", "distance_mm", "error_mm"} <= set(e)
    # leads on the branches: on the veins (navigation error < 0.5 mm), 8 mm off the endocardium
    for k in ("LV1", "LV2", "CS1"):
        assert leads[k]["error_mm"] < 0.5 and not leads[k]["far"]
        assert leads[k]["distance_mm"] == pytest.approx(8.0, abs=0.1)
    assert leads["LV1"]["t"] == 0.0 and leads["CS1"]["t"] == 0.2
    # the stray position: 60 mm above the base plane, flagged with its distance (to the rim,
    # sqrt(60² + 25²) = 65 mm), not snapped; no segment (beyond the rim)
    assert leads["stray"]["far"] and leads["stray"]["segment"] == 0
    assert leads["stray"]["distance_mm"] == pytest.approx(np.hypot(60.0, 25.0), abs=0.1)
    ne = d["navigation_error_mm"]
    assert ne["n"] == 3 and ne["mean"] < 0.5 and ne["sd"] is not None
    assert d["veins"]["n_lines"] == 4 and d["veins"]["names"][3] == "CS"
    assert d["scar"]["area_mm2"] > 0 and max(d["scar"]["per_segment_percent"]) > 50
    st = d["segment_statistics"]
    assert d["color"] == "thickness" and len(st["min"]) == 17 and len(st["max"]) == 17
    assert all(lo <= m <= hi for lo, m, hi in zip(st["min"], st["mean"], st["max"]))
    assert (f / "be.png").read_bytes()[:8] == PNG
    assert (f / "veins2d.vtp").stat().st_size > 0


@pytest.mark.parametrize(
    "extra,match",
    [
        (["--veins-out", "v.vtp"], "--veins-out needs --veins"),
        (["--veins", "VEINS", "--voxel-mm", "-1"], "--voxel-mm"),
        (["--leads", "LEADS", "--far-mm", "0"], "--far-mm"),
        (["--scar", "nope"], "no such point array"),
        (["--scar", "thickness"], "0 or 1"),
        (["--leads", "BADLEADS"], "no column 'z'"),
        (["--veins", "missing.vtp"], "no such file"),
        (["--leads", "BADT"], "column 't'"),
    ],
)
def test_overlay_errors_exit_2_with_one_line(files, capsys, extra, match):
    (files / "bad.csv").write_text("x,y\n1,2\n")
    (files / "badt.csv").write_text("x,y,z,t\n1,2,3,soon\n")
    names = {"VEINS": "veins.csv", "LEADS": "leads.csv", "BADLEADS": "bad.csv", "BADT": "badt.csv"}
    extra = [str(files / names[a]) if a in names else a for a in extra]
    extra = [str(files / a) if a in ("v.vtp", "missing.vtp") else a for a in extra]
    rc, _, err = _run(
        capsys, "lv", files / "lv.vtp", "--rv", files / "rv.vtp", "-o", files / "o.vtp", *extra
    )
    assert rc == 2, err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    assert match in err
    assert not (files / "o.vtp").exists()


def test_leads_without_veins_have_no_error(files, capsys):
    f = files
    rc, out, err = _lv(
        capsys,
        f,
        "--leads",
        f / "leads.csv",
        "--json",
        f / "be.json",
        "--lead-mapping",
        "nearest",
    )
    assert rc == 0, err
    d = json.loads((f / "be.json").read_text())
    assert all(e["error_mm"] is None for e in d["leads"])
    assert d["navigation_error_mm"] == {"mean": None, "sd": None, "n": 0}
    assert d["lead_mapping"] == "nearest" and "veins" not in d
