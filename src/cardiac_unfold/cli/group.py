"""``cardiac-unfold group OUTDIR --array NAME -o GROUPDIR``: cohort maps of one point array."""

from __future__ import annotations

from pathlib import Path

from cardiac_unfold.cli._common import formatter

HELP = """\
Resample one point array of every finished case of a batch onto a common 2D grid and map the
cohort's mean, standard deviation and frequency (the fraction of cases above --threshold, or below
it with --below) at each place. LA cases must share one --layout (template: veins and LAA on fixed
circles; or standard) and one --boundary: each map is scaled to the unit square (disc) and drawn as
seen from outside; LV cases use the bull's-eye. Pixels covered by fewer than --min-cases cases
(default: half of them) are left empty. Writes GROUPDIR/NAME_group.npz (arrays x, y, mean, sd,
frequency (0-1), n (cases covering each pixel), case_ids), NAME_group.json (what was computed) and
NAME_group.png (four panels with colour bars).

examples:
  cardiac-unfold group cohort/ --array scar -o cohort_maps/                  # % of cases with scar
  cardiac-unfold group cohort/ --array bipolar_mV --threshold 0.5 --below -o maps/  # low voltage
  cardiac-unfold group cohort/ --array lat_ms --grid 300 -o maps/
"""


def add_parser(sub):
    p = sub.add_parser(
        "group",
        help="cohort mean / SD / frequency maps of a point array over a batch's cases",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("outdir", metavar="OUTDIR", help="output folder of 'cardiac-unfold batch'")
    p.add_argument("--array", required=True, metavar="NAME", help="point array (e.g. scar, bipolar_mV)")
    p.add_argument("-o", "--output", required=True, metavar="GROUPDIR", help="folder for the maps")
    p.add_argument(
        "--threshold",
        type=float,
        default=0.5,
        metavar="T",
        help="frequency map: cases with the value above T, in the array's unit (default 0.5: a"
        " 0/1 label)",
    )
    p.add_argument("--below", action="store_true", help="count values below --threshold instead")
    p.add_argument("--grid", type=int, default=200, metavar="N", help="pixels per side (default 200)")
    p.add_argument(
        "--min-cases", type=int, default=None, metavar="K",
        help="leave pixels covered by fewer than K cases empty (default: half the cases)",
    )
    p.add_argument("--pipeline", choices=("la", "lv"), default=None,
                   help="which cases, when OUTDIR holds both")
    p.add_argument("--units", metavar="TEXT", default=None,
                   help="unit of the array for the colour bars (default: from its name, e.g. mV)")
    return p


def run(args) -> int:
    from cardiac_unfold.cohort.group import group_maps
    from cardiac_unfold.errors import InputFileError
    from cardiac_unfold.render.cohort import plot_group_maps

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputFileError(f"output '{out}' is a file; give a folder")
    if not out.parent.exists():
        raise InputFileError(f"output folder's parent '{out.parent}' does not exist; create it first")
    gm = group_maps(args.outdir, args.array, grid=args.grid, threshold=args.threshold,
                    below=args.below, min_cases=args.min_cases, pipeline=args.pipeline)
    out.mkdir(exist_ok=True)
    paths = gm.save(out)
    png = plot_group_maps(gm, out / f"{args.array}_group.png", units=args.units)
    print(
        f"group maps of {args.array} over {gm.n_cases} {gm.pipeline} cases ({gm.frame} frame,"
        f" {gm.x.size} x {gm.x.size} grid): wrote {paths['npz']}, {paths['json']}, {png}"
    )
    return 0
