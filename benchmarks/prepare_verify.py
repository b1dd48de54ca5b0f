"""Every real atrium of ../shared/data through the LA pipeline, each way it can be opened.

Closed atria (b002 mesh and label volume, Nuñez, SUM): opened by labels, by points (one per vein
at the far end of its label region, or SUM's own seeds) and zero-click (labels removed); open
atria (b003, the five shape-cohort LAs, the four-chamber LA, b002's and SUM's standardised
meshes): their holes named from geometry. Each opening is unfolded with the default options and
the standard layout. Reported per run: loops, the largest distance of a PV/LAA loop centre from
the label opening of the same name (mm, where labels exist), whether the outer boundary is the
MV, the gate, quadrants, flipped triangles. Prints a Markdown table (docs/prepare.md).

    .venv/bin/python benchmarks/prepare_verify.py
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import numpy as np

from cardiac_unfold.anatomy import LASC_LABELS
from cardiac_unfold.errors import CardiacUnfoldError
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.geometry import surface_area
from cardiac_unfold.prepare import gate
from cardiac_unfold.prepare.cut import open_la
from cardiac_unfold.prepare.mitral import read_mitral_plane
from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard

ROOT = Path(__file__).resolve().parents[1]
D = ROOT / ".." / "shared" / "data"
B002 = D / "lasc2013_b002/data/mri/testing/b002"
SUM_SEEDS = {"RIPV": (222.2, 182.1, 132.9), "RSPV": (244.3, 205.8, 134.5),
             "LSPV": (257.0, 185.2, 57.9), "LIPV": (239.6, 157.2, 62.8)}
PV = ("LSPV", "LIPV", "RSPV", "RIPV")


def far_ends(mesh):
    """One point per labelled vein/LAA: its vertex farthest from the label's border centre."""
    lab = np.rint(mesh.point_data["autolabels"]).astype(int)
    out = {}
    for nm in (*PV, "LAA"):
        vv = np.flatnonzero(lab == LASC_LABELS[nm])
        if vv.size:
            border = np.unique(mesh.F[(lab[mesh.F] == LASC_LABELS[nm]).any(axis=1)
                                      & (lab[mesh.F] != LASC_LABELS[nm]).any(axis=1)])
            c = mesh.V[border].mean(axis=0)
            out[nm] = mesh.V[vv[np.argmax(np.linalg.norm(mesh.V[vv] - c, axis=1))]]
    return out


def closed_cases():
    b002 = read_mesh(B002 / "gt_noclip_mesh.vtp")
    mv = read_mitral_plane(B002 / "mitralplane.csv")
    yield "b002 mesh", b002, dict(mv_plane=mv), True
    from cardiac_unfold.prepare.volume import surface_from_labels

    yield "b002 volume", surface_from_labels(B002 / "gt_noclip.mhd"), dict(mv_plane=mv), True
    yield ("Nuñez", read_mesh(D / "la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp"),
           {}, True)
    yield "SUM", read_mesh(D / "sum_tobon_gomez/data/lat/mock_lat.vtk"), {}, True


OPEN = [
    ("b003", "vampy_lasc_b003/models/atrium/atrium.vtp", True),
    *[(f"shape {i}", f"lsprior_la_shapes/LA_with_fibers_{i}.vtk", False) for i in range(1, 6)],
    ("four-chamber LA", "pyansys_heart_la/la_endo.vtk", False),
    ("b002 gt_std", "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp", True),
    ("SUM atlas", "sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk", True),
]


def run_unfold(mesh, mirrored):
    res, lay = unfold_la_standard(mesh, mirrored_frame=mirrored, keep_largest=True)
    return res, lay


def main() -> None:
    rows = []
    truth = json.loads((ROOT / "tests/data/open_la_names.json").read_text())["cases"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, mesh, kw, mirrored in closed_cases():
            has_labels = "autolabels" in mesh.point_data
            ref = open_la(mesh, labels=True, **kw) if has_labels else None
            modes = []
            if has_labels:
                modes.append(("labels", dict(labels=True)))
                modes.append(("points", dict(points=far_ends(mesh))))
            else:
                modes.append(("points", dict(points=SUM_SEEDS)))
            modes.append(("zero-click", dict(auto=True, mirrored_frame=mirrored)))
            for mode, extra in modes:
                m = mesh.replace(point_data={}) if mode == "zero-click" else mesh
                t0 = time.perf_counter()
                try:
                    op = open_la(m, **kw, **extra)
                    fails = gate.check_opening(op, surface_area(m.V, m.F))
                    res, lay = run_unfold(op.mesh, mirrored)
                    fails += gate.check_layout(lay)
                except CardiacUnfoldError as exc:
                    rows.append((name, mode, f"error: {exc}"[:90], "", "", "", "", ""))
                    continue
                dist = ""
                if ref is not None:
                    d = [np.linalg.norm(op.info[n].centroid - ref.info[n].centroid)
                         for n in (*PV, "LAA") if n in op.info and n in ref.info]
                    dist = f"{max(d):.1f}" if d else ""
                outer = set(op.mesh.point_data["ostium"][res.rim].tolist()) == {1}
                loops = " ".join(k for k in op.info)
                rows.append((name, mode, loops, dist, "yes" if outer else "NO",
                             "ok" if not fails else ",".join(f.check for f in fails),
                             str(res.n_flipped), f"{time.perf_counter() - t0:.1f}"))
        for name, path, mirrored in OPEN:
            mesh = read_mesh(D / path)
            t0 = time.perf_counter()
            res, lay = run_unfold(mesh, mirrored)
            names = hole_names(res, mirrored_frame=mirrored)
            tr = {tuple(lp["centroid_mm"]): lp["name"] for lp in truth.get(path, {}).get("loops", [])}
            agree = ""
            if tr:
                ok = [tr[min(tr, key=lambda k: np.linalg.norm(np.subtract(k, h.centroid_mm)))] == n
                      for h, n in zip(res.holes, names) if n]
                agree = f"{sum(ok)}/{len(ok)} as by eye"
            rows.append((name, "open, geometry names", " ".join(n or "-" for n in names), agree,
                         "yes", "ok" if lay.quadrants_ok else "quadrants", str(res.n_flipped),
                         f"{time.perf_counter() - t0:.1f}"))
    print("| atrium | opened by | loops / names | max Δ to labels (mm) | MV outer | gate | flips | s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
