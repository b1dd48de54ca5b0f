"""Atrial regions, regional distance/area statistics and lesion rings around the veins.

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

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from cardiac_unfold.anatomy import LASC_NAMES, OSTIUM_CODES
from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError, TopologyError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics.geodesic import (
    DistanceComparison,
    ExactGeodesics,
    HeatGeodesics,
    compare_distances,
    farthest_point_sampling,
    fit_line,
    have_exact,
    ratio_summary,
)
from cardiac_unfold.prepare.hole_names import name_holes
from cardiac_unfold.unfold.boundary import rim_plane_normal, ring_label

PV_NAMES = ("LSPV", "LIPV", "RSPV", "RIPV")
OPENING_NAMES = (*PV_NAMES, "LAA")
#: ``autolabels`` value -> opening name (LASC'13 convention, without the body)
LASC_CODES = {k: v for k, v in LASC_NAMES.items() if v in OPENING_NAMES}
#: ``ostium`` code (cardiac-unfold prepare) -> opening name
OSTIUM_NAMES = {v: k for k, v in OSTIUM_CODES.items() if k in OPENING_NAMES}
SIDES = {"LSPV": "left", "LIPV": "left", "RSPV": "right", "RIPV": "right"}
#: region names in label order (label = index); the first five are the paper's
REGIONS = ("roof", "anterior", "posterior", "left", "right", "inferior")
PAPER_REGIONS = REGIONS[:5]
#: Karim et al. 2014, §3.3: ratio 2D/3D of lesion points' distance to the vein ostium
PAPER_LESION_RATIOS = {
    "left": {"mean": 1.032, "sd": 0.034},
    "right": {"mean": 0.964, "sd": 0.039},
    "source": "Karim et al. 2014, §3.3 and Fig. 13 (14 patients). The text prints"
    " L = (1.032, 1.034) and R = (0.964, 1.039) under 'mean and standard deviations' of ratios"
    " plotted on a log scale; read here as mean ± SD 0.034 / 0.039 (the second numbers may be"
    " geometric SD factors, which we also report as 'geometric_sd_factor').",
}


# ---------------------------------------------------------------------------------------------
# openings
@dataclass(frozen=True, eq=False)
class Opening:
    """One hole of the unfolded surface.

    Attributes
    ----------
    name : str or None
        ``LSPV``, ``LIPV``, ``RSPV``, ``RIPV``, ``LAA`` or None (unnamed hole or defect).
    vertices : (k,) int64
        Its boundary loop, in surface orientation.
    centroid_mm : (3,) float64, mm
        Length-weighted centroid of the loop.
    perimeter_mm : float, mm
    label : int or None
        Most common ``autolabels`` value around the hole.
    """

    name: str | None
    vertices: np.ndarray = field(repr=False)
    centroid_mm: np.ndarray
    perimeter_mm: float
    label: int | float | None = None

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "n_vertices": int(self.vertices.size),
            "centroid_mm": np.asarray(self.centroid_mm).tolist(),
            "perimeter_mm": self.perimeter_mm,
            "label": self.label,
        }


@dataclass(frozen=True, eq=False)
class AtrialOpenings:
    """The MV rim and the holes of an unfold, with names where known.

    Attributes
    ----------
    rim : (k,) int64
        The MV rim (the outer loop of the map).
    rim_centroid_mm : (3,) float64, mm
    holes : tuple of Opening
        Every other loop, longest first.
    naming : str
        How the holes were named: ``"sidecar"``, ``"ostium"`` (the array of
        ``cardiac-unfold prepare``), ``"autolabels"``, ``"position"`` or ``"none"``.
    notes : tuple of str
        What was ambiguous (duplicate labels, unnamed holes).
    """

    rim: np.ndarray = field(repr=False)
    rim_centroid_mm: np.ndarray
    holes: tuple[Opening, ...]
    naming: str
    notes: tuple[str, ...] = ()

    def named(self) -> dict[str, Opening]:
        """Named holes by name."""
        return {h.name: h for h in self.holes if h.name is not None}

    def missing_veins(self) -> list[str]:
        have = self.named()
        return [n for n in PV_NAMES if n not in have]

    def to_dict(self) -> dict:
        return {
            "naming": self.naming,
            "notes": list(self.notes),
            "mv_rim": {
                "n_vertices": int(self.rim.size),
                "centroid_mm": np.asarray(self.rim_centroid_mm).tolist(),
            },
            "holes": [h.to_dict() for h in self.holes],
        }


def name_pv_holes_by_position(centroids, *, left_dir, superior_dir) -> list[str]:
    """Name four pulmonary-vein holes from their positions.

    The four centroids are split into the two pairs with the smallest sum of within-pair
    distances (the left and the right veins sit together); the pair farther along ``left_dir`` is
    the left one; in each pair the vein farther along ``superior_dir`` is the superior one.

    Parameters
    ----------
    centroids : (4, 3) float64, mm
    left_dir, superior_dir : (3,) float64
        Patient left and superior directions in the mesh's coordinates (e.g. (1, 0, 0) and
        (0, 0, 1) in LPS). Only their rough direction matters.

    Returns
    -------
    list of 4 str, the name of each centroid

    Examples
    --------
    >>> C = [[15, 10, 14], [-15, 10, 14], [16, 12, -11], [-16, 12, -11]]
    >>> name_pv_holes_by_position(C, left_dir=(1, 0, 0), superior_dir=(0, 0, 1))
    ['LSPV', 'RSPV', 'LIPV', 'RIPV']
    """
    C = np.asarray(centroids, dtype=np.float64)
    if C.shape != (4, 3) or not np.isfinite(C).all():
        raise LandmarkError(f"expected 4 vein centroids (4, 3) in mm; got shape {C.shape}")
    from cardiac_unfold.prepare.naming import best_pairing

    left = geometry.unit(left_dir, what="left_dir", error=LandmarkError)
    sup = geometry.unit(superior_dir, what="superior_dir", error=LandmarkError)
    (p, q), _ = best_pairing(C)
    if C[list(p)].mean(axis=0) @ left < C[list(q)].mean(axis=0) @ left:
        p, q = q, p
    names = [""] * 4
    for pair, side in ((p, "L"), (q, "R")):
        s, i = pair if C[pair[0]] @ sup >= C[pair[1]] @ sup else pair[::-1]
        names[s], names[i] = f"{side}SPV", f"{side}IPV"
    return names


def read_ostia_json(path) -> dict[str, np.ndarray]:
    """Read a sidecar naming the ostia: ``{"LSPV": [x, y, z], ...}`` (mm), or the same under a key
    ``"ostia"``, or a list of ``{"name": ..., "centroid": [x, y, z]}``. Names: LSPV, LIPV, RSPV,
    RIPV, LAA (others, e.g. "MV", are ignored).

    Raises
    ------
    InputFileError
        Missing file, invalid JSON, or an entry that is not three finite numbers.
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"ostia file '{p}' does not exist")
    try:
        obj = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{p}: not valid JSON ({exc})") from exc
    if isinstance(obj, dict) and "ostia" in obj:
        obj = obj["ostia"]
    elif isinstance(obj, dict) and isinstance(obj.get("loops"), dict):
        obj = {
            k: (v.get("centroid_mm") if isinstance(v, dict) else v) for k, v in obj["loops"].items()
        }
    if isinstance(obj, list):
        try:
            obj = {e["name"]: e.get("centroid", e.get("centroid_mm", e.get("center"))) for e in obj}
        except (TypeError, KeyError) as exc:
            raise InputFileError(
                f"{p}: list entries must be objects with 'name' and 'centroid'"
            ) from exc
    if not isinstance(obj, dict):
        raise InputFileError(f"{p}: expected an object mapping names to [x, y, z] (mm)")
    out = {}
    for name, xyz in obj.items():
        if str(name).upper() not in OPENING_NAMES:
            continue
        try:
            a = np.asarray(xyz, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            a = np.empty(0)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise InputFileError(f"{p}: {name} is {xyz!r}; expected [x, y, z] in mm")
        out[str(name).upper()] = a
    if not out:
        raise InputFileError(
            f"{p}: no ostium named {', '.join(OPENING_NAMES)}; expected e.g."
            ' {"LSPV": [x, y, z], "LIPV": [...], "RSPV": [...], "RIPV": [...]}'
        )
    return out


def _outer_loop(uv: np.ndarray, loops: list[np.ndarray]) -> int:
    return int(np.argmax([abs(geometry.polygon_signed_area(uv[lp])) for lp in loops]))


def find_openings(
    mesh: Mesh,
    uv: np.ndarray | None = None,
    *,
    named: Mapping[str, np.ndarray] | None = None,
    left_dir=None,
    superior_dir=None,
    min_perimeter_mm: float = 15.0,
    max_match_mm: float = 20.0,
) -> AtrialOpenings:
    """The MV rim and the holes of an unfolded LA, named where possible (see the module notes).

    Parameters
    ----------
    mesh : Mesh
        The unfold (its ``autolabels`` point or cell array is used when present).
    uv : (n, 2) float64, mm, optional
        The map; the MV rim is its outer loop. Without it, the longest loop is the rim.
    named : mapping of str to (3,) float, mm, optional
        Ostium names and centroids (sidecar or phantom).
    left_dir, superior_dir : (3,) float, optional
        Patient directions for naming four unlabelled vein holes by position.
    min_perimeter_mm : float, mm
        Holes below this perimeter are defects for naming by position.
    max_match_mm : float, mm
        A named centroid farther than this from every hole centroid is an error.

    Returns
    -------
    AtrialOpenings

    Raises
    ------
    TopologyError
        The mesh has no boundary loop (it was not opened at the MV).
    LandmarkError
        A named centroid matches no hole; naming by position without exactly four candidate holes.
    """
    V, F = mesh.V, mesh.F
    loops = topology.boundary_loops(F, mesh.n_vertices)
    if not loops:
        raise TopologyError(
            "the surface has no boundary loop; an unfold is open at the MV (run 'cardiac-unfold la')"
        )
    rim_i = (
        _outer_loop(uv, loops)
        if uv is not None
        else int(np.argmax([topology.loop_length(V, lp) for lp in loops]))
    )
    rim = loops[rim_i]
    plab = mesh.point_data.get("autolabels")
    clab = mesh.cell_data.get("autolabels")
    raw = [
        Opening(
            name=None,
            vertices=lp,
            centroid_mm=geometry.loop_centroid(V, lp),
            perimeter_mm=topology.loop_length(V, lp),
            label=ring_label(F, lp, point_labels=plab, cell_labels=clab),
        )
        for i, lp in enumerate(loops)
        if i != rim_i
    ]
    raw.sort(key=lambda h: -h.perimeter_mm)
    names: list[str | None] = [None] * len(raw)
    notes: list[str] = []
    naming = "none"
    # without a sidecar: the one rule of prepare.hole_names (as 'la' names its holes), unless
    # the stored names are incomplete and the patient directions are given
    auto = None if named else name_holes(mesh, rim, raw)
    if named:
        naming = "sidecar"
        keys = [k for k in named if k in OPENING_NAMES]
        if len(keys) > len(raw):
            raise LandmarkError(
                f"{len(keys)} named ostia ({', '.join(keys)}) but the unfold has only {len(raw)}"
                " holes besides the MV rim"
            )
        if keys:
            Cn = np.array([np.asarray(named[k], dtype=np.float64) for k in keys])
            Ch = np.array([h.centroid_mm for h in raw])
            cost = np.linalg.norm(Cn[:, None, :] - Ch[None, :, :], axis=2)
            r, c = linear_sum_assignment(cost)
            for a, b in zip(r, c):
                if cost[a, b] > max_match_mm:
                    raise LandmarkError(
                        f"ostium {keys[a]} at ({', '.join(f'{x:.1f}' for x in Cn[a])}) is {cost[a, b]:.1f} mm"
                        f" from the nearest free hole (> {max_match_mm:g} mm); check the sidecar's"
                        " coordinates (mm, the mesh's frame)"
                    )
                names[b] = keys[a]
    elif (left_dir is not None and superior_dir is not None
          and not (auto.source in ("ostium", "autolabels")
                   and all(v in auto.names for v in PV_NAMES))):
        naming = "position"
        cand = [i for i, h in enumerate(raw) if h.perimeter_mm >= min_perimeter_mm]
        if len(cand) != 4:
            raise LandmarkError(
                f"naming veins by position needs exactly 4 holes of perimeter >="
                f" {min_perimeter_mm:g} mm; found {len(cand)}; pass the ostia as a JSON sidecar"
                " (--ostia)"
            )
        nm = name_pv_holes_by_position(
            [raw[i].centroid_mm for i in cand], left_dir=left_dir, superior_dir=superior_dir
        )
        for i, n in zip(cand, nm):
            names[i] = n
    else:
        naming = auto.source
        names = [n if n in OPENING_NAMES else None for n in auto.names]
        notes.extend(auto.notes)
    holes = tuple(replace(h, name=n) for n, h in zip(names, raw))
    unnamed = [i for i, h in enumerate(holes) if h.name is None]
    if unnamed and naming != "none":
        notes.append(f"{len(unnamed)} hole(s) without a name: {unnamed}")
    return AtrialOpenings(
        rim=rim,
        rim_centroid_mm=geometry.loop_centroid(V, rim),
        holes=holes,
        naming=naming,
        notes=tuple(notes),
    )


# ---------------------------------------------------------------------------------------------
# frame and regions
@dataclass(frozen=True)
class AtrialFrame:
    """Anatomical directions of one LA (unit vectors in the mesh's coordinates) and its centre.

    Attributes
    ----------
    origin : (3,) float64, mm
        Area-weighted centroid of the surface.
    left, posterior, superior : (3,) float64
        Orthonormal axes (see the module notes).
    handedness : str
        ``"right"`` if superior = left × posterior (vein names agree with a right-handed patient
        frame), else ``"left"``.
    """

    origin: np.ndarray
    left: np.ndarray
    posterior: np.ndarray
    superior: np.ndarray
    handedness: str

    def to_dict(self) -> dict:
        return {
            k: (np.asarray(getattr(self, k)).tolist() if k != "handedness" else self.handedness)
            for k in ("origin", "left", "posterior", "superior", "handedness")
        }


def atrial_frame(V, F, openings: AtrialOpenings) -> AtrialFrame:
    """The region frame of :func:`region_labels` from the four named veins and the MV rim.

    Raises
    ------
    LandmarkError
        One of LSPV, LIPV, RSPV, RIPV is not named (the message says how to name it).
    """
    missing = openings.missing_veins()
    if missing:
        raise LandmarkError(
            f"regions need the four pulmonary veins; {', '.join(missing)} not named"
            f" (naming: {openings.naming}); pass --ostia JSON with their centroids, or"
            " --left-dir/--superior-dir to name four unlabelled holes by position"
        )
    nm = openings.named()
    C = {k: np.asarray(nm[k].centroid_mm, dtype=np.float64) for k in PV_NAMES}
    left = C["LSPV"] + C["LIPV"] - C["RSPV"] - C["RIPV"]
    left /= np.linalg.norm(left)
    P4 = np.array([C[k] for k in PV_NAMES])
    c = P4.mean(axis=0)
    mv = np.asarray(openings.rim_centroid_mm, dtype=np.float64)
    _, sv, vt = np.linalg.svd(P4 - c)
    post = vt[2] - (vt[2] @ left) * left
    if np.linalg.norm(post) < 0.3:  # veins nearly in a line: fall back on the MV direction
        post = (c - mv) - ((c - mv) @ left) * left
    post /= np.linalg.norm(post)
    if post @ (c - mv) < 0:
        post = -post
    sup = np.cross(left, post)
    s_veins = C["LSPV"] + C["RSPV"] - C["LIPV"] - C["RIPV"]
    hand = "right"
    if sup @ s_veins < 0:
        sup, hand = -sup, "left"
    origin = geometry.area_centroid(V, F)
    return AtrialFrame(origin=origin, left=left, posterior=post, superior=sup, handedness=hand)


def region_labels(V, frame: AtrialFrame) -> np.ndarray:
    """Region of every vertex, ``(n,) int64`` indexing :data:`REGIONS` (module notes)."""
    D = np.asarray(V, dtype=np.float64) - frame.origin
    D /= np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-12)
    S = np.stack(
        [
            D @ frame.superior,
            -(D @ frame.posterior),
            D @ frame.posterior,
            D @ frame.left,
            -(D @ frame.left),
            -(D @ frame.superior),
        ],
        axis=1,
    )
    return np.argmax(S, axis=1).astype(np.int64)


def region_landmarks(
    V,
    F,
    labels,
    *,
    per_region: int = 8,
    margin_mm: float = 2.0,
    boundary_vertices: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """``per_region`` landmark vertices per region by farthest-point sampling.

    Candidates are the region's vertices at least ``margin_mm`` (3D) from every boundary vertex.
    """
    V = np.asarray(V)
    if boundary_vertices is None:
        boundary_vertices = np.unique(topology.boundary_halfedges(F))
    ok = np.ones(V.shape[0], dtype=bool)
    if boundary_vertices.size:
        d, _ = cKDTree(V[boundary_vertices]).query(V)
        ok = d >= margin_mm
    out = {}
    for r, name in enumerate(REGIONS):
        cand = np.flatnonzero((labels == r) & ok)
        out[name] = cand[farthest_point_sampling(V[cand], per_region)] if cand.size else cand
    return out


# ---------------------------------------------------------------------------------------------
# areas: 2D triangles of landmarks and their preimage on the surface
def _clip_halfplane(P: np.ndarray, cnt: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Clip convex polygons ``P (k, M, 2)`` (first ``cnt`` points valid, CCW) to the left of a→b."""
    k, M, _ = P.shape
    idx = np.arange(M)[None, :]
    valid = idx < cnt[:, None]
    nxt = np.where(idx + 1 < cnt[:, None], idx + 1, 0)
    Q = np.take_along_axis(P, nxt[:, :, None].repeat(2, axis=2), axis=1)
    e = b - a
    s0 = e[0] * (P[..., 1] - a[1]) - e[1] * (P[..., 0] - a[0])
    s1 = e[0] * (Q[..., 1] - a[1]) - e[1] * (Q[..., 0] - a[0])
    in0, in1 = s0 >= 0, s1 >= 0
    emit0 = valid & in0
    emit1 = valid & (in0 != in1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(emit1, s0 / (s0 - s1), 0.0)
    X = P + t[..., None] * (Q - P)
    nout = emit0.astype(np.int64) + emit1
    pos = np.minimum(np.cumsum(nout, axis=1) - nout, M)
    out = np.zeros((k, M + 1, 2))
    r0 = np.nonzero(emit0)
    out[r0[0], pos[emit0]] = P[emit0]
    r1 = np.nonzero(emit1)
    out[r1[0], np.minimum(pos[emit1] + emit0[emit1], M)] = X[emit1]
    return out, np.minimum(nout.sum(axis=1), M + 1)


def _polygon_areas(P: np.ndarray, cnt: np.ndarray) -> np.ndarray:
    M = P.shape[1]
    idx = np.arange(M)[None, :]
    valid = idx < cnt[:, None]
    nxt = np.where(idx + 1 < cnt[:, None], idx + 1, 0)
    Q = np.take_along_axis(P, nxt[:, :, None].repeat(2, axis=2), axis=1)
    cr = P[..., 0] * Q[..., 1] - Q[..., 0] * P[..., 1]
    return 0.5 * np.where(valid, cr, 0.0).sum(axis=1)


def preimage_areas(V, F, uv, triangles_uv) -> tuple[np.ndarray, np.ndarray]:
    """3D area of the surface mapped onto each 2D triangle, and the 2D area the map covers there.

    Every map triangle is clipped against the query triangle (Sutherland–Hodgman, vectorised over
    the triangles whose bounding box overlaps); the clipped 2D area times that triangle's
    A3D/A2D is its 3D contribution (the map is affine per triangle, so this is exact).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, mm
    triangles_uv : (t, 3, 2) float64, mm
        Query triangles on the map (either orientation).

    Returns
    -------
    area3_mm2 : (t,) float64, mm²
    covered2_mm2 : (t,) float64, mm²
        The part of each query triangle covered by the map (less than its area where it overlaps
        a hole or leaves the map).
    """
    T = np.asarray(triangles_uv, dtype=np.float64)
    a3 = geometry.face_areas(V, F)
    a2 = geometry.face_areas(uv, F)
    Fc = np.where((a2 < 0)[:, None], F[:, ::-1], F)  # every map triangle counter-clockwise
    tri = uv[Fc]  # (m, 3, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        dens = np.where(np.abs(a2) > 0, a3 / np.abs(a2), 0.0)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    out3 = np.zeros(T.shape[0])
    out2 = np.zeros(T.shape[0])
    for q, Q in enumerate(T):
        if geometry.face_areas(Q, np.array([[0, 1, 2]]))[0] < 0:
            Q = Q[::-1]
        qlo, qhi = Q.min(axis=0), Q.max(axis=0)
        cand = np.flatnonzero(
            (lo[:, 0] <= qhi[0])
            & (hi[:, 0] >= qlo[0])
            & (lo[:, 1] <= qhi[1])
            & (hi[:, 1] >= qlo[1])
        )
        if cand.size == 0:
            continue
        # edge functions of Q at the candidates' corners: whole triangles inside Q count fully,
        # triangles beyond one edge of Q not at all; only the ones crossing Q's edges are clipped
        T3 = tri[cand]
        s = np.stack(
            [
                (Q[(k + 1) % 3, 0] - Q[k, 0]) * (T3[..., 1] - Q[k, 1])
                - (Q[(k + 1) % 3, 1] - Q[k, 1]) * (T3[..., 0] - Q[k, 0])
                for k in range(3)
            ],
            axis=2,
        )  # (c, corner, edge)
        inside = (s >= 0).all(axis=(1, 2))
        outside = (s < 0).all(axis=1).any(axis=1)
        full = np.abs(a2[cand[inside]])
        out2[q] = full.sum()
        out3[q] = a3[cand[inside]].sum()
        cut = ~inside & ~outside
        if not cut.any():
            continue
        P = T3[cut].copy()
        cnt = np.full(P.shape[0], 3, dtype=np.int64)
        for k in range(3):
            P, cnt = _clip_halfplane(P, cnt, Q[k], Q[(k + 1) % 3])
        ar = np.maximum(_polygon_areas(P, cnt), 0.0)
        out2[q] += ar.sum()
        out3[q] += (ar * dens[cand[cut]]).sum()
    return out3, out2


@dataclass(frozen=True, eq=False)
class AreaComparison:
    """Areas of the triangles spanned by landmark triples: 3D (preimage) against 2D (map).

    Attributes
    ----------
    vertices : (k,) int64
    triangles : (t, 3) int64, positions in ``vertices``
    a3_mm2, a2_mm2 : (t,) float64, mm²
        3D surface area mapped onto the covered part of each 2D triangle, and that 2D area.
    coverage : (t,) float64
        Covered fraction of the 2D triangle (1 unless it overlaps a hole or leaves the map).
    a3_chord_mm2 : (t,) float64, mm²
        Area of the flat 3D triangle through the three landmarks (a second, cruder reading of
        "the area of a landmark triangle in 3D"; it cuts across the chamber for large triangles).
    fit : LineFit
        a2 against a3.
    ratio : dict
        :func:`~cardiac_unfold.metrics.geodesic.ratio_summary` of a2/a3.
    """

    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    a3_mm2: np.ndarray = field(repr=False)
    a2_mm2: np.ndarray = field(repr=False)
    coverage: np.ndarray = field(repr=False)
    fit: object
    ratio: dict
    a3_chord_mm2: np.ndarray = field(repr=False, default=None)

    def to_dict(self, *, arrays: bool = True) -> dict:
        out = {
            "n_triangles": int(self.triangles.shape[0]),
            "n_partly_outside_map": int((self.coverage < 0.999).sum()),
            "fit_2d_vs_3d": self.fit.to_dict(),
            "ratio_2d_over_3d": self.ratio,
        }
        if arrays:
            out.update(
                {
                    "triangles": self.triangles.tolist(),
                    "area_3d_mm2": self.a3_mm2.tolist(),
                    "area_2d_mm2": self.a2_mm2.tolist(),
                    "coverage": self.coverage.tolist(),
                }
            )
            if self.a3_chord_mm2 is not None:
                out["area_3d_flat_triangle_mm2"] = self.a3_chord_mm2.tolist()
        return out


def compare_areas(V, F, uv, vertices, *, min_area_mm2: float = 1.0) -> AreaComparison:
    """3D against 2D area for every triangle of three landmark vertices (Karim 2014, Fig. 10).

    Triangles whose 2D area is below ``min_area_mm2`` (nearly collinear landmarks) are left out.
    """
    v = np.asarray(vertices, dtype=np.int64).ravel()
    if v.size < 3:
        raise LandmarkError(f"{v.size} landmark(s); at least 3 are needed for areas")
    from itertools import combinations

    tris = np.array(list(combinations(range(v.size), 3)), dtype=np.int64)
    Tuv = uv[v[tris]]
    full = np.abs(geometry.face_areas(Tuv.reshape(-1, 2), np.arange(tris.size).reshape(-1, 3)))
    keep = full >= min_area_mm2
    tris, Tuv, full = tris[keep], Tuv[keep], full[keep]
    a3, a2 = preimage_areas(V, F, uv, Tuv)
    cov = np.where(full > 0, a2 / full, 0.0)
    P = np.asarray(V)[v[tris]]
    chord = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    return AreaComparison(
        vertices=v,
        triangles=tris,
        a3_mm2=a3,
        a2_mm2=a2,
        coverage=cov,
        fit=fit_line(a3, a2),
        ratio=ratio_summary(a2, a3),
        a3_chord_mm2=chord,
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


# ---------------------------------------------------------------------------------------------
# lesion rings
@dataclass(frozen=True, eq=False)
class LesionRing:
    """Lesion points on the iso-line at ``ring_mm`` geodesic distance around one ostium.

    Attributes
    ----------
    name, side : str
        Vein and side (``"left"``/``"right"``).
    ring_mm : float, mm
    xyz : (k, 3) float64, mm
    uv : (k, 2) float64, mm
    d3_mm : (k,) float64, mm
        Geodesic distance to the ostium's boundary: exact (edge flips) from the lesion point, a
        vertex next to the iso-line, or the heat value ``ring_mm`` (``method="heat"``).
    d3_chord_mm : (k,) float64, mm
        Straight 3D distance to the ostium's boundary polyline (a check: close to ``d3_mm``).
    d2_mm : (k,) float64, mm
        Distance on the map to the ostium's 2D boundary polygon.
    ratio : (k,) float64
        ``d2_mm / d3_mm``.
    ring_length_mm : float, mm
        3D length of the iso-line.
    local_scale : float
        Linear scale of the map inside the ring: sqrt(2D area / 3D area) of the triangles closer
        than ``ring_mm`` to the ostium. ``ratio / local_scale`` is the ring's distortion once the
        uniform shrinking or growing of the vein's neighbourhood is taken out.
    """

    name: str
    side: str
    ring_mm: float
    xyz: np.ndarray = field(repr=False)
    uv: np.ndarray = field(repr=False)
    d3_mm: np.ndarray = field(repr=False)
    d3_chord_mm: np.ndarray = field(repr=False)
    d2_mm: np.ndarray = field(repr=False)
    ratio: np.ndarray = field(repr=False)
    ring_length_mm: float
    local_scale: float

    @property
    def ratio_local(self) -> np.ndarray:
        """``ratio / local_scale``, (k,)."""
        return self.ratio / self.local_scale

    def to_dict(self, *, arrays: bool = True) -> dict:
        out = {
            "name": self.name,
            "side": self.side,
            "ring_mm": self.ring_mm,
            "n_points": int(self.ratio.size),
            "ring_length_mm": self.ring_length_mm,
            "local_scale": self.local_scale,
            "ratio_2d_over_3d": ratio_summary(self.d2_mm, self.d3_mm),
            "ratio_over_local_scale": ratio_summary(self.ratio_local, np.ones(self.ratio.size)),
        }
        if arrays:
            out.update(
                {
                    "xyz_mm": self.xyz.tolist(),
                    "uv_mm": self.uv.tolist(),
                    "geodesic_3d_mm": self.d3_mm.tolist(),
                    "chord_3d_mm": self.d3_chord_mm.tolist(),
                    "map_2d_mm": self.d2_mm.tolist(),
                    "ratio": self.ratio.tolist(),
                }
            )
        return out


def _point_polyline_distance(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Distance from points ``P (k, d)`` to the closed polyline through ``Q (l, d)``."""
    A = Q
    B = np.roll(Q, -1, axis=0)
    AB = B - A
    ab2 = np.maximum((AB * AB).sum(axis=1), 1e-300)
    t = np.clip(np.einsum("kld,ld->kl", P[:, None, :] - A[None], AB) / ab2, 0.0, 1.0)
    C = A[None] + t[..., None] * AB[None]
    return np.linalg.norm(P[:, None, :] - C, axis=2).min(axis=1)


def isoline_segments(V, F, values, level, *, extra=None, faces: bool = False):
    """Segments of the iso-line ``values == level`` of a piecewise-linear field, vectorised.

    Returns the two end points of each segment in 3D and, if given, in the ``extra`` per-vertex
    coordinates (e.g. ``uv``), ``((s, 2, 3), (s, 2, d) or None)``, and with ``faces=True`` also
    the triangle of each segment ``(s,) int64``.
    """
    f = np.asarray(values, dtype=np.float64)[F] - level
    pos = f > 0
    cross = np.stack([pos[:, k] != pos[:, (k + 1) % 3] for k in range(3)], axis=1)  # edge k→k+1
    fidx = np.flatnonzero(cross.sum(axis=1) == 2)
    if fidx.size == 0:
        empty = (np.zeros((0, 2, 3)), None if extra is None else np.zeros((0, 2, extra.shape[1])))
        return (*empty, fidx) if faces else empty
    c = cross[fidx]
    first = np.argmax(c, axis=1)
    second = 2 - np.argmax(c[:, ::-1], axis=1)
    ends = []
    ends_x = []
    for e in (first, second):
        a = F[fidx, e]
        b = F[fidx, (e + 1) % 3]
        fa = f[fidx, e]
        fb = f[fidx, (e + 1) % 3]
        t = fa / (fa - fb)
        ends.append(V[a] + t[:, None] * (V[b] - V[a]))
        if extra is not None:
            ends_x.append(extra[a] + t[:, None] * (extra[b] - extra[a]))
    seg = np.stack(ends, axis=1)
    out = (seg, np.stack(ends_x, axis=1) if extra is not None else None)
    return (*out, fidx) if faces else out


def lesion_rings(
    V,
    F,
    uv,
    openings: AtrialOpenings,
    *,
    ring_mm: float = 5.0,
    n_points: int = 24,
    geodesics: HeatGeodesics | None = None,
    veins=PV_NAMES,
    method: str = "auto",
) -> tuple[LesionRing, ...]:
    """Lesion points around each named pulmonary vein and their 2D/3D distance ratio.

    Parameters
    ----------
    V, F, uv : the unfold (mm)
    openings : AtrialOpenings
        With the veins named (:func:`find_openings`).
    ring_mm : float, mm
        Geodesic distance of the ring from the ostium's boundary (> 0).
    n_points : int
        Lesion points per vein, spread evenly by 3D arc length along the ring.
    geodesics : HeatGeodesics, optional
    veins : names to process (those that are named)
    method : {"auto", "exact", "heat"}
        3D distance of each lesion point to the ostium. ``"exact"``: the points are moved to the
        nearest vertex of the heat iso-line's triangles and their distance to the ostium's rim
        vertices is measured by exact geodesics (:class:`ExactGeodesics`, extra ``geodesic``);
        ``"heat"``: the heat-method value (= ``ring_mm`` on the iso-line), which overestimates by
        ~2–6 % at 5 mm from a small hole on 1 mm meshes (tests/metrics/test_regions.py);
        ``"auto"``: exact when potpourri3d is installed.

    Returns
    -------
    tuple of LesionRing, in the order of ``veins`` (unnamed veins are skipped)

    Raises
    ------
    OptionError
        ``ring_mm`` not positive.
    LandmarkError
        No vein named.
    """
    if not (np.isfinite(ring_mm) and ring_mm > 0):
        raise OptionError(f"ring distance {ring_mm!r} mm must be a positive number of mm")
    if method not in ("auto", "exact", "heat"):
        raise OptionError(f"unknown ring method {method!r}; use auto, exact or heat")
    exact = method == "exact" or (method == "auto" and have_exact())
    nm = openings.named()
    todo = [v for v in veins if v in nm]
    if not todo:
        raise LandmarkError(
            f"no pulmonary vein is named (naming: {openings.naming}); lesion rings need the veins:"
            " pass --ostia JSON or --left-dir/--superior-dir"
        )
    hg = geodesics or HeatGeodesics(V, F)
    D = hg.distances([nm[v].vertices for v in todo])
    eg = ExactGeodesics(V, F) if exact else None
    a3 = geometry.face_areas(V, F)
    a2 = np.abs(geometry.face_areas(uv, F))
    out = []
    for c, name in enumerate(todo):
        op = nm[name]
        seg, seg_uv, seg_face = isoline_segments(V, F, D[:, c], ring_mm, extra=uv, faces=True)
        if seg.shape[0] == 0:
            continue
        mid = seg.mean(axis=1)
        mid_uv = seg_uv.mean(axis=1)
        ln = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        cen = np.asarray(op.centroid_mm)
        nrm = rim_plane_normal(V, op.vertices)
        e1 = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nrm, e1)
        ang = np.arctan2((mid - cen) @ e2, (mid - cen) @ e1)
        o = np.argsort(ang, kind="stable")
        cum = np.cumsum(ln[o])
        total = float(cum[-1])
        targets = (np.arange(n_points) + 0.5) / n_points * total
        pick = o[np.minimum(np.searchsorted(cum, targets), o.size - 1)]
        if eg is not None:
            # the nearest corner of the iso-line's triangle, then an exact geodesic to the rim
            tri = F[seg_face[pick]]
            k = np.argmin(np.linalg.norm(V[tri] - mid[pick][:, None, :], axis=2), axis=1)
            pv = tri[np.arange(tri.shape[0]), k]
            xyz, puv = V[pv], uv[pv]
            d3, _ = eg.to_set(pv, op.vertices)
        else:
            xyz, puv = mid[pick], mid_uv[pick]
            d3 = np.full(pick.size, float(ring_mm))
        d2 = _point_polyline_distance(puv, uv[op.vertices])
        chord = _point_polyline_distance(xyz, V[op.vertices])
        inside = (D[:, c][F] < ring_mm).all(axis=1)
        scale = float(np.sqrt(a2[inside].sum() / a3[inside].sum())) if inside.any() else np.nan
        out.append(
            LesionRing(
                name=name,
                side=SIDES.get(name, "other"),
                ring_mm=float(ring_mm),
                xyz=xyz,
                uv=puv,
                d3_mm=d3,
                d3_chord_mm=chord,
                d2_mm=d2,
                ratio=d2 / d3,
                ring_length_mm=total,
                local_scale=scale,
            )
        )
    return tuple(out)


def lesion_summary(rings) -> dict:
    """Ratios per side (left = LSPV + LIPV, right = RSPV + RIPV) and per vein, with the paper's.

    ``left``/``right``: :func:`~cardiac_unfold.metrics.geodesic.ratio_summary` of the 2D/3D
    ratios; ``left_over_local_scale``/``right_over_local_scale``: of the ratios divided by each
    vein's ``local_scale``."""
    out: dict = {"per_vein": {}, "paper": dict(PAPER_LESION_RATIOS)}
    for side in ("left", "right"):
        rs = [r for r in rings if r.side == side]
        if rs:
            out[side] = ratio_summary(
                np.concatenate([r.d2_mm for r in rs]), np.concatenate([r.d3_mm for r in rs])
            )
            out[side]["veins"] = [r.name for r in rs]
            loc = np.concatenate([r.ratio_local for r in rs])
            out[side + "_over_local_scale"] = ratio_summary(loc, np.ones(loc.size))
    for r in rings:
        out["per_vein"][r.name] = {**ratio_summary(r.d2_mm, r.d3_mm), "local_scale": r.local_scale}
    return out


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
