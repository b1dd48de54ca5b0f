"""``cardiac-unfold phantom NAME -o FILE``: write a synthetic shape with known geometry."""

from __future__ import annotations

from cardiac_unfold.cli._common import check_output, formatter
from cardiac_unfold.mesh import write_mesh

HELP = """\
Write one of the built-in phantoms (millimetres). Regular shapes from Karim et al. 2014 §2.2.1
(hemisphere, paraboloid, truncated_ellipsoid), planar disc and square (their unfold must reproduce
them exactly), an LA phantom (closed, or opened at the mitral valve with holes at the four pulmonary
veins and the appendage; point array 'autolabels' with the LASC convention) and an LV + RV pair
whose RV insertions are known (LV point arrays 'true_aha_16', 'true_aha_17').

examples:
  cardiac-unfold phantom la_open -o la.vtp
  cardiac-unfold phantom hemisphere --resolution 20000 -o hemi.vtp
  cardiac-unfold phantom lv -o lv.vtp && cardiac-unfold phantom rv -o rv.vtp
  cardiac-unfold phantom carto_la -o carto_export/      # a synthetic CARTO 3 export folder:
                                   # closed LA with bipolar/unipolar/LAT, a low-voltage patch,
                                   # mapping points and a catheter trace (carto_la_rough: with
                                   # zero-area and duplicate triangles and a non-manifold vertex)
"""

#: phantoms written as a CARTO 3 export folder (cardiac_unfold.io.synthetic)
CARTO_PHANTOMS = ("carto_la", "carto_la_rough")


def add_parser(sub):
    from cardiac_unfold.phantoms import PHANTOM_NAMES

    p = sub.add_parser(
        "phantom",
        help="write a synthetic shape with known geometry",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("name", metavar="NAME", choices=(*PHANTOM_NAMES, *CARTO_PHANTOMS),
                   help=", ".join((*PHANTOM_NAMES, *CARTO_PHANTOMS)))
    p.add_argument(
        "-o", "--output", required=True, metavar="FILE", help="output mesh (.vtp recommended)"
    )
    p.add_argument(
        "--resolution",
        type=float,
        default=None,
        help="approximate vertex count (regular shapes, LV/RV) or edge length in mm (LA)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="random seed of the irregular sampling (default 0)"
    )
    return p


def run(args) -> int:
    from cardiac_unfold.phantoms import make_phantom

    if args.name in CARTO_PHANTOMS:
        return _carto(args)
    out = check_output(args.output)
    mesh = make_phantom(args.name, resolution=args.resolution, seed=args.seed)
    write_mesh(mesh, out)
    print(f"wrote {out}: {mesh.n_vertices} vertices, {mesh.n_faces} triangles (mm)")
    if args.name == "la_closed":
        from cardiac_unfold.phantoms import la

        mv = la(closed=True, edge_mm=args.resolution or 1.5, seed=args.seed).mv
        plane = ",".join(f"{x:.3f}" for x in mv.center) + ":" + ",".join(f"{x:.4f}" for x in mv.normal)
        print(f"  its mitral valve: cardiac-unfold la {out} --labels --mv-plane={plane} -o OUT.vtp")
    return 0


def _carto(args) -> int:
    from pathlib import Path

    from cardiac_unfold.errors import InputFileError
    from cardiac_unfold.io.synthetic import mapping_la, write_carto_export

    out = Path(args.output)
    if not out.parent.exists():
        raise InputFileError(f"output folder's parent '{out.parent}' does not exist; create it first")
    if out.exists() and not out.is_dir():
        raise InputFileError(f"output '{out}' is a file; {args.name} writes a CARTO export folder")
    study = mapping_la(edge_mm=args.resolution or 2.0, rough=args.name.endswith("_rough"), seed=args.seed)
    write_carto_export(study, out)
    faults = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in study.n_faults.items()) or "none"
    print(f"wrote {out}/: CARTO 3 export, map 1-LA ({study.mesh.n_vertices} vertices,"
          f" {study.mesh.n_faces} triangles; faults: {faults}), {len(study.points)} points,"
          f" {len(study.trace)} trace positions")
    return 0
