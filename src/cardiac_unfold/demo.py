"""The product's front door: ``make demo`` runs the fullest pipeline that exists on the built-in
phantoms and writes meshes, figures and a JSON summary to ``out/demo/``.

Each stage is a function that adds its outputs to the summary; a stage that fails stops the demo
with a non-zero exit (the demo is also a smoke test).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

from cardiac_unfold import phantoms
from cardiac_unfold.cli._common import write_json
from cardiac_unfold.mesh import write_mesh
from cardiac_unfold.mesh.checks import inspect_mesh


def stage_phantoms(out: Path, summary: dict) -> None:
    """Every phantom as a .vtp with its ``info`` as JSON."""
    rows = {}
    for name in phantoms.PHANTOM_NAMES:
        mesh = phantoms.make_phantom(name)
        path = write_mesh(mesh, out / "phantoms" / f"{name}.vtp")
        rep = inspect_mesh(mesh)
        write_json(out / "phantoms" / f"{name}_info.json", rep.to_dict())
        rows[name] = {
            "file": str(path.relative_to(out)),
            "n_vertices": rep.n_vertices,
            "n_faces": rep.n_faces,
            "area_mm2": round(rep.area_mm2, 2),
            "n_loops": len(rep.loops),
        }
    summary["phantoms"] = rows


def stage_lv(out: Path, summary: dict) -> None:
    """LV + RV phantom → AHA 17-segment bull's-eye; accuracy against the analytic truth; a
    simulated pacing-lead track located on the map (mm from the surface)."""
    import numpy as np

    from cardiac_unfold.mapping.locate import UnfoldMap
    from cardiac_unfold.render.bullseye import plot_bullseye, render_3d
    from cardiac_unfold.unfold.lv import bullseye

    d = out / "lv"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.lv_rv(n_vertices=8000)
    # the phantom's apical cap is the bottom 10 % of the axis; use the same cap for the comparison
    be = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    write_mesh(be.mesh, d / "lv_bullseye.vtp")
    write_mesh(ph.rv, d / "rv.vtp")
    plot_bullseye(be, d / "bullseye_segments.png", title="LV phantom: AHA 17-segment bull's-eye")
    # a smooth scalar to show Gouraud shading: distance of each LV vertex to the RV (mm)
    from scipy.spatial import cKDTree

    dist = cKDTree(ph.rv.V).query(ph.lv.V)[0]
    plot_bullseye(
        be,
        d / "bullseye_rv_distance.png",
        values=dist,
        values_label="distance to the RV (mm)",
        title="LV phantom: distance to the RV",
    )
    render_3d(be, ph.rv, d / "lv_3d.png")
    seg = np.asarray(be.mesh.point_data["aha_segment"])
    ok = ~np.asarray(ph.near_border)
    acc = float((seg[ok] == np.asarray(ph.true_segments_17)[ok]).mean())
    # a pacing lead 2 mm outside the lateral wall, from base to mid-ventricle
    z = np.linspace(0.85, 0.45, 12) * ph.length_mm
    lead = np.c_[np.full(z.size, 0.0), np.zeros(z.size), z]
    r_at = np.interp(z, ph.lv.V[:, 2][np.argsort(ph.lv.V[:, 2])],
                     np.hypot(ph.lv.V[:, 0], ph.lv.V[:, 1])[np.argsort(ph.lv.V[:, 2])])
    lead[:, 0] = r_at + 2.0  # +x is lateral in the phantom
    m = UnfoldMap.from_mesh(be.mesh, uv_array="bullseye")
    uv, face, dmm = m.to_uv(lead)
    lead_seg = seg[be.mesh.F[face, 0]]
    np.savetxt(d / "lead_track.csv", np.c_[lead, uv, dmm, lead_seg], delimiter=",",
               header="x,y,z,u,v,distance_mm,aha_segment", comments="", fmt="%.6g")
    summary["lv"] = {
        "files": ["lv/lv_bullseye.vtp", "lv/bullseye_segments.png", "lv/bullseye_rv_distance.png",
                  "lv/lv_3d.png", "lv/lead_track.csv"],
        "segments_correct_away_from_borders": round(acc, 4),
        "mm_per_unit": be.mm_per_unit,
        "lead_segments": sorted({int(x) for x in lead_seg}),
        "lead_distance_mm": {"min": float(dmm.min()), "max": float(dmm.max())},
        "bullseye": be.to_dict(),
    }


def stage_lv_overlays(out: Path, summary: dict) -> None:
    """CRT guidance on the LV phantom through the published command: a synthetic vein tree on
    the epicardium at known angles, a scar patch, a wall-thickness scalar and pacing leads on the
    branches (plus one stray position) → ``cardiac-unfold lv --veins --leads --scar --color
    --json --png``; and the one-to-one check on tilted, bent and closed LV phantoms."""
    import json

    import numpy as np

    from cardiac_unfold.cli import main as cli
    from cardiac_unfold.unfold.lv import bullseye

    d = out / "lv_overlays"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.lv_rv(n_vertices=8000)
    tree = phantoms.vein_tree(ph)
    scar = (np.abs(ph.angle_deg - 150.0) < 25.0) & (np.abs(ph.height_fraction - 0.55) < 0.12)
    # a wall-thickness-like scalar (mm): 8 mm, thinner over the scar
    thick = 8.0 + 3.0 * ph.height_fraction - 4.0 * scar
    lv = ph.lv.with_point_data(scar=scar.astype(np.uint8), wall_thickness_mm=thick)
    write_mesh(lv, d / "lv.vtp")
    write_mesh(ph.rv, d / "rv.vtp")
    rows = ["x,y,z,branch"] + [
        f"{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{n}" for n, C in zip(tree.names, tree.centrelines) for p in C
    ]
    (d / "veins.csv").write_text("\n".join(rows) + "\n")
    write_mesh(tree.tube, d / "veins_surface.vtp")
    lat, ant, cs = tree.centrelines[1], tree.centrelines[0], tree.centrelines[3]
    # LV1/LV2 sit 1 mm off the lateral vein's centreline, across it (inside a ~3 mm vein): their
    # navigation error is that offset as the map draws it; ANT and CS sit on their centrelines
    leads = [("LV1", lat[30] + 1.0 * ph.anterior_dir), ("LV2", lat[45] - 1.0 * ph.anterior_dir),
             ("ANT", ant[35]), ("CS", cs[60]), ("stray", ph.base_center + 50.0 * ph.long_axis)]
    (d / "leads.csv").write_text(
        "id,x,y,z,t\n" + "".join(f"{i},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{k * 0.1:.1f}\n"
                                 for k, (i, p) in enumerate(leads))
    )
    argv = ["lv", str(d / "lv.vtp"), "--rv", str(d / "rv.vtp"), "-o", str(d / "lv_bullseye.vtp"),
            "--segments", "17", "--veins", str(d / "veins.csv"), "--leads", str(d / "leads.csv"),
            "--scar", "scar", "--color", "wall_thickness_mm", "--cmap", "YlOrRd", "--color-label",
            "wall thickness (mm)", "--json", str(d / "lv_overlays.json"), "--png",
            str(d / "lv_overlays.png"), "--veins-out", str(d / "veins_2d.vtp"),
            "--title", "LV phantom: veins, scar, leads on wall thickness"]
    if cli(argv) != 0:
        raise RuntimeError("cardiac-unfold lv with overlays failed")
    res = json.loads((d / "lv_overlays.json").read_text())
    one_to_one = {}
    for name, kw in (("tilted_rim_30deg", {"rim_tilt_deg": 30.0}), ("bent_30deg", {"bend_deg": 30.0}),
                     ("closed", {"closed": True})):
        dp = phantoms.lv_rv_deformed(n_vertices=6000, **kw)
        be = bullseye(dp.lv, dp.rv, segments=17, apex_cap=dp.apex_cap_fraction)
        sid = be.mesh.point_data["source_id"]
        ok = ~dp.near_border[sid]
        one_to_one[name] = {
            "n_flipped": be.n_flipped,
            "valve_cap_faces": be.valve_cap_faces,
            "segments_correct_away_from_borders": round(
                float((be.aha_segment == dp.true_segments_17[sid])[ok].mean()), 4
            ),
        }
    summary["lv_overlays"] = {
        "files": ["lv_overlays/lv_overlays.png", "lv_overlays/lv_overlays.json",
                  "lv_overlays/lv_bullseye.vtp", "lv_overlays/veins_2d.vtp",
                  "lv_overlays/veins.csv", "lv_overlays/leads.csv",
                  "lv_overlays/veins_surface.vtp"],
        "n_flipped": res["n_flipped"],
        "navigation_error_mm": res["navigation_error_mm"],
        "leads": [{k: e[k] for k in ("id", "segment", "distance_mm", "far", "error_mm")}
                  for e in res["leads"]],
        "scar_percent": res["scar"]["percent"],
        "one_to_one": one_to_one,
    }


def stage_la(out: Path, summary: dict) -> None:
    """LA phantom: closed surface opened by its labels at the veins and at the known MV plane,
    flattened onto the square and the disc in the standard layout; a synthetic PV-isolation
    lesion field and simulated catheter tips shown on the map (tips located 3D→2D, then back);
    the hemisphere checked against the stereographic projection."""
    import numpy as np

    from cardiac_unfold.mapping.locate import UnfoldMap
    from cardiac_unfold.prepare.cut import Plane, open_la
    from cardiac_unfold.render.maps import plot_map
    from cardiac_unfold.render.views import render_surface
    from cardiac_unfold.unfold.la import unfold_la
    from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard

    d = out / "la"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.la(closed=True, edge_mm=1.0)
    op = open_la(ph.mesh, labels=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    # a wide-area circumferential ablation lesion: a band 4-9 mm from each vein ostium (3D)
    V = op.mesh.V
    dist = np.min([np.linalg.norm(V - ph.ostia[n].center, axis=1) - ph.ostia[n].radius_mm
                   for n in ("LSPV", "LIPV", "RSPV", "RIPV")], axis=0)
    lesion = ((dist > 4.0) & (dist < 9.0)).astype(np.float64)
    mesh = op.mesh.with_point_data(lesion=lesion, ostium_distance_mm=dist)
    write_mesh(mesh, d / "la_opened.vtp")
    render_surface(mesh, d / "la_3d_lesion.png", scalars="lesion", cmap="YlOrRd",
                   view_direction=(0, -1, 0), title="LA phantom, posterior view (from behind): lesion field",
                   scalar_bar_title="lesion (1 = ablated)")
    rows = {}
    rng = np.random.default_rng(7)
    tips_idx = rng.choice(mesh.n_vertices, 8, replace=False)
    for boundary in ("square", "disc"):
        res, lay = unfold_la_standard(mesh, boundary=boundary)
        names = hole_names(res)
        write_mesh(res.mesh, d / f"la_unfold_{boundary}.vtp")
        write_mesh(res.flat_mesh(), d / f"la_flat_{boundary}.vtp")
        # catheter tips: vertices pushed 1.5 mm along their normals (mm), located on the map
        from cardiac_unfold.mesh.geometry import vertex_normals

        tips = res.V[tips_idx] + 1.5 * vertex_normals(res.V, res.F)[tips_idx]
        umap = UnfoldMap(res.V, res.F, res.uv)
        uv, face, dmm = umap.to_uv(tips)
        back, _ = umap.to_xyz(uv)
        # 3D→2D→3D: the tip's foot point on the wall comes back (mm)
        round_trip = float(np.abs(back - umap.surface.nearest(tips).point).max())
        np.savetxt(d / f"catheter_tips_{boundary}.csv", np.c_[tips, uv, dmm, face],
                   delimiter=",", header="x,y,z,u,v,distance_mm,face", comments="",
                   fmt=["%.6f"] * 6 + ["%d"])
        plot_map(res.uv, res.F, d / f"la_unfold_{boundary}.png",
                 values=res.mesh.point_data["lesion"], cmap="YlOrRd",
                 loops=[res.rim, *[h.vertices for h in res.holes]],
                 loop_names=["", *[n or "" for n in names]],
                 title=f"LA phantom unfold ({boundary}, λ=1, standard layout, posterior view)",
                 colorbar_label="lesion (1 = ablated)", points_uv=uv,
                 points_label="catheter tips (1.5 mm off the wall)")
        rows[boundary] = {
            "files": [f"la/la_unfold_{boundary}.vtp", f"la/la_unfold_{boundary}.png",
                      f"la/la_flat_{boundary}.vtp", f"la/catheter_tips_{boundary}.csv"],
            "unfold": res.to_dict(),
            "hole_names": names,
            "layout": lay.to_dict(),
            "catheter_tips": {"n": int(len(tips)), "distance_mm_max": float(dmm.max()),
                              "round_trip_error_mm": round_trip},
        }
    # the same atrium in three maps (the paper's method, the area-faithful map, the template),
    # coloured by the area ratio, with a 3D→2D→3D round trip on each. The phantom's LAA is
    # superior, unlike the real atria the template is drawn from: its veins go on the template
    # and its LAA moves with the wall.
    from cardiac_unfold.render.maps import compare_maps
    from cardiac_unfold.unfold.template import TEMPLATE, unfold_la_template

    panels, three = [], {}
    for key, title in (
        ("desbrun_0.5", "Karim 2014 (--method desbrun, λ = 0.5)"),
        ("area", "area-faithful (λ = 0)"),
        ("template", "template (--layout template, veins)"),
    ):
        if key == "template":
            veins = {k: v for k, v in TEMPLATE.items() if k != "LAA"}
            res, _ = unfold_la_template(mesh, template=veins)
        else:
            kw = {"method": "desbrun", "lam": 0.5} if key == "desbrun_0.5" else {"lam": 0.0}
            res, _ = unfold_la_standard(mesh, **kw)
        umap = UnfoldMap(res.V, res.F, res.uv)
        uv, _, _ = umap.to_uv(res.V[tips_idx])
        back, _ = umap.to_xyz(uv)
        three[key] = {"n_flipped": res.n_flipped,
                      "round_trip_error_mm": float(np.abs(back - res.V[tips_idx]).max())}
        panels.append((title, res, hole_names(res)))
    compare_maps(panels, d / "la_three_maps.png",
                 title="LA phantom: the same atrium in three maps (standard layout)")
    rows["three_maps"] = {"files": ["la/la_three_maps.png"], **three}
    # hemisphere → disc (λ = 1) against the stereographic projection (exact for the smooth map)
    hemi = phantoms.hemisphere(radius_mm=20.0, n_vertices=8000)
    hres = unfold_la(hemi, boundary="disc")
    x, y, z = (hemi.V / 20.0).T
    stereo = np.c_[x, y] / (1.0 + z)[:, None]
    uvn = hres.uv / hres.scale
    # the unfold is the stereographic map up to a rotation of the disc: align by least squares
    a = np.vdot(stereo[:, 0] + 1j * stereo[:, 1], uvn[:, 0] + 1j * uvn[:, 1])
    rot = np.conj(a / abs(a))
    aligned = (uvn[:, 0] + 1j * uvn[:, 1]) * rot
    err = float(np.abs(aligned - (stereo[:, 0] + 1j * stereo[:, 1])).max())
    summary["la"] = {**rows, "lesion": "band 4–9 mm outside each PV ostium (3D distance)",
                     "hemisphere_vs_stereographic_max_error": err,
                     "files": ["la/la_opened.vtp", "la/la_3d_lesion.png"]}


def stage_la_bspline(out: Path, summary: dict) -> None:
    """The LA phantom (opened by its labels at the known MV plane) through both engines: the
    mesh parameterization (square, standard layout) beside the B-spline unfold (Ma et al. 2012:
    contours, 20 x 10 surface, PV trimming, warped map), with the fit error, the folds and the
    times; a side-by-side figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cardiac_unfold.prepare.cut import Plane, open_la
    from cardiac_unfold.render.maps import plot_map
    from cardiac_unfold.unfold.bspline import unfold_la_bspline
    from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard

    d = out / "la_bspline"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.la(closed=True, edge_mm=1.0)
    op = open_la(ph.mesh, labels=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    t0 = time.perf_counter()
    mres, _ = unfold_la_standard(op.mesh, boundary="square")
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    bres = unfold_la_bspline(op.mesh)
    t_bs = time.perf_counter() - t0
    write_mesh(bres.mesh, d / "la_unfold_bspline.vtp")
    names = hole_names(mres)
    plot_map(mres.uv, mres.F, d / "mesh.png", loops=[mres.rim, *[h.vertices for h in mres.holes]],
             loop_names=["", *[n or "" for n in names]], title="mesh engine (square, standard layout)")
    loops, lnames = bres.map_loops()
    fe = bres.fit_error_summary()
    plot_map(bres.uv, bres.F, d / "bspline.png", values=bres.fit_error_mm, loops=loops,
             loop_names=lnames, colorbar_label="fit error (mm)",
             title=f"B-spline engine (warped map), fit error {fe['mean']:.2f} ± {fe['sd']:.2f} mm")
    from cardiac_unfold.render.views import render_surface

    # Ma et al. Fig. 7A: the fit error on the surface
    render_surface(bres.mesh, d / "fit_error_3d.png", scalars="fit_error_mm",
                   view_direction=(0, -1, 0), scalar_bar_title="fit error (mm)",
                   title="LA phantom: B-spline fit error (posterior view, from behind)")
    fig, ax = plt.subplots(1, 2, figsize=(16, 7))
    for a, f in zip(ax, ("mesh.png", "bspline.png")):
        a.imshow(plt.imread(d / f))
        a.axis("off")
    fig.suptitle("LA phantom: the two LA engines (uv in mm)")
    fig.tight_layout()
    fig.savefig(d / "engines.png", dpi=110)
    plt.close(fig)
    summary["la_bspline"] = {
        "files": ["la_bspline/la_unfold_bspline.vtp", "la_bspline/engines.png",
                  "la_bspline/mesh.png", "la_bspline/bspline.png", "la_bspline/fit_error_3d.png"],
        "fit_error_mm": fe,
        "n_flipped": {"mesh": mres.n_flipped, "bspline": bres.n_flipped},
        "seconds": {"mesh": round(t_mesh, 3), "bspline": round(t_bs, 3)},
        "bspline": bres.to_dict() | {"trimming_curves_uv": sorted(bres.trimming)},
    }


def stage_la_zero_click(out: Path, summary: dict) -> None:
    """Zero-click: the closed LA phantom with its labels removed; the veins and the appendage
    found and named from the shape alone (prepare/auto.py), checked by the plausibility gate,
    flattened in the standard layout. The phantom's valve is a plane through its ellipsoid (no
    anatomical valve to find), so its MV plane is given."""
    import numpy as np

    from cardiac_unfold.mesh.geometry import surface_area
    from cardiac_unfold.prepare import gate
    from cardiac_unfold.prepare.cut import Plane, open_la
    from cardiac_unfold.render.maps import plot_map
    from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard

    d = out / "la_zero_click"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.la(closed=True, edge_mm=1.0)
    bare = ph.mesh.replace(point_data={})
    write_mesh(bare, d / "la_closed_unlabelled.vtp")
    op = open_la(bare, auto=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    failures = gate.check_opening(op, surface_area(bare.V, bare.F))
    res, lay = unfold_la_standard(op.mesh)
    names = hole_names(res)
    conf = {k: c.confidence for k, c in op.info.items()}
    write_mesh(res.mesh, d / "la_unfold_zero_click.vtp")
    plot_map(res.uv, res.F, d / "la_unfold_zero_click.png",
             loops=[res.rim, *[h.vertices for h in res.holes]],
             loop_names=["", *[f"{n} ({conf.get(n, 0):.2f})" if n else "" for n in names]],
             title="LA phantom, zero-click: veins and LAA found from the shape\n"
                   "(square, λ=1, standard layout; name (confidence))")
    found = {k: {"method": c.method, "confidence": round(c.confidence, 3),
                 "perimeter_mm": round(c.perimeter_mm, 2),
                 "error_to_true_ostium_mm": round(float(np.linalg.norm(
                     c.centroid - ph.ostia[k].center)), 2) if k in ph.ostia else None}
             for k, c in op.info.items()}
    summary["la_zero_click"] = {
        "files": ["la_zero_click/la_closed_unlabelled.vtp", "la_zero_click/la_unfold_zero_click.vtp",
                  "la_zero_click/la_unfold_zero_click.png"],
        "loops": found,
        "plausibility": gate.summary(failures),
        "quadrants_ok": lay.quadrants_ok,
        "n_flipped": res.n_flipped,
    }


def stage_mapping(out: Path, summary: dict) -> None:
    """Electroanatomical mapping through the CLI (docs/mapping_systems.md): a synthetic CARTO 3
    export of the closed LA phantom with mapping-system faults (zero-area and duplicate
    triangles, a non-manifold vertex), a low-voltage patch, LAT and a catheter trace → import →
    zero-click prepare + unfold → clinical bipolar / LAT maps → catheter trace on the unfold."""
    import csv

    import numpy as np

    from cardiac_unfold.cli import main as cli
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.mesh.geometry import face_areas

    d = out / "mapping"
    d.mkdir(parents=True, exist_ok=True)

    def run(*argv):
        if cli([str(a) for a in argv]) != 0:
            raise RuntimeError(f"cardiac-unfold {' '.join(map(str, argv))} failed")

    run("phantom", "carto_la_rough", "-o", d / "carto_export")
    run("import-carto", d / "carto_export", "-o", d / "carto", "--interpolate", "idw")
    run("la", d / "carto" / "1-LA.vtp", "--layout", "standard", "-o", d / "la_unfold.vtp",
        "--json", d / "la_unfold.json", "--color", "bipolar_mV", "--png", d / "bipolar.png")
    run("catheter", d / "la_unfold.vtp", "--positions", d / "carto" / "positions.csv",
        "-o", d / "catheter.csv", "--color", "lat_ms", "--png", d / "lat_catheter.png")
    un = read_mesh(d / "la_unfold.vtp")
    low = (un.point_data["bipolar_mV"][un.F] < 0.5).all(axis=1)
    rows = list(csv.DictReader((d / "catheter.csv").read_text().splitlines()))
    dist = [float(r["distance_mm"]) for r in rows]
    side = json.loads((d / "la_unfold.json").read_text())
    summary["mapping"] = {
        "files": ["mapping/carto_export/", "mapping/carto/", "mapping/la_unfold.vtp",
                  "mapping/bipolar.png", "mapping/lat_catheter.png", "mapping/catheter.csv"],
        "n_flipped": side["n_flipped"],
        "loops": sorted(lp["name"] for lp in side["loops"]),
        "point_arrays": sorted(un.point_data),
        "low_voltage_area_mm2": round(float(face_areas(un.V, un.F)[low].sum()), 1),
        "catheter_positions": len(rows),
        "catheter_in_contact": sum(int(r["in_contact"]) for r in rows),
        "catheter_distance_mm": [round(float(np.min(dist)), 2), round(float(np.max(dist)), 2)],
    }


def stage_metrics(out: Path, summary: dict) -> None:
    """How faithful the maps are: the paper's regular-shape experiment (Karim et al. 2014 Fig. 8)
    and the full metrics report (distortion, geodesic vs 2D, regions, lesion rings, textures,
    HTML page) of the LA phantom's standard-layout unfold, both through the CLI."""
    import json

    from cardiac_unfold.cli import main as cli

    shapes_dir = out / "metrics" / "shapes"
    report_dir = out / "metrics" / "la_phantom"
    (out / "metrics").mkdir(parents=True, exist_ok=True)
    if cli(["validate-shapes", "-o", str(shapes_dir)]) != 0:
        raise RuntimeError("validate-shapes failed")
    if cli(["metrics", str(out / "la" / "la_unfold_square.vtp"), "-o", str(report_dir)]) != 0:
        raise RuntimeError("metrics failed")
    rep = json.loads((report_dir / "metrics.json").read_text())
    shapes = json.loads((shapes_dir / "shapes.json").read_text())
    summary["metrics"] = {
        "files": ["metrics/shapes/shapes.png", "metrics/shapes/shapes.md",
                  "metrics/la_phantom/index.html", "metrics/la_phantom/metrics.json"],
        "regular_shapes": shapes.get("trend", shapes),
        "la_phantom_distortion": rep.get("distortion", {}).get("summary", rep.get("distortion")),
        "la_phantom_lesion_rings": rep.get("lesion_rings"),
    }


def stage_de_mri(out: Path, summary: dict) -> None:
    """Synthetic DE-MRI on the LA phantom (0.6 × 0.6 × 2 mm voxels, oblique axes, Rician noise,
    PV-pair ablation rings with three placed gaps and two patches), through the CLI:
    project-image (MIP, blood-pool SD, scar) → la --color de_sd --png → gaps (JSON, map, 3D);
    Dice of the projected scar against the truth and the gaps found against those placed."""
    import json

    import numpy as np

    from cardiac_unfold.cli import main as cli
    from cardiac_unfold.mapping.deimage import write_image

    d = out / "de_mri"
    d.mkdir(parents=True, exist_ok=True)
    ph = phantoms.la(edge_mm=1.5)
    de = phantoms.de_mri_la(ph)
    write_mesh(ph.mesh, d / "la.vtp")
    write_image(de.image, d / "de_mri.nii.gz")
    write_image(de.mask, d / "blood_pool_mask.nrrd")
    steps = [
        ["project-image", str(d / "la.vtp"), str(d / "de_mri.nii.gz"), "-o", str(d / "la_de.vtp"),
         "--json", str(d / "la_de.json"), "--mask", str(d / "blood_pool_mask.nrrd"),
         "--views", str(d / "la_de_3d.png")],
        ["la", str(d / "la_de.vtp"), "--layout", "standard", "-o", str(d / "la_de_unfold.vtp"),
         "--color", "de_sd", "--png", str(d / "la_de_unfold.png")],
        ["gaps", str(d / "la_de_unfold.vtp"), "--json", str(d / "gaps.json"), "--png",
         str(d / "gaps.png"), "--views", str(d / "gaps_3d.png")],
    ]
    for argv in steps:
        if cli(argv) != 0:
            raise RuntimeError(f"cardiac-unfold {argv[0]} failed")
    from cardiac_unfold.mesh import read_mesh

    m = read_mesh(d / "la_de.vtp")
    s = np.asarray(m.point_data["de_scar"], bool)
    t = de.enhanced_at(m.V)
    gaps = json.loads((d / "gaps.json").read_text())
    summary["de_mri"] = {
        "files": [f"de_mri/{n}" for n in ("de_mri.nii.gz", "blood_pool_mask.nrrd", "la_de.vtp",
                                          "la_de.json", "la_de_3d.png", "la_de_unfold.png",
                                          "gaps.json", "gaps.png", "gaps_3d.png")],
        "dice_vs_truth": float(2 * (s & t).sum() / (s.sum() + t.sum())),
        "projection": json.loads((d / "la_de.json").read_text()),
        "gaps_placed": [{"pair": p, "angle_deg": a, "width_deg": w} for p, a, w in de.gaps],
        "gaps_found": [
            {"pair": r["name"], "length_mm": g["length_mm"], "region": g["region"],
             "angle_deg": float(de.angle_deg(r["name"], np.asarray([g["centre_mm"]]))[0])}
            for r in gaps["rings"] for g in r["gaps"]
        ],
    }


def stage_live(out: Path, summary: dict) -> None:
    """`cardiac-unfold serve` on the square LA unfold for a few seconds: 20 positions replayed
    over OpenIGTLink on 127.0.0.1, the state read back, the server stopped (docs/live.md)."""
    from cardiac_unfold.live.smoke import smoke
    from cardiac_unfold.mesh import read_mesh

    unfold = out / "la" / "la_unfold_square.vtp"
    V = read_mesh(unfold).V
    state = smoke(unfold, V[:: max(1, len(V) // 20)][:20] + 1.0)
    (out / "live").mkdir(exist_ok=True)
    write_json(out / "live" / "state.json", state)
    summary["live"] = {"received": state["devices"]["demo"]["received"],
                       "dropped": state["dropped"], "files": ["live/state.json"]}


def stage_cohort(out: Path, summary: dict) -> None:
    """A 6-case synthetic LA cohort (random anatomy, resolution, scaling, scar patches; one
    broken file) through ``cardiac-unfold batch``, then ``cardiac-unfold group`` of its scar
    (docs/cohorts.md)."""
    import contextlib
    import io

    from cardiac_unfold.cli import main as cli
    from cardiac_unfold.cohort.batch import read_summary
    from cardiac_unfold.cohort.synthetic import synthetic_cohort

    d = out / "cohort"
    sc = synthetic_cohort(d / "inputs", 6, seed=7, edge_range_mm=(2.5, 3.0), broken=(2,))
    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        rc = cli(["batch", str(sc.manifest), "-o", str(d / "batch"), "--jobs", "1", "--force"])
        rc |= cli(["group", str(d / "batch"), "--array", "scar", "-o", str(d / "group")])
    if rc:
        raise RuntimeError(f"cohort stage failed:\n{log.getvalue()}")
    rows = read_summary(d / "batch" / "summary.csv")
    summary["cohort"] = {
        "status": {r["id"]: r["status"] + (f": {r['error']}" if r["error"] else "") for r in rows},
        "patch_frequency_put_in": {p.name: p.probability for p in sc.patches},
        "patch_frequency_realised": dict(zip([p.name for p in sc.patches],
                                             sc.frequency().round(3).tolist())),
        "files": ["cohort/batch/summary.csv", "cohort/group/scar_group.png",
                  "cohort/group/scar_group.npz"],
    }


STAGES = [stage_phantoms, stage_lv, stage_lv_overlays, stage_la, stage_la_bspline,
          stage_la_zero_click, stage_de_mri, stage_mapping, stage_metrics, stage_live,
          stage_cohort]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cardiac_unfold.demo", description=__doc__)
    ap.add_argument("-o", "--out", default="out/demo", help="output folder (default out/demo)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "phantoms").mkdir(parents=True, exist_ok=True)
    summary: dict = {"units": {"3d": "mm", "uv": "mm", "area": "mm²"}, "stages": {}}
    for stage in STAGES:
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stage(out, summary)
        summary["stages"][stage.__name__.removeprefix("stage_")] = {
            "seconds": round(time.perf_counter() - t0, 3),
            "warnings": [str(w.message) for w in caught],
        }
        print(
            f"[demo] {stage.__name__.removeprefix('stage_'):<12} done in {time.perf_counter() - t0:.2f} s"
        )
    write_json(out / "summary.json", summary)
    print(f"[demo] wrote {out}/summary.json")
    print(json.dumps(summary["stages"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
