"""``cardiac-unfold lv LV_MESH --rv RV_MESH -o OUT``: the LV AHA bull's-eye (Ma et al. 2012)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import add_units, check_output, formatter, load, stage, write_json
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import write_mesh
from cardiac_unfold.unfold.aha import DEFAULT_APEX_CAP

HELP = """\
Map an LV surface onto the AHA bull's-eye (Ma et al. 2012 §2.1): long axis by PCA, a cubic
Bezier centre curve from the apex to the mitral centre, the two RV insertions in every
cross-section, and a warp that puts the septum on 120° between them. OUT is the LV surface with
point arrays aha_segment (1-16, or 1-17 with --segments 17), bullseye (unit disc: apex at the
centre, base at radius 1, anterior up, septum left, inferior down, lateral right) and
source_id, plus every input array.

Input: an LV surface and a separate RV surface (--rv), or one biventricular surface with a
per-vertex class array (--labels): the LV (RV) is every triangle whose three vertices carry
--lv-label (--rv-label), or a label volume (.nii .nii.gz .nrrd .mha .mhd): the LV blood pool
is the voxels labelled --lv-label, the RV those labelled --rv-label, each contoured into a surface
in patient mm (the LA preparation's surface extraction, edges ~--edge-mm). Both surfaces must be in one right-handed patient frame (LPS or RAS): a mirrored
mesh swaps anterior and inferior.

examples:
  cardiac-unfold lv heart_endo_lv.ply --rv heart_endo_rv.ply -o lv_bullseye.vtp \\
      --segments 17 --png bullseye.png --json bullseye.json
  cardiac-unfold lv heart.vtp --labels class --lv-label 3 --rv-label 4 -o lv.vtp --png be.png
  cardiac-unfold lv heart_labels.nii.gz --lv-label 1 --rv-label 3 -o lv.vtp --png be.png
  cardiac-unfold lv lv.vtp --rv rv.vtp -o lv_be.vtp --png scar.png --color scar --json segments.json
  cardiac-unfold lv lv.vtp --rv rv.vtp -o lv_be.vtp --veins cs_centrelines.vtp --leads leads.csv \\
      --scar scar --color wall_thickness --cmap YlOrRd --json crt.json --png crt.png

CRT overlays (Ma et al. 2012 §2.2, §4.1): --veins (centrelines or a vein surface) are mapped
point by point with the bull's-eye transform and re-triangulated in 2D (Delaunay, edge-length rule
sqrt(3) x --voxel-mm); --scar draws the 2D scar mesh and reports scar % per segment; --leads
(x,y,z[,id,t]) gives each electrode's u,v, segment, distance to the LV surface (flagged beyond
--far-mm) and, with --veins, the navigation error in mm to the nearest mapped vein.
"""


def add_parser(sub):
    p = sub.add_parser(
        "lv",
        help="LV AHA bull's-eye (16/17 segments) from LV + RV surfaces",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "mesh", metavar="LV_MESH", help="LV surface, or a biventricular surface with --labels"
    )
    p.add_argument("--rv", metavar="RV_MESH", help="RV surface (separate file)")
    p.add_argument(
        "--labels",
        metavar="ARRAY",
        help="point array of LV_MESH holding per-vertex classes (e.g. 'class')",
    )
    p.add_argument(
        "--lv-label",
        type=int,
        default=3,
        metavar="K",
        help="class of the LV surface with --labels (default: 3, Cobiveco's LV endocardium)",
    )
    p.add_argument(
        "--rv-label",
        type=int,
        default=4,
        metavar="K",
        help="class of the RV surface with --labels (default: 4, Cobiveco's RV endocardium)",
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="OUT", help="output mesh (.vtp recommended)"
    )
    p.add_argument(
        "--segments",
        type=int,
        choices=(16, 17),
        default=16,
        help="AHA model: 16, or 17 with the apical cap (default: 16)",
    )
    p.add_argument(
        "--radius",
        choices=("arclength", "bezier_t"),
        default="arclength",
        help="bull's-eye radius: normalised arc length along the centre curve (default;"
        " rings are equal thirds of the long axis) or the raw Bezier parameter",
    )
    p.add_argument(
        "--sections",
        type=int,
        default=24,
        metavar="N",
        help="cross-sections cut along the long axis (default: 24)",
    )
    p.add_argument(
        "--apex-cap",
        type=float,
        default=DEFAULT_APEX_CAP,
        metavar="R",
        help="radius of segment 17 as a fraction of the bull's-eye radius (default: 1/16)",
    )
    p.add_argument(
        "--max-rv-gap",
        type=float,
        default=30.0,
        metavar="MM",
        help="largest allowed distance between RV and LV in mm (default: 30)",
    )
    p.add_argument("--png", metavar="FILE", help="draw the bull's-eye plot (needs matplotlib)")
    p.add_argument(
        "--color",
        metavar="ARRAY",
        help="per-vertex point array to shade on the plot and average per segment",
    )
    p.add_argument(
        "--color-label", metavar="TEXT", help="colour-bar label (default: the array name)"
    )
    p.add_argument(
        "--cmap",
        default="viridis",
        metavar="NAME",
        help="matplotlib colour map for --color (default viridis; YlOrRd keeps blue veins apart)",
    )
    p.add_argument("--title", metavar="TEXT", help="plot title")
    p.add_argument(
        "--json",
        metavar="FILE",
        help="landmarks, axis, scale, insertions and per-segment counts/areas/means",
    )
    g = p.add_argument_group("CRT guidance overlays (Ma et al. 2012 §2.2, §4.1)")
    g.add_argument(
        "--veins",
        metavar="VEINS",
        help="coronary veins in the LV's space: centrelines (.vtp/.vtk lines, or .csv with"
        " x,y,z and optional branch) or a vein surface (any mesh format)",
    )
    g.add_argument(
        "--voxel-mm",
        type=float,
        metavar="MM",
        help="voxel size of the veins' source image: the 2D vein mesh drops Delaunay triangles"
        " with an edge longer than sqrt(3) x MM (default: the veins' median edge length)",
    )
    g.add_argument(
        "--veins-out",
        metavar="FILE",
        help="write the 2D vein mesh and mapped centrelines (.vtp; points u,v,0)",
    )
    g.add_argument(
        "--scar",
        metavar="ARRAY",
        help="binary (0/1) per-vertex scar array of the LV: 2D scar mesh on the plot, scar %% per"
        " segment in the JSON",
    )
    g.add_argument(
        "--leads",
        metavar="LEADS.csv",
        help="electrode positions (header x,y,z in mm, optional id and t): bull's-eye u,v,"
        " segment, distance to the LV surface; with --veins the navigation error in mm",
    )
    g.add_argument(
        "--lead-mapping",
        choices=("radial", "nearest"),
        default="radial",
        help="a lead's map position: the bull's-eye transform of the position itself, as for"
        " the veins (default), or the map position of the nearest LV surface point",
    )
    g.add_argument(
        "--far-mm",
        type=float,
        default=15.0,
        metavar="MM",
        help="flag leads farther than MM from the LV surface (default 15: one wall thickness)",
    )
    p.add_argument(
        "--edge-mm",
        type=float,
        default=1.5,
        metavar="MM",
        help="label volumes: target edge length of the contoured surfaces (default 1.5 mm)",
    )
    add_units(p)
    return p


def _inputs(args):
    from cardiac_unfold.prepare.volume import is_volume_path, read_label_volume, surface_from_labels
    from cardiac_unfold.unfold.lv import select_label

    if args.labels and args.rv:
        raise OptionError("--rv and --labels exclude each other: give an RV file or a class array")
    if is_volume_path(args.mesh):
        if args.rv or args.labels:
            raise OptionError(
                "a label volume holds both ventricles: give --lv-label and --rv-label, not --rv/--labels"
            )
        if args.lv_label == args.rv_label:
            raise OptionError(
                f"--lv-label and --rv-label are both {args.lv_label}; they must differ"
            )
        vol = read_label_volume(args.mesh)
        lv = surface_from_labels(vol, labels=[args.lv_label], edge_mm=args.edge_mm)
        rv = surface_from_labels(vol, labels=[args.rv_label], edge_mm=args.edge_mm)
        print(f"contoured {args.mesh}: LV {lv.n_vertices} vertices, RV {rv.n_vertices} vertices")
        return lv, rv
    mesh = load(args.mesh, args.units)
    if args.labels:
        if args.lv_label == args.rv_label:
            raise OptionError(
                f"--lv-label and --rv-label are both {args.lv_label}; they must differ"
            )
        return select_label(mesh, args.labels, args.lv_label), select_label(
            mesh, args.labels, args.rv_label
        )
    if not args.rv:
        raise OptionError(
            "no RV given: pass --rv RV_MESH, or --labels ARRAY for a biventricular mesh"
        )
    return mesh, load(args.rv, args.units)


def _color_values(mesh, name):
    if name not in mesh.point_data:
        have = (
            ", ".join(k for k in mesh.point_data if k not in ("aha_segment", "bullseye")) or "none"
        )
        raise OptionError(
            f"--color {name}: the LV mesh has no such point array (point arrays: {have})"
        )
    v = np.asarray(mesh.point_data[name])
    if v.ndim != 1 or v.dtype.kind not in "biuf":
        raise OptionError(
            f"--color {name}: expected one number per vertex, got shape {v.shape} {v.dtype}"
        )
    return v.astype(np.float64)


def run(args) -> int:
    from cardiac_unfold.unfold.lv import bullseye

    check_output(args.output, inputs=[args.mesh, args.rv, args.veins, args.leads])
    if args.png:
        check_output(args.png, kind="png")
    if args.json:
        check_output(args.json, kind="json")
    if args.png and args.color:
        import matplotlib

        if args.cmap not in matplotlib.colormaps:
            raise OptionError(
                f"--cmap {args.cmap}: no such matplotlib colour map (e.g. viridis, YlOrRd)"
            )
    if args.veins_out:
        check_output(args.veins_out, inputs=[args.mesh, args.rv, args.veins])
        if not args.veins:
            raise OptionError("--veins-out needs --veins")
    if args.voxel_mm is not None and not (np.isfinite(args.voxel_mm) and args.voxel_mm > 0):
        raise OptionError(f"--voxel-mm {args.voxel_mm:g}: expected a positive voxel size in mm")
    if not (np.isfinite(args.far_mm) and args.far_mm > 0):
        raise OptionError(f"--far-mm {args.far_mm:g}: expected a positive distance in mm")
    veins_in = _read_veins(args.veins, args.units) if args.veins else None
    leads_in = _read_leads(args.leads) if args.leads else None
    with stage(f"reading {Path(args.mesh).name}"):
        lv, rv = _inputs(args)
    values = _color_values(lv, args.color) if args.color else None
    if args.scar:
        _color_values(lv, args.scar)  # exists and is numeric (checked before the long step)
    with stage(f"bull's-eye of {lv.n_vertices:,} LV vertices"):
        res = bullseye(
            lv,
            rv,
            segments=args.segments,
            radius=args.radius,
            n_sections=args.sections,
            apex_cap=args.apex_cap,
            max_rv_gap_mm=args.max_rv_gap,
        )
    if values is not None:  # the LV may have lost its valve cap: take the output's array
        values = _color_values(res.mesh, args.color)
    overlays = _overlays(args, res, veins_in, leads_in)
    write_mesh(res.mesh, args.output)
    if args.veins_out:
        overlays["veins"].write(args.veins_out)
    if args.png:
        from cardiac_unfold.render.bullseye import plot_bullseye

        plot_bullseye(
            res,
            args.png,
            values=values,
            values_label=args.color_label or args.color,
            title=args.title,
            cmap=args.cmap,
            veins=overlays.get("veins"),
            scar=overlays.get("scar"),
            leads=overlays.get("leads"),
        )
    if args.json:
        d = res.to_dict()
        d["input"] = {
            "lv": args.mesh,
            "rv": args.rv,
            "labels": args.labels,
            "lv_label": args.lv_label if args.labels else None,
            "rv_label": args.rv_label if args.labels else None,
            "units": args.units,
        }
        if values is not None:
            d["color"] = args.color
            d["segment_statistics"] = res.statistics(values)
        if "veins" in overlays:
            d["veins"] = {"input": args.veins, **overlays["veins"].to_dict()}
        if "scar" in overlays:
            d["scar"] = {"array": args.scar, **overlays["scar"].to_dict()}
        if "leads" in overlays:
            lm = overlays["leads"]
            d["leads"] = lm.to_list()
            d["navigation_error_mm"] = lm.navigation_error()
            d["lead_mapping"] = lm.mapping
            d["far_mm"] = lm.far_mm
        write_json(args.json, d)
    n_valid = int(res.section_valid.sum())
    cap = (
        f"; closed LV: valve cap of {res.valve_cap_faces} triangles ({res.valve_cap_area_mm2:.0f}"
        " mm²) cut off first"
        if res.valve_cap_faces
        else ""
    )
    print(
        f"wrote {args.output}: {res.mesh.n_vertices} vertices, AHA {res.segments} segments;"
        f" apex-mitral {res.mm_per_unit:.1f} mm, RV insertions from {n_valid}"
        f" of {res.section_valid.size} sections; {res.n_flipped} flipped triangles{cap}"
    )
    _print_overlays(overlays)
    return 0


def _read_veins(path, units):
    from cardiac_unfold.mapping.lv_overlays import Polylines, read_veins

    if Path(path).suffix.lower() == ".csv":
        from cardiac_unfold.cli.locate import read_points_csv

        header, body, xyz = read_points_csv(path, ("x", "y", "z"))
        lower = [h.lower() for h in header]
        if "branch" in lower:
            labels = [r[lower.index("branch")] for r in body]
            names = list(dict.fromkeys(labels))  # first-appearance order
            lab = np.array([names.index(v) for v in labels])
            lines = [np.flatnonzero(lab == k) for k in range(len(names))]
        else:
            names, lines = ["1"], [np.arange(xyz.shape[0])]
        short = [n for n, ln in zip(names, lines) if ln.size < 2]
        if short:
            raise OptionError(f"--veins {path}: branch {short[0]!r} has one point; need ≥ 2")
        scale = {"mm": 1.0, "cm": 10.0, "m": 1000.0}[units]
        return Polylines(xyz * scale, tuple(lines), tuple(names))
    return read_veins(path, units=units)


def _read_leads(path):
    from cardiac_unfold.cli.locate import _is_float, read_points_csv

    header, body, xyz = read_points_csv(path, ("x", "y", "z"))
    lower = [h.lower() for h in header]
    ids = [r[lower.index("id")] for r in body] if "id" in lower else None
    t = None
    if "t" in lower:
        col = lower.index("t")
        try:
            t = np.array([float(r[col]) if r[col] else np.nan for r in body])
        except ValueError:
            bad = next(i for i, r in enumerate(body) if not _is_float(r[col]))
            raise OptionError(
                f"--leads {path}: line {bad + 2}, column 't': {body[bad][col]!r} is not a number"
            ) from None
    return xyz, ids, t


def _overlays(args, res, veins_in, leads_in) -> dict:
    if veins_in is None and leads_in is None and not args.scar:
        return {}
    from cardiac_unfold.mapping.lv_overlays import Navigator, map_veins, scar_overlay

    out: dict = {}
    nav = Navigator(res, far_mm=args.far_mm, mapping=args.lead_mapping)
    if veins_in is not None:
        out["veins"] = map_veins(nav, veins_in, voxel_mm=args.voxel_mm)
    if args.scar:
        out["scar"] = scar_overlay(res, _color_values(res.mesh, args.scar))
    if leads_in is not None:
        xyz, ids, t = leads_in
        out["leads"] = nav.locate(xyz, ids=ids, t=t, veins=out.get("veins"))
    return out


def _print_overlays(ov: dict) -> None:
    if "veins" in ov:
        vm = ov["veins"]
        print(
            f"veins: {vm.xyz.shape[0]} points, {len(vm.lines)} centrelines, 2D vein mesh of"
            f" {vm.triangles.shape[0]} triangles (edge rule {vm.threshold_mm:.2f} mm removed"
            f" {vm.n_removed_long} of {vm.n_delaunay}); {vm.n_beyond_rim} points beyond the rim"
        )
    if "scar" in ov:
        sc = ov["scar"]
        print(f"scar: {sc.area_mm2:.0f} mm² ({sc.percent:.1f} % of the LV)")
    if "leads" in ov:
        lm = ov["leads"]
        ne = lm.navigation_error()
        err = (
            f"; navigation error {ne['mean']:.2f} ± {ne['sd'] if ne['sd'] is not None else 0:.2f}"
            f" mm (n = {ne['n']})"
            if ne["n"]
            else ""
        )
        print(f"leads: {len(lm.ids)} mapped{err}")
        for i in np.flatnonzero(lm.far):
            print(
                f"  lead {lm.ids[i]} is {lm.distance_mm[i]:.1f} mm from the LV surface"
                f" (> {lm.far_mm:g} mm): flagged, not on this LV"
            )
