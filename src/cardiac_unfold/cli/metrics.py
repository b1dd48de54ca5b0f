"""``cardiac-unfold metrics UNFOLD [-o OUTDIR]``: how faithful an LA unfold is."""

from __future__ import annotations

from pathlib import Path

from cardiac_unfold.cli._common import add_units, formatter, load, parse_xyz, stage
from cardiac_unfold.errors import InputFileError, OptionError

HELP = """\
Measure how faithful an LA unfold (an output of 'cardiac-unfold la') is, following Karim et al.
2014 (§2.2, §3):

  * local distortion: the paper's map (2D/3D ratio of the mean distance to adjacent vertices) and,
    per triangle, the area ratio and the angle distortion sigma1/sigma2 of the 3D->2D Jacobian;
  * regions roof, anterior, posterior, left, right (and inferior), defined from the four
    pulmonary veins and the mitral valve: geodesic (3D) against map (2D) distances between
    landmark pairs and areas of landmark triangles, with best-fit line and Pearson R (Fig. 10);
  * lesion rings: points RING_MM (geodesic) around each vein ostium, ratio 2D/3D of their
    distance to the ostium per side, next to the paper's 1.032 +/- 0.034 (left) and
    0.964 +/- 0.039 (right) (Fig. 13);
  * antrum share: the map's share over the 3D share of the wall within 5, 10, 15 mm (geodesic)
    of each named ostium (1 = the antrum gets its area; the harmonic map gives 0.05-0.7);
  * with --tradeoff: the surface unfolded again at lambda 1, 0.75, 0.5, 0.25, 0, and the
    angle/area trade-off (mean |log2 area ratio| against mean sigma1/sigma2);
  * textures (stripes, checkerboard, spots) defined in 3D, on the surface and on the map.

OUTDIR receives metrics.json (every number), unfold_metrics.vtp (the unfold with the distortion
point/cell arrays, 'region' and the textures), PNG figures and index.html tying them together.

The veins are named from --ostia (a JSON sidecar {"LSPV": [x,y,z], "LIPV": ..., "RSPV": ...,
"RIPV": ...} in mm), else from the 'autolabels' array (LASC convention), else by position with
--left-dir and --superior-dir (the patient's left and superior directions in the mesh's
coordinates; exactly four holes needed). Without names, regions and rings are skipped.

example:
  cardiac-unfold la ../shared/data/lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp -o b002.vtp
  cardiac-unfold metrics b002.vtp -o b002_metrics --tradeoff
  cardiac-unfold la ../shared/data/vampy_lasc_b003/models/atrium/atrium.vtp -o b003.vtp
  cardiac-unfold metrics b003.vtp -o b003_metrics --left-dir=0,0,-1 --superior-dir=1,1,0
  cardiac-unfold metrics la_unfold.vtp --landmarks points.csv --ostia ostia.json --ring-mm 5

--landmarks CSV: header x,y,z (mm; snapped to the nearest vertex) or vertex (0-based), and an
optional 'group' column; each group's pairs are compared like a region's.
Coordinates starting with '-' need '=': --left-dir=-1,0,0.
"""


def add_parser(sub):
    from cardiac_unfold.metrics.geodesic import METHODS

    p = sub.add_parser(
        "metrics",
        help="how faithful an unfold is: distortion, regions, lesion"
        " rings, textures (JSON, PNG, HTML)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "unfold", metavar="UNFOLD", help="output of 'cardiac-unfold la' (point array uv, mm)"
    )
    p.add_argument(
        "-o",
        "--output-dir",
        metavar="OUTDIR",
        default=None,
        help="output folder (created; default: UNFOLD's name + '_metrics' beside it)",
    )
    p.add_argument(
        "--landmarks",
        metavar="CSV",
        default=None,
        help="landmarks (x,y,z or vertex, optional group) compared pairwise",
    )
    p.add_argument(
        "--ostia",
        metavar="JSON",
        default=None,
        help='names and centroids (mm) of the ostia: {"LSPV": [x, y, z], ...}',
    )
    p.add_argument(
        "--left-dir",
        metavar="X,Y,Z",
        default=None,
        help="patient left in the mesh's coordinates (naming veins by position)",
    )
    p.add_argument(
        "--superior-dir",
        metavar="X,Y,Z",
        default=None,
        help="patient superior in the mesh's coordinates (naming veins by position)",
    )
    p.add_argument(
        "--ring-mm",
        type=float,
        default=5.0,
        metavar="D",
        help="geodesic distance of the lesion rings from each ostium (default 5 mm)",
    )
    p.add_argument(
        "--ring-points",
        type=int,
        default=24,
        metavar="K",
        help="lesion points per vein (default 24)",
    )
    p.add_argument(
        "--region-landmarks",
        type=int,
        default=8,
        metavar="K",
        help="landmarks per region, by farthest-point sampling (default 8)",
    )
    p.add_argument(
        "--geodesic",
        choices=METHODS,
        default="heat",
        help="heat: heat method, fast (default); exact: edge-flip geodesics between"
        " landmarks (slower; extra 'geodesic')",
    )
    p.add_argument("--title", default=None, help="title of the figures and the page")
    p.add_argument("--no-figures", action="store_true", help="numbers and meshes only")
    p.add_argument(
        "--tradeoff",
        action="store_true",
        help="also unfold the surface at lambda 1, 0.75, 0.5, 0.25, 0 and report the angle/area"
        " trade-off curve (mean |log2 area ratio| vs mean sigma1/sigma2)",
    )
    add_units(p)
    return p


def _positive_int(value: int, what: str, lo: int) -> int:
    if value < lo:
        raise OptionError(f"{what} {value} is out of range; expected an integer >= {lo}")
    return value


def run(args) -> int:
    from cardiac_unfold.metrics import regions as reg
    from cardiac_unfold.metrics.geodesic import read_landmarks_csv
    from cardiac_unfold.metrics.report import metrics_report
    from cardiac_unfold.render.report import write_report

    src = Path(args.unfold)
    out = Path(args.output_dir) if args.output_dir else src.with_name(src.stem + "_metrics")
    if not out.parent.exists():
        raise InputFileError(f"output folder '{out.parent}' does not exist; create it first")
    if out.exists() and not out.is_dir():
        raise InputFileError(f"'{out}' exists and is not a folder; pass another -o OUTDIR")
    if not (args.ring_mm > 0):
        raise OptionError(f"--ring-mm {args.ring_mm:g} must be a positive distance in mm")
    _positive_int(args.ring_points, "--ring-points", 4)
    _positive_int(args.region_landmarks, "--region-landmarks", 3)
    left = parse_xyz(args.left_dir, what="--left-dir") if args.left_dir else None
    sup = parse_xyz(args.superior_dir, what="--superior-dir") if args.superior_dir else None
    if (left is None) != (sup is None):
        raise OptionError("--left-dir and --superior-dir go together; pass both or neither")
    ostia = reg.read_ostia_json(args.ostia) if args.ostia else None
    marks = read_landmarks_csv(args.landmarks) if args.landmarks else None
    with stage(f"reading {src.name}"):
        mesh = load(args.unfold, args.units)
    with stage(f"measuring the map ({mesh.n_vertices:,} vertices, geodesics)"):
        rep = metrics_report(
            mesh,
            landmarks=marks,
            ostia=ostia,
            left_dir=left,
            superior_dir=sup,
            ring_mm=args.ring_mm,
            ring_points=args.ring_points,
            region_landmarks=args.region_landmarks,
            method=args.geodesic,
            tradeoff=args.tradeoff,
        )
    with stage(f"writing the report to {out}"):
        files = write_report(
            rep, out, title=args.title or src.stem, figures=not args.no_figures, source=str(src)
        )
    d = rep.distortion.summary()
    er = d["edge_ratio"]
    print(
        f"{src}: {mesh.n_vertices} vertices, {d['n_flipped']} flipped triangles; 2D/3D edge"
        f" ratio median {er['median']:.2f} [p5 {er['p5']:.2f}, p95 {er['p95']:.2f}], mean"
        f" |log2| {er['mean_abs_log2']:.2f}"
    )
    print(
        f"  holes named by {rep.openings.naming}: "
        + ", ".join(h.name or "unnamed" for h in rep.openings.holes)
    )
    if rep.regions:
        print(
            "  regions (R of 2D vs 3D distances): "
            + ", ".join(f"{r.name} {r.distances.fit.r:.2f}" for r in rep.regions if r.distances)
        )
    if rep.rings:
        s = reg.lesion_summary(rep.rings)
        for side in ("left", "right"):
            if side in s:
                p = reg.PAPER_LESION_RATIOS[side]
                loc = s[side + "_over_local_scale"]
                print(
                    f"  lesion ring {args.ring_mm:g} mm, {side}: {s[side]['mean']:.3f} ±"
                    f" {s[side]['sd']:.3f} (÷ local scale {loc['mean']:.3f} ± {loc['sd']:.3f});"
                    f" paper {p['mean']:.3f} ± {p['sd']:.3f}"
                )
    if rep.tradeoff is not None:
        c = rep.tradeoff
        print(
            "  angle/area trade-off (lambda: mean |log2 area ratio|, mean sigma1/sigma2): "
            + ", ".join(f"{a:g}: {b:.3f}, {g:.3f}" for a, b, g in zip(c.lam, c.area_error, c.angle_error))
            + f" ({'monotone' if c.monotone else 'NOT monotone'})"
        )
    if rep.antra:
        print(
            "  antrum share (map / 3D, "
            + "/".join(f"{r:g}" for r in rep.antra[0].radius_mm)
            + " mm): "
            + ", ".join(f"{a.name} " + "/".join(f"{x:.2f}" for x in a.ratio) for a in rep.antra)
        )
    for n in rep.notes:
        print(f"  note: {n}")
    print(f"wrote {out}/ ({', '.join(sorted(Path(p).name for p in files.values()))})")
    return 0
