"""Make docs/img/lv_overlays_geo2.png: the Cobiveco geo2 bull's-eye with a synthetic coronary vein
tree and scar patch generated on its epicardium, pacing leads in the veins, and the LV wall
thickness as the scalar map. Reads ../shared/data in place (run from the repository root):

    .venv/bin/python docs/scripts/lv_overlays_geo2.py

The veins are drawn where a cardiologist expects them, as lines of constant bull's-eye angle
(lateral, anterolateral, inferolateral/posterior branches, the anterior interventricular vein
just lateral of the anterior RV insertion) and the coronary sinus as an arc round the inferior
base; each point is taken on the endocardium (2D → 3D through the map) and moved to the nearest
point of the epicardium (``heart_epi.ply``), so the veins lie on the real epicardium, 6–12 mm
off the LV surface. The scar is the endocardial patch within 14 mm of a mid inferolateral point;
the scalar is the wall thickness (to the epicardium, or to the RV endocardium across the septum).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from cardiac_unfold.mapping.locate import SurfaceLocator, UnfoldMap
from cardiac_unfold.mapping.lv_overlays import Navigator, Polylines, map_veins, scar_overlay
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.render.bullseye import plot_bullseye
from cardiac_unfold.unfold.lv import bullseye

G = Path("../shared/data/cobiveco_biv/examples/geo2")


def _branch(um, epi, phi_deg, r0, r1, n=120):
    """Endocardial points along a curve of the map (angle φ, radius r0 → r1), moved to the
    nearest epicardial point; resampled every ~1 mm."""
    t = np.linspace(0.0, 1.0, n)
    phi = np.radians(
        np.interp(t, [0, 1], np.atleast_1d(phi_deg) if np.ndim(phi_deg) else [phi_deg, phi_deg])
    )
    r = r0 + (r1 - r0) * t
    xyz = um.to_xyz(np.c_[r * np.cos(phi), r * np.sin(phi)]).xyz
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    P = epi.nearest(xyz).point
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    s = np.linspace(0.0, arc[-1], max(2, int(arc[-1])))
    return np.stack([np.interp(s, arc, P[:, k]) for k in range(3)], axis=1)


def main(out="docs/img/lv_overlays_geo2.png") -> int:
    if not G.is_dir():
        print(f"{G} not found: run from the repository root next to ../shared/data")
        return 1
    lv = read_mesh(G / "heart_endo_lv.ply")
    rv = read_mesh(G / "heart_endo_rv.ply")
    epi_mesh = read_mesh(G / "heart_epi.ply")
    res = bullseye(lv, rv, segments=17)
    um = UnfoldMap(res.mesh.V, res.mesh.F, res.uv)
    epi = SurfaceLocator(epi_mesh.V, epi_mesh.F)
    branches = {
        "AIV": (112.0, 0.25, 0.97),  # anterior interventricular vein, lateral of the insertion
        "anterolateral": (35.0, 0.35, 0.97),
        "lateral": (-5.0, 0.3, 0.97),
        "posterolateral": (-45.0, 0.3, 0.97),
        "CS": ((-165.0, -20.0), 0.955, 0.955),  # round the inferior base
    }
    lines, names = [], []
    for name, (phi, r0, r1) in branches.items():
        lines.append(_branch(um, epi, phi, r0, r1))
        names.append(name)
    off = np.cumsum([0] + [len(c) for c in lines])
    veins = Polylines(
        np.vstack(lines), tuple(np.arange(off[i], off[i + 1]) for i in range(len(lines))), names
    )
    nav = Navigator(res)
    vm = map_veins(nav, veins, voxel_mm=1.0)
    # scar: endocardial vertices within 14 mm of the mid inferolateral wall
    c = um.to_xyz([[0.55 * np.cos(np.radians(-60)), 0.55 * np.sin(np.radians(-60))]]).xyz[0]
    scar = np.linalg.norm(res.mesh.V - c, axis=1) < 14.0
    sc = scar_overlay(res, scar)
    # wall thickness: distance from each endocardial vertex to the epicardium, or across the
    # septum to the RV endocardium where that is nearer (mm)
    thick = np.minimum(
        epi.nearest(res.mesh.V).distance_mm,
        SurfaceLocator(rv.V, rv.F).nearest(res.mesh.V).distance_mm,
    )
    # leads: LV lead tip and ring in the lateral branch, one in the posterolateral branch, a CS
    # electrode, and one stray position 40 mm outside the heart (flagged)
    lat, pl, cs = lines[2], lines[3], lines[4]
    L = np.vstack(
        [lat[len(lat) // 2], lat[len(lat) * 3 // 4], pl[len(pl) * 2 // 3], cs[len(cs) * 2 // 3]]
    )
    stray = res.base_center + 40.0 * res.axis
    leads = nav.locate(np.vstack([L, stray]), ids=["LV1", "LV2", "PL", "CS", "stray"], veins=vm)
    plot_bullseye(
        res,
        out,
        values=thick,
        values_label="LV wall thickness (mm)",
        cmap="YlOrRd",
        vmin=2.0,
        vmax=14.0,
        title="Cobiveco geo2: coronary veins, scar, pacing leads (synthetic) on wall thickness",
        veins=vm,
        scar=sc,
        leads=leads,
        dpi=160,
    )
    summary = {
        "n_flipped": res.n_flipped,
        "veins": vm.to_dict(),
        "scar": sc.to_dict(),
        "leads": leads.to_list(),
        "navigation_error_mm": leads.navigation_error(),
        "wall_thickness_mm": {"median": float(np.median(thick)), "max": float(thick.max())},
    }
    json.dump(summary, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:]))
