"""Zero-click: find the veins and the appendage of a closed LA from its shape alone.

Nothing but the closed surface is needed (no labels, no points). The pulmonary veins and the
appendage are the protrusions of the atrium; each is found, measured and named:

1. **tips** — vertices that are the farthest from the body's area centroid within
   ``tip_radius_mm`` (10 mm) of themselves (a KD-tree ball around each vertex): the far ends of
   the veins, the appendage and any other bulge;
2. **ostia** — from each tip, farthest first, the geodesic-ring profile of
   :class:`~cardiac_unfold.prepare.ostia.OstiumFinder` walks back towards the body and stops where
   the tube opens into it. A tip inside an ostium already found is the same protrusion; a tip
   whose profile has no tube stretch (slope never below :data:`MAX_TUBE_SLOPE`), or whose ring is a body-sized circle
   (perimeter above :data:`~cardiac_unfold.prepare.gate.MAX_OSTIUM_PERIMETER_MM`), is a bulge of
   the body, not a vein; an ostium with two or more tips beyond it is a common trunk that
   divides (the naming is told so);
3. **names** — the ostia are named by :func:`~cardiac_unfold.prepare.naming.name_openings` with
   the MV found opposite them (:func:`~cardiac_unfold.prepare.mitral.auto_mitral_plane`), each
   name with its confidence.

The result feeds :func:`~cardiac_unfold.prepare.cut.open_la` as ``points`` (the tips), so a
zero-click opening is cut exactly as one with ``--pv`` points at the veins' far ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import area_centroid, face_areas

__all__ = ["FoundOpening", "ZeroClick", "find_openings", "find_appendage", "min_slope", "protrusion_tips"]


@dataclass(frozen=True, eq=False)
class FoundOpening:
    """A vein or the appendage found on a closed LA.

    Attributes
    ----------
    name : str
        From :func:`~cardiac_unfold.prepare.naming.name_openings`.
    confidence : float
        In [0, 1].
    reason : str
    tip : (3,) float64, mm
        The protrusion's far end (the point given to the cut).
    ring : OstiumRing
        The ostium found from the tip.
    """

    name: str
    confidence: float
    reason: str
    tip: np.ndarray
    ring: object = field(repr=False)


@dataclass(frozen=True, eq=False)
class ZeroClick:
    """What zero-click found.

    Attributes
    ----------
    openings : tuple of FoundOpening
    rejected : tuple of str
        Tips that were not taken, and why (for the report).
    """

    openings: tuple
    rejected: tuple

    def points(self) -> dict:
        """Name → tip, for :func:`~cardiac_unfold.prepare.cut.open_la` (``points=``); only the
        names the cutter knows (the four PVs and the LAA)."""
        from cardiac_unfold.anatomy import OPENING_NAMES

        return {o.name: o.tip for o in self.openings if o.name in OPENING_NAMES}

    def to_dict(self) -> dict:
        return {
            "openings": [
                {"name": o.name, "confidence": round(o.confidence, 3), "reason": o.reason,
                 "tip_mm": [float(x) for x in o.tip],
                 "ostium_centroid_mm": [float(x) for x in o.ring.centroid],
                 "ostium_perimeter_mm": float(2 * np.pi * o.ring.radius_mm)}
                for o in self.openings
            ],
            "rejected": list(self.rejected),
        }


#: A protrusion is a vein or the appendage only if its ring profile has a tube or funnel stretch:
#: the slope dr/dt of the ring radius falls to at most this (0 in a tube, 0.3–0.5 in the real
#: funnel-shaped veins, 0.1–0.4 at an appendage neck); a bulge of the body widens like a cap
#: (0.6–0.75 on the phantom's ellipsoid ends and b002's broad appendage lobe). Chosen by
#: leave-one-out with the finder's flare threshold (``benchmarks/prepare_loo.py``): 0.4 misses
#: b002's LIPV (0.44) and Nuñez's RSPV (0.45); 0.5 and 0.6 find the same openings everywhere.
MAX_TUBE_SLOPE = 0.5


def min_slope(ring, sigma_mm: float) -> float:
    """Smallest slope dr/dt of a ring profile, smoothed as the finder smooths it."""
    from cardiac_unfold.prepare.ostia import profile_slope

    t, r = ring.profile_t, ring.profile_r
    if t.size < 3:
        return np.inf
    dt = float(t[1] - t[0])
    s = profile_slope(r, dt, sigma_mm)
    keep = (t > 2 * sigma_mm) & (t < t[-1] - 2 * sigma_mm)  # away from the padded ends
    return float(s[keep].min()) if keep.any() else np.inf


def protrusion_tips(mesh: Mesh, *, tip_radius_mm: float = 10.0) -> np.ndarray:
    """Vertices farthest from the area centroid within ``tip_radius_mm`` of themselves.

    Returns
    -------
    (k,) int64
        Vertex indices, farthest from the centroid first.
    """
    V = np.asarray(mesh.V)
    c = area_centroid(V, mesh.F)
    r = np.linalg.norm(V - c, axis=1)
    # A vertex is beaten when a vertex within tip_radius_mm lies farther out. All pairs within the
    # radius are ~n²/8 on a 200k-vertex atrium (out of memory), so first the cheap necessary
    # condition: not beaten by an edge neighbour within the radius; then the ball test for the
    # few vertices left (tens on the real atria) against every vertex, in chunks of bounded size
    # (no KD-tree: its scipy.spatial import costs more than these scans).
    E = np.concatenate([mesh.F[:, [0, 1]], mesh.F[:, [1, 2]], mesh.F[:, [2, 0]]])
    E = np.concatenate([E, E[:, ::-1]])
    near = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1) <= tip_radius_mm
    beaten = np.zeros(V.shape[0], dtype=bool)
    beaten[E[near & (r[E[:, 1]] > r[E[:, 0]]), 0]] = True
    cand = np.flatnonzero(~beaten)
    chunk = max(1, int(4e6 // max(V.shape[0], 1)))
    for s in range(0, cand.size, chunk):
        c = cand[s : s + chunk]
        d2 = sum((V[None, :, k] - V[c, k, None]) ** 2 for k in range(3))
        best = np.where(d2 <= tip_radius_mm ** 2, r, -np.inf).max(axis=1)  # each ball holds c
        beaten[c[best > r[c]]] = True
    tips = np.flatnonzero(~beaten)
    return tips[np.argsort(-r[tips])].astype(np.int64)


def find_openings(mesh: Mesh, *, tip_radius_mm: float = 10.0, max_tips: int = 16,
                  mirrored_frame: bool = False, finder=None, mv_plane=None) -> ZeroClick:
    """Find and name the veins and the appendage of a closed LA (module docstring).

    Parameters
    ----------
    mesh : Mesh
        Closed LA surface, mm.
    tip_radius_mm : float, mm
        Neighbourhood of the tip test.
    max_tips : int
        At most this many tips are followed (farthest first).
    mirrored_frame : bool
        Passed to the naming (superior and inferior swap in a left-handed frame).
    finder : OstiumFinder, optional
        Reuse one built for the mesh.
    mv_plane : Plane, optional
        The valve, when known (its point names the openings); else found opposite them.

    Raises
    ------
    LandmarkError
        Fewer than three vein-like protrusions: the LA cannot be opened without help.
    """
    from cardiac_unfold.prepare.mitral import auto_mitral_plane
    from cardiac_unfold.prepare.naming import name_openings
    from cardiac_unfold.prepare.ostia import OstiumFinder

    finder = finder if finder is not None else OstiumFinder(mesh)
    tips, rings, rejected, branches = protrusion_rings(mesh, finder, tip_radius_mm=tip_radius_mm,
                                                       max_tips=max_tips)
    F = np.asarray(mesh.F)
    if len(rings) < 3:
        raise LandmarkError(
            f"zero-click found {len(rings)} vein-like protrusion(s) on the closed LA (at least three"
            " are needed to tell the veins apart); give the veins with --pv NAME:X,Y,Z (one point"
            " per vein, anywhere along it) or --labels"
        )
    C = np.array([r.centroid for r in rings])
    trunks = np.array(branches) >= 2
    removed = np.zeros(F.shape[0], dtype=bool)
    for r in rings:
        removed |= r.vein_faces
    # the MV opposite the openings (all of them: the LAA is not known yet), then named, then the
    # MV again opposite the veins alone
    if mv_plane is not None:
        # the given plane's point is taken as the valve's centre (LASC's mitralplane.csv, the
        # phantom's valve); the plane itself may also cross a vein far from it
        names = name_openings(mv_plane.point, C, mirrored_frame=mirrored_frame, trunks=trunks)
    else:
        mv = auto_mitral_plane(mesh, removed, C)
        names = name_openings(mv.point, C, mirrored_frame=mirrored_frame, trunks=trunks)
        pv = [i for i, n in enumerate(names) if n.name != "LAA"]
        mv = auto_mitral_plane(mesh, removed, C[pv])
        names = name_openings(mv.point, C, mirrored_frame=mirrored_frame, trunks=trunks)
    found = tuple(
        FoundOpening(n.name, n.confidence, n.reason, tips[i], rings[i])
        for i, n in enumerate(names)
    )
    return ZeroClick(found, tuple(rejected))


def find_appendage(mesh: Mesh, *, tip_radius_mm: float = 10.0, max_tips: int = 8,
                   hole_clearance_mm: float = 3.0):
    """The appendage of an *open* LA that kept it on its surface (no LAA hole), or None.

    The holes are closed for the search by temporary fans (one vertex at each loop's centroid),
    so that the geodesic rings do not run into them. Tips (:func:`protrusion_tips`) farther than
    ``hole_clearance_mm`` from every boundary loop (the vein stubs' rims are tips too) are
    followed by the geodesic-ring finder, farthest first; the first with a tube or neck stretch
    (slope ≤ :data:`MAX_TUBE_SLOPE`) and an ostium's size is the appendage (the only protrusion an
    open LA keeps besides the vein stubs).

    Returns
    -------
    OstiumRing or None
        The ring at the appendage's neck (its ``centroid``, mm, is the appendage's position).
    """
    from cardiac_unfold.errors import MissingDependencyError
    from cardiac_unfold.mesh.topology import boundary_loops
    from cardiac_unfold.prepare.gate import MAX_OSTIUM_AREA_FRACTION, MAX_OSTIUM_PERIMETER_MM

    loops = boundary_loops(mesh.F, mesh.n_vertices)
    if not loops:
        return None
    from cardiac_unfold.mesh.geometry import hole_fans

    n = mesh.n_vertices
    centres, fans = hole_fans(np.asarray(mesh.V), loops)
    closed = Mesh(np.concatenate([mesh.V, centres]), np.concatenate([mesh.F, fans]))
    try:
        from cardiac_unfold.prepare.ostia import OstiumFinder

        finder = OstiumFinder(closed)
    except MissingDependencyError:
        return None
    V, F = np.asarray(closed.V), np.asarray(closed.F)
    rim = V[np.concatenate(loops)]
    A = face_areas(V, F)
    for t in protrusion_tips(closed, tip_radius_mm=tip_radius_mm)[:max_tips]:
        if t >= n or np.sqrt(((rim - V[t]) ** 2).sum(axis=1).min()) < hole_clearance_mm:
            continue
        try:
            ring = finder.find(V[t], name="LAA")
        except LandmarkError:
            continue
        if (min_slope(ring, finder.sigma_mm) <= MAX_TUBE_SLOPE
                and 2 * np.pi * ring.radius_mm <= MAX_OSTIUM_PERIMETER_MM
                and A[ring.vein_faces].sum() <= MAX_OSTIUM_AREA_FRACTION * A.sum()):
            return ring
    return None


def protrusion_rings(mesh: Mesh, finder, *, tip_radius_mm: float = 10.0, max_tips: int = 16,
                     max_tube_slope: float = None):
    """The protrusions of a closed LA that are veins or the appendage, each with its ostium ring.

    Steps 1–2 of the module docstring (no naming).

    Returns
    -------
    tips : list of (3,) float64, mm
    rings : list of OstiumRing
    rejected : list of str
        Tips not taken, and why.
    branches : list of int
        How many protrusion tips (far ends, at least ``tip_radius_mm`` apart) lie beyond each
        ring: 1 for a vein or the appendage, 2 or more for a common trunk that divides beyond
        its ostium.
    """
    from cardiac_unfold.prepare.gate import MAX_OSTIUM_AREA_FRACTION, MAX_OSTIUM_PERIMETER_MM

    max_tube_slope = MAX_TUBE_SLOPE if max_tube_slope is None else float(max_tube_slope)
    V, F = np.asarray(mesh.V), np.asarray(mesh.F)
    A = face_areas(V, F)
    covered = np.zeros(V.shape[0], dtype=bool)
    rings, tips, rejected = [], [], []
    all_tips = protrusion_tips(mesh, tip_radius_mm=tip_radius_mm)[:max_tips]
    for t in all_tips:
        if covered[t]:
            continue
        where = "(" + ", ".join(f"{x:.1f}" for x in V[t]) + ")"
        try:
            ring = finder.find(V[t], name="protrusion")
        except LandmarkError:
            rejected.append(f"tip {where}: no tube opening into the body")
            continue
        per = 2 * np.pi * ring.radius_mm
        s_min = min_slope(ring, finder.sigma_mm)
        if s_min > max_tube_slope:
            rejected.append(f"tip {where}: widens like a cap all the way (slope {s_min:.2f} >"
                            f" {max_tube_slope}: a bulge of the body, not a vein)")
            continue
        frac = float(A[ring.vein_faces].sum() / A.sum())
        if per > MAX_OSTIUM_PERIMETER_MM or frac > MAX_OSTIUM_AREA_FRACTION:
            rejected.append(f"tip {where}: ring {per:.0f} mm, {100 * frac:.0f}% of the surface"
                            " (a bulge of the body)")
            continue
        vein_v = np.unique(F[ring.vein_faces])
        if covered[vein_v].mean() > 0.5:
            continue
        covered[vein_v] = True
        rings.append(ring)
        tips.append(V[t].copy())
    # far ends beyond each ostium (tips are >= tip_radius_mm apart): two on one ring is a
    # common trunk dividing beyond its ostium
    branches = [int(np.isin(all_tips, np.unique(F[r.vein_faces])).sum()) for r in rings]
    return tips, rings, rejected, branches


def ring_for_point(mesh: Mesh, finder, point, *, name: str, max_distance_mm: float = 15.0,
                   candidates=None):
    """The ostium of the vein (or appendage) a point lies on, the same wherever along it.

    The vein is the protrusion (:func:`protrusion_rings`) whose cut-off side holds the point's
    nearest vertex, and its ostium is the ring found from that protrusion's far end: so a point
    at the far end, half-way or just inside the ostium gives one and the same loop. When no
    protrusion holds the point (e.g. on the antrum just outside the ring), the protrusion whose
    ring centre is nearest (within its radius + 5 mm) is taken; else the rings are grown from the
    point itself (:meth:`~cardiac_unfold.prepare.ostia.OstiumFinder.find`), stepping it into the
    lumen when that ring is wider than an ostium (:func:`_ring_stepping_in`).

    Parameters
    ----------
    candidates : (tips, rings), optional
        :func:`protrusion_rings` of the mesh, when computed already (reused for every vein).

    Returns
    -------
    (OstiumRing, str)
        The ring and how it was found: ``"vein"`` (its protrusion) or ``"point"``.

    Raises
    ------
    LandmarkError
        The point is too far from the surface, or no ostium is found.
    """
    p = np.asarray(point, dtype=np.float64).reshape(-1)
    V, F = np.asarray(mesh.V), np.asarray(mesh.F)
    seed, offset = finder.nearest_vertex(p)
    if offset > max_distance_mm:
        return finder.find(p, name=name, max_distance_mm=max_distance_mm), "point"  # raises
    tips, rings = candidates if candidates is not None else protrusion_rings(mesh, finder)[:2]
    at_seed = (F == seed).any(axis=1)
    holding = [r for r in rings if r.vein_faces[at_seed].any()]
    if holding:
        A = face_areas(V, F)
        return min(holding, key=lambda r: A[r.vein_faces].sum()), "vein"
    near = [r for r in rings if np.linalg.norm(r.centroid - p) < r.radius_mm + 5.0]
    if near:
        return min(near, key=lambda r: np.linalg.norm(r.centroid - p)), "vein"
    return _ring_stepping_in(mesh, finder, p, name=name, max_distance_mm=max_distance_mm), "point"


def _ring_stepping_in(mesh: Mesh, finder, p: np.ndarray, *, name: str, max_distance_mm: float,
                      step_mm: float = 4.0, max_steps: int = 3):
    """Rings grown from the point; when the ring is wider than an ostium (the point sat at the
    end of a shallow lobe, where the rings cannot tell it from the body), the point is stepped
    ``step_mm`` at a time towards the body's centroid (into the lumen) and the first ring of an
    ostium's size is taken. Measured on b002's appendage, a 9 mm-deep lobe with an 85 mm mouth:
    from its far end the ring is 124 mm around; 8 mm in, 84 mm, 3.5 mm from its label border."""
    from cardiac_unfold.prepare.gate import MAX_OSTIUM_PERIMETER_MM

    ring = finder.find(p, name=name, max_distance_mm=max_distance_mm)
    if 2 * np.pi * ring.radius_mm <= MAX_OSTIUM_PERIMETER_MM:
        return ring
    c = area_centroid(np.asarray(mesh.V), np.asarray(mesh.F))
    u = (c - p) / max(float(np.linalg.norm(c - p)), 1e-9)
    for k in range(1, max_steps + 1):
        try:
            r = finder.find(p + k * step_mm * u, name=name, max_distance_mm=max_distance_mm)
        except LandmarkError:
            continue
        if 2 * np.pi * r.radius_mm <= MAX_OSTIUM_PERIMETER_MM:
            return r
    return ring
