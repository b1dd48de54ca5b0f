"""``cardiac-unfold prepare IN -o OUT``: open a closed LA (mesh or label volume) at the MV and veins."""

from __future__ import annotations

import warnings
from pathlib import Path

from cardiac_unfold.cli._common import (
    add_units,
    check_output,
    formatter,
    load,
    parse_xyz,
    stage,
    write_json,
)
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, write_mesh

D = "../shared/data"
HELP = f"""\
Open a closed left atrium at the mitral valve (the outer rim of the unfold) and at the four
pulmonary veins and the appendage (one labelled hole each), ready for 'cardiac-unfold la'.

IN is a closed LA surface (.vtk .vtp .vtu .ply .stl .obj) or a label volume (.nii .nii.gz .nrrd
.mha .mhd); a volume is contoured first (marching cubes, Taubin smoothing, ~--edge-mm edges) and
its labels carried to the vertices as 'autolabels' (LASC: 36 body, 37 LAA, 76 RIPV, 77 RSPV,
78 LIPV, 79 LSPV).

The veins and the appendage are cut by one of
  --labels                 at their label borders (default when IN has 'autolabels')
  --pv NAME:X,Y,Z          at the ostium found from a point on or in the vein (mm), anywhere from
                           the ostium to its far end (geodesic rings; see docs/prepare.md)
  --cut NAME:PX,PY,PZ:NX,NY,NZ
                           by a plane, the side the normal points to is removed (only the part
                           connected to that vein)
NAME is LSPV, LIPV, RSPV, RIPV or LAA (--pv and --cut can be mixed, one per name). The MV is cut
by --mv-plane (a point and the normal into the ventricle, or a file like LASC's mitralplane.csv:
line 1 normal, line 2 point, line 3 insideout flag) or found automatically opposite the veins.

OUT keeps the input's vertices (point array 'source_id' maps back) and arrays and adds 'ostium'
(int32 per vertex: 1 MV, 2 LSPV, 3 LIPV, 4 RSPV, 5 RIPV, 6 LAA, 7 other hole, 0 elsewhere).
--json writes each loop's name, centroid (mm), normal, perimeter (mm) and vertices.

examples:
  cardiac-unfold prepare {D}/lasc2013_b002/data/mri/testing/b002/gt_noclip.mhd \\
      --mv-plane {D}/lasc2013_b002/data/mri/testing/b002/mitralplane.csv -o b002_open.vtp
  cardiac-unfold prepare {D}/lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp --labels \\
      -o b002_open.vtp --json b002_open.json
  cardiac-unfold prepare {D}/sum_tobon_gomez/data/lat/mock_lat.vtk -o sum_open.vtp \\
      --pv RIPV:222.2,182.1,132.9 --pv RSPV:244.3,205.8,134.5 \\
      --pv LSPV:257.0,185.2,57.9 --pv LIPV:239.6,157.2,62.8
  cardiac-unfold prepare {D}/la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp -o nunez_open.vtp
"""


def add_cut_options(p, *, mv_near: bool = True) -> None:
    """The options that say how to open a closed LA (shared by ``prepare`` and ``la``)."""
    p.add_argument("--labels", action="store_true",
                   help="cut the veins and LAA at their 'autolabels' borders")
    p.add_argument("--pv", action="append", default=[], metavar="NAME:X,Y,Z",
                   help="a point on or in a vein / the LAA (repeatable)")
    p.add_argument("--cut", action="append", default=[], metavar="NAME:PX,PY,PZ:NX,NY,NZ",
                   help="a cutting plane for a vein / the LAA (repeatable)")
    p.add_argument("--mv-plane", metavar="PX,PY,PZ:NX,NY,NZ|FILE",
                   help="the MV plane (normal into the ventricle) or a mitralplane.csv file;"
                   " default: automatic")
    if mv_near:
        p.add_argument("--mv-near", metavar="X,Y,Z",
                       help="automatic MV: a point on or near the valve that sets its direction")
    p.add_argument("--edge-mm", type=float, default=1.0, metavar="MM",
                   help="label volumes: target edge length of the surface (default 1.0 mm)")
    p.add_argument("--max-distance", type=float, default=15.0, metavar="MM",
                   help="--pv: how far a point may be from the surface (default 15 mm)")
    p.add_argument("--mirrored-frame", action="store_true",
                   help="zero-click / geometric naming: the coordinates are a mirrored"
                   " (left-handed) frame, e.g. a volume whose direction matrix was lost; superior"
                   " and inferior veins swap (default: a right-handed patient frame, LPS/RAS)")
    p.add_argument("--force", action="store_true",
                   help="write the result even when it fails its plausibility check"
                   " (docs/prepare.md); the failed checks are still reported")


def wants_opening(args) -> bool:
    """True when the options ask for the LA to be opened (cut options given)."""
    return bool(args.labels or args.pv or args.cut or args.mv_plane)


def load_surface(args):
    """The input as a surface: a mesh file, or a label volume contoured first."""
    from cardiac_unfold.prepare.volume import is_volume_path, surface_from_labels

    if is_volume_path(args.input):
        mesh = surface_from_labels(args.input, edge_mm=args.edge_mm)
        print(f"contoured {args.input}: {mesh.n_vertices} vertices, {mesh.n_faces} triangles")
        return mesh
    mesh = load(args.input, args.units)
    if args.edge_mm != 1.0:
        warnings.warn("--edge-mm applies to label volumes; a mesh keeps its own vertices",
                      CardiacUnfoldWarning, stacklevel=1)
    return mesh


def open_from_args(args, mesh, *, fill_holes_below_mm: float = 15.0):
    """Run :func:`cardiac_unfold.prepare.cut.open_la` with the options of :func:`add_cut_options`."""
    from cardiac_unfold.prepare.cut import open_la, parse_named_plane, parse_named_point
    from cardiac_unfold.prepare.mitral import parse_mv_plane

    points, planes = {}, {}
    for text in args.pv:
        name, p = parse_named_point(text)
        if name in points:
            raise OptionError(f"--pv {name} given twice; one point per vein")
        points[name] = p
    for text in args.cut:
        name, pl = parse_named_plane(text)
        if name in planes:
            raise OptionError(f"--cut {name} given twice; one plane per vein")
        planes[name] = pl
    mv_plane = parse_mv_plane(args.mv_plane) if args.mv_plane else None
    near = getattr(args, "mv_near", None)
    mv_near = parse_xyz(near, what="--mv-near") if near else None
    labels = args.labels
    auto = False
    if not (labels or points or planes):
        # labels when the mesh has them, else zero-click: the veins from the shape alone
        labels = "autolabels" in mesh.point_data
        auto = not labels
    return open_la(mesh, labels=labels, planes=planes, points=points, mv_plane=mv_plane,
                   mv_near=mv_near, fill_holes_below_mm=fill_holes_below_mm,
                   max_distance_mm=args.max_distance, auto=auto,
                   mirrored_frame=getattr(args, "mirrored_frame", False))


def print_loops(op) -> None:
    for c in op.info.values():
        cen = ", ".join(f"{x:.1f}" for x in c.centroid)
        conf = f", confidence {c.confidence:.2f}" if c.confidence < 1 else ""
        print(f"  {c.name:<7} {c.perimeter_mm:6.1f} mm  centroid ({cen})  [{c.method}{conf}]")
    for a in op.actions:
        print(f"  note: {a}")


def add_parser(sub):
    p = sub.add_parser("prepare", help="open a closed LA (mesh or label volume) at the MV, veins, LAA",
                       description=HELP, formatter_class=formatter)
    p.add_argument("input", metavar="IN", help="closed LA mesh or label volume")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="opened mesh (.vtp recommended)")
    add_cut_options(p)
    p.add_argument("--json", metavar="SIDECAR", help="write the loops (names, centroids, normals,"
                   " perimeters, vertices) as JSON")
    p.add_argument("--fill-holes-below", type=float, default=15.0, metavar="MM",
                   help="fill leftover holes shorter than this (default 15 mm)")
    add_units(p)
    return p


def run(args) -> int:
    out = check_output(args.output, inputs=[args.input])
    if args.json:
        check_output(args.json, kind="json")
    with stage(f"reading {Path(args.input).name}"):
        mesh = load_surface(args)
    from cardiac_unfold.mesh.geometry import surface_area
    from cardiac_unfold.prepare import gate

    with stage("opening the LA at its veins and the MV"):
        op = open_from_args(args, mesh, fill_holes_below_mm=args.fill_holes_below)
    failures = gate.check_opening(op, surface_area(mesh.V, mesh.F))
    gate.enforce(failures, force=args.force)
    write_mesh(op.mesh, out)
    print(f"wrote {out}: {op.mesh.n_vertices} vertices, {op.mesh.n_faces} triangles,"
          f" {len(op.info)} loops")
    print_loops(op)
    for f in failures:
        print(f"  failed check (--force): {f.message}")
    if args.json:
        write_json(args.json, {"input": args.input, "output": str(out), **op.to_dict(),
                               "plausibility": gate.summary(failures)})
        print(f"wrote {args.json}")
    return 0
