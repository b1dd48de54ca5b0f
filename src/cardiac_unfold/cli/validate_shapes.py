"""``cardiac-unfold validate-shapes -o DIR``: the regular-shape validation of Karim et al. 2014."""

from __future__ import annotations

from pathlib import Path

from cardiac_unfold.cli._common import formatter, write_json
from cardiac_unfold.errors import InputFileError, OptionError

HELP = """\
Reproduce the regular-shape validation of Karim et al. 2014 (§2.2.1, §3.1, Fig. 8): a hemisphere,
a paraboloid and a truncated ellipsoid (cardiac-unfold phantoms) are unfolded onto the square,
textured with stripes defined in 3D (along the axis for the hemisphere, around it for the others)
and measured. DIR receives

  shapes.png        one column per shape; rows: stripes in 3D, stripes on the unfold, and the
                    paper's distortion map (2D/3D mean distance to adjacent vertices)
  shapes.json       every number (distortion summaries, corner and centre zones, the trend)
  shapes.md         the same as a markdown table
  SHAPE_unfold.vtp  each unfold with the distortion arrays and the texture

example:
  cardiac-unfold validate-shapes -o shapes
  cardiac-unfold validate-shapes -o shapes_authalic --lambda 0 --n-vertices 20000
"""


def add_parser(sub):
    from cardiac_unfold.unfold.la import METHODS

    p = sub.add_parser(
        "validate-shapes",
        help="unfold and measure the regular shapes (paper Fig. 8): PNG, JSON, markdown",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "-o",
        "--output-dir",
        metavar="DIR",
        required=True,
        help="output folder (created if its parent exists)",
    )
    p.add_argument(
        "--n-vertices",
        type=int,
        default=6000,
        metavar="N",
        help="phantom resolution (default 6000)",
    )
    p.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        default=1.0,
        metavar="L",
        help="unfold's Dirichlet weight (Karim eq. 7), 0..1 (default 1.0: the harmonic map)",
    )
    p.add_argument(
        "--method", choices=METHODS, default="desbrun", help="unfold's weights (default desbrun)"
    )
    p.add_argument(
        "--period-mm", type=float, default=6.0, metavar="P", help="stripe period (default 6 mm)"
    )
    p.add_argument("--seed", type=int, default=0, help="phantom sampler seed (default 0)")
    p.add_argument("--no-figures", action="store_true", help="numbers and meshes only")
    return p


def run(args) -> int:
    from cardiac_unfold.mesh import write_atomic, write_mesh
    from cardiac_unfold.metrics import shapes

    out = Path(args.output_dir)
    if not out.parent.exists():
        raise InputFileError(f"output folder '{out.parent}' does not exist; create it first")
    if out.exists() and not out.is_dir():
        raise InputFileError(f"'{out}' exists and is not a folder; pass another -o DIR")
    if not (args.period_mm > 0):
        raise OptionError(f"--period-mm {args.period_mm:g} must be a positive length in mm")
    res = shapes.validate_shapes(
        n_vertices=args.n_vertices,
        seed=args.seed,
        lam=args.lam,
        method=args.method,
        period_mm=args.period_mm,
    )
    out.mkdir(exist_ok=True)
    for r in res:
        write_mesh(r.mesh, out / f"{r.name}_unfold.vtp")
    tr = shapes.trend(res)
    write_json(
        out / "shapes.json",
        {
            "options": {
                "n_vertices": args.n_vertices,
                "lambda": args.lam,
                "method": args.method,
                "period_mm": args.period_mm,
                "seed": args.seed,
            },
            "trend": tr,
            "shapes": [r.to_dict() for r in res],
            "paper": "Karim et al. 2014 §3.1: stretching increases from the hemisphere to the"
            " ellipsoid; corners of the square are stretched most",
        },
    )
    md = (
        f"# Regular shapes on the square (lambda {args.lam:g}, {args.method})\n\n"
        + shapes.markdown_table(res)
        + "\nTrend (mean |log2 edge ratio|): "
        + " < ".join(f"{n} {v:.3f}" for n, v in zip(tr["order"], tr["edge_ratio_mean_abs_log2"]))
        + f" — increasing: {tr['increasing']}; corners more stretched than the centre:"
        f" {tr['corners_most_stretched']}.\n"
    )
    write_atomic(out / "shapes.md", lambda tmp: tmp.write_text(md, encoding="utf-8"))
    if not args.no_figures:
        from cardiac_unfold.render.metrics_plots import shapes_figure_png

        shapes_figure_png(res, out / "shapes.png")
    for r in res:
        print(
            f"{r.name:20s} edge ratio mean |log2| "
            f"{r.distortion.summary()['edge_ratio']['mean_abs_log2']:.3f}; corners"
            f" {r.corner_edge_ratio:.2f}, centre {r.centre_edge_ratio:.2f}; {r.n_flipped}"
            " flipped"
        )
    print(
        f"trend increasing: {tr['increasing']}; corners most stretched:"
        f" {tr['corners_most_stretched']}"
    )
    print(
        f"wrote {out}/ (shapes.json, shapes.md"
        + ("" if args.no_figures else ", shapes.png")
        + ", *_unfold.vtp)"
    )
    return 0
