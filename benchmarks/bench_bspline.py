"""The two LA engines side by side (``docs/bspline.md``), and the B-spline engine at 100k vertices.

Not a test: run by hand and record the tables in ``docs/bspline.md``. For every case the LA is
opened once (``prepare.cut.open_la``), then flattened by both engines in this process:
``unfold.la`` (square, λ = 1, standard layout) and ``unfold.bspline`` (default settings). Measures
(``metrics.distortion``, area-weighted): mean |log2| of the 2D/3D edge-length ratio after the
area scaling, mean conformal distortion σ1/σ2, folded triangles, and the vein scale: each PV hole's
perimeter on the map over its 3D perimeter (1 = true size). Then the fit error of the B-spline
surface for several control-point counts (the trade-off), and the 100k-vertex timing (LASC b002's
label volume contoured at 0.35 mm edges: 96 890 vertices opened).

Usage::

    python benchmarks/bench_bspline.py [--json out.json] [--skip-100k]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
B002 = DATA / "lasc2013_b002/data/mri/testing/b002"


def cases(edge_mm_b002: float = 1.0):
    from cardiac_unfold import phantoms
    from cardiac_unfold.mesh.io import read_mesh
    from cardiac_unfold.prepare.cut import Plane, open_la
    from cardiac_unfold.prepare.mitral import read_mitral_plane
    from cardiac_unfold.prepare.volume import surface_from_labels

    ph = phantoms.la(closed=True, edge_mm=1.0)
    yield "LA phantom (labels, true MV)", open_la(
        ph.mesh, labels=True, mv_plane=Plane(ph.mv.center, ph.mv.normal)).mesh
    if B002.exists():
        m = surface_from_labels(B002 / "gt_noclip.mhd", edge_mm=edge_mm_b002)
        yield "LASC b002 (label volume, mitralplane.csv)", open_la(
            m, labels=True, mv_plane=read_mitral_plane(B002 / "mitralplane.csv")).mesh
    nunez = DATA / "la_pvi_gap_nunez/data/mesh.vtk"
    if nunez.exists():
        yield "Nuñez post-PVI (zero-click)", open_la(read_mesh(nunez), auto=True,
                                                     mirrored_frame=True).mesh
    sum_ = DATA / "sum_tobon_gomez/data/lat/mock_lat.vtk"
    if sum_.exists():
        pts = {"RIPV": (222.2, 182.1, 132.9), "RSPV": (244.3, 205.8, 134.5),
               "LSPV": (257.0, 185.2, 57.9), "LIPV": (239.6, 157.2, 62.8)}
        m = read_mesh(sum_)
        yield "SUM mock LA (zero-click)", open_la(m.replace(point_data={}), auto=True).mesh
        yield "SUM mock LA (4 seeds + LAA point)", open_la(
            m, points={**pts, "LAA": (222.0, 180.3, 67.0)}).mesh
        yield "SUM mock LA (4 seeds, LAA not cut)", open_la(m, points=pts).mesh
    # the open atria of ../shared/data (benchmarks/prepare_verify.py): flattened as given
    for name, rel in OPEN:
        if (DATA / rel).exists():
            yield name, read_mesh(DATA / rel)


OPEN = [
    ("four-chamber LA (open)", "pyansys_heart_la/la_endo.vtk"),
    ("SUM atlas (open)", "sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk"),
    ("b002 gt_std (open)", "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp"),
    ("b003 (open)", "vampy_lasc_b003/models/atrium/atrium.vtp"),
    *[(f"shape-cohort LA {i} (open)", f"lsprior_la_shapes/LA_with_fibers_{i}.vtk")
      for i in range(1, 6)],
]


def measures(V, F, uv, loops_3d) -> dict:
    from cardiac_unfold.mesh.topology import loop_length
    from cardiac_unfold.metrics.distortion import distortion, summarize

    d = distortion(V, F, uv)
    er = summarize(d.edge_ratio, d.vertex_area_mm2)
    cf = summarize(d.conformal, d.face_area_mm2)
    vein = [loop_length(uv_pad(uv), lp) / loop_length(V, lp) for lp in loops_3d]
    return {"edge_ratio_mean_abs_log2": er["mean_abs_log2"], "conformal_mean": cf["mean"],
            "n_flipped": int(d.n_flipped), "vein_scale": [round(float(x), 3) for x in vein]}


def uv_pad(uv):
    return np.c_[uv, np.zeros(len(uv))]


def compare(name, mesh, tradeoff: bool = True) -> dict:
    from cardiac_unfold.anatomy import OSTIUM_CODES
    from cardiac_unfold.prepare import gate
    from cardiac_unfold.unfold.bspline import unfold_la_bspline
    from cardiac_unfold.unfold.layout import unfold_la_standard

    row = {"case": name, "n_vertices": mesh.n_vertices}
    code = mesh.point_data.get("ostium")  # open atria as given: no names, no vein scale
    pv_codes = [OSTIUM_CODES[k] for k in ("LSPV", "LIPV", "RSPV", "RIPV")]

    def pvs(holes):
        return [h.vertices for h in holes if code is not None and int(code[h.vertices[0]]) in pv_codes]

    t0 = time.perf_counter()
    res, _ = unfold_la_standard(mesh, boundary="square", keep_largest=True)
    row["mesh_s"] = time.perf_counter() - t0
    row["mesh"] = measures(res.V, res.F, res.uv, pvs(res.holes))
    try:
        t0 = time.perf_counter()
        b = unfold_la_bspline(mesh)
        row["bspline_s"] = time.perf_counter() - t0
        row["bspline"] = measures(b.V, b.F, b.uv, pvs(b.holes)) | {
            "fit_error_mm": b.fit_error_summary(), "relaxed": b.n_relaxed, "slicing": b.slicing,
            "tilt_deg": b.tilt_deg, "gate": [f.message + "; " + f.fix for f in gate.check_map(b)]}
        row["tradeoff"] = {}
        for cp in [(6, 12), (8, 16), (10, 20), (12, 24), (16, 32), (24, 48)] if tradeoff else []:
            r = unfold_la_bspline(mesh, control_points=cp)
            row["tradeoff"][f"{cp[1]}x{cp[0]}"] = {**{k: round(v, 3) for k, v in
                                                      r.fit_error_summary().items()},
                                                   "n_flipped": r.n_flipped}
    except Exception as e:  # noqa: BLE001 - reported in the table
        row["bspline"] = {"error": str(e)}
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--skip-100k", action="store_true")
    ap.add_argument("--only", default=None, help="cases whose name contains this text")
    ap.add_argument("--no-tradeoff", action="store_true", help="skip the control-point sweep")
    ap.add_argument("--write-100k", default=None,
                    help="write the opened 96 890-vertex b002 here (to time `la` on it) and stop")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    if args.write_100k:
        from cardiac_unfold.mesh.io import write_mesh
        from cardiac_unfold.prepare.cut import open_la
        from cardiac_unfold.prepare.mitral import read_mitral_plane
        from cardiac_unfold.prepare.volume import surface_from_labels

        m = surface_from_labels(B002 / "gt_noclip.mhd", edge_mm=0.35)
        write_mesh(open_la(m, labels=True, mv_plane=read_mitral_plane(B002 / "mitralplane.csv")).mesh,
                   args.write_100k)
        return 0
    rows = []
    for name, mesh in cases():
        if args.only and args.only not in name:
            continue
        rows.append(compare(name, mesh, tradeoff=not args.no_tradeoff and "open" not in name))
        print(json.dumps(rows[-1]), flush=True)
    if not args.skip_100k and B002.exists():
        from cardiac_unfold.prepare.cut import open_la
        from cardiac_unfold.prepare.mitral import read_mitral_plane
        from cardiac_unfold.prepare.volume import surface_from_labels
        from cardiac_unfold.unfold.bspline import unfold_la_bspline

        m = surface_from_labels(B002 / "gt_noclip.mhd", edge_mm=0.35)
        mesh = open_la(m, labels=True, mv_plane=read_mitral_plane(B002 / "mitralplane.csv")).mesh
        unfold_la_bspline(mesh)  # warm-up (imports, numba)
        t0 = time.perf_counter()
        r = unfold_la_bspline(mesh)
        big = {"n_vertices": mesh.n_vertices, "seconds": time.perf_counter() - t0,
               "timings": dict(r.timings), "fit_error_mm": r.fit_error_summary(),
               "n_flipped": r.n_flipped}
        print(json.dumps({"100k": big}), flush=True)
        rows.append({"100k": big})
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
