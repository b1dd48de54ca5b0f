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


STAGES = [stage_phantoms, stage_lv]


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
