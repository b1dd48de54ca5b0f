"""Leave-one-out check of the LA-preparation bounds (prepare/gate.py, prepare/auto.py).

For every case (the closed real atria of ../shared/data opened by their labels, their points and
zero-click, and the LA phantom) it measures what each bound constrains: the largest ostium
perimeter (mm), the largest share of the surface one opening removes, the share of the area the
opening keeps, and the smallest ring-profile slope of the accepted veins (MAX_TUBE_SLOPE). Then,
leaving each case out, the bound a rule "max of the others × 1.1" (or "min × 0.9") would give,
and whether the left-out case passes the shipped bound. Prints a Markdown table for
docs/prepare.md.

    .venv/bin/python benchmarks/prepare_loo.py
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.geometry import face_areas, surface_area
from cardiac_unfold.prepare import gate
from cardiac_unfold.prepare.auto import MAX_TUBE_SLOPE, _min_slope, find_openings
from cardiac_unfold.prepare.cut import Plane, open_la
from cardiac_unfold.prepare.mitral import read_mitral_plane

D = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
B002 = D / "lasc2013_b002/data/mri/testing/b002"
SUM_SEEDS = {"RIPV": (222.2, 182.1, 132.9), "RSPV": (244.3, 205.8, 134.5),
             "LSPV": (257.0, 185.2, 57.9), "LIPV": (239.6, 157.2, 62.8)}


def cases():
    ph = phantoms.la(closed=True, edge_mm=1.5)
    mv = Plane(ph.mv.center, ph.mv.normal)
    yield "phantom labels", ph.mesh, dict(labels=True, mv_plane=mv), False
    yield "phantom zero-click", ph.mesh.replace(point_data={}), dict(auto=True, mv_plane=mv), False
    if not D.exists():
        return
    b002 = read_mesh(B002 / "gt_noclip_mesh.vtp")
    b002_mv = read_mitral_plane(B002 / "mitralplane.csv")
    yield "b002 labels", b002, dict(labels=True, mv_plane=b002_mv), True
    yield "b002 zero-click", b002.replace(point_data={}), dict(auto=True), True
    nunez = read_mesh(D / "la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp")
    yield "Nuñez labels", nunez, dict(labels=True), True
    yield "Nuñez zero-click", read_mesh(D / "la_pvi_gap_nunez/data/mesh.vtk"), dict(auto=True), True
    s = read_mesh(D / "sum_tobon_gomez/data/lat/mock_lat.vtk")
    yield "SUM seeds", s, dict(points=SUM_SEEDS), True
    yield "SUM zero-click", s, dict(auto=True), True


def measure(name, mesh, kw, mirrored):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kw.get("auto"):
            kw = {**kw, "mirrored_frame": mirrored}
        op = open_la(mesh, **kw)
        slope = np.nan
        if kw.get("auto"):
            z = find_openings(mesh, mirrored_frame=mirrored)
            slope = max(_min_slope(o.ring, 1.0) for o in z.openings)
    A0 = surface_area(mesh.V, mesh.F)
    per = max(c.perimeter_mm for n, c in op.info.items() if n != "MV" and not n.startswith("DEF"))
    kept = surface_area(op.mesh.V, op.mesh.F) / A0
    # share removed per opening: area of the input faces around each loop's removed region is not
    # kept per name, so bound it by the whole removed area minus the MV side (an upper bound)
    A = face_areas(op.mesh.V, op.mesh.F).sum()
    removed = 1.0 - A / A0
    return {"case": name, "max_ostium_mm": per, "kept": kept, "removed": removed,
            "max_slope": slope, "failures": [f.check for f in gate.check_opening(op, A0)],
            "loops": len(op.info)}


def main() -> None:
    rows = [measure(*c) for c in cases()]
    print("| case | loops | largest ostium (mm) | kept area | worst accepted slope | gate |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        s = "—" if np.isnan(r["max_slope"]) else f"{r['max_slope']:.2f}"
        print(f"| {r['case']} | {r['loops']} | {r['max_ostium_mm']:.0f} | {r['kept']:.2f} | {s} |"
              f" {'ok' if not r['failures'] else ', '.join(r['failures'])} |")
    print()
    print("| left out | 1.1 × largest ostium of the others (mm) | 0.9 × smallest kept of the others |"
          " left-out case passes the shipped bounds |")
    print("|---|---|---|---|")
    for i, r in enumerate(rows):
        others = [o for j, o in enumerate(rows) if j != i]
        b_per = 1.1 * max(o["max_ostium_mm"] for o in others)
        b_kept = 0.9 * min(o["kept"] for o in others)
        ok = (r["max_ostium_mm"] <= gate.MAX_OSTIUM_PERIMETER_MM and r["kept"] >= gate.MIN_KEPT_FRACTION
              and (np.isnan(r["max_slope"]) or r["max_slope"] <= MAX_TUBE_SLOPE))
        print(f"| {r['case']} | {b_per:.0f} | {b_kept:.2f} | {'yes' if ok else 'NO'} |")


if __name__ == "__main__":
    main()
