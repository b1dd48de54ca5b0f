"""``cardiac-unfold import-carto EXPORT_DIR -o OUTDIR``: a CARTO 3 export folder → one ``.vtp`` per
map, the point tables and position traces as CSV, and ``import.json`` listing what was read."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import formatter, write_json
from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import write_atomic, write_mesh

HELP = """\
Import a CARTO 3 export folder (Biosense Webster): every map, point table and trace.

OUTDIR (created if missing; its parent must exist) receives
  <map>.vtp              the map surface in mm, vertices in file order, deleted triangles
                         (groupId -1000000) dropped, hidden ones kept with cell array 'hidden'=1;
                         point arrays per colour channel: unipolar_mV, bipolar_mV, lat_ms,
                         impedance (ohm), force (g), ... (-10000 -> NaN), scar_tag, eml_tag,
                         normal, group_id
  <map>_points.csv       the map's _car.txt: point_id, x,y,z (mm), orientation, unipolar_mV,
                         bipolar_mV, lat_ms, impedance, col_<k> (empty = no value)
  <map>_point_xml.csv    per point XML: voltages, annotations, window of interest (ms)
  positions.csv          every electrode/sensor trace: map, point_id, kind, on_annotation, file,
                         electrode, time_ms, x, y, z (mm)
  contact_force.csv      every contact-force file (force in g)
  visitag_<name>.csv     VisiTag tables (Sites: x, y, z in mm)
  import.json            study name, units, maps (counts), tags, and every file with what read it
--interpolate nearest|idw|rbf also puts each map's mapping points (its _car.txt) onto its surface
as point arrays bipolar_mV_points, unipolar_mV_points, lat_ms_points (NaN farther than
--max-distance-mm, default 10 mm, from every point with a value), as mapping systems colour
their shells; the arrays from the .mesh colours are kept as they are.
A broken, truncated or unknown-version file is an error naming the file and line (exit 2); nothing
is written then.

example:
  cardiac-unfold import-carto Export_Study-1 -o carto/
  cardiac-unfold prepare carto/2-Map.vtp -o la_open.vtp            # or straight to 'la'
  cardiac-unfold la carto/2-Map.vtp --layout standard -o la_unfold.vtp --color bipolar_mV --png la.png
"""


def add_parser(sub):
    p = sub.add_parser(
        "import-carto",
        help="CARTO 3 export folder → one .vtp per map + points/traces CSV",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("export_dir", metavar="EXPORT_DIR", help="the CARTO export folder")
    p.add_argument("-o", "--output", metavar="OUTDIR", required=True, help="output folder")
    p.add_argument(
        "--interpolate",
        choices=("nearest", "idw", "rbf"),
        default=None,
        help="also interpolate the mapping points onto each map (arrays *_points)",
    )
    p.add_argument(
        "--max-distance-mm",
        type=float,
        default=10.0,
        metavar="D",
        help="--interpolate: NaN beyond D mm from every point (default 10)",
    )
    return p


POINT_SIGNALS = ("bipolar_mV", "unipolar_mV", "lat_ms")


def _with_points(mesh, table, *, method: str, max_distance_mm: float):
    """``mesh`` with the table's signals interpolated onto it (arrays ``<signal>_points``)."""
    import numpy as np

    from cardiac_unfold.mapping.points import interpolate_points

    P = np.c_[table["x"], table["y"], table["z"]]
    vals = np.c_[tuple(table[k] for k in POINT_SIGNALS)]
    r = interpolate_points(mesh.V, P, vals, method=method, max_distance_mm=max_distance_mm)
    return mesh.with_point_data(
        **{f"{k}_points": r.values[:, j] for j, k in enumerate(POINT_SIGNALS)}
    )


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "map"


def _write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda tmp: tmp.write_text(text))


def run(args) -> int:
    from cardiac_unfold.io.carto import read_carto_export

    out = Path(args.output)
    if not out.parent.exists():
        raise InputFileError(
            f"output folder's parent '{out.parent}' does not exist; create it first"
        )
    if out.exists() and not out.is_dir():
        raise InputFileError(f"output '{out}' is a file; give a folder")
    src = Path(args.export_dir).resolve()
    if out.exists() and out.resolve() == src:
        raise InputFileError(
            "OUTDIR is the export folder; inputs are never overwritten, choose another"
        )
    if args.interpolate and not args.max_distance_mm > 0:
        raise OptionError(f"--max-distance-mm {args.max_distance_mm}; expected > 0 mm")
    # everything is read (and checked) before anything is written
    ex = read_carto_export(args.export_dir)
    meshes = {}
    for name, cm in ex.maps.items():
        m = cm.mesh
        if args.interpolate and name in ex.points and ex.points[name].table.n_rows:
            m = _with_points(
                m,
                ex.points[name].table,
                method=args.interpolate,
                max_distance_mm=args.max_distance_mm,
            )
        # the contract's source_id: each vertex's row in the .mesh (vertices are never reordered)
        meshes[name] = m.with_point_data(source_id=np.arange(m.n_vertices, dtype=np.int64))
    out.mkdir(exist_ok=True)
    summary = {"study": None, "maps": {}, "files": dict(ex.files)}
    if ex.study is not None:
        summary["study"] = {
            "name": ex.study.name,
            "distance_unit": ex.study.distance_unit,
            "colourings": {
                str(k): {"name": n, "unit": u} for k, (n, u) in ex.study.colourings.items()
            },
            "tags": {str(k): {"short": s, "full": f} for k, (s, f) in ex.study.tags.items()},
        }
    for name, cm in ex.maps.items():
        fn = out / f"{_safe(name)}.vtp"
        write_mesh(meshes[name], fn)
        entry = {
            "file": fn.name,
            "n_vertices": cm.mesh.n_vertices,
            "n_triangles": cm.mesh.n_faces,
            "n_deleted_triangles": cm.n_deleted,
            "n_hidden_triangles": cm.n_hidden,
            "point_arrays": list(meshes[name].point_data),
        }
        if name in ex.points:
            cp = ex.points[name]
            pfn = out / f"{_safe(name)}_points.csv"
            _write_text(pfn, cp.table.to_csv_text())
            entry.update(points_file=pfn.name, n_points=cp.table.n_rows, car_version=cp.version)
        if name in ex.point_xml:
            xfn = out / f"{_safe(name)}_point_xml.csv"
            _write_text(xfn, ex.point_xml[name].to_csv_text())
            entry["point_xml_file"] = xfn.name
        summary["maps"][name] = entry
        print(
            f"{name}: {cm.mesh.n_vertices} vertices, {cm.mesh.n_faces} triangles, "
            f"{entry.get('n_points', 0)} points -> {fn}"
        )
    _write_text(out / "positions.csv", ex.traces.to_csv_text())
    _write_text(out / "contact_force.csv", ex.contact_force.to_csv_text())
    for stem, t in ex.visitag.items():
        _write_text(out / f"visitag_{_safe(stem)}.csv", t.to_csv_text())
    summary["n_position_rows"] = ex.traces.n_rows
    summary["n_contact_force_rows"] = ex.contact_force.n_rows
    summary["visitag"] = {k: t.n_rows for k, t in ex.visitag.items()}
    summary["visitag_settings"] = dict(ex.visitag_settings)
    write_json(out / "import.json", summary)
    print(
        f"positions: {ex.traces.n_rows} rows; contact force: {ex.contact_force.n_rows} rows; "
        f"VisiTag: {', '.join(f'{k} {t.n_rows}' for k, t in ex.visitag.items()) or 'none'} -> {out}"
    )
    return 0
