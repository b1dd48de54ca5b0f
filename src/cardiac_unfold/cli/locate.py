"""``cardiac-unfold locate UNFOLD --xyz IN.csv -o OUT.csv`` (and ``--uv IN.csv``): move points
between a surface and its 2D map."""

from __future__ import annotations

import csv
import io
import warnings
from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import check_output, formatter, load
from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning, write_atomic

HELP = """\
Move points between an unfolded surface and its 2D map.

  --xyz IN.csv   3D points (mm), header x,y,z. OUT.csv repeats every input column and adds
                 u,v (the map position of the nearest surface point), distance_mm (from the
                 point to the surface, mm) and face (the triangle index). The nearest point is
                 the exact closest point on the triangles, not the nearest vertex.
  --uv IN.csv    map points, header u,v. OUT.csv adds x,y,z (mm) and face; a point outside
                 the map (or in a hole) gets empty x,y,z and face -1, and so does a point on a
                 folded triangle of the map (a warning says how many).

UNFOLD is an output of 'cardiac-unfold la' (point array uv, mm) or 'lv' (point array bullseye,
the unit disc); --map-array names another 2D point array. Columns may come in any order, with
spaces around names and values; other columns are carried through unchanged. Numbers are
written with full precision.

example:
  cardiac-unfold la la.vtp -o la_unfold.vtp
  printf 'x,y,z,label\\n12.5,-3.0,40.2,tip1\\n' > tips.csv
  cardiac-unfold locate la_unfold.vtp --xyz tips.csv -o tips_uv.csv
  #  tips_uv.csv:  x,y,z,label,u,v,distance_mm,face
  cardiac-unfold locate la_unfold.vtp --uv picks.csv -o picks_xyz.csv
  cardiac-unfold locate lv_bullseye.vtp --xyz carto_points.csv -o carto_bullseye.csv \\
      --max-distance-mm 10
"""

XYZ_IN = ("x", "y", "z")
XYZ_OUT = ("u", "v", "distance_mm", "face")
UV_IN = ("u", "v")
UV_OUT = ("x", "y", "z", "face")


def add_parser(sub):
    p = sub.add_parser(
        "locate",
        help="move points between a surface and its 2D map (CSV in, CSV out)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument(
        "unfold", metavar="UNFOLD", help="output of 'la' or 'lv' (mesh with a 2D point array)"
    )
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument(
        "--xyz", metavar="IN.csv", help="3D points in mm (columns x,y,z) → map positions"
    )
    g.add_argument("--uv", metavar="IN.csv", help="map points (columns u,v) → 3D points in mm")
    p.add_argument("-o", "--output", metavar="OUT.csv", required=True, help="output CSV")
    p.add_argument(
        "--map-array",
        metavar="NAME",
        default=None,
        help="point array holding the 2D map (default: uv, else bullseye)",
    )
    p.add_argument(
        "--max-distance-mm",
        type=float,
        default=None,
        metavar="D",
        help="with --xyz: points farther than D mm from the surface get empty u,v,"
        "distance_mm and face -1",
    )
    return p


def read_points_csv(
    path, required: tuple[str, ...]
) -> tuple[list[str], list[list[str]], np.ndarray]:
    """Read a CSV with a header naming at least ``required`` columns (any order, any case).

    Returns the header (names stripped), the rows (cells stripped) and the required columns as a
    (k, len(required)) float64 array.

    Raises
    ------
    InputFileError
        Missing or empty file, missing columns, ragged rows, non-numeric, NaN or inf values.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    rows = [
        r
        for r in csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
        if any(c.strip() for c in r)
    ]
    want = ", ".join(required)
    if not rows:
        raise InputFileError(
            f"{path} is empty; expected a header line '{want}' and one row per point"
        )
    header = [c.strip() for c in rows[0]]
    lower = [h.lower() for h in header]
    cols = []
    for name in required:
        hits = [i for i, h in enumerate(lower) if h == name]
        if not hits:
            raise InputFileError(
                f"{path}: header has no column '{name}' (found: {', '.join(header) or 'nothing'});"
                f" expected columns {want}"
            )
        if len(hits) > 1:
            raise InputFileError(f"{path}: column '{name}' appears {len(hits)} times in the header")
        cols.append(hits[0])
    body = [[c.strip() for c in r] for r in rows[1:]]
    if not body:
        raise InputFileError(f"{path} has a header but no points; expected one row per point")
    for i, r in enumerate(body):
        if len(r) != len(header):
            raise InputFileError(
                f"{path}: line {i + 2} has {len(r)} fields but the header has {len(header)}"
            )
    vals = np.empty((len(body), len(required)))
    for j, c in enumerate(cols):
        col = [r[c] for r in body]
        try:
            vals[:, j] = np.asarray(col, dtype=np.float64)
        except ValueError:
            bad = next(i for i, x in enumerate(col) if not _is_float(x))
            raise InputFileError(
                f"{path}: line {bad + 2}, column '{header[c]}': '{col[bad]}' is not a number"
            ) from None
        nonfinite = ~np.isfinite(vals[:, j])
        if nonfinite.any():
            bad = int(np.flatnonzero(nonfinite)[0])
            raise InputFileError(
                f"{path}: line {bad + 2}, column '{header[c]}' is '{col[bad]}';"
                " every point needs finite coordinates (remove the row)"
            )
    return header, body, vals


def _is_float(x: str) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


def _fmt(a: np.ndarray) -> list[str]:
    """Full-precision text (shortest repr that round-trips); NaN → empty cell."""
    return ["" if x != x else repr(x) for x in a.tolist()]


def write_points_csv(
    path, header: list[str], body: list[list[str]], new: dict[str, list[str]]
) -> Path:
    """Write the input columns (minus any replaced by ``new``) followed by the ``new`` columns."""
    lower = [h.lower() for h in header]
    replaced = [h for h, lo in zip(header, lower) if lo in new]
    if replaced:
        warnings.warn(
            f"input columns {', '.join(replaced)} are replaced by the computed ones",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    keep = [i for i, lo in enumerate(lower) if lo not in new]
    names = [header[i] for i in keep] + list(new)
    cols = list(new.values())

    def writer(tmp: Path) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(names)
            w.writerows([r[i] for i in keep] + [c[k] for c in cols] for k, r in enumerate(body))

    return write_atomic(path, writer)


def run(args) -> int:
    from cardiac_unfold.mapping.locate import UnfoldMap

    out = check_output(args.output, kind="csv", inputs=[args.unfold, args.xyz, args.uv])
    src = args.xyz if args.xyz is not None else args.uv
    if Path(src).resolve() == out.resolve():
        raise InputFileError(f"output {out} is the input CSV; choose another output name")
    if args.uv is not None and args.max_distance_mm is not None:
        raise OptionError(
            "--max-distance-mm applies to --xyz only (a --uv point is on the map or not)"
        )
    required = XYZ_IN if args.xyz is not None else UV_IN
    header, body, vals = read_points_csv(src, required)
    um = UnfoldMap.from_mesh(load(args.unfold), args.map_array)
    if args.xyz is not None:
        uv, face, dist = um.to_uv(vals, max_distance_mm=args.max_distance_mm)
        new = {
            "u": _fmt(uv[:, 0]),
            "v": _fmt(uv[:, 1]),
            "distance_mm": _fmt(dist),
            "face": [str(f) for f in face.tolist()],
        }
    else:
        res = um.to_xyz(vals)
        xyz, face = res.xyz, res.face
        if res.on_fold.any():
            warnings.warn(
                f"{int(res.on_fold.sum())} of {len(face)} map points lie on the map's"
                f" {int(um.folded.sum())} folded triangles, where a map position stands for more"
                " than one surface point: refused (empty x,y,z and face -1)",
                CardiacUnfoldWarning,
                stacklevel=2,
            )
        new = {
            "x": _fmt(xyz[:, 0]),
            "y": _fmt(xyz[:, 1]),
            "z": _fmt(xyz[:, 2]),
            "face": [str(f) for f in face.tolist()],
        }
    write_points_csv(out, header, body, new)
    return 0
