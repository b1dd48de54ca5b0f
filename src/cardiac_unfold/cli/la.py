"""``cardiac-unfold la MESH -o OUT``: flatten a left atrium opened at the mitral valve."""

from __future__ import annotations

import sys
from pathlib import Path

from cardiac_unfold.anatomy import LASC_LABELS
from cardiac_unfold.cli._common import (
    add_units,
    check_output,
    formatter,
    load,
    parse_xyz,
    stage,
    write_json,
)
from cardiac_unfold.mesh import write_mesh

HELP = """\
Flatten an LA surface opened at the mitral valve (MV) onto a square or a disc (Karim et al. 2014):
the MV rim (the longest boundary loop) is spread over the 2D boundary by arc length and the
surface is mapped inside it. --lambda trades angles for areas: 1 = the angle-faithful discrete
harmonic map (cotangent weights, folds repaired locally), 0 = the area-faithful map (a density-
equalizing flow from it; the rim slides along the border; square only), in between a measured
trade-off. --method desbrun is the paper's exact method (lambda * Dirichlet + (1 - lambda) *
Desbrun's chi energy). Every other boundary loop (pulmonary-vein ostia, appendage, defects) stays
a hole. OUT is the same surface in 3D with the point array 'uv' (mm; total 2D area = 3D area),
'source_id' and every input array; its cells are the real triangles only.

examples:
  cardiac-unfold phantom la_open -o la.vtp
  cardiac-unfold la la.vtp -o la_unfold.vtp --flat la_flat.vtp --json la_unfold.json
  cardiac-unfold la ../shared/data/vampy_lasc_b003/models/atrium/atrium.vtp -o b003_area.vtp \\
      --lambda 0    # area-faithful: every region keeps its share of the area
  cardiac-unfold la ../shared/data/vampy_lasc_b003/models/atrium/atrium.vtp -o b003_unfold.vtp \\
      --boundary disc --method desbrun --lambda 0.5 --start=216,180,68
  # a closed LA opened on the fly (labels + LASC's MV plane), in the standard layout, with a figure
  cardiac-unfold la ../shared/data/lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp \\
      --labels --mv-plane ../shared/data/lasc2013_b002/data/mri/testing/b002/mitralplane.csv \\
      --layout standard -o b002_unfold.vtp --png b002_unfold.png
  # the same on the template: veins and LAA on fixed circles of the square (area-faithful map)
  cardiac-unfold la ../shared/data/lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp \\
      --labels --mv-plane ../shared/data/lasc2013_b002/data/mri/testing/b002/mitralplane.csv \\
      --layout template -o b002_template.vtp --png b002_template.png

Defaults: --boundary square, --lambda 1.0 (angle-faithful, and the fastest), --method harmonic,
--view epi (as seen from outside; the map is mirrored if the faces point
inward), start = the rim vertex towards which the chamber leans over the valve (from the rim
centroid towards the surface's area centroid, within the rim plane). Coordinates starting with
'-' need '=': --start=-10,2,3. A --start or --mv-near farther than 20 mm from the rim is an error.
The default map has no folded triangles on the real atria we test; --method desbrun can fold
on obtuse triangles (a warning says so).
"""


def add_parser(sub):
    from cardiac_unfold.unfold.boundary import BOUNDARIES
    from cardiac_unfold.unfold.la import METHODS, VIEWS
    from cardiac_unfold.unfold.solvers import SOLVERS

    p = sub.add_parser(
        "la",
        help="flatten a left atrium opened at the MV onto a square or disc",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "mesh", metavar="MESH", help="LA surface opened at the MV (.vtk .vtp .vtu .ply .stl .obj)"
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="OUT", help="output mesh (.vtp recommended)"
    )
    p.add_argument(
        "--boundary",
        choices=BOUNDARIES,
        default="square",
        help="2D boundary of the map (default: square)",
    )
    p.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        default=1.0,
        metavar="L",
        help="0 <= L <= 1: 1 = angle-faithful (harmonic), 0 = area-faithful, in between a"
        " trade-off; --method desbrun: weight of the Dirichlet term, 1 - L of Desbrun's chi term"
        " (default: 1.0)",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="harmonic",
        help="harmonic (default): cotangent harmonic map with local fold repair, area flow for"
        " lambda < 1;"
        " desbrun: the paper's lambda mix of cotangent and chi weights; mvc: mean-value weights;"
        " tutte: uniform weights",
    )
    p.add_argument(
        "--start",
        metavar="X,Y,Z",
        default=None,
        help="the MV-rim vertex nearest this point (mm) goes to uv (0, 0) of the square or"
        " angle 0 of the disc",
    )
    p.add_argument(
        "--mv-near",
        metavar="X,Y,Z",
        default=None,
        help="a point near the MV rim (mm): its boundary loop is the rim (default: the"
        " longest loop)",
    )
    p.add_argument(
        "--view",
        choices=VIEWS,
        default="epi",
        help="epi: map as seen from outside (default); endo: from inside (mirrored)",
    )
    p.add_argument(
        "--defects-below",
        "--fill-holes-below",
        dest="fill_below",
        type=float,
        default=None,
        metavar="P_MM",
        help="holes with perimeter below P_MM are small defects: reported apart from the"
        " ostia, still open in OUT (nothing is filled: prepare --fill-holes-below fills;"
        " --fill-holes-below is this option's old name)",
    )
    p.add_argument(
        "--keep-largest", action="store_true", help="keep only the largest connected component"
    )
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default="auto",
        help="sparse direct solver (default: auto = PARDISO for large meshes if installed)",
    )
    p.add_argument(
        "--flat",
        metavar="FILE",
        default=None,
        help="also write the map as a flat mesh, points (u, v, 0) mm, for ParaView",
    )
    p.add_argument(
        "--json",
        metavar="FILE",
        default=None,
        help="also write a JSON report (options, holes, flips, solver, timings)",
    )
    p.add_argument(
        "--layout",
        choices=("standard", "template"),
        default=None,
        help="standard: start and orientation chosen from the named ostia so every case comes"
        " out the same way (left veins left, superior veins up; docs/la_unfold.md); template:"
        " as standard, area-faithful, with the four veins and the LAA on fixed circles of the"
        " square (unfold/template.py)",
    )
    p.add_argument(
        "--png",
        metavar="FILE",
        default=None,
        help="also draw the map (holes outlined and named) as a PNG",
    )
    p.add_argument(
        "--color",
        metavar="ARRAY",
        default=None,
        help="--png: colour the map by this point array (e.g. scar, voltage); de_sd, de_iir and"
        " de_scar (project-image) get the DE scale, yellow at the scar threshold to red;"
        " bipolar_mV, micro_bipolar_mV, unipolar_mV and lat_ms the clinical scales (bipolar"
        " 0.5/1.5 mV, red low → purple high, grey no data; LAT isochrones 10 ms); default: none",
    )
    p.add_argument(
        "--name-holes",
        action="store_true",
        help="name the holes from their geometry (MV, PVs, LAA; docs/prepare.md) even when the"
        " mesh carries names; the names and their confidence go to --json",
    )
    p.add_argument(
        "--engine",
        choices=("mesh", "bspline"),
        default="mesh",
        help="mesh: the intrinsic parameterization (default); bspline: through a trimmed B-spline"
        " surface (Ma et al. 2012; adds point array fit_error_mm; docs/bspline.md)",
    )
    p.add_argument(
        "--slice-direction",
        metavar="X,Y,Z",
        default=None,
        help="--engine bspline: slicing direction (default: foot to head, from the named veins)",
    )
    p.add_argument(
        "--control-points",
        metavar="NU,NV",
        default=None,
        help="--engine bspline: control points of the rebuilt surface along the slicing"
        " direction and around (default 10,20: the paper's 20 x 10)",
    )
    p.add_argument(
        "--keep-sleeves",
        action="store_true",
        help="--engine bspline on an open LA: fit the surface to the veins' sleeves as given"
        " (default: each vein / appendage sleeve left on beyond its ostium is cut off there"
        " before fitting, and listed in --json as trimmed_sleeves; docs/bspline.md)",
    )
    g = p.add_argument_group(
        "closed LA or label volume",
        "MESH may be a closed LA surface or a label volume (.nii .nii.gz .nrrd .mha .mhd): it is"
        " opened first, as by 'cardiac-unfold prepare' (veins and LAA by --labels, --pv or --cut,"
        " or zero-click from the shape when none is given and the mesh has no 'autolabels';"
        " MV by --mv-plane or automatically, --mv-near giving its direction)",
    )
    from cardiac_unfold.cli.prepare import add_cut_options

    add_cut_options(g, mv_near=False)
    add_units(p)
    return p


def _loops_json(res, names, confid, opened) -> list[dict]:
    """Each loop of the map: name, perimeter (mm), centroid (mm), method, confidence."""
    import numpy as np

    from cardiac_unfold.mesh.geometry import loop_centroid
    from cardiac_unfold.mesh.topology import loop_length

    how = {k: (c.method, c.confidence) for k, c in opened.info.items()} if opened else {}
    rows = []
    for name, lp, conf in [("MV", res.rim, 1.0), *zip(names, [h.vertices for h in res.holes], confid)]:
        method, c0 = how.get(name, (None, None))
        if method is None:
            method = "ostium array" if "ostium" in res.mesh.point_data and name else (
                "geometry" if name else "unnamed")
        rows.append({
            "name": name,
            "perimeter_mm": float(loop_length(res.V, lp)),
            "centroid_mm": [float(x) for x in loop_centroid(res.V, np.asarray(lp))],
            "n_vertices": int(len(lp)),
            "method": "mv-rim" if name == "MV" and method == "ostium array" else method,
            "confidence": float(c0 if c0 is not None else (conf if conf is not None else 0.0)),
        })
    return rows


def _timing_lines(res) -> str:
    t = res.timings
    return (
        f"  prepare {t['prepare']:.3f} s, assembly {t['assembly']:.3f} s, factorization"
        f" {t['factorization']:.3f} s, solve {t['solve']:.3f} s, total {t['total']:.3f} s"
        f" ({res.solver})"
    )


def _needs_opening(args, mesh) -> bool:
    from cardiac_unfold.cli.prepare import wants_opening
    from cardiac_unfold.mesh.topology import boundary_edges, oriented_boundary

    if wants_opening(args):
        return True
    # closed: open it (labels or an error naming --pv). The one-sort boundary of an oriented
    # surface (the usual input; 4× cheaper than the edge table), else the edge table.
    rim = oriented_boundary(mesh.F, mesh.n_vertices)
    return (rim if rim is not None else boundary_edges(mesh.F)).size == 0


def run(args) -> int:
    from cardiac_unfold.cli.prepare import load_surface, open_from_args, print_loops
    from cardiac_unfold.prepare.volume import is_volume_path
    from cardiac_unfold.render.clinical import CLINICAL_ARRAYS, plot_clinical_map
    from cardiac_unfold.unfold.la import unfold_la
    from cardiac_unfold.unfold.layout import hole_confidences, hole_names, unfold_la_standard

    out = check_output(args.output, inputs=[args.mesh])
    flat = check_output(args.flat, inputs=[args.mesh]) if args.flat else None
    js = check_output(args.json, kind="json") if args.json else None
    png = check_output(args.png, kind="png") if args.png else None
    start = parse_xyz(args.start, what="--start") if args.start is not None else None
    mv_near = parse_xyz(args.mv_near, what="--mv-near") if args.mv_near is not None else None
    args.input = args.mesh
    with stage(f"reading {Path(args.mesh).name}"):
        mesh = load_surface(args) if is_volume_path(args.mesh) else load(args.mesh, args.units)
    from cardiac_unfold.prepare import gate

    opened = None
    failures = []
    if _needs_opening(args, mesh):
        from cardiac_unfold.mesh.geometry import surface_area

        with stage("opening the LA at its veins and the MV"):
            opened = open_from_args(args, mesh)
        print(f"opened {args.mesh}: {len(opened.info)} loops")
        print_loops(opened)
        failures += gate.check_opening(opened, surface_area(mesh.V, mesh.F))
        gate.enforce(failures, force=args.force)
        mesh = opened.mesh
        mv_near = None  # the opened mesh's MV rim is the loop named MV ('ostium' == 1)
    kw = dict(
        boundary=args.boundary,
        lam=args.lam,
        method=args.method,
        mv_near_xyz=mv_near,
        defects_below_mm=args.fill_below,
        view=args.view,
        keep_largest=args.keep_largest,
        solver=args.solver,
    )
    layout = None
    _check_engine_options(args)
    if args.engine == "bspline":
        return _run_bspline(args, mesh, opened, out, flat, js, png, mv_near, failures)
    if args.layout == "template":
        from cardiac_unfold.unfold.template import unfold_la_template

        if start is not None:
            from cardiac_unfold.errors import OptionError

            raise OptionError("--layout template chooses the start itself; drop --start")
        with stage(f"unfolding {mesh.n_vertices:,} vertices onto the template"):
            res, layout = unfold_la_template(mesh, mirrored_frame=args.mirrored_frame, **kw)
    elif args.layout == "standard":
        if start is not None:
            from cardiac_unfold.errors import OptionError

            raise OptionError("--layout standard chooses the start itself; drop --start")
        with stage(f"unfolding {mesh.n_vertices:,} vertices"):
            res, layout = unfold_la_standard(mesh, mirrored_frame=args.mirrored_frame, **kw)
    else:
        with stage(f"unfolding {mesh.n_vertices:,} vertices"):
            res = unfold_la(mesh, start_xyz=start, **kw)
    if layout is not None:
        failures += gate.check_layout(layout)
    failures += gate.check_map(res, args.layout)
    gate.enforce(failures, force=args.force)
    result_mesh = res.mesh
    if opened is not None and "input_source_id" in result_mesh.point_data:
        # the contract: source_id indexes the file the user gave (the closed LA), not the opened one
        pd = dict(result_mesh.point_data)
        pd["source_id"] = pd.pop("input_source_id")
        result_mesh = result_mesh.replace(point_data=pd)
    names = hole_names(res, geometry=args.name_holes, mirrored_frame=args.mirrored_frame)
    confid = hole_confidences(res, geometry=args.name_holes, mirrored_frame=args.mirrored_frame)
    if args.color and args.color not in result_mesh.point_data:
        from cardiac_unfold.errors import OptionError

        raise OptionError(
            f"--color {args.color}: no such point array; the mesh has"
            f" {', '.join(result_mesh.point_data) or 'none'}"
        )
    with stage(f"writing {out.name}"):
        write_mesh(result_mesh, out)
        if flat is not None:
            write_mesh(res.flat_mesh(), flat)
    if js is not None:
        d = {
            "input": str(Path(args.mesh)),
            "output": str(out),
            "flat": str(flat) if flat else None,
            **res.to_dict(),
            "hole_names": names,
            "loops": _loops_json(res, names, confid, opened),
            "plausibility": gate.summary(failures),
        }
        if opened is not None:
            d["prepare"] = opened.to_dict()
        if layout is not None:
            d["layout"] = layout.to_dict()
        write_json(js, d)
    if png is not None and args.color in CLINICAL_ARRAYS:  # voltage / LAT: clinical colours
        with stage(f"drawing {png.name}"):
            plot_clinical_map(
                res.uv,
                res.F,
                png,
                values=result_mesh.point_data[args.color],
                name=args.color,
                loops=[res.rim, *[h.vertices for h in res.holes]],
                loop_names=["", *[n or "" for n in names]],
                title=f"{Path(args.mesh).name}: {args.color} on the LA unfold",
            )
    elif png is not None:
        from cardiac_unfold.render.maps import plot_map
        from cardiac_unfold.render.scar import array_style, plot_scar_map

        values = result_mesh.point_data[args.color] if args.color else None
        loops = [res.rim, *[h.vertices for h in res.holes]]
        loop_names = ["", *[n or "" for n in names]]
        title = (
            f"{Path(args.mesh).name}: LA unfold\n({res.boundary}, λ={res.lam:g},"
            f" {args.view} view{(', ' + args.layout + ' layout') if layout else ''}"
            f"{', mirrored frame' if layout is not None and layout.frame_mirrored else ''})"
        )
        # DE arrays (de_sd, de_iir, de_scar, scar) get the DE scale, yellow at the threshold to
        # red, and no-data (outside the image) hatched
        style = array_style(args.color) if args.color else None
        with stage(f"drawing {png.name}"):
            if style is not None:
                plot_scar_map(res.uv, res.F, png, values=values, style=style, loops=loops,
                              loop_names=loop_names, title=title)
            else:
                plot_map(
                    res.uv,
                    res.F,
                    png,
                    values=values,
                    loops=loops,
                    loop_names=loop_names,
                    title=title,
                    colorbar_label=args.color or "",
                )
    holes = (
        ", ".join(
            f"{(n + ' ') if n else ''}{h.perimeter_mm:.1f} mm"
            + (f" (label {h.label})" if h.label is not None and not n and h.label != LASC_LABELS["body"] else "")
            for h, n in zip(res.holes, names)
        )
        or "none"
    )
    size = (
        f"square side {res.scale:.1f} mm"
        if res.boundary == "square"
        else f"disc radius {res.scale:.1f} mm"
    )
    print(
        f"wrote {out}: {res.mesh.n_vertices} vertices, {res.mesh.n_faces} triangles, {size},"
        f" {len(res.holes)} holes ({holes}), {res.n_flipped} flipped"
    )
    for f in failures:
        print(f"  failed check (--force): {f.message}")
    if layout is not None and hasattr(layout, "holes"):
        print(
            "  template: "
            + ", ".join(
                f"{h.name} moved {h.moved_mm:.1f} mm, x{h.resized:.2f}"
                + ("" if h.circular else " (own shape)")
                for h in layout.holes
            )
        )
    if layout is not None:
        print(
            f"  {args.layout} layout: veins in their quadrants: {'yes' if layout.quadrants_ok else 'NO'},"
            f" residual rotation {layout.rotation_residual_deg:.1f} deg, {layout.n_unfolds} unfolds"
        )
    if sys.stderr.isatty():
        print(_timing_lines(res), file=sys.stderr)
    return 0


def _check_engine_options(args) -> None:
    """Options of one engine given to the other are errors, not silently ignored."""
    from cardiac_unfold.errors import OptionError

    if args.engine == "bspline":
        given = [name for name, on in (
            ("--boundary", args.boundary != "square"), ("--lambda", args.lam != 1.0),
            ("--method", args.method != "harmonic"), ("--start", args.start is not None),
            ("--view", args.view != "epi"), ("--solver", args.solver != "auto"),
            ("--layout", args.layout not in (None, "standard"))) if on]
        if given:
            raise OptionError(
                f"{', '.join(given)} apply to --engine mesh only; the B-spline map's shape and"
                " orientation come from the surface (docs/bspline.md): drop them"
            )
    elif (args.slice_direction is not None or args.control_points is not None
          or args.keep_sleeves):
        raise OptionError("--slice-direction, --control-points and --keep-sleeves apply to"
                          " --engine bspline only")


def _run_bspline(args, mesh, opened, out, flat, js, png, mv_near, failures) -> int:
    """``--engine bspline``: the same outputs through a trimmed B-spline surface (docs/bspline.md)."""
    from cardiac_unfold.errors import OptionError
    from cardiac_unfold.prepare import gate
    from cardiac_unfold.unfold.bspline import CONTROL_POINTS, unfold_la_bspline

    direction = parse_xyz(args.slice_direction, what="--slice-direction") if args.slice_direction else None
    cp = CONTROL_POINTS
    if args.control_points:
        try:
            cp = tuple(int(x) for x in args.control_points.split(","))
        except ValueError:
            cp = ()
        if len(cp) != 2:
            raise OptionError(f"--control-points {args.control_points!r}: expected NU,NV, e.g. 24,48")
    with stage(f"fitting a B-spline surface to {mesh.n_vertices:,} vertices"):
        # an LA opened here is cut at its ostia already; one given open may keep its sleeves:
        # they are trimmed when the map of the mesh as given folds (docs/bspline.md)
        trim = "auto" if opened is None and not args.keep_sleeves else False
        res = unfold_la_bspline(mesh, direction=direction, control_points=cp, mv_near_xyz=mv_near,
                                keep_largest=args.keep_largest, trim_sleeves=trim)
    for sl in res.trimmed_sleeves:
        print(f"trimmed the {sl.name} sleeve at its ostium: {sl.length_mm:.1f} mm long,"
              f" {sl.n_vertices} vertices not in the map (ring {sl.perimeter_mm:.0f} mm)")
    failures += gate.check_map(res)  # a folded map is refused as for the mesh engine
    gate.enforce(failures, force=args.force)
    result_mesh = res.mesh
    if opened is not None and "input_source_id" in result_mesh.point_data:
        pd = dict(result_mesh.point_data)
        pd["source_id"] = pd.pop("input_source_id")
        result_mesh = result_mesh.replace(point_data=pd)
    if args.color and args.color not in result_mesh.point_data:
        raise OptionError(
            f"--color {args.color}: no such point array; the mesh has {', '.join(result_mesh.point_data)}"
        )
    with stage(f"writing {out.name}"):
        write_mesh(result_mesh, out)
        if flat is not None:
            write_mesh(res.flat_mesh(), flat)
    from cardiac_unfold.anatomy import OSTIUM_CODES

    inv = {c: k for k, c in OSTIUM_CODES.items()}
    code = result_mesh.point_data.get("ostium")
    names = [inv.get(int(code[h.vertices[0]]), "") if code is not None else "" for h in res.holes]
    if js is not None:
        d = {"input": str(Path(args.mesh)), "output": str(out), "flat": str(flat) if flat else None,
             **res.to_dict(), "hole_names": names, "plausibility": gate.summary(failures)}
        if opened is not None:
            d["prepare"] = opened.to_dict()
        write_json(js, d)
    if png is not None:
        from cardiac_unfold.render.maps import plot_map

        loops, loop_names = res.map_loops()
        with stage(f"drawing {png.name}"):
            plot_map(res.uv, res.F, png,
                     values=result_mesh.point_data[args.color] if args.color else res.fit_error_mm,
                     loops=loops, loop_names=loop_names,
                     title=f"{Path(args.mesh).name}: B-spline LA unfold (Ma et al. 2012)",
                     colorbar_label=args.color or "fit error (mm)")
    fe = res.fit_error_summary()
    print(
        f"wrote {out}: {result_mesh.n_vertices} vertices ({result_mesh.n_vertices - res.n_input} seam"
        f" copies), {result_mesh.n_faces} triangles, {len(res.holes)} holes, {res.n_flipped} flipped;"
        f" fit error {fe['mean']:.2f} ± {fe['sd']:.2f} mm (max {fe['max']:.2f})"
    )
    for f in failures:
        print(f"  failed check (--force): {f.message}")
    return 0
