"""``cardiac-unfold import-ensite DIF.xml -o OUT.vtp``: an EnSite DIF 5.0 geometry export → mesh."""

from __future__ import annotations

from cardiac_unfold.cli._common import check_output, formatter, write_json
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import write_mesh

HELP = """\
Import an EnSite NavX / Precision DIF 5.0 export (DxLandmarkGeo.xml, ModelGroups.xml).

OUT holds the volume's surface in mm (vertices in file order, the 1-based polygons made 0-based)
with point arrays normal, map_status and the map data named from the file's comment: bipolar_mV
('P-P Voltage', 'Bipolar'), unipolar_mV, lat_ms ('LAT'), else map_data. A file with several
volumes needs --volume NAME. --json writes the volume names, the raw map names, the status codes
and the <Labels> landmarks (mm). A broken or unknown-version file is an error naming file and line.

example:
  cardiac-unfold import-ensite DxLandmarkGeo.xml -o la.vtp --json la_ensite.json
  cardiac-unfold la la.vtp --layout standard -o la_unfold.vtp --color bipolar_mV --png la.png
"""


def add_parser(sub):
    p = sub.add_parser(
        "import-ensite",
        help="EnSite DIF 5.0 XML → mesh with its map data",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("dif", metavar="DIF.xml", help="DxLandmarkGeo.xml or ModelGroups.xml")
    p.add_argument("-o", "--output", metavar="OUT", required=True, help="output mesh (.vtp)")
    p.add_argument(
        "--volume", metavar="NAME", default=None, help="the volume to write (several in the file)"
    )
    p.add_argument(
        "--json", metavar="SIDECAR", default=None, help="volume names, map names, labels"
    )
    return p


def run(args) -> int:
    from cardiac_unfold.io.ensite import read_ensite_dif

    out = check_output(args.output, inputs=[args.dif])
    js = check_output(args.json, kind="json") if args.json else None
    vols = read_ensite_dif(args.dif)
    names = [v.name for v in vols]
    if args.volume is not None:
        if args.volume not in names:
            raise OptionError(
                f"--volume {args.volume}: not in the file; its volumes: {', '.join(names)}"
            )
        vol = vols[names.index(args.volume)]
    elif len(vols) > 1:
        raise OptionError(
            f"the file holds {len(vols)} volumes ({', '.join(names)}); pick one with --volume NAME"
        )
    else:
        vol = vols[0]
    import numpy as np

    # the contract's source_id: each vertex's row in the file (vertices are never reordered)
    write_mesh(
        vol.mesh.with_point_data(source_id=np.arange(vol.mesh.n_vertices, dtype=np.int64)), out
    )
    if js is not None:
        write_json(
            js,
            {
                "volumes": names,
                "volume": vol.name,
                "version": vol.version,
                "map_names": list(vol.map_names),
                "point_arrays": list(vol.mesh.point_data),
                "status_codes": {str(k): v for k, v in vol.status_codes.items()},
                "labels_mm": {k: v.tolist() for k, v in vol.labels.items()},
            },
        )
    print(
        f"wrote {out}: volume {vol.name}, {vol.mesh.n_vertices} vertices, {vol.mesh.n_faces} triangles,"
        f" arrays {', '.join(vol.mesh.point_data) or 'none'}"
    )
    return 0
