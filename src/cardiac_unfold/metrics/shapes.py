"""The regular-shape validation of Karim et al. (2014, §2.2.1, §3.1, Figs. 4 and 8).

A hemisphere, a paraboloid and a truncated ellipsoid (the phantoms of
:mod:`cardiac_unfold.phantoms`, open at their rim) are unfolded onto the square by
:func:`cardiac_unfold.unfold.la.unfold_la`, textured with stripes defined in 3D (along the axis for
the hemisphere, around it for the other two, as in the paper) and measured with
:func:`cardiac_unfold.metrics.distortion.distortion`.

Two numbers carry the paper's qualitative findings:

* **the trend between shapes** — "increased stretching going from the hemisphere to the
  ellipsoid": the area-weighted mean of |log2 r| of the paper's map r (2D/3D mean adjacent
  distance; 0 = no distortion, 1 = a factor of two), and the same for the triangle area ratio;
* **the corners** — "the corners generally experience greater stretching": the mean r over the
  vertices within 15 % of the side from a corner of the square against that within 25 % of the
  side from its centre.

Examples
--------
>>> res = validate_shapes(n_vertices=800)
>>> [r.name for r in res]
['hemisphere', 'paraboloid', 'truncated_ellipsoid']
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics.distortion import Distortion, add_distortion_arrays, distortion
from cardiac_unfold.metrics.textures import face_texture, subdivide

#: name -> (label, phantom options, texture options, view direction)
SHAPES = {
    "hemisphere": (
        "Hemisphere (R 20 mm)",
        {"radius_mm": 20.0},
        {"direction": (1.0, 0.0, 0.0)},
        (0.0, 1.0, -0.55),
    ),
    "paraboloid": (
        "Paraboloid (R 20, depth 30 mm)",
        {"radius_mm": 20.0, "depth_mm": 30.0},
        {"direction": (0.0, 0.0, 1.0)},
        (0.0, 1.0, -0.35),
    ),
    "truncated_ellipsoid": (
        "Truncated ellipsoid (20, 20, 30 mm, cut z = 15)",
        {"semi_axes_mm": (20.0, 20.0, 30.0), "cut_z_mm": 15.0},
        {"direction": (0.0, 0.0, 1.0)},
        (0.0, 1.0, -0.35),
    ),
}
#: corner zone: within this fraction of the side from a corner; centre zone: from the centre
CORNER_FRACTION = 0.15
CENTRE_FRACTION = 0.25


@dataclass(frozen=True, eq=False)
class ShapeResult:
    """One shape unfolded and measured.

    Attributes
    ----------
    name, label : str
    mesh : Mesh
        The unfold (3D, mm) with ``uv``, the texture (cell array ``texture``) and the distortion
        arrays.
    uv : (n, 2) float64, mm
    side_mm : float, mm
        Side of the square.
    distortion : Distortion
    texture : (m,) float64
        Stripes at the triangle centroids.
    texture_mesh : Mesh
        The surface subdivided ``texture_levels`` times (for drawing the texture finer than the
        mesh), with point array ``uv`` and cell array ``texture``.
    texture_name : str
    corner_edge_ratio, centre_edge_ratio : float
        Vertex-area-weighted mean of the paper's ratio in the corner and centre zones.
    corner_abs_log2, centre_abs_log2 : float
        Same for |log2 ratio|.
    n_flipped : int
    view_direction, view_up : (3,) float
        Camera of the 3D view.
    """

    name: str
    label: str
    mesh: Mesh = field(repr=False)
    uv: np.ndarray = field(repr=False)
    side_mm: float
    distortion: Distortion = field(repr=False)
    texture: np.ndarray = field(repr=False)
    texture_mesh: Mesh = field(repr=False)
    texture_name: str
    corner_edge_ratio: float
    centre_edge_ratio: float
    corner_abs_log2: float
    centre_abs_log2: float
    n_flipped: int
    view_direction: tuple = (0.0, 1.0, -0.4)
    view_up: tuple = (0.0, 0.0, 1.0)

    def to_dict(self) -> dict:
        s = self.distortion.summary()
        s.pop("definitions", None)
        return {
            "name": self.name,
            "label": self.label,
            "n_vertices": self.mesh.n_vertices,
            "n_faces": self.mesh.n_faces,
            "area_mm2": float(self.distortion.face_area_mm2.sum()),
            "side_mm": self.side_mm,
            "n_flipped": self.n_flipped,
            "zones": {
                "corner_fraction_of_side": CORNER_FRACTION,
                "centre_fraction_of_side": CENTRE_FRACTION,
                "corner_edge_ratio_mean": self.corner_edge_ratio,
                "centre_edge_ratio_mean": self.centre_edge_ratio,
                "corner_edge_ratio_mean_abs_log2": self.corner_abs_log2,
                "centre_edge_ratio_mean_abs_log2": self.centre_abs_log2,
            },
            "distortion": s,
        }


def square_zones(uv: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the corner zone and the centre zone of the square [0, side]²."""
    corners = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    dc = np.linalg.norm(uv[:, None, :] - corners[None], axis=2).min(axis=1)
    corner = dc < CORNER_FRACTION * side
    centre = np.linalg.norm(uv - side / 2.0, axis=1) < CENTRE_FRACTION * side
    return corner, centre


def _wmean(x, w, mask) -> float:
    keep = mask & np.isfinite(x) & (w > 0)
    return float(np.average(x[keep], weights=w[keep])) if keep.any() else float("nan")


def validate_shape(
    name: str,
    *,
    n_vertices: int = 6000,
    seed: int = 0,
    lam: float = 1.0,
    method: str = "desbrun",
    period_mm: float = 6.0,
    texture_levels: int = 2,
) -> ShapeResult:
    """Unfold and measure one of :data:`SHAPES` (see the module notes).

    Parameters
    ----------
    name : str
        A key of :data:`SHAPES`.
    n_vertices : int
        Phantom resolution.
    lam, method
        Unfold options (:func:`cardiac_unfold.unfold.la.unfold_la`).
    period_mm : float, mm
        Stripe period (one dark and one light stripe).
    texture_levels : int
        Midpoint subdivisions of the texture mesh used for drawing.
    """
    from cardiac_unfold.unfold.la import unfold_la

    if name not in SHAPES:
        from cardiac_unfold.errors import OptionError

        raise OptionError(f"unknown shape {name!r}; use one of {', '.join(SHAPES)}")
    label, opts, tex, view = SHAPES[name]
    mesh = phantoms.get(name, n_vertices=n_vertices, seed=seed, **opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the corners' degenerate-triangle note is expected
        res = unfold_la(mesh, boundary="square", lam=lam, method=method)
    d = distortion(res.V, res.F, res.uv)
    texture = face_texture(res.V, res.F, "stripes", period_mm=period_mm, **tex)
    out = add_distortion_arrays(res.mesh, d).with_cell_data(texture=texture)
    V2, F2, uv2 = subdivide(res.V, res.F, res.uv, levels=texture_levels)
    tmesh = Mesh(
        V2,
        F2,
        point_data={"uv": uv2},
        cell_data={"texture": face_texture(V2, F2, "stripes", period_mm=period_mm, **tex)},
    )
    corner, centre = square_zones(res.uv, res.scale)
    w = d.vertex_area_mm2
    with np.errstate(divide="ignore", invalid="ignore"):
        al = np.abs(np.log2(d.edge_ratio))
    return ShapeResult(
        name=name,
        label=label,
        mesh=out,
        uv=res.uv,
        side_mm=res.scale,
        distortion=d,
        texture=texture,
        texture_mesh=tmesh,
        texture_name="stripes",
        corner_edge_ratio=_wmean(d.edge_ratio, w, corner),
        centre_edge_ratio=_wmean(d.edge_ratio, w, centre),
        corner_abs_log2=_wmean(al, w, corner),
        centre_abs_log2=_wmean(al, w, centre),
        n_flipped=d.n_flipped,
        view_direction=view,
    )


def validate_shapes(
    *,
    n_vertices: int = 6000,
    seed: int = 0,
    lam: float = 1.0,
    method: str = "desbrun",
    period_mm: float = 6.0,
    texture_levels: int = 2,
) -> list[ShapeResult]:
    """:func:`validate_shape` for the hemisphere, the paraboloid and the truncated ellipsoid."""
    return [
        validate_shape(
            n,
            n_vertices=n_vertices,
            seed=seed,
            lam=lam,
            method=method,
            period_mm=period_mm,
            texture_levels=texture_levels,
        )
        for n in SHAPES
    ]


def trend(results) -> dict:
    """The two findings as numbers: the shapes' mean |log2| (edge and area ratios) in order, whether
    they increase, and whether every shape's corners are more stretched than its centre."""
    e = [r.distortion.summary()["edge_ratio"]["mean_abs_log2"] for r in results]
    a = [r.distortion.summary()["area_ratio"]["mean_abs_log2"] for r in results]
    return {
        "order": [r.name for r in results],
        "edge_ratio_mean_abs_log2": e,
        "area_ratio_mean_abs_log2": a,
        "increasing": bool(np.all(np.diff(e) > 0) and np.all(np.diff(a) > 0)),
        "corners_over_centre": [r.corner_edge_ratio / r.centre_edge_ratio for r in results],
        "corners_most_stretched": bool(
            all(r.corner_edge_ratio > r.centre_edge_ratio for r in results)
        ),
    }


def markdown_table(results) -> str:
    """A markdown table of the per-shape numbers."""
    rows = [
        "| shape | vertices | area (mm²) | square side (mm) | edge ratio median [p5, p95] |"
        " mean abs log2 edge ratio | area ratio p5–p95 | mean abs log2 area ratio |"
        " σ1/σ2 mean | corners / centre edge ratio | flipped |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        s = r.distortion.summary()
        er, ar, cf = s["edge_ratio"], s["area_ratio"], s["conformal"]
        rows.append(
            f"| {r.name} | {r.mesh.n_vertices} | {float(r.distortion.face_area_mm2.sum()):.0f}"
            f" | {r.side_mm:.1f} | {er['median']:.2f} [{er['p5']:.2f}, {er['p95']:.2f}]"
            f" | {er['mean_abs_log2']:.3f} | {ar['p5']:.2f}–{ar['p95']:.2f}"
            f" | {ar['mean_abs_log2']:.3f} | {cf['mean']:.3f}"
            f" | {r.corner_edge_ratio:.2f} / {r.centre_edge_ratio:.2f} | {r.n_flipped} |"
        )
    return "\n".join(rows) + "\n"


__all__ = [
    "SHAPES",
    "ShapeResult",
    "validate_shape",
    "validate_shapes",
    "trend",
    "markdown_table",
    "square_zones",
]
