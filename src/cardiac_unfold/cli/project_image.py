"""``cardiac-unfold project-image MESH IMAGE -o OUT``: DE-MRI (LGE) intensity onto the LA surface."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.cli._common import (
    add_units,
    check_output,
    formatter,
    load,
    parse_pair,
    stage,
    write_json,
)
from cardiac_unfold.errors import OptionError
from cardiac_unfold.mesh import write_mesh

HELP = """\
Project a delayed-enhancement MRI (DE-MRI / LGE) onto an LA surface (Karim et al. 2014, sec. 4.1).

For every vertex the image is sampled (trilinear, in physical space: spacing, origin and
direction) along the outward normal from A to B mm (--window, default -1,3: 1 mm into the blood
pool to 3 mm out, through the wall) every STEP mm, and the maximum is kept (MIP; --projection
mean for the mean). OUT is MESH with point arrays
  de_intensity  float32, image units (NaN where the window leaves the image)
  de_sd         float32, SDs above the blood-pool mean
  de_iir        float32, intensity / blood-pool mean (image-intensity ratio)
  de_scar       uint8 0/1: de_sd >= 3.3 (--scar-sd T) or de_iir >= T (--scar-iir T)
and every input array unchanged (an input that already has de_* arrays is refused: --prefix).
The blood pool is the --mask segmentation (non-zero voxels, or --mask-label) eroded by
--margin-mm (default 3 mm), or without a mask the image voxels at least that far inside the
surface. --json: scar_area_mm2, scar_percent (of the sampled wall area), blood_pool_mean,
blood_pool_sd and the settings. MESH must be in the image's patient space (ITK/LPS mm): an image
that does not overlap it is an error that says whether the mesh looks like m, cm, RAS or voxel
indices.

examples:
  cardiac-unfold project-image la.vtp lge.nii.gz -o la_de.vtp --json la_de.json
  cardiac-unfold project-image la.vtp lge.nrrd --mask la_seg.nrrd --scar-iir 1.32 -o la_de.vtp
  cardiac-unfold project-image la.vtp lge.mha -o la_de.vtp --views la_de_3d.png
  # then the unfold, coloured in SD with the holes named, and the gaps in the PV rings
  cardiac-unfold la la_de.vtp --layout standard -o la_unfold.vtp --color de_sd --png la_de.png
  cardiac-unfold gaps la_unfold.vtp --json gaps.json --png gaps.png --views gaps_3d.png
"""


def add_parser(sub):
    p = sub.add_parser(
        "project-image",
        help="DE-MRI (LGE) onto the surface: MIP along the normal, SD / IIR, scar",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("mesh", metavar="MESH", help="LA surface in the image's space (mm)")
    p.add_argument("image", metavar="IMAGE", help="DE-MRI: .nii .nii.gz .nrrd .mha .mhd")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output mesh (.vtp)")
    p.add_argument("--json", metavar="FILE", default=None, help="also write a JSON report")
    p.add_argument(
        "--mask",
        metavar="SEG",
        default=None,
        help="blood-pool segmentation (label volume, same patient space)",
    )
    p.add_argument(
        "--mask-label",
        type=int,
        action="append",
        default=None,
        metavar="L",
        help="label of --mask that is blood pool (repeatable; default: non-zero)",
    )
    p.add_argument(
        "--window",
        default="-1,3",
        metavar="A,B",
        help="sampling window along the outward normal, mm (default: -1,3); negative"
        " values need '=': --window=-2,3",
    )
    p.add_argument(
        "--step-mm",
        type=float,
        default=None,
        metavar="S",
        help="sample spacing along the normal (default: min(0.25, half a voxel))",
    )
    p.add_argument(
        "--projection",
        choices=("max", "mean"),
        default="max",
        help="max: maximum-intensity projection (default); mean",
    )
    p.add_argument(
        "--margin-mm",
        type=float,
        default=3.0,
        metavar="M",
        help="blood pool: erosion of the mask / distance inside the surface (default 3)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scar-sd",
        type=float,
        default=None,
        metavar="T",
        help="scar where de_sd >= T (default 3.3)",
    )
    g.add_argument(
        "--scar-iir",
        type=float,
        default=None,
        metavar="T",
        help="scar where de_iir >= T instead (e.g. 1.32, Benito et al. 2017, defined on the"
        " wall's mean intensity: use with --projection mean)",
    )
    p.add_argument("--prefix", default="de", help="prefix of the output arrays (default: de)")
    p.add_argument(
        "--views",
        metavar="PNG",
        default=None,
        help="also render posterior / anterior / left-lateral 3D views (LPS axes)",
    )
    add_units(p)
    return p


def run(args) -> int:
    from cardiac_unfold.mapping.deimage import project_image, read_image
    from cardiac_unfold.prepare.volume import read_label_volume

    out = check_output(args.output, inputs=[args.mesh, args.image])
    js = check_output(args.json, kind="json") if args.json else None
    views = check_output(args.views, kind="png") if args.views else None
    window = parse_pair(args.window, what="--window")
    if not args.prefix.isidentifier():
        raise OptionError(f"--prefix '{args.prefix}' must be a plain name (letters, digits, _)")
    if args.mask_label and not args.mask:
        raise OptionError("--mask-label needs --mask (the segmentation it labels)")
    with stage(f"reading {Path(args.mesh).name}"):
        mesh = load(args.mesh, args.units)
    with stage(f"reading {Path(args.image).name}"):
        image = read_image(args.image)
        mask = read_label_volume(args.mask) if args.mask else None
    with stage(f"projecting onto {mesh.n_vertices:,} vertices"):
        res = project_image(
            mesh,
            image,
            mask=mask,
            mask_labels=args.mask_label,
            window_mm=window,
            step_mm=args.step_mm,
            projection=args.projection,
            margin_mm=args.margin_mm,
            threshold_sd=args.scar_sd,
            threshold_iir=args.scar_iir,
        )
    result = res.to_mesh(mesh, prefix=args.prefix)
    if "source_id" not in result.point_data:
        result = result.with_point_data(source_id=np.arange(mesh.n_vertices, dtype=np.int64))
    with stage(f"writing {out.name}"):
        write_mesh(result, out)
    if js is not None:
        write_json(
            js,
            {
                "input": str(args.mesh),
                "image": str(args.image),
                "mask": args.mask,
                "output": str(out),
                **res.to_dict(),
            },
        )
    if views is not None:
        from cardiac_unfold.render.scar import array_style, render_scar_views

        name = f"{args.prefix}_sd" if res.rule == "sd" else f"{args.prefix}_iir"
        with stage(f"drawing {views.name}"):
            render_scar_views(
                result,
                views,
                scalars=name,
                style=array_style(name, threshold=res.threshold),
                axes={"posterior": (0, 1, 0), "left": (1, 0, 0), "superior": (0, 0, 1)},
                title=f"{Path(args.mesh).name}: DE-MRI MIP (LPS views)",
            )
    if res.covered_fraction < 1.0:
        import warnings

        warnings.warn(
            f"the image covers {100 * res.covered_fraction:.1f} % of the vertices; the others"
            f" have NaN {args.prefix}_intensity and are not counted in the wall area",
            stacklevel=1,
        )
    p = res.pool
    print(
        f"wrote {out}: {mesh.n_vertices} vertices, scar {res.scar_area_mm2:.1f} mm²"
        f" ({res.scar_percent:.1f} % of {res.wall_area_mm2:.1f} mm² sampled wall), blood pool"
        f" {p.mean:.4g} ± {p.sd:.4g} ({p.source}, {p.n_samples} voxels), threshold"
        f" {res.rule} >= {res.threshold:g}"
    )
    return 0
