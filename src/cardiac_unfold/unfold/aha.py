"""The AHA 16/17-segment model of the left ventricle on the bull's-eye disc.

Everything here works on bull's-eye coordinates, so the labels, the outlines drawn by
:mod:`cardiac_unfold.render.bullseye` and the statistics all use one definition.

Display convention (Cerqueira et al. 2002; the package's published interface): the disc is the LV
seen from the apex, apex at (0, 0), base at radius 1, anterior at +y (12 o'clock), septum at −x
(9 o'clock), inferior at −y, lateral at +x. Angles φ are counter-clockwise from +x, in degrees.

Rings are equal thirds of the normalised radius r (which :func:`cardiac_unfold.unfold.lv.bullseye`
makes the normalised arc length from the apex along the LV centre curve, so the rings are equal
thirds of the long axis as the AHA statement prescribes):

=========  ===============  =====================================================================
ring       r                sectors (display angle φ)
=========  ===============  =====================================================================
basal      [2/3, 1]         six 60° sectors: 1 anterior [60°, 120°), 2 anteroseptal [120°, 180°),
                            3 inferoseptal [180°, 240°), 4 inferior [240°, 300°),
                            5 inferolateral [300°, 360°), 6 anterolateral [0°, 60°)
mid        [1/3, 2/3)       the same six sectors, 7–12
apical     [0, 1/3)         four 90° sectors centred on the septum: 13 anterior [45°, 135°),
                            14 septal [135°, 225°), 15 inferior [225°, 315°),
                            16 lateral [315°, 45°)
apex (17)  [0, apex_cap)    17-segment model only; default cap ``r < 1/16`` (≈ 5 mm on an
                            80–90 mm LV, about the apical wall's thickness: the AHA "apex" is the
                            myocardium beyond the end of the cavity)
=========  ===============  =====================================================================

The anterior RV insertion is the boundary 1|2 (and 7|8) at φ = 120°, the inferior one the boundary
3|4 (and 9|10) at φ = 240°: :func:`~cardiac_unfold.unfold.lv.bullseye` warps the angle so that this
holds at every height.

References
----------
Cerqueira MD, Weissman NJ, Dilsizian V, et al. Standardized myocardial segmentation and
nomenclature for tomographic imaging of the heart. A statement for healthcare professionals from
the Cardiac Imaging Committee of the Council on Clinical Cardiology of the American Heart
Association. Circulation 105(4):539–542, 2002.
"""

from __future__ import annotations

import numpy as np

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mesh import geometry

#: AHA segment names (Cerqueira et al. 2002, table 1)
SEGMENT_NAMES: dict[int, str] = {
    1: "basal anterior",
    2: "basal anteroseptal",
    3: "basal inferoseptal",
    4: "basal inferior",
    5: "basal inferolateral",
    6: "basal anterolateral",
    7: "mid anterior",
    8: "mid anteroseptal",
    9: "mid inferoseptal",
    10: "mid inferior",
    11: "mid inferolateral",
    12: "mid anterolateral",
    13: "apical anterior",
    14: "apical septal",
    15: "apical inferior",
    16: "apical lateral",
    17: "apex",
}

#: ring boundaries in normalised radius (equal thirds of the long axis)
RING_EDGES = (1.0 / 3.0, 2.0 / 3.0)
#: default size of the apical cap (segment 17) in normalised radius
DEFAULT_APEX_CAP = 1.0 / 16.0
#: display angles (deg) of the sector boundaries: basal/mid rings and apical ring
BASAL_MID_BOUNDARIES_DEG = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
APICAL_BOUNDARIES_DEG = (45.0, 135.0, 225.0, 315.0)


def check_segments(segments: int) -> int:
    """Validate the model size: 16 or 17 segments."""
    if segments not in (16, 17) or isinstance(segments, bool):
        raise OptionError(f"segments={segments!r}; the AHA model has 16 or 17 segments")
    return int(segments)


def check_apex_cap(apex_cap: float) -> float:
    """Validate the apical-cap radius: 0 < apex_cap < 1/3 (inside the apical ring)."""
    cap = float(apex_cap)
    if not (0.0 < cap < RING_EDGES[0]):
        raise OptionError(
            f"apex_cap={apex_cap!r}; expected 0 < apex_cap < 1/3 (inside the apical ring)"
        )
    return cap


def segments_from_polar(
    radius, angle_deg, *, segments: int = 16, apex_cap: float = DEFAULT_APEX_CAP
) -> np.ndarray:
    """AHA segment of each point given its normalised radius and display angle.

    Parameters
    ----------
    radius : (n,) float
        Normalised radius, 0 at the apex, 1 at the base (values are clipped to [0, 1]).
    angle_deg : (n,) float, degrees
        Display angle, counter-clockwise from +x (lateral); anterior is 90°, septum 180°.
    segments : {16, 17}
    apex_cap : float
        Radius of the apical cap (segment 17), used only when ``segments=17``.

    Returns
    -------
    (n,) int64
        Segment numbers 1–16 (1–17).

    Examples
    --------
    >>> segments_from_polar([0.9, 0.5, 0.2], [90.0, 150.0, 0.0]).tolist()
    [1, 8, 16]
    """
    segments = check_segments(segments)
    r = np.clip(np.asarray(radius, dtype=np.float64), 0.0, 1.0)
    phi = np.mod(np.asarray(angle_deg, dtype=np.float64), 360.0)
    if r.shape != phi.shape:
        raise MeshError(f"radius has shape {r.shape} but angle_deg has shape {phi.shape}")
    k6 = np.floor(np.mod(phi - 60.0, 360.0) / 60.0).astype(np.int64) % 6
    k4 = np.floor(np.mod(phi - 45.0, 360.0) / 90.0).astype(np.int64) % 4
    seg = np.where(r >= RING_EDGES[1], 1 + k6, np.where(r >= RING_EDGES[0], 7 + k6, 13 + k4))
    if segments == 17:
        seg = np.where(r < check_apex_cap(apex_cap), 17, seg)
    return seg.astype(np.int64)


def segments_from_bullseye(
    xy, *, segments: int = 16, apex_cap: float = DEFAULT_APEX_CAP
) -> np.ndarray:
    """AHA segment of each bull's-eye position ``xy`` (n, 2) in the unit disc (see module doc)."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise MeshError(f"bull's-eye coordinates have shape {xy.shape}; expected (n, 2)")
    r = np.hypot(xy[:, 0], xy[:, 1])
    phi = np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    return segments_from_polar(r, phi, segments=segments, apex_cap=apex_cap)


def segment_centres(
    *, segments: int = 16, apex_cap: float = DEFAULT_APEX_CAP
) -> dict[int, tuple[float, float]]:
    """Display position (x, y) of the middle of each segment, for labels."""
    segments = check_segments(segments)
    out: dict[int, tuple[float, float]] = {}
    r_in = check_apex_cap(apex_cap) if segments == 17 else 0.0
    rings = ((1, 5.0 / 6.0), (7, 0.5))
    for first, rr in rings:
        for k in range(6):
            phi = np.radians(90.0 + 60.0 * k)
            out[first + k] = (float(rr * np.cos(phi)), float(rr * np.sin(phi)))
    ra = 0.5 * (r_in + RING_EDGES[0]) if segments == 17 else 0.2
    for k in range(4):
        phi = np.radians(90.0 + 90.0 * k)
        out[13 + k] = (float(ra * np.cos(phi)), float(ra * np.sin(phi)))
    if segments == 17:
        out[17] = (0.0, 0.0)
    return out


def segment_statistics(
    V: np.ndarray, F: np.ndarray, labels, *, values=None, segments: int = 16
) -> dict:
    """Per-segment vertex counts, area shares and (optionally) area-weighted means of a scalar.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    labels : (n,) int
        AHA segment per vertex (1–16 or 1–17).
    values : (n,) float, optional
        A per-vertex scalar; NaN values are ignored (a segment with no finite value gets NaN).
    segments : {16, 17}

    Returns
    -------
    dict
        ``{"segment": [1, ...], "name": [...], "n_vertices": [...], "area_mm2": [...],
        "area_share": [...], "mean": [...], "min": [...], "max": [...]}`` (``mean``, ``min``,
        ``max`` only with ``values``; None for a segment without a finite value). Areas are
        barycentric vertex areas, so the shares sum to 1.
    """
    segments = check_segments(segments)
    labels = np.asarray(labels)
    if labels.shape != (V.shape[0],):
        raise MeshError(
            f"labels have shape {labels.shape}; expected ({V.shape[0]},), one per vertex"
        )
    w = geometry.vertex_areas(V, F)
    ids = np.arange(1, segments + 1)
    lab = np.clip(labels.astype(np.int64), 0, segments + 1)
    counts = np.bincount(lab, minlength=segments + 2)[ids]
    areas = np.bincount(lab, w, minlength=segments + 2)[ids]
    total = float(w.sum())
    out = {
        "segment": ids.tolist(),
        "name": [SEGMENT_NAMES[i] for i in ids],
        "n_vertices": counts.astype(int).tolist(),
        "area_mm2": areas.tolist(),
        "area_share": (areas / total if total > 0 else np.zeros_like(areas)).tolist(),
    }
    if values is not None:
        x = np.asarray(values, dtype=np.float64)
        if x.shape != (V.shape[0],):
            raise MeshError(
                f"values have shape {x.shape}; expected ({V.shape[0]},), one per vertex"
            )
        ok = np.isfinite(x)
        sw = np.bincount(lab[ok], w[ok], minlength=segments + 2)[ids]
        sx = np.bincount(lab[ok], w[ok] * x[ok], minlength=segments + 2)[ids]
        # a segment whose finite vertices have zero total area still gets the plain mean
        sc = np.bincount(lab[ok], minlength=segments + 2)[ids]
        sxu = np.bincount(lab[ok], x[ok], minlength=segments + 2)[ids]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(
                sw > 0,
                sx / np.where(sw > 0, sw, 1.0),
                np.where(sc > 0, sxu / np.maximum(sc, 1), np.nan),
            )
        out["mean"] = [float(m) if np.isfinite(m) else None for m in mean]
        # min / max per segment: one sort by (segment, value), first and last of each segment
        li, xi = lab[ok], x[ok]
        o = np.lexsort((xi, li))
        ls = li[o]
        first = np.flatnonzero(np.r_[True, ls[1:] != ls[:-1]])
        last = np.r_[first[1:] - 1, ls.size - 1]
        mn = np.full(segments + 2, np.nan)
        mx = np.full(segments + 2, np.nan)
        if ls.size:
            mn[ls[first]] = xi[o][first]
            mx[ls[last]] = xi[o][last]
        out["min"] = [float(v) if np.isfinite(v) else None for v in mn[ids]]
        out["max"] = [float(v) if np.isfinite(v) else None for v in mx[ids]]
    return out


def scar_statistics(V: np.ndarray, F: np.ndarray, labels, scar, *, segments: int = 16) -> dict:
    """Scar area per AHA segment (barycentric vertex areas of the scar vertices, mm²) and its
    share of the segment's area (%).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    labels : (n,) int, AHA segment per vertex
    scar : (n,) bool
    segments : {16, 17}

    Returns
    -------
    dict
        ``area_mm2``, ``percent`` (of the whole LV), ``per_segment_area_mm2`` and
        ``per_segment_percent`` (lists, segment 1 first; 0 for a segment without scar).
    """
    segments = check_segments(segments)
    b = np.asarray(scar, dtype=bool)
    if b.shape != (V.shape[0],):
        raise MeshError(f"scar has shape {b.shape}; expected ({V.shape[0]},), one per vertex")
    w = geometry.vertex_areas(V, F)
    ids = np.arange(1, segments + 1)
    lab = np.clip(np.asarray(labels).astype(np.int64), 0, segments + 1)
    seg_area = np.bincount(lab, w, minlength=segments + 2)[ids]
    scar_area = np.bincount(lab[b], w[b], minlength=segments + 2)[ids]
    with np.errstate(invalid="ignore", divide="ignore"):
        pct = np.where(seg_area > 0, 100.0 * scar_area / np.where(seg_area > 0, seg_area, 1), 0.0)
    total = float(w.sum())
    return {
        "area_mm2": float(w[b].sum()),
        "percent": 100.0 * float(w[b].sum()) / total if total > 0 else 0.0,
        "per_segment_area_mm2": scar_area.tolist(),
        "per_segment_percent": pct.tolist(),
    }
