"""Leave-one-out check of the LA-preparation bounds (prepare/gate.py, prepare/auto.py).

For every case (the closed real atria of ../shared/data opened by their labels, their points and
zero-click, and the LA phantom) it measures what each bound constrains: the largest ostium
perimeter (mm), the largest share of the surface one opening removes, the share of the area the
opening keeps, and the smallest ring-profile slope of the accepted veins (MAX_TUBE_SLOPE). Then,
leaving each case out, the bound a rule "max of the others × 1.1" (or "min × 0.9") would give,
and whether the left-out case passes the shipped bound. Prints a Markdown table for
docs/prepare.md.

Second part, the ring rule of zero-click (``OstiumFinder(weak_flare_slope=...)`` and
``auto.MAX_TUBE_SLOPE``): on every LA phantom variant and every labelled real atrium (b002 mesh,
b002 label volume, Nuñez), the protrusion rings for each pair of values on a grid; per case the
openings missed (no ring within 5 mm of a constructed ostium / label-border centre) and the extra
rings (near no opening). Leaving each case out: the values with the fewest misses + extras on
the others, whether the shipped pair is among them, and the left-out case at the shipped pair
(the tube threshold is the middle of the gap between the real veins' slopes and the caps' —
first table).

    .venv/bin/python benchmarks/prepare_loo.py            # both parts (~15 min on a quiet box)
    .venv/bin/python benchmarks/prepare_loo.py --rings    # the ring rule only
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.anatomy import LASC_LABELS
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.geometry import face_areas, surface_area
from cardiac_unfold.prepare import gate
from cardiac_unfold.prepare.auto import MAX_TUBE_SLOPE, find_openings, min_slope, protrusion_rings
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
            slope = max(min_slope(o.ring, 1.0) for o in z.openings)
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


#: weak_flare_slope values (0.85 = the finder's flare_slope: no weaker retry) × MAX_TUBE_SLOPE
WEAK_FLARE_SLOPES = (0.75, 0.80, 0.85)
TUBE_SLOPES = (0.4, 0.5, 0.6)


def label_openings(mesh) -> dict:
    """Name → centre of the label border of each labelled vein / LAA (mm)."""
    lab = np.rint(mesh.point_data["autolabels"]).astype(int)
    out = {}
    for nm in ("LSPV", "LIPV", "RSPV", "RIPV", "LAA"):
        L = LASC_LABELS[nm]
        b = np.unique(mesh.F[(lab[mesh.F] == L).any(axis=1) & (lab[mesh.F] != L).any(axis=1)])
        if b.size:
            out[nm] = mesh.V[b].mean(axis=0)
    return out


def ring_cases():
    """(name, closed mesh without labels, name → true opening centre in mm)."""
    for v in phantoms.LA_VARIANTS:
        ph = phantoms.la(closed=True, edge_mm=1.5, variant=v)
        truth = {k: o.center for k, o in ph.ostia.items()}
        if v.common_left_trunk:  # both left veins leave through the trunk's one ostium
            truth.pop("LIPV")
            truth["LCPV"] = truth.pop("LSPV")
        yield f"phantom {v.name}", ph.mesh.replace(point_data={}), truth
    if not D.exists():
        return
    from cardiac_unfold.prepare.volume import surface_from_labels

    for name, mesh in (("b002 mesh", read_mesh(B002 / "gt_noclip_mesh.vtp")),
                       ("b002 volume", surface_from_labels(B002 / "gt_noclip.mhd")),
                       ("Nuñez", read_mesh(D / "la_pvi_gap_nunez/data/output_example/"
                                            "mesh_autolabels.vtp"))):
        yield name, mesh.replace(point_data={}), label_openings(mesh)


def score_rings(mesh, truth, flare, tube) -> dict:
    from cardiac_unfold.prepare.ostia import OstiumFinder

    finder = OstiumFinder(mesh, weak_flare_slope=flare)
    _, rings, _, _ = protrusion_rings(mesh, finder, max_tube_slope=tube)
    C = np.array([r.centroid for r in rings]).reshape(-1, 3)
    err, used = {}, set()
    for nm, c in truth.items():
        d = np.linalg.norm(C - c, axis=1) if len(C) else np.array([np.inf])
        j = int(np.argmin(d))
        err[nm] = float(d[j])
        if d[j] < 5.0:
            used.add(j)
    return {"miss": sum(e >= 5.0 for e in err.values()), "extra": len(rings) - len(used),
            "mean": float(np.mean([min(e, 30.0) for e in err.values()])), "err": err}


def ring_rule_loo() -> None:
    grid = [(f, t) for f in WEAK_FLARE_SLOPES for t in TUBE_SLOPES]
    table = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, mesh, truth in ring_cases():
            table[name] = {g: score_rings(mesh, truth, *g) for g in grid}
    names = list(table)
    from cardiac_unfold.prepare.ostia import WEAK_FLARE_SLOPE

    shipped = (WEAK_FLARE_SLOPE, MAX_TUBE_SLOPE)
    print("| left out | best on the others: weak_flare_slope | MAX_TUBE_SLOPE | shipped among them |"
          " left-out case at the shipped values: missed | extra | largest distance (mm) |")
    print("|---|---|---|---|---|---|---|")
    for c in names:
        cost = {g: sum(table[o][g]["miss"] + table[o][g]["extra"] for o in names if o != c)
                for g in grid}
        best = [g for g in grid if cost[g] == min(cost.values())]
        fl = sorted({g[0] for g in best})
        ts = sorted({g[1] for g in best})
        r = table[c][shipped]
        print(f"| {c} | {fl[0]:.2f}–{fl[-1]:.2f} | {ts[0]:.1f}–{ts[-1]:.1f} |"
              f" {'yes' if shipped in best else 'NO'} | {r['miss']} | {r['extra']} |"
              f" {max(r['err'].values()):.1f} |")
    print()
    print("| case | " + " | ".join(f"{f:.2f}/{t:.1f}" for f, t in grid) + " |")
    print("|---|" + "---|" * len(grid))
    for c in names:
        print(f"| {c} | " + " | ".join(f"{table[c][g]['miss']}+{table[c][g]['extra']}"
                                       for g in grid) + " |")


def main() -> None:
    import sys

    if "--rings" in sys.argv[1:]:
        ring_rule_loo()
        return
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
    print()
    ring_rule_loo()


if __name__ == "__main__":
    main()
