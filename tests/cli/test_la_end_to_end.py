"""`cardiac-unfold la` on a closed LA or a label volume: prepare → flatten in one command."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import read_mesh, write_mesh
from cardiac_unfold.mesh.checks import inspect_mesh

B002 = "lasc2013_b002/data/mri/testing/b002"


def _plane_arg(o):
    return "{:.6f},{:.6f},{:.6f}:{:.6f},{:.6f},{:.6f}".format(*o.center, *o.normal)


@pytest.fixture(scope="module")
def closed_la(tmp_path_factory):
    ph = phantoms.la(closed=True, edge_mm=2.0)
    path = write_mesh(ph.mesh, tmp_path_factory.mktemp("la") / "la_closed.vtp")
    return ph, path


def test_closed_phantom_with_labels_standard_layout(closed_la, tmp_path, capsys):
    ph, path = closed_la
    out, js, png = tmp_path / "u.vtp", tmp_path / "u.json", tmp_path / "u.png"
    rc = main(
        [
            "la",
            str(path),
            "--labels",
            f"--mv-plane={_plane_arg(ph.mv)}",
            "--layout",
            "standard",
            "-o",
            str(out),
            "--json",
            str(js),
            "--png",
            str(png),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    m = read_mesh(out)
    for name in ("uv", "source_id", "autolabels", "ostium"):
        assert name in m.point_data
    # source_id indexes the closed input: the output vertices are those input vertices, except
    # the MV-rim vertices, which the plane cut snaps onto the plane (moved less than an edge)
    on_loop = m.point_data["ostium"] > 0
    src = ph.mesh.V[m.point_data["source_id"]]
    np.testing.assert_array_equal(m.V[~on_loop], src[~on_loop])
    assert np.linalg.norm(m.V - src, axis=1).max() < 2.0
    d = json.loads(js.read_text())
    assert d["layout"]["quadrants_ok"] is True
    assert sorted(n for n in d["hole_names"] if n) == ["LAA", "LIPV", "LSPV", "RIPV", "RSPV"]
    assert len(inspect_mesh(m).loops) == 6
    assert png.stat().st_size > 10_000


def test_closed_phantom_with_vein_points(closed_la, tmp_path, capsys):
    ph, path = closed_la
    # points well inside each vein (half-way along its axis beyond the ostium)
    pvs = []
    for name, o in ph.ostia.items():
        p = o.center + 7.0 * o.normal
        pvs += ["--pv", f"{name}:{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}"]
    out = tmp_path / "u.vtp"
    rc = main(["la", str(path), *pvs, f"--mv-plane={_plane_arg(ph.mv)}", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert len(inspect_mesh(read_mesh(out)).loops) == 6


def test_closed_mesh_without_cut_information_is_opened_zero_click(tmp_path, capsys):
    ph = phantoms.la(closed=True, edge_mm=2.0)
    bare = ph.mesh.replace(point_data={})
    path = write_mesh(bare, tmp_path / "bare.vtp")
    js = tmp_path / "u.json"
    rc = main(["la", str(path), "--layout", "standard", f"--mv-plane={_plane_arg(ph.mv)}",
               "-o", str(tmp_path / "u.vtp"), "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(js.read_text())
    loops = {row["name"]: row for row in d["loops"]}
    assert set(loops) == {"MV", "LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    for nm, o in ph.ostia.items():
        assert loops[nm]["method"].startswith("auto") and 0 < loops[nm]["confidence"] <= 1
        assert np.linalg.norm(np.subtract(loops[nm]["centroid_mm"], o.center)) < 4.0, nm
    assert loops["MV"]["method"] == "mv-plane" and d["plausibility"]["ok"]
    assert d["layout"]["quadrants_ok"] and d["n_flipped"] == 0


def test_standard_layout_on_unnamed_open_mesh_names_holes_from_geometry(tmp_path, capsys):
    ph = phantoms.la(closed=False, edge_mm=2.0)
    anon = ph.mesh.replace(point_data={"autolabels": np.full(ph.mesh.n_vertices, 36)})
    path = write_mesh(anon, tmp_path / "open.vtp")
    js = tmp_path / "u.json"
    rc = main(["la", str(path), "--layout", "standard", "-o", str(tmp_path / "u.vtp"),
               "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(js.read_text())
    # the truth: the open phantom's own 'ostium' names (dropped from the input above)
    truth = read_mesh(write_mesh(ph.mesh, tmp_path / "named.vtp")).point_data["ostium"]
    m = read_mesh(tmp_path / "u.vtp")
    for row in d["loops"][1:]:
        c = np.asarray(row["centroid_mm"])
        v = int(np.argmin(np.linalg.norm(ph.mesh.V - c, axis=1) + 1e9 * (truth == 0)))
        assert row["name"] == {2: "LSPV", 3: "LIPV", 4: "RSPV", 5: "RIPV", 6: "LAA"}[int(truth[v])]
        assert row["method"] == "geometry" and 0 < row["confidence"] <= 1
    assert d["layout"]["quadrants_ok"]
    assert "ostium" not in anon.point_data and m.n_vertices == anon.n_vertices


def test_named_mv_rim_is_the_rim_even_when_a_hole_is_longer(tmp_path, capsys):
    ph = phantoms.la(closed=False, edge_mm=2.0)
    code = ph.mesh.point_data["ostium"]
    # shrink the mesh across the MV end so that the MV rim becomes shorter than the LAA loop:
    # the rim must still be the loop named MV, never "the longest"
    V = np.array(ph.mesh.V)
    V[code == 1] = V[code == 1] * 0.3 + 0.7 * V[code == 1].mean(axis=0)
    path = write_mesh(ph.mesh.replace(V=V), tmp_path / "short_mv.vtp")
    js = tmp_path / "u.json"
    assert main(["la", str(path), "-o", str(tmp_path / "u.vtp"), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    rim = d["loops"][0]
    assert rim["name"] == "MV" and rim["perimeter_mm"] < max(r["perimeter_mm"] for r in d["loops"])


@pytest.mark.filterwarnings("always::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_wrong_names_fail_the_layout_gate(closed_la, tmp_path, capsys):
    ph, path = closed_la
    swap = {"LSPV": "LIPV", "LIPV": "LSPV"}  # one side upside down: no frame arranges that
    pvs = []
    for name, o in ph.ostia.items():
        p = o.center + 7.0 * o.normal
        pvs += ["--pv", f"{swap.get(name, name)}:{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}"]
    args = ["la", str(path), *pvs, f"--mv-plane={_plane_arg(ph.mv)}", "--layout", "standard",
            "-o", str(tmp_path / "u.vtp")]
    assert main(args) == 2
    e = capsys.readouterr().err.strip().splitlines()
    assert len(e) == 1 and "quadrants" in e[0] and "--force" in e[0]
    assert not (tmp_path / "u.vtp").exists()
    assert main([*args, "--force"]) == 0
    assert "failed check (--force)" in capsys.readouterr().out


@pytest.mark.filterwarnings("always::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_stray_speck_is_dropped_with_a_warning(tmp_path, capsys):
    ph = phantoms.la(closed=False, edge_mm=2.5)
    m = ph.mesh
    far = m.V.max(axis=0) + 20.0
    V = np.vstack([m.V, far, far + [1.0, 0, 0], far + [0, 1.0, 0]])
    n = m.n_vertices
    speck = m.replace(V=V, F=np.vstack([m.F, [[n, n + 1, n + 2]]]),
                      point_data={k: np.concatenate([v, v[:3]]) for k, v in m.point_data.items()})
    path = write_mesh(speck, tmp_path / "speck.vtp")
    assert main(["la", str(path), "-o", str(tmp_path / "u.vtp")]) == 0
    err = capsys.readouterr().err
    assert "dropped 1 stray speck of 1 triangle(s)" in err


# both real data sets use mirrored (image-like) frames: the standard layout warns that it follows
# the vein names; that warning is expected here
@pytest.mark.filterwarnings("ignore::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_b002_label_volume_end_to_end(shared_data, tmp_path, capsys):
    vol = shared_data(f"{B002}/gt_noclip.mhd")
    mv = shared_data(f"{B002}/mitralplane.csv")
    out, js = tmp_path / "b002.vtp", tmp_path / "b002.json"
    rc = main(
        [
            "la",
            str(vol),
            "--mv-plane",
            str(mv),
            "--layout",
            "standard",
            "-o",
            str(out),
            "--json",
            str(js),
            "--edge-mm",
            "1.5",
            "--method",
            "mvc",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    d = json.loads(js.read_text())
    assert sorted(n for n in d["hole_names"] if n) == ["LAA", "LIPV", "LSPV", "RIPV", "RSPV"]
    assert d["layout"]["quadrants_ok"] and d["n_flipped"] == 0
    assert "autolabels" in read_mesh(out).point_data


@pytest.mark.filterwarnings("ignore::cardiac_unfold.mesh.io.CardiacUnfoldWarning")
def test_sum_closed_la_with_seed_points(shared_data, tmp_path, capsys):
    mesh = shared_data("sum_tobon_gomez/data/lat/mock_lat.vtk")
    seeds = read_seed_points(shared_data("sum_tobon_gomez/data/lat/mock_latseeds.vtp"))
    pvs = []
    for name, p in seeds.items():
        pvs += ["--pv", f"{name}:{p[0]:.3f},{p[1]:.3f},{p[2]:.3f}"]
    out, js = tmp_path / "sum.vtp", tmp_path / "sum.json"
    rc = main(["la", str(mesh), *pvs, "--layout", "standard", "-o", str(out), "--json", str(js)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(js.read_text())
    assert sorted(n for n in d["hole_names"] if n) == ["LIPV", "LSPV", "RIPV", "RSPV"]
    assert d["layout"]["quadrants_ok"]
    m = read_mesh(out)
    assert "CS_LAT" in m.point_data and "ostium" in m.point_data  # input arrays carried


def read_seed_points(path):
    """The SUM seeds: 4 points with GTLabels in the LASC convention."""
    import pyvista as pv

    from cardiac_unfold.anatomy import LASC_NAMES

    pts = pv.read(str(path))
    lab = np.asarray(pts.point_data["GTLabels"]).astype(int)
    return {LASC_NAMES[int(v)]: np.asarray(pts.points[i]) for i, v in enumerate(lab)}


def test_closed_phantom_prints_a_working_la_command(tmp_path, capsys):
    path = tmp_path / "la_closed.vtp"
    assert main(["phantom", "la_closed", "-o", str(path), "--resolution", "2.5"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    argv = line.split("cardiac-unfold ", 1)[1].replace("OUT.vtp", str(tmp_path / "u.vtp")).split()
    assert main(argv) == 0, capsys.readouterr().err
    assert len(inspect_mesh(read_mesh(tmp_path / "u.vtp")).loops) == 6


def test_b002_on_the_template(shared_data, tmp_path, capsys):
    # the closed LASC b002 surface opened by its labels and flattened onto the template in one
    # command: holes at the template centres (< 1 mm), no folds, the report in the sidecar
    mesh = shared_data(f"{B002}/gt_noclip_mesh.vtp")
    mv = shared_data(f"{B002}/mitralplane.csv")
    out, js = tmp_path / "b002_t.vtp", tmp_path / "b002_t.json"
    args = ["la", str(mesh), "--labels", "--mv-plane", str(mv), "--layout", "template"]
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # b002 is in a mirrored frame: a warning line says so
        rc = main([*args, "-o", str(out), "--json", str(js)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "mirrored" in cap.err
    text = cap.out
    assert "template: " in text and "template layout: veins in their quadrants: yes" in text
    d = json.loads(js.read_text())
    assert d["n_flipped"] == 0
    holes = d["layout"]["template"]["holes"]
    assert sorted(h["name"] for h in holes) == ["LAA", "LIPV", "LSPV", "RIPV", "RSPV"]
    assert max(h["centre_error_mm"] for h in holes) < 1.0
    assert main([*args, "-o", str(out), "--lambda", "0.5"]) == 2  # the template chooses λ
    assert "chooses --lambda itself" in capsys.readouterr().err
