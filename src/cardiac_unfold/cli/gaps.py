"""``cardiac-unfold gaps UNFOLD --json J``: gaps in the scar ring around each PV pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import (
    check_output,
    formatter,
    load,
    parse_pair,
    stage,
    write_json,
)
from cardiac_unfold.errors import LandmarkError, OptionError

HELP = """\
Gaps in the scar that encircles the pulmonary veins (after PV isolation), on an LA unfold.

Around each PV pair (left = LSPV+LIPV, right = RSPV+RIPV; --groups veins: each vein alone) the
ring is the line at the middle of the band R0..R1 mm of geodesic distance from the veins' ostia
(--band-mm, default 2,12). A ring position is closed where scar lies across the band there;
gaps are the arcs of at least --min-gap-mm (default 2 mm) that are not closed. The JSON lists
per ring its length (mm), scar_fraction and gap_fraction, and each gap: length along the ring
(mm), centre / start / end (mm), its place on the map (uv, mm) and atrial region. --png draws the
unfold coloured by --color (default: de_sd if present, else the scar array) with the holes named,
the rings dashed and the gaps thick blue and numbered; --views the same in 3D (posterior,
anterior, left lateral, from the veins' anatomical frame).

UNFOLD is an output of 'cardiac-unfold la' (point arrays uv and ostium: the holes are named).

examples:
  cardiac-unfold la la_de.vtp --layout standard -o la_unfold.vtp
  cardiac-unfold gaps la_unfold.vtp --json gaps.json --png gaps.png --views gaps_3d.png
  cardiac-unfold gaps nunez_unfold.vtp --scar scar --color scar --json gaps.json --png gaps.png
"""


def add_parser(sub):
    p = sub.add_parser(
        "gaps",
        help="gaps in the scar ring around each PV pair (JSON, map and 3D figures)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("unfold", metavar="UNFOLD", help="output of 'cardiac-unfold la'")
    p.add_argument(
        "--scar",
        default=None,
        metavar="ARRAY",
        help="0/1 scar point array (default: de_scar, else scar)",
    )
    p.add_argument(
        "--groups",
        choices=("pairs", "veins"),
        default="pairs",
        help="pairs: joint encirclement of each PV pair (default); veins: each vein",
    )
    p.add_argument(
        "--band-mm",
        default="2,12",
        metavar="R0,R1",
        help="distances from the ostia between which the ring lies (default 2,12)",
    )
    p.add_argument(
        "--min-gap-mm",
        type=float,
        default=2.0,
        metavar="G",
        help="shorter unscarred arcs are not gaps (default 2 mm)",
    )
    p.add_argument("--json", metavar="FILE", default=None, help="write the gap report")
    p.add_argument("--png", metavar="FILE", default=None, help="draw the unfold with the gaps")
    p.add_argument("--views", metavar="FILE", default=None, help="3D views with the gaps (PNG)")
    p.add_argument(
        "--color",
        metavar="ARRAY",
        default=None,
        help="array colouring the figures (default: de_sd if present, else --scar)",
    )
    return p


def run(args) -> int:
    from cardiac_unfold.metrics.gaps import gap_summary, ring_gaps
    from cardiac_unfold.metrics.regions import atrial_frame, find_openings

    js = check_output(args.json, kind="json") if args.json else None
    png = check_output(args.png, kind="png") if args.png else None
    views = check_output(args.views, kind="png") if args.views else None
    if not (js or png or views):
        raise OptionError("nothing to write: give --json, --png and/or --views")
    band = parse_pair(args.band_mm, what="--band-mm")
    with stage(f"reading {Path(args.unfold).name}"):
        mesh = load(args.unfold)
    pd = mesh.point_data
    if "uv" not in pd:
        raise OptionError(
            f"{args.unfold} has no point array 'uv': give an output of 'cardiac-unfold la'"
        )
    scar_name = args.scar or ("de_scar" if "de_scar" in pd else "scar")
    if scar_name not in pd:
        raise OptionError(
            f"no scar array '{scar_name}' in {args.unfold} (arrays:"
            f" {', '.join(pd) or 'none'}); run project-image first or pass --scar"
        )
    color = args.color or ("de_sd" if "de_sd" in pd else scar_name)
    if color not in pd:
        raise OptionError(f"--color {color}: no such point array; the mesh has {', '.join(pd)}")
    # vertices outside the image's field of view (NaN intensity of the same projection) are
    # unmeasured, not healthy: their ring positions are neither scar nor gap
    stem = scar_name[: -len("_scar")] if scar_name.endswith("_scar") else None
    valid = (
        np.isfinite(np.asarray(pd[f"{stem}_intensity"], dtype=np.float64))
        if stem and f"{stem}_intensity" in pd
        else None
    )
    uv = np.asarray(pd["uv"], dtype=np.float64)
    openings = find_openings(mesh, uv)
    with stage("measuring the rings"):
        rings = ring_gaps(
            mesh,
            pd[scar_name],
            openings,
            uv=uv,
            groups=args.groups,
            band_mm=band,
            min_gap_mm=args.min_gap_mm,
            valid=valid,
        )
    if js is not None:
        write_json(
            js,
            {
                "input": str(args.unfold),
                "scar_array": scar_name,
                "groups": args.groups,
                "min_gap_mm": args.min_gap_mm,
                **gap_summary(rings),
                "openings": openings.to_dict(),
            },
        )
    from cardiac_unfold.render.scar import (
        ArrayStyle,
        array_style,
        plot_scar_map,
        render_scar_views,
    )

    vals = np.asarray(pd[color], dtype=np.float64)
    style = array_style(color)
    if style is None:
        fin = vals[np.isfinite(vals)]
        lo, hi = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
        style = ArrayStyle("YlOrRd", lo, hi if hi > lo else lo + 1.0, color)
    loops = [openings.rim, *[h.vertices for h in openings.holes]]
    names = ["", *[h.name or "" for h in openings.holes]]
    if png is not None:
        with stage(f"drawing {png.name}"):
            plot_scar_map(
                uv,
                mesh.F,
                png,
                values=vals,
                style=style,
                loops=loops,
                loop_names=names,
                rings=rings,
                title=f"{Path(args.unfold).name}: scar rings and gaps ({color})",
            )
    if views is not None:
        try:
            fr = atrial_frame(mesh.V, mesh.F, openings)
            axes = {"posterior": fr.posterior, "left": fr.left, "superior": fr.superior}
            mirror = fr.handedness == "left"
            how = "veins' frame" + (", mirrored frame drawn right-handed" if mirror else "")
        except LandmarkError:  # fewer than four named veins: the patient's LPS axes
            axes = {"posterior": (0, 1, 0), "left": (1, 0, 0), "superior": (0, 0, 1)}
            mirror, how = False, "LPS axes"
        with stage(f"drawing {views.name}"):
            render_scar_views(
                mesh,
                views,
                scalars=color,
                style=style,
                axes=axes,
                rings=rings,
                labels={h.name: h.centroid_mm for h in openings.holes if h.name},
                mirror=mirror,
                title=f"{Path(args.unfold).name} ({how})",
            )
    for r in rings:
        gl = ", ".join(
            f"{g.length_mm:.1f} mm {g.region or ''}{' (at the edge)' if g.at_boundary else ''}".strip()
            for g in r.gaps
        )
        seen = (
            f" ({r.measured_length_mm:.1f} mm measured)"
            if r.measured_length_mm < r.length_mm - 1e-6
            else ""
        )
        print(
            f"{r.name} ring ({'+'.join(r.veins)}): {r.length_mm:.1f} mm{seen}, scar"
            f" {100 * r.scar_fraction:.1f} %, {len(r.gaps)} gap(s){': ' + gl if gl else ''}"
        )
    return 0
