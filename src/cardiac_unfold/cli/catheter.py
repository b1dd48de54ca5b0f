"""``cardiac-unfold catheter UNFOLD --positions POS.csv -o OUT.csv [--png FIG]``: catheter
positions (a CARTO trace, tips) onto the wall and the unfold, with contact and distance."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import check_output, formatter, load
from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import write_atomic

HELP = """\
Place catheter positions on an LA unfold (Karim et al. 2014 §4.3).

POS.csv has columns x,y,z (mm; any others are carried through), e.g. the positions.csv written by
'import-carto'. OUT.csv repeats every input column and adds wall_x,wall_y,wall_z (the closest point
of the wall, mm), distance_mm (to the wall), in_contact (1 when distance_mm <= --contact-mm),
u,v (the place on the unfold, mm), face (triangle index; -1 and empty values beyond
--max-distance-mm) and side: the region of the wall point (roof, anterior, posterior, left, right,
inferior; the frame of 'metrics' from the four named veins and the MV; empty when the unfold's
veins are not named, e.g. an LA without --layout or zero-click names). Rows keep their order: within a trace, time order.

--png draws the unfold (holes outlined and named) with each trace as a line fading from old to
new, filled markers in contact, hollow ones off the wall, a star at the latest position; --color
colours the map (bipolar_mV, unipolar_mV, lat_ms with the clinical scales). --where COL=VALUE
(repeatable) keeps matching rows only (e.g. --where map=2-Map --where kind=sensor); a trace is the
rows sharing the --trace-by columns (default: file and electrode where present, else all rows).

example:
  cardiac-unfold phantom carto_la -o export/ && cardiac-unfold import-carto export/ -o carto/
  cardiac-unfold la carto/1-LA.vtp --layout standard -o la_unfold.vtp
  cardiac-unfold catheter la_unfold.vtp --positions carto/positions.csv -o tips.csv \\
      --png tips.png --color bipolar_mV
"""

OUT_COLUMNS = ("wall_x", "wall_y", "wall_z", "distance_mm", "in_contact", "u", "v", "face", "side")


def _sides(mesh, uv, wall_xyz) -> tuple[list[str], str]:
    """Region of each wall point (roof, anterior, posterior, left, right, inferior: Karim et al.
    §2.2.3.4, metrics.regions' frame from the four named veins and the MV); empty names and the
    reason when the unfold's veins are not named."""
    from cardiac_unfold.errors import CardiacUnfoldError
    from cardiac_unfold.metrics.regions import REGIONS, atrial_frame, find_openings, region_labels

    try:
        frame = atrial_frame(mesh.V, mesh.F, find_openings(mesh, uv))
    except CardiacUnfoldError as exc:
        return [""] * len(wall_xyz), " ".join(str(exc).split())
    ok = np.isfinite(wall_xyz).all(axis=1)
    lab = np.full(len(wall_xyz), -1)
    if ok.any():
        lab[ok] = region_labels(wall_xyz[ok], frame)
    return [REGIONS[i] if i >= 0 else "" for i in lab], ""


def add_parser(sub):
    p = sub.add_parser(
        "catheter",
        help="catheter positions → wall distance, contact and place on the unfold (CSV, PNG)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "unfold", metavar="UNFOLD", help="output of 'cardiac-unfold la' (point array uv)"
    )
    p.add_argument(
        "--positions", metavar="POS.csv", required=True, help="positions, columns x,y,z (mm)"
    )
    p.add_argument("-o", "--output", metavar="OUT.csv", required=True, help="output CSV")
    p.add_argument(
        "--contact-mm",
        type=float,
        default=3.0,
        metavar="D",
        help="in contact within D mm of the wall (default 3)",
    )
    p.add_argument(
        "--max-distance-mm",
        type=float,
        default=None,
        metavar="D",
        help="positions farther than D mm from the wall are not placed",
    )
    p.add_argument(
        "--where", action="append", default=[], metavar="COL=VALUE", help="keep matching rows"
    )
    p.add_argument(
        "--trace-by",
        metavar="COL[,COL]",
        default=None,
        help="columns grouping rows into traces (default: file,electrode when present)",
    )
    p.add_argument("--png", metavar="FILE", default=None, help="also draw the traces on the unfold")
    p.add_argument(
        "--color", metavar="ARRAY", default=None, help="--png: colour the map by this point array"
    )
    p.add_argument(
        "--zoom-mm",
        type=float,
        default=None,
        metavar="M",
        help="--png: show only the traces' extent plus M mm around it",
    )
    return p


def _read_csv(path: str):
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{path}: not UTF-8 text ({exc.reason})") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputFileError(f"{path}: empty CSV; expected a header with x,y,z")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in "xyz" if c not in header]
    if missing:
        raise InputFileError(
            f"{path}: no column {', '.join(missing)} (header: {','.join(header)}); expected x,y,z in mm"
        )
    body = [r for r in rows[1:] if any(x.strip() for x in r)]
    for i, r in enumerate(body):
        if len(r) != len(header):
            raise InputFileError(f"{path}:{i + 2}: {len(r)} fields; the header has {len(header)}")
    return header, body


def run(args) -> int:
    from cardiac_unfold.mapping.catheter import CatheterMapper

    out = check_output(args.output, kind="csv", inputs=[args.unfold, args.positions])
    png = check_output(args.png, kind="png") if args.png else None
    header, body = _read_csv(args.positions)
    for w in args.where:
        col, sep, val = w.partition("=")
        if not sep or col.strip() not in header:
            raise OptionError(
                f"--where {w}: expected COL=VALUE with COL one of {', '.join(header)}"
            )
        j = header.index(col.strip())
        body = [r for r in body if r[j].strip() == val.strip()]
    if not body:
        raise InputFileError(
            f"{args.positions}: no position rows{' match --where' if args.where else ''}"
        )
    idx = [header.index(c) for c in "xyz"]
    try:
        X = np.array([[float(r[j]) for j in idx] for r in body])
    except ValueError as exc:
        raise InputFileError(f"{args.positions}: x,y,z must be numbers ({exc})") from None
    mesh = load(args.unfold)
    mapper = CatheterMapper(mesh, contact_mm=args.contact_mm)
    t = mapper.map(X, max_distance_mm=args.max_distance_mm)

    sides, why = _sides(mesh, mapper.map_.uv, t.wall_xyz)

    def fmt(v):
        return "" if not np.isfinite(v) else repr(float(v))

    lines = [",".join([*header, *OUT_COLUMNS])]
    for i, r in enumerate(body):
        ok = t.face[i] >= 0
        extra = [
            *map(fmt, t.wall_xyz[i]),
            fmt(t.distance_mm[i]),
            str(int(t.in_contact[i])) if ok else "",
            *map(fmt, t.uv[i]),
            str(int(t.face[i])),
            sides[i],
        ]
        lines.append(",".join([*r, *extra]))
    text = "\n".join(lines) + "\n"
    write_atomic(out, lambda tmp: tmp.write_text(text))
    if args.trace_by is not None:
        by = [c.strip() for c in args.trace_by.split(",")]
    else:  # import-carto's positions.csv: one trace per file and electrode
        by = [c for c in ("file", "electrode") if c in header]
    bad = [c for c in by if c not in header]
    if bad:
        raise OptionError(
            f"--trace-by {args.trace_by}: no column {', '.join(bad)} (header: {','.join(header)})"
        )
    cols = [header.index(c) for c in by]
    keys = [tuple(r[j] for j in cols) for r in body]
    order: dict = {}
    for i, k in enumerate(keys):
        order.setdefault(k, []).append(i)
    groups = [np.array(v) for v in order.values()]
    if png is not None:
        from cardiac_unfold.mesh.topology import boundary_loops
        from cardiac_unfold.render.clinical import CLINICAL_ARRAYS, plot_clinical_map

        if args.color and args.color not in mesh.point_data:
            raise OptionError(
                f"--color {args.color}: no such point array; the mesh has {', '.join(mesh.point_data)}"
            )
        loops = boundary_loops(mesh.F, mesh.n_vertices)
        names = []
        if "ostium" in mesh.point_data:
            from cardiac_unfold.anatomy import OSTIUM_CODES

            code_name = {v: k for k, v in OSTIUM_CODES.items() if k != "DEFECT"}
            names = [code_name.get(int(mesh.point_data["ostium"][lp[0]]), "") for lp in loops]
        name = args.color if args.color in CLINICAL_ARRAYS else None
        plot_clinical_map(
            mapper.map_.uv,
            mesh.F,
            png,
            values=mesh.point_data.get(args.color) if name else None,
            name=name,
            loops=loops,
            loop_names=[n if n != "MV" else "" for n in names],
            traces=[(t.uv[g], t.in_contact[g]) for g in groups],
            zoom_mm=args.zoom_mm,
            title=f"{Path(args.unfold).name}: {len(body)} catheter positions"
            f" ({int(t.in_contact.sum())} within {args.contact_mm:g} mm of the wall)",
        )
    n_ok = int((t.face >= 0).sum())
    print(
        f"wrote {out}: {len(body)} positions, {n_ok} placed, {int(t.in_contact.sum())} in contact"
        f" (<= {args.contact_mm:g} mm), distance to the wall {np.nanmin(t.distance_mm):.2f}–"
        f"{np.nanmax(t.distance_mm):.2f} mm"
        if n_ok
        else f"wrote {out}: no position within --max-distance-mm"
    )
    if why:
        print(f"  side: not labelled ({why})")
    else:
        counts = {k: sides.count(k) for k in dict.fromkeys(sides) if k}
        print("  side: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0
