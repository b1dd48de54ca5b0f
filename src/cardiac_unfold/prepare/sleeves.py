"""Trim the vein sleeves of an already-open LA at their ostia.

Open atria often come with their veins (and the appendage) left on as tubes 5–15 mm long beyond
the ostium, cut wherever the segmentation stopped. Such a sleeve is a narrow tube that a smooth
surface over the atrium cannot follow: the B-spline engine (:mod:`cardiac_unfold.unfold.bspline`)
folds beside it. :func:`trim_sleeves` finds, for every hole but the mitral valve, the ostium along
its sleeve and cuts the sleeve off there:

1. every hole is closed for the search by a temporary fan (one vertex at its rim's centroid,
   :func:`~cardiac_unfold.mesh.geometry.hole_fans`), so the open LA becomes a closed surface whose
   veins are protrusions ending at those fan centres;
2. the protrusions and their ostium rings are found exactly as on a closed LA
   (:func:`~cardiac_unfold.prepare.auto.protrusion_rings`: geodesic rings from each far end, a
   tube stretch with slope ≤ :data:`~cardiac_unfold.prepare.auto.MAX_TUBE_SLOPE`, an ostium's
   size); the ring of a hole is that of the protrusion whose vein side holds the hole's fan
   centre (:func:`~cardiac_unfold.prepare.auto.ring_for_point`) — the hole's rim *is* the far end;
3. the sleeve is cut off by the plane of its ring, or along the ring where the plane would reach
   the body (:func:`~cardiac_unfold.prepare.cut.ring_cut_region`, the cut of ``prepare``), and the
   cut is cleaned (:func:`~cardiac_unfold.prepare.cut.prune_cut`).

A hole that no protrusion holds (its rim is already at the ostium: no tube stretch between it and
the body), or whose sleeve is shorter than :data:`MIN_SLEEVE_MM`, is kept as it is. The MV rim is
the loop named MV in point array ``ostium``, else the loop nearest ``mv_near_xyz``, else the
longest (as the B-spline engine chooses it).

The trimmed atrium keeps the input's remaining vertices in order (``base`` maps each to its input
index); the sleeve vertices are not in it. Point array ``ostium`` (when present) is carried to the
new rims: each new rim takes the code of the hole it replaces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.anatomy import OSTIUM_CODES
from cardiac_unfold.errors import LandmarkError, MissingDependencyError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import face_areas, hole_fans
from cardiac_unfold.mesh.topology import boundary_loops, loop_length

__all__ = ["MIN_SLEEVE_MM", "Sleeve", "TrimmedLA", "trim_sleeves"]

#: A sleeve is trimmed only if its ostium ring lies at least this far (mm, geodesic, mean over
#: the ring) from the hole's rim: closer, the hole is at its ostium already (a ring one or two
#: edges from the rim is the finder's resolution, not a sleeve).
MIN_SLEEVE_MM = 2.0

#: Holes shorter than this (mm) are defects of the segmentation, not veins (the default of
#: ``prepare --fill-holes-below``): never trimmed around.
MIN_HOLE_MM = 15.0


@dataclass(frozen=True, eq=False)
class Sleeve:
    """A vein sleeve cut off an open LA.

    Attributes
    ----------
    name : str
        From point array ``ostium`` (e.g. ``LSPV``), else ``hole<k>`` (k: the hole's rank by
        perimeter, 1 the longest after the MV).
    n_vertices : int
        Input vertices removed with the sleeve (not in the trimmed atrium nor in its map).
    length_mm : float, mm
        Mean Euclidean distance from the new rim's vertices to the old rim (the sleeve's length).
    hole_perimeter_mm : float, mm
        The old rim (the sleeve's far end).
    perimeter_mm : float, mm
        The new rim (the ostium ring the sleeve was cut at).
    centroid : (3,) float64, mm
        Length-weighted centroid of the new rim.
    method : str
        ``plane`` (cut by the plane of the ring) or ``ring`` (along the geodesic ring).
    """

    name: str
    n_vertices: int
    length_mm: float
    hole_perimeter_mm: float
    perimeter_mm: float
    centroid: np.ndarray
    method: str

    def to_dict(self) -> dict:
        return {"name": self.name, "n_vertices": int(self.n_vertices),
                "length_mm": round(float(self.length_mm), 3),
                "hole_perimeter_mm": round(float(self.hole_perimeter_mm), 3),
                "perimeter_mm": round(float(self.perimeter_mm), 3),
                "centroid_mm": [round(float(x), 3) for x in self.centroid],
                "method": self.method}


@dataclass(frozen=True, eq=False)
class TrimmedLA:
    """An open LA with its vein sleeves cut off at their ostia.

    Attributes
    ----------
    mesh : Mesh
        The trimmed atrium (mm): the input's remaining vertices, in order, every point array.
    base : (n,) int64
        Index of each vertex of ``mesh`` in the input mesh.
    sleeves : tuple of Sleeve
        What was cut off (empty: nothing needed trimming, ``mesh`` is the input).
    kept : tuple of str
        The holes kept as they were, and why.
    """

    mesh: Mesh
    base: np.ndarray
    sleeves: tuple
    kept: tuple

    def to_dict(self) -> dict:
        return {"trimmed_sleeves": [s.to_dict() for s in self.sleeves],
                "kept_holes": list(self.kept),
                "n_vertices_removed": int(sum(s.n_vertices for s in self.sleeves)),
                "units": {"length": "mm"}}


def _mv_index(mesh: Mesh, loops: list, mv_near_xyz) -> int:
    V = np.asarray(mesh.V)
    if mv_near_xyz is not None:
        p = np.asarray(mv_near_xyz, dtype=np.float64)
        return int(np.argmin([np.linalg.norm(V[lp] - p, axis=1).min() for lp in loops]))
    code = mesh.point_data.get("ostium")
    if code is not None:
        share = [float(np.mean(np.asarray(code)[lp] == OSTIUM_CODES["MV"])) for lp in loops]
        if max(share) > 0.5:
            return int(np.argmax(share))
    return int(np.argmax([loop_length(V, lp) for lp in loops]))


def _hole_name(mesh: Mesh, lp: np.ndarray, rank: int) -> tuple[str, int]:
    code = mesh.point_data.get("ostium")
    c = int(np.bincount(np.asarray(code)[lp].astype(np.int64)).argmax()) if code is not None else 0
    inv = {v: k for k, v in OSTIUM_CODES.items()}
    if c not in (0, OSTIUM_CODES["MV"]) and c in inv:
        return inv[c], c
    return f"hole{rank}", c


def trim_sleeves(mesh: Mesh, *, mv_near_xyz=None, tip_radius_mm: float = 10.0) -> TrimmedLA:
    """Cut every vein / appendage sleeve of an open LA off at its ostium (module docstring).

    Parameters
    ----------
    mesh : Mesh
        Open LA (mm): a disc with holes, the MV rim and one hole per vein / appendage.
    mv_near_xyz : (3,) float, mm, optional
        A point near the MV rim (else the loop named MV, else the longest).
    tip_radius_mm : float, mm
        Neighbourhood of the protrusion-tip test (:func:`~cardiac_unfold.prepare.auto.protrusion_tips`).

    Returns
    -------
    TrimmedLA
        ``sleeves`` empty (and ``mesh`` the input) when no hole has a sleeve, or when the
        geodesic solver (potpourri3d) is not installed (then ``kept`` says so).
    """
    from cardiac_unfold.prepare.cut import prune_cut, ring_cut_region

    V, F = np.asarray(mesh.V), np.asarray(mesh.F)
    n, m = mesh.n_vertices, mesh.n_faces
    ident = TrimmedLA(mesh, np.arange(n, dtype=np.int64), (), ())
    loops = boundary_loops(F, n)
    if len(loops) < 2:
        return ident
    mv = _mv_index(mesh, loops, mv_near_xyz)
    centres, fans = hole_fans(V, loops)
    closed = Mesh(np.concatenate([V, centres]), np.concatenate([F, fans]))
    try:
        from cardiac_unfold.prepare.ostia import OstiumFinder

        finder = OstiumFinder(closed)
    except MissingDependencyError as e:
        return TrimmedLA(mesh, ident.base, (), (f"all holes: not trimmed ({e})",))
    Vc, Fc = np.asarray(closed.V), np.asarray(closed.F)
    A = face_areas(Vc, Fc)
    fan_of = np.repeat(np.arange(len(loops)), [lp.size for lp in loops])  # fan face -> loop
    perim = np.array([loop_length(V, lp) for lp in loops])
    others = sorted((i for i in range(len(loops)) if i != mv), key=lambda i: -perim[i])
    taken = np.zeros(Fc.shape[0], dtype=bool)
    taken[m:] = True  # the fans are never part of a cut (they go anyway)
    cuts, kept, done = [], [], set()
    for rank, i in enumerate(others, start=1):
        name, code = _hole_name(mesh, loops[i], rank)
        if perim[i] < MIN_HOLE_MM:
            kept.append(f"{name}: kept (a {perim[i]:.0f} mm defect, not a vein)")
            continue
        try:
            ring = finder.find(centres[i], name=name)
        except LandmarkError:
            kept.append(f"{name}: kept (no ostium ring found from its rim)")
            continue
        why = _not_a_vein(ring, finder, A)
        if why:
            kept.append(f"{name}: kept ({why})")
            continue
        group = np.unique(fan_of[ring.vein_faces[m:]])  # the holes beyond the ring
        group = group[perim[group] >= MIN_HOLE_MM]  # a defect on the way is cut with the sleeve
        if any(j in done for j in group):
            continue  # a common trunk already cut with another of its holes
        if group.size > 1:  # a common trunk: one cut takes all its holes
            name = "+".join(_hole_name(mesh, loops[j], others.index(j) + 1)[0]
                            for j in group if j != mv)
        if mv in group:
            kept.append(f"{name}: kept (its ostium ring encloses the MV)")
            continue
        length = _distance_to(ring.ring, V[np.concatenate([loops[j] for j in group])])
        if length < MIN_SLEEVE_MM:
            kept.append(f"{name}: kept (ostium ring {length:.1f} mm from its rim: at its"
                        " ostium already)")
            continue
        reg, plane = ring_cut_region(closed, ring, taken, A=A)
        reg[m:] = False
        if not reg.any():
            kept.append(f"{name}: kept (already at its ostium)")
            continue
        cuts.append((group, name, code, reg, "ring" if plane is None else "plane"))
        done.update(group.tolist())
        taken |= reg
    if not cuts:
        return TrimmedLA(mesh, ident.base, (), tuple(kept))
    removed = np.zeros(m, dtype=bool)
    for cut in cuts:
        removed |= cut[3][:m]
    keep = prune_cut(F, ~removed, n)
    out = mesh.submesh(keep)
    base = np.unique(F[keep]).astype(np.int64)
    if "source_id" not in mesh.point_data:  # the same arrays as the input (``base`` maps back)
        out = out.replace(point_data={k: v for k, v in out.point_data.items() if k != "source_id"})
    new_loops = boundary_loops(out.F, out.n_vertices)
    Vo = np.asarray(out.V)
    sleeves = []
    code_arr = (np.asarray(out.point_data["ostium"]).copy() if "ostium" in out.point_data
                else None)
    for group, name, code, reg, method in cuts:
        old = V[np.concatenate([loops[j] for j in group])]
        gone = np.ones(n, dtype=bool)
        gone[base] = False
        touch = np.zeros(n, dtype=bool)
        touch[F[reg[:m]].ravel()] = True
        gone &= touch
        # the new rim: the output loop with the most vertices on the removed faces' rim
        lp = max(new_loops, key=lambda q: float(touch[base[q]].mean()))
        seg = np.linalg.norm(Vo[lp] - Vo[np.roll(lp, -1)], axis=1)
        mid = 0.5 * (Vo[lp] + Vo[np.roll(lp, -1)])
        centroid = (seg[:, None] * mid).sum(axis=0) / max(seg.sum(), 1e-12)
        if code_arr is not None and code:
            code_arr[lp] = code
        sleeves.append(Sleeve(name, int(gone.sum()), _distance_to(Vo[lp], old),
                              float(perim[group].sum()), float(seg.sum()),
                              centroid, method))
    if code_arr is not None:
        out = out.replace(point_data={**out.point_data, "ostium": code_arr})
    return TrimmedLA(out, base, tuple(sleeves), tuple(kept))


def _not_a_vein(ring, finder, A: np.ndarray) -> str:
    """Why the ring is not a vein's or the appendage's ostium ("" when it is): the rule
    :func:`~cardiac_unfold.prepare.auto.protrusion_rings` applies to a closed LA's protrusions."""
    from cardiac_unfold.prepare.auto import MAX_TUBE_SLOPE, min_slope
    from cardiac_unfold.prepare.gate import MAX_OSTIUM_AREA_FRACTION, MAX_OSTIUM_PERIMETER_MM

    s_min = min_slope(ring, finder.sigma_mm)
    if s_min > MAX_TUBE_SLOPE:
        return f"no tube between its rim and the body: slope {s_min:.2f} > {MAX_TUBE_SLOPE}"
    per = 2 * np.pi * ring.radius_mm
    frac = float(A[ring.vein_faces].sum() / A.sum())
    if per > MAX_OSTIUM_PERIMETER_MM or frac > MAX_OSTIUM_AREA_FRACTION:
        return f"its ring is {per:.0f} mm, {100 * frac:.0f}% of the surface: the body, not a vein"
    return ""


def _distance_to(P: np.ndarray, Q: np.ndarray) -> float:
    """Mean distance (mm) from the points P to their nearest point of Q."""
    from scipy.spatial import cKDTree

    return float(cKDTree(Q).query(P)[0].mean())
