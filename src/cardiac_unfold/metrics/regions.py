"""Atrial regions, regional distance/area statistics and lesion rings around the veins.

One concern per module, every name re-exported here (the public API stays
``cardiac_unfold.metrics.regions``): :mod:`~cardiac_unfold.metrics.openings` (the MV rim and the
named holes), :mod:`~cardiac_unfold.metrics.frame` (the atrial frame and the regions),
:mod:`~cardiac_unfold.metrics.preimage` (areas of 2D triangles and of their preimage in 3D),
:mod:`~cardiac_unfold.metrics.lesions` (lesion rings); the regional statistics are in this module.

Openings
--------
An unfold's boundary loops are the mitral-valve (MV) rim — the outer loop of the map — and the
holes (pulmonary-vein ostia, appendage, defects). :func:`find_openings` names the holes, in this
order of preference:

1. ``named`` — names and 3D centroids (a JSON sidecar, :func:`read_ostia_json`, e.g. the one of
   ``cardiac-unfold prepare --json``, or a phantom's ostia): each name goes to the hole with the
   nearest centroid (optimal one-to-one assignment);
2. ``left_dir`` and ``superior_dir`` — the patient's left and superior directions in the mesh's
   coordinates — for exactly four holes with perimeter ≥ ``min_perimeter_mm``
   (:func:`name_pv_holes_by_position`), unless the mesh's own labels name the four veins;
3. otherwise the one rule that ``la`` names its holes by
   (:func:`cardiac_unfold.prepare.hole_names.name_holes`): the ``ostium`` point array that
   ``cardiac-unfold prepare`` writes on loop vertices (:data:`cardiac_unfold.anatomy.OSTIUM_CODES`),
   else the ``autolabels`` ring label (LASC convention 76 RIPV, 77 RSPV, 78 LIPV, 79 LSPV,
   37 LAA), the longer hole keeping a repeated name; when these do not name the four veins, the
   holes' geometry (:mod:`cardiac_unfold.prepare.naming`).

Regions (Karim et al. 2014, §2.2.3.4: roof, anterior, posterior, left, right)
-----------------------------------------------------------------------------
:func:`atrial_frame` builds an orthonormal frame from the named veins and the MV:

* **L** (left): from the centroid of the right veins (RSPV, RIPV) to that of the left veins
  (LSPV, LIPV);
* **P** (posterior): the normal of the least-squares plane through the four ostium centroids (the
  posterior wall that carries the veins), made orthogonal to L and pointing away from the MV (the
  veins are posterior to the valve);
* **S** (superior): ± L × P, the sign chosen so that the superior veins (LSPV, RSPV) lie above the
  inferior ones. In a right-handed patient frame (LPS, RAS) S = L × P; ``handedness`` records
  whether the vein names agree with that (image-index frames can be left-handed).

The origin O is the area-weighted centroid of the surface. Every vertex x goes to the region whose
axis has the largest component of the unit vector (x − O)/|x − O|: **roof** +S, **posterior** +P,
**anterior** −P, **left** +L, **right** −L, and **inferior** −S (the floor next to the MV, not one
of the paper's five regions, reported apart).

Regional statistics
-------------------
Per region, ``per_region`` landmark vertices are spread by farthest-point sampling over its
vertices at least ``margin_mm`` from any boundary (like the hand-picked points of the paper's
Fig. 7). For every pair: geodesic distance in 3D against the straight-line distance on the map
(:func:`cardiac_unfold.metrics.geodesic.compare_distances`). For every triple: the area of the
2D triangle the three landmarks span on the map against the 3D area of the surface that the map
sends onto that triangle (its preimage; exact, by clipping every map triangle against it). Where
a triangle overlaps a hole or leaves the map only the covered part is compared, both in 2D and 3D.

Lesion rings (Karim et al. 2014, §3.3, Fig. 13)
-----------------------------------------------
Around each pulmonary vein, the ring is the iso-line at geodesic distance ``ring_mm`` from the
ostium's boundary loop (heat method, :class:`~cardiac_unfold.metrics.geodesic.HeatGeodesics`).
``n_points`` "lesion points" are spread along it evenly by 3D arc length and moved to the nearest
vertex; their 3D distance to the ostium's rim is then measured exactly (edge-flip geodesics; the
heat method alone overestimates short distances from a small hole by a few per cent). For each
point the ratio is (distance on the map from the point to the ostium's 2D boundary polygon) / (its
geodesic distance to the ostium's rim). Ratios are summarised per side: left = LSPV + LIPV, right
= RSPV + RIPV, and printed next to the paper's values (:data:`PAPER_LESION_RATIOS`).

References
----------
Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 2014;38(4):251-266.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.mesh import geometry
from cardiac_unfold.metrics.frame import (  # noqa: F401  (moved; re-exported)
    PAPER_REGIONS,
    REGIONS,
    AtrialFrame,
    atrial_frame,
    region_labels,
    region_landmarks,
)
from cardiac_unfold.metrics.geodesic import (
    DistanceComparison,
    ExactGeodesics,
    HeatGeodesics,
    compare_distances,
)
from cardiac_unfold.metrics.lesions import (  # noqa: F401  (moved; re-exported)
    PAPER_LESION_RATIOS,
    LesionRing,
    _point_polyline_distance,
    isoline_segments,
    lesion_rings,
    lesion_summary,
)
from cardiac_unfold.metrics.openings import (  # noqa: F401  (moved; re-exported)
    LASC_CODES,
    OPENING_NAMES,
    OSTIUM_NAMES,
    PV_NAMES,
    SIDES,
    AtrialOpenings,
    Opening,
    _outer_loop,
    find_openings,
    name_pv_holes_by_position,
    read_ostia_json,
)
from cardiac_unfold.metrics.preimage import (  # noqa: F401  (moved; re-exported)
    AreaComparison,
    _clip_halfplane,
    _polygon_areas,
    compare_areas,
    preimage_areas,
)


# ---------------------------------------------------------------------------------------------
# regional statistics
@dataclass(frozen=True, eq=False)
class RegionStats:
    """Distances and areas of one region.

    Attributes
    ----------
    name : str
    n_vertices : int
    area3_mm2, area2_mm2 : float, mm²
        Area of the region's triangles (majority label of their vertices) in 3D and on the map.
    landmarks : (k,) int64
    distances : DistanceComparison or None
    areas : AreaComparison or None
    """

    name: str
    n_vertices: int
    area3_mm2: float
    area2_mm2: float
    landmarks: np.ndarray = field(repr=False)
    distances: DistanceComparison | None
    areas: AreaComparison | None

    def to_dict(self, *, arrays: bool = True) -> dict:
        return {
            "name": self.name,
            "in_paper": self.name in PAPER_REGIONS,
            "n_vertices": self.n_vertices,
            "area_3d_mm2": self.area3_mm2,
            "area_2d_mm2": self.area2_mm2,
            "area_ratio_2d_over_3d": self.area2_mm2 / self.area3_mm2 if self.area3_mm2 else None,
            "landmark_vertices": self.landmarks.tolist(),
            "distances": self.distances.to_dict(arrays=arrays) if self.distances else None,
            "areas": self.areas.to_dict(arrays=arrays) if self.areas else None,
        }


def face_regions(F, labels) -> np.ndarray:
    """Region of each triangle: the most common label of its vertices (ties: the first vertex)."""
    L = labels[F]
    out = L[:, 0].copy()
    same12 = L[:, 1] == L[:, 2]
    out[same12 & (L[:, 1] != L[:, 0])] = L[same12 & (L[:, 1] != L[:, 0]), 1]
    return out


def region_statistics(
    V,
    F,
    uv,
    labels,
    *,
    per_region: int = 8,
    margin_mm: float = 2.0,
    method: str = "heat",
    geodesics: HeatGeodesics | None = None,
) -> tuple[RegionStats, ...]:
    """Per-region distance and area statistics (module notes), one heat solve for all regions.

    Parameters
    ----------
    V, F, uv : the unfold (mm)
    labels : (n,) int64
        :func:`region_labels`.
    per_region : int
        Landmarks per region.
    method : {"heat", "exact"}
    geodesics : HeatGeodesics, optional
        Reuse an existing solver.
    """
    marks = region_landmarks(V, F, labels, per_region=per_region, margin_mm=margin_mm)
    allv = np.concatenate([marks[r] for r in REGIONS]) if marks else np.zeros(0, np.int64)
    allv = np.unique(allv)
    D = None
    eg = ExactGeodesics(V, F) if method == "exact" else None
    if allv.size and method == "heat":
        hg = geodesics or HeatGeodesics(V, F)
        Dcols = hg.distances(list(allv))  # (n, k)
        col = {int(v): i for i, v in enumerate(allv)}
    fr = face_regions(F, labels)
    a3 = geometry.face_areas(V, F)
    a2 = np.abs(geometry.face_areas(uv, F))
    out = []
    for r, name in enumerate(REGIONS):
        lm = marks[name]
        dist = area = None
        if lm.size >= 2:
            if method == "heat":
                cols = [col[int(v)] for v in lm]
                D = Dcols[lm][:, cols]
                D = 0.5 * (D + D.T)
                np.fill_diagonal(D, 0.0)
            else:
                D = eg.pairwise(lm)
            dist = compare_distances(V, F, uv, lm, D3=D, method=method)
        if lm.size >= 3:
            area = compare_areas(V, F, uv, lm)
        sel = fr == r
        out.append(
            RegionStats(
                name=name,
                n_vertices=int((labels == r).sum()),
                area3_mm2=float(a3[sel].sum()),
                area2_mm2=float(a2[sel].sum()),
                landmarks=lm,
                distances=dist,
                areas=area,
            )
        )
    return tuple(out)


__all__ = [
    "PV_NAMES",
    "OPENING_NAMES",
    "REGIONS",
    "PAPER_REGIONS",
    "PAPER_LESION_RATIOS",
    "Opening",
    "AtrialOpenings",
    "find_openings",
    "name_pv_holes_by_position",
    "read_ostia_json",
    "AtrialFrame",
    "atrial_frame",
    "region_labels",
    "region_landmarks",
    "face_regions",
    "preimage_areas",
    "AreaComparison",
    "compare_areas",
    "RegionStats",
    "region_statistics",
    "LesionRing",
    "lesion_rings",
    "lesion_summary",
    "isoline_segments",
]
