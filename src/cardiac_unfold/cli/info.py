"""``cardiac-unfold info MESH``: what is in a mesh file."""

from __future__ import annotations

import json

from cardiac_unfold.cli._common import _jsonable, add_units, formatter, load
from cardiac_unfold.mesh.checks import inspect_mesh

HELP = """\
Print vertex/triangle counts, surface area (mm²), bounding box (mm), connected components,
boundary loops (each loop's length in mm and vertex count), non-manifold elements and the
point/cell arrays with their ranges.

example:
  cardiac-unfold info ../shared/data/vampy_lasc_b003/models/atrium/atrium.vtp
  cardiac-unfold info la.vtp --json > la_info.json
"""


def add_parser(sub):
    p = sub.add_parser(
        "info",
        help="describe a mesh (counts, area, loops, arrays)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("mesh", metavar="MESH", help="mesh file (.vtk .vtp .vtu .ply .stl .obj)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    add_units(p)
    return p


def format_report(path: str, r) -> str:
    lines = [
        f"{path}",
        f"  vertices      {r.n_vertices}",
        f"  triangles     {r.n_faces}",
        f"  area          {r.area_mm2:.1f} mm²",
        "  bounding box  "
        + " × ".join(f"{hi - lo:.1f}" for lo, hi in zip(r.bbox_min_mm, r.bbox_max_mm))
        + f" mm  (min {tuple(round(x, 1) for x in r.bbox_min_mm)}, max {tuple(round(x, 1) for x in r.bbox_max_mm)})",
        f"  components    {r.n_components}"
        + (
            f"  (triangles: {', '.join(map(str, r.component_faces[:8]))})"
            if r.n_components > 1
            else ""
        ),
        f"  Euler char.   {r.euler_characteristic}",
        f"  boundary loops {len(r.loops)}",
    ]
    for i, lp in enumerate(r.loops):
        c = ", ".join(f"{x:.1f}" for x in lp.centroid_mm)
        lines.append(
            f"    loop {i}: {lp.n_vertices} vertices, {lp.length_mm:.1f} mm, centroid ({c})"
        )
    defects = {
        "non-manifold edges": r.n_nonmanifold_edges,
        "non-manifold vertices": r.n_nonmanifold_vertices,
        "inconsistently oriented edges": r.n_inconsistent_edges,
        "degenerate triangles": r.n_degenerate_faces,
        "duplicate triangles": r.n_duplicate_faces,
        "unreferenced vertices": r.n_unreferenced_vertices,
    }
    found = [f"{v} {k}" for k, v in defects.items() if v]
    lines.append("  defects       " + (", ".join(found) if found else "none"))
    for kind, arrays in (("point", r.point_arrays), ("cell", r.cell_arrays)):
        for name, a in arrays.items():
            shape = "×".join(map(str, a["shape"]))
            rng = (
                f"[{a['min']:.6g}, {a['max']:.6g}]"
                if a["min"] is not None
                else "(no finite values)"
            )
            nan = f", {a['n_nan']} NaN" if a.get("n_nan") else ""
            lines.append(f"  {kind} array   {name} {a['dtype']} {shape} {rng}{nan}")
    return "\n".join(lines)


def run(args) -> int:
    mesh = load(args.mesh, args.units)
    r = inspect_mesh(mesh)
    if args.json:
        print(json.dumps({"file": args.mesh, **r.to_dict()}, indent=2, default=_jsonable))
    else:
        print(format_report(args.mesh, r))
    return 0
