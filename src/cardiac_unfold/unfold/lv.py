"""LV bull's-eye unfold (Ma et al. 2012, §2.1): long axis, Bézier centre curve, RV insertions.

Pipeline of :func:`bullseye` (every choice the paper leaves open is marked *choice*):

0. **Closed LV** (no boundary): cut at its valve first, :func:`cut_valve_cap` (the flat basal
   cap, reported as ``valve_cap_faces``/``valve_cap_area_mm2``); then as an open LV.
1. **Long axis.** First eigenvector of the centred covariance of the LV vertices, each vertex
   weighted by its barycentric area (*choice*: area weighting makes the axis independent of mesh
   density; the paper weights vertices equally). Its sign points apex → base, the side of the
   basal rim (the boundary loop with the longest perimeter). The apex is the LV vertex lowest
   along the axis (paper, step 3). *Choice:* the axis is then refined to the line from the apex to
   the mitral centre (the AHA long axis; a tilted rim tilts the PCA axis by up to 19°).
2. **Centre curve.** The LV is cut into ``n_sections`` equal slabs perpendicular to the axis from
   the apex to the base; a slab's centre is the area-weighted centroid of its LV vertices, kept
   only when they surround it (no empty angular run ≥ 90° in 15° bins, *choice*: a slab
   straddling a tilted basal rim is incomplete and its centroid is biased). The cubic Bézier
   control points (:func:`_control_points`) are ``P1``/``P2`` = section centres interpolated at
   1/3 and 2/3 of the apex–base height H and placed exactly at those heights, ``P3`` = the mitral
   (basal) centre, the length-weighted centroid of the basal rim (*choice*; the paper does not
   say which sections), and ``P0`` the vertex lowest along the initial tangent ``P1 − P0``, so no
   vertex lies behind the curve's start (*choice*).
3. **RV insertions.** In each slab, the LV centre is the centre-curve point at the slab's height
   (*choice*: smoother than the raw LV centroid and defined in incomplete basal slabs too) and the
   RV centre the area centroid of the slab's RV vertices. The reference line joins them; seen from
   the LV centre, the RV vertex with the largest angle on the anterior side (counter-clockwise
   about the axis) and on the inferior side (clockwise) are the two insertion landmarks (paper).
   *Robustness choices:* slabs with fewer than ``min_section_points`` RV vertices are skipped, and
   so are slabs whose RV spans less than half the median angular span (the RV's tip and partial
   sections at the valves are not crescents: their extremes are not insertions); the angles are
   unwrapped along the axis, slabs farther than max(10°, 3σ) from a robust (Tukey-bisquare)
   quadratic fit in height are rejected, and the rest median filtered (``median_window``).
4. **Polar coordinates** (:class:`BullseyeTransform`, the same for the LV's vertices and for any
   3D point: veins, leads). Each point is projected onto the curve, continued along its end
   tangents beyond the apex and the mitral centre: start at the curve point at its height, then
   two vectorised Newton steps on ``(B(t) − X)·B′(t) = 0`` (*choice*; on the patient meshes
   within 1e-7 of the global nearest point that :func:`project_onto_bezier` finds with a KD-tree
   over curve samples). The raw radius is the normalised arc length from the apex
   (``radius="arclength"``, default, so the three AHA rings are equal thirds of the long axis) or
   the Bézier parameter ``t`` (``radius="bezier_t"``, as in the paper); beyond the mitral centre
   it keeps growing (no clipping onto radius 1, which folded the map). The basal ring is then
   stretched per angle so that the rim is radius 1 exactly (:func:`_rim_normalised`; the mid and
   apical ring borders stay the AHA planes). The angle θ is measured about the long axis in the
   plane perpendicular to it, from the septal direction ``s`` (LV centroid → RV centroid,
   perpendicular to the axis), counter-clockwise seen from the base (right-hand rule about
   ``a``), so the anterior direction ``a × s`` is θ = +90°. The insertion angles are
   interpolated linearly in the bull's-eye radius between the valid slabs and held constant
   beyond them (the RV is shorter than the LV). The linear warp W(θ) maps the septum between the
   insertions onto 120° (−60°…+60°) and the free wall onto 240°; the display angle is
   φ = 180° − W(θ): septum at −x, anterior at +y, inferior at −y, lateral at +x. Folded triangles
   are counted; if the per-slab insertions fold the map it is made again with their robust
   quadratic fit along the axis, and what still folds is a warning (``n_flipped``).
5. **AHA segments** from the bull's-eye position (:mod:`cardiac_unfold.unfold.aha`).
6. **Scale.** ``mm_per_unit`` = distance from the apex to the mitral centre along the axis
   (paper §4.1): a bull's-eye distance times it is an approximate distance in mm.

Chirality: with a right-handed patient frame (LPS, RAS), a × s is anterior. A mirrored mesh (one
image axis flipped) cannot be told from a real one by its shape: it swaps anterior and inferior
(segments 1↔4, 2↔3, 5↔6, 7↔10, 8↔9, 11↔12, 13↔15).

References
----------
Ma Y, Karim R, Housden RJ, et al. Cardiac unfold: a novel technique for image-guided cardiac
catheterization procedures. IPCAI 2012, LNCS 7330, §2.1.

Cerqueira MD, Weissman NJ, Dilsizian V, et al. Standardized myocardial segmentation and
nomenclature for tomographic imaging of the heart. Circulation 105(4):539–542, 2002.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import median_filter
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from cardiac_unfold.errors import LandmarkError, MeshError, OptionError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.io import CardiacUnfoldWarning
from cardiac_unfold.unfold import aha

RADIUS_MODES = ("arclength", "bezier_t")
_N_CURVE_SAMPLES = 512


# ---------------------------------------------------------------------------------------------
# the transform
@dataclass(frozen=True, eq=False)
class BullseyeTransform:
    """The bull's-eye map of :func:`bullseye` as a function of any 3D point (mm).

    A point is projected onto the centre curve (continued along its end tangents beyond the apex
    and the mitral centre), its raw radius is the arc length (or Bézier parameter) of the foot
    point and its angle that of the point about the long axis; the basal ring is stretched per
    angle so that the rim is radius 1 (:func:`_rim_normalised`), and the angle is warped between
    the RV insertions interpolated at the radius (:func:`warp_angle`). For an LV vertex this is
    exactly the ``bullseye`` array (the rim vertices are set to radius 1); for a point off the
    surface (an epicardial vein, a lead in a coronary vein) it is the place on the map of the wall
    under it, seen from the centre curve. Points beyond the rim get radii > 1.

    Attributes
    ----------
    origin : (3,) float64, mm
        Origin of ``frame`` (the apex along the long axis).
    frame : (3, 3) float64
        Columns: septal direction, anterior direction, long axis.
    curve : (4, 3) float64, mm
        Bézier control points in ``frame`` coordinates.
    radius_table : (k,) float64
        Raw radius at k evenly spaced Bézier parameters.
    height_mm, curve_length_mm : float, mm
    radius_mode : str
    rim_theta, rim_rho : (b,) float64
        Angle (radians, increasing) and raw radius of each rim vertex.
    insertion_radius : (s,) float64
        Raw radius of the slabs with usable RV insertions.
    anterior_rad, inferior_rad : (s,) float64, radians
        Their insertion angles about the axis from the septal direction.
    """

    origin: np.ndarray
    frame: np.ndarray
    curve: np.ndarray
    radius_table: np.ndarray = field(repr=False)
    height_mm: float
    curve_length_mm: float
    radius_mode: str
    rim_theta: np.ndarray = field(repr=False)
    rim_rho: np.ndarray = field(repr=False)
    insertion_radius: np.ndarray = field(repr=False)
    anterior_rad: np.ndarray = field(repr=False)
    inferior_rad: np.ndarray = field(repr=False)

    def curve_coordinates(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Raw radius (n,) and angle (n,) radians about the centre curve of points (n, 3) mm."""
        Q = (np.asarray(points, dtype=np.float64) - self.origin) @ self.frame
        return _curve_coordinates(
            self.curve,
            Q,
            t0=Q[:, 2] / self.height_mm,
            rad_of_t=self.radius_table,
            length_mm=self.curve_length_mm,
            mode=self.radius_mode,
        )

    def polar_from_curve(self, rho, theta) -> tuple[np.ndarray, np.ndarray]:
        """Bull's-eye radius and display angle φ (radians) from raw radius and angle."""
        r = _rim_normalised(rho, theta, self.rim_theta, self.rim_rho)
        omega = warp_angle(
            theta,
            np.interp(r, self.insertion_radius, self.anterior_rad),
            np.interp(r, self.insertion_radius, self.inferior_rad),
        )
        return r, np.pi - omega

    def polar(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Bull's-eye radius (n,) (1 at the rim) and display angle φ (n,) radians of points."""
        return self.polar_from_curve(*self.curve_coordinates(points))

    def __call__(self, points) -> np.ndarray:
        """Bull's-eye position (n, 2) of 3D points (n, 3) mm (unit disc; > 1 beyond the rim)."""
        r, phi = self.polar(points)
        return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


# ---------------------------------------------------------------------------------------------
# Result
@dataclass(frozen=True, eq=False)
class Bullseye:
    """Result of :func:`bullseye`. Lengths in mm, angles in degrees.

    Attributes
    ----------
    mesh : Mesh
        The LV surface, input vertex order, with point arrays ``aha_segment`` (n,) int64,
        ``bullseye`` (n, 2) float64 (unit disc, apex (0, 0), base radius 1, anterior +y, septum −x),
        ``source_id`` (n,) int64 and every input array.
    apex : (3,) float64, mm
        ``P0``, where the centre curve starts: the LV vertex lowest along the curve's initial
        tangent (within about an edge of the vertex lowest along the long axis).
    base_center : (3,) float64, mm
        Mitral (basal) centre (``P3``).
    axis : (3,) float64
        Unit long axis, apex → base.
    septal_dir : (3,) float64
        Unit direction LV centre → RV centre, perpendicular to ``axis``.
    anterior_dir : (3,) float64
        ``axis × septal_dir``: the anterior direction (right-handed patient frame).
    bezier_control_points : (4, 3) float64, mm
        ``P0`` (apex) … ``P3`` (mitral centre) of the cubic Bézier centre curve.
    section_height_mm : (k,) float64, mm
        Height of each slab's middle above the apex, along ``axis``.
    section_radius : (k,) float64
        Normalised radius of each slab's curve point (same mode as the vertices').
    section_valid : (k,) bool
        Slabs whose RV insertions were used.
    anterior_insertion_deg, inferior_insertion_deg : (k,) float64, degrees
        Insertion angles per slab about ``axis`` from ``septal_dir`` (anterior ≈ +60°, inferior
        ≈ −60°), after unwrapping and median filtering; NaN where ``section_valid`` is False.
    insertion_points : (k, 2, 3) float64, mm
        The RV vertices that define the anterior (``[:, 0]``) and inferior (``[:, 1]``) insertion
        in each slab, before filtering; NaN for skipped slabs.
    mm_per_unit : float, mm
        Apex-to-mitral-centre distance along the axis: one bull's-eye radius in mm.
    curve_length_mm : float, mm
        Arc length of the centre curve.
    segments : int
        16 or 17.
    radius_mode : str
        ``"arclength"`` or ``"bezier_t"``.
    apex_cap : float
        Normalised radius of segment 17 (used with ``segments=17``).
    n_flipped : int
        Folded triangles of the map (orientation against the disc's; cell array
        ``bullseye_flipped`` marks them). 0 unless the wall is not a radial graph about the
        centre curve; a warning names where they are.
    insertion_model : str
        ``"per-slab"`` (the filtered angle of each slab) or ``"quadratic fit"`` (their robust
        quadratic fit along the axis, used when the per-slab angles fold the map).
    valve_cap_faces : int
        Triangles of a closed LV's valve cap removed before mapping (0 for an open LV).
    valve_cap_area_mm2 : float, mm²
        Their area.
    transform : BullseyeTransform
        The map itself, for any 3D point (veins, leads, catheter positions): ``transform(P)``.
    """

    mesh: Mesh
    apex: np.ndarray
    base_center: np.ndarray
    axis: np.ndarray
    septal_dir: np.ndarray
    anterior_dir: np.ndarray
    bezier_control_points: np.ndarray
    section_height_mm: np.ndarray
    section_radius: np.ndarray
    section_valid: np.ndarray
    anterior_insertion_deg: np.ndarray
    inferior_insertion_deg: np.ndarray
    insertion_points: np.ndarray = field(repr=False)
    mm_per_unit: float = 1.0
    curve_length_mm: float = 1.0
    segments: int = 16
    radius_mode: str = "arclength"
    apex_cap: float = aha.DEFAULT_APEX_CAP
    n_flipped: int = 0
    insertion_model: str = "per-slab"
    valve_cap_faces: int = 0
    valve_cap_area_mm2: float = 0.0
    transform: BullseyeTransform | None = field(default=None, repr=False)

    @property
    def aha_segment(self) -> np.ndarray:
        """(n,) int64 AHA segment per LV vertex."""
        return self.mesh.point_data["aha_segment"]

    @property
    def uv(self) -> np.ndarray:
        """(n, 2) float64 bull's-eye position per LV vertex (same as the ``bullseye`` array)."""
        return self.mesh.point_data["bullseye"]

    def statistics(self, values=None) -> dict:
        """Per-segment vertex counts, area shares and optional means: see
        :func:`cardiac_unfold.unfold.aha.segment_statistics`."""
        return aha.segment_statistics(
            self.mesh.V, self.mesh.F, self.aha_segment, values=values, segments=self.segments
        )

    def to_dict(self) -> dict:
        """JSON-ready summary: landmarks, axis, scale, insertions per slab, segment statistics."""

        def arr(x):
            a = np.asarray(x, dtype=np.float64)
            return np.where(np.isfinite(a), a, np.nan).tolist()

        def clean(x):
            if isinstance(x, list):
                return [clean(v) for v in x]
            return None if isinstance(x, float) and not np.isfinite(x) else x

        return {
            "method": "Ma et al. 2012 bull's-eye (cubic Bezier centre curve, RV insertions)",
            "segments": self.segments,
            "radius_mode": self.radius_mode,
            "apex_cap": self.apex_cap if self.segments == 17 else None,
            "apex_mm": arr(self.apex),
            "base_center_mm": arr(self.base_center),
            "axis": arr(self.axis),
            "septal_dir": arr(self.septal_dir),
            "anterior_dir": arr(self.anterior_dir),
            "bezier_control_points_mm": arr(self.bezier_control_points),
            "mm_per_unit": float(self.mm_per_unit),
            "curve_length_mm": float(self.curve_length_mm),
            "sections": {
                "height_mm": arr(self.section_height_mm),
                "radius": arr(self.section_radius),
                "valid": self.section_valid.astype(bool).tolist(),
                "anterior_insertion_deg": clean(arr(self.anterior_insertion_deg)),
                "inferior_insertion_deg": clean(arr(self.inferior_insertion_deg)),
                "insertion_points_mm": clean(arr(self.insertion_points)),
            },
            "n_flipped": int(self.n_flipped),
            "insertion_model": self.insertion_model,
            "valve_cap": {
                "n_faces": int(self.valve_cap_faces),
                "area_mm2": float(self.valve_cap_area_mm2),
            },
            "segment_statistics": self.statistics(),
        }


# ---------------------------------------------------------------------------------------------
# Geometry helpers (public: documented and tested on their own)
def principal_axis(
    V: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First principal axis of a point set (Ma et al. 2012, step 2).

    Parameters
    ----------
    V : (n, 3) float64, mm
    weights : (n,) float64, optional
        Non-negative weights (e.g. vertex areas in mm²); uniform when omitted.

    Returns
    -------
    axis : (3,) float64
        Unit first eigenvector of the weighted centred covariance (sign arbitrary).
    centroid : (3,) float64, mm
    eigenvalues : (3,) float64, mm², descending
    """
    w = np.ones(V.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    tw = float(w.sum())
    if not tw > 0:
        raise MeshError("the LV mesh has zero total area; every triangle is degenerate")
    mu = (w @ V) / tw
    M = (V.T * w) @ V / tw - np.outer(mu, mu)  # weighted covariance without an (n, 3) copy
    ev, E = np.linalg.eigh(M)
    return E[:, 2].copy(), mu, ev[::-1].copy()


def _power_basis(P: np.ndarray) -> np.ndarray:
    """Coefficients ``C`` (4, 3) with ``B(t) = C0 + C1 t + C2 t² + C3 t³``."""
    P = np.asarray(P, dtype=np.float64)
    return np.stack(
        [P[0], 3 * (P[1] - P[0]), 3 * (P[2] - 2 * P[1] + P[0]), P[3] - 3 * P[2] + 3 * P[1] - P[0]]
    )


def bezier_points(P: np.ndarray, t) -> np.ndarray:
    """Cubic Bézier ``B(t) = Σ C(3,i) (1−t)^(3−i) t^i P_i``, ``P`` (4, 3), ``t`` (k,) → (k, 3)."""
    C = _power_basis(P)
    t = np.asarray(t, dtype=np.float64)[:, None]
    return C[0] + t * (C[1] + t * (C[2] + t * C[3]))


def project_onto_bezier(
    P: np.ndarray,
    X: np.ndarray,
    *,
    t0=None,
    n_samples: int = _N_CURVE_SAMPLES,
    newton_steps: int = 3,
) -> np.ndarray:
    """Parameter ``t`` in [0, 1] of the point of the cubic Bézier ``P`` (4, 3) nearest each ``X``.

    Vectorised over the points ``X`` (n, 3): the start is ``t0`` (n,) when given, else the nearest
    of ``n_samples`` curve samples (KD-tree); then ``newton_steps`` Newton iterations on
    ``g(t) = (B(t) − X)·B′(t) = 0`` (steps limited to 0.1, where ``g′ > 0``), clipped to [0, 1].

    Returns
    -------
    (n,) float64
    """
    X = np.asarray(X, dtype=np.float64)
    if t0 is None:
        ts = np.linspace(0.0, 1.0, n_samples)
        _, j = cKDTree(bezier_points(P, ts)).query(X)
        t = ts[j]
    else:
        t = np.clip(np.asarray(t0, dtype=np.float64), 0.0, 1.0).copy()
    C = _power_basis(P)
    comps = [(X[:, c], *C[:, c]) for c in range(3)]  # per coordinate: x and c0..c3 (1-D math)
    for _ in range(newton_steps):
        g = np.zeros_like(t)
        gp = np.zeros_like(t)
        for xc, c0, c1, c2, c3 in comps:
            diff = c0 - xc + t * (c1 + t * (c2 + t * c3))
            d1 = c1 + t * (2 * c2 + 3 * c3 * t)
            g += diff * d1
            gp += d1 * d1 + diff * (2 * c2 + 6 * c3 * t)
        step = np.divide(g, gp, out=np.zeros_like(g), where=gp > 1e-12)
        t = np.clip(t - np.clip(step, -0.1, 0.1), 0.0, 1.0)
    return t


def warp_angle(theta, anterior, inferior) -> np.ndarray:
    """Linear warp W(θ) of Ma et al. 2012: septum → 120°, free wall → 240°.

    Parameters
    ----------
    theta : (n,) float, radians
        Angle about the long axis from the septal direction (anterior side positive).
    anterior, inferior : (n,) or scalar float, radians
        Insertion angles (anterior > inferior, ``anterior − inferior`` in (0, 2π)).

    Returns
    -------
    (n,) float64, radians, in [−π/3, 5π/3)
        ``inferior → −π/3``, ``anterior → +π/3`` linearly across the septum; the free wall from
        the anterior insertion onward maps linearly onto [π/3, 5π/3).
    """
    theta = np.asarray(theta, dtype=np.float64)
    A = np.asarray(anterior, dtype=np.float64)
    I = np.asarray(inferior, dtype=np.float64)
    span = A - I
    rel = np.mod(theta - I, 2 * np.pi)
    sept = rel <= span
    return np.where(
        sept,
        -np.pi / 3 + rel * (2 * np.pi / 3) / span,
        np.pi / 3 + (rel - span) * (4 * np.pi / 3) / (2 * np.pi - span),
    )


def select_label(mesh: Mesh, array: str, label: int) -> Mesh:
    """The triangles whose three vertices have ``mesh.point_data[array] == label``.

    Returns a :class:`Mesh` (vertices in input order) whose ``source_id`` indexes ``mesh``.

    Raises
    ------
    OptionError
        No such point array, or no triangle has the label (the message lists the values present).
    """
    if array not in mesh.point_data:
        have = ", ".join(mesh.point_data) or "none"
        raise OptionError(f"the mesh has no point array '{array}' (point arrays: {have})")
    lab = np.asarray(mesh.point_data[array])
    if lab.ndim != 1:
        raise OptionError(
            f"point array '{array}' has shape {lab.shape}; expected one label per vertex"
        )
    keep = (lab[mesh.F] == label).all(axis=1)
    if not keep.any():
        vals = np.unique(lab)
        shown = ", ".join(str(v) for v in vals[:12].tolist()) + (", ..." if vals.size > 12 else "")
        raise OptionError(
            f"no triangle has all three vertices with {array} == {label} (values present: {shown});"
            " check --lv-label/--rv-label"
        )
    return mesh.submesh(keep)


# ---------------------------------------------------------------------------------------------
# one-to-one polar coordinates
def _curve_coordinates(cf, Q, *, t0, rad_of_t, length_mm, mode):
    """Raw radius and angle of points ``Q`` (n, 3) (in the (s, ant, a) frame, apex at 0) about the
    centre curve ``cf``.

    The foot point is the nearest curve point (Newton from ``t0``); beyond the curve's ends the
    curve is continued along its end tangents, so a point above the mitral centre (the high side
    of a tilted rim) gets a radius > 1 that keeps growing with its distance along the axis,
    instead of being clipped onto radius 1 (which folded the map there). Radius: arc length / L
    (``arclength``) or the Bézier parameter (``bezier_t``; continued linearly, dt = ds / |B′|).
    Angle: of Q − foot in the plane perpendicular to the long axis, radians.
    """
    t = project_onto_bezier(cf, Q, t0=t0, newton_steps=2)
    n_tab = rad_of_t.size
    fi = t * (n_tab - 1)  # uniform table lookup of the radius (faster than interp)
    i0 = np.minimum(fi.astype(np.int64), n_tab - 2)
    fi -= i0
    rho = rad_of_t[i0] * (1.0 - fi) + rad_of_t[i0 + 1] * fi
    C = _power_basis(cf)
    foot = np.stack([C[0, c] + t * (C[1, c] + t * (C[2, c] + t * C[3, c])) for c in range(3)], 1)
    for at_end, tangent in ((t >= 1.0, C[1] + 2 * C[2] + 3 * C[3]), (t <= 0.0, C[1])):
        if not at_end.any():
            continue
        speed = float(np.linalg.norm(tangent))
        e = (Q[at_end] - foot[at_end]) @ (tangent / speed)  # mm along the end tangent
        foot[at_end] += e[:, None] * (tangent / speed)
        rho[at_end] += e / length_mm if mode == "arclength" else e / speed
    theta = np.arctan2(Q[:, 1] - foot[:, 1], Q[:, 0] - foot[:, 0])
    return rho, theta


def _control_points(V, used, apex_idx, base_center, frame, H, zk, cx, cy) -> np.ndarray:
    """Cubic Bézier control points (4, 3), mm, of the centre curve.

    ``P1``, ``P2``: the slab centres interpolated at 1/3 and 2/3 of the apex–base height H, placed
    at exactly those heights (paper: section centres as control points); ``P3`` = the mitral
    centre. ``P0``: the LV vertex lowest along the curve's initial tangent ``P1 − P0``, found by
    a few fixed-point passes from the apex (*choice*). Then no vertex lies behind the curve's
    start: every foot point has t ≥ 0 and a radius ≥ 0. (With ``P0`` the lowest vertex along the
    long axis instead, 12 vertices round geo2's apex had negative radii and one triangle folded.)
    """
    s_dir, ant, a = frame[:, 0], frame[:, 1], frame[:, 2]
    apex = V[apex_idx]
    mids = []
    for frac in (1.0 / 3.0, 2.0 / 3.0):
        px = np.interp(frac * H, zk, cx)
        py = np.interp(frac * H, zk, cy)
        mids.append(apex + px * s_dir + py * ant + frac * H * a)
    idx = np.flatnonzero(used)
    p0 = apex_idx
    for _ in range(8):
        nxt = int(idx[np.argmin(V[idx] @ (mids[0] - V[p0]))])
        if nxt == p0:
            break
        p0 = nxt
    return np.stack([V[p0], *mids, np.asarray(base_center, dtype=np.float64)])


def _rim_normalised(rho, theta, rim_theta, rim_rho) -> np.ndarray:
    """Bull's-eye radius from the raw radius: the rim is r = 1 at every angle.

    AHA rings are equal thirds of the long axis cut by planes perpendicular to it (Cerqueira
    2002), and only the basal ring ends at the annulus. So r = rho up to the basal ring's lower
    border ``k`` = 2/3, and above it the basal ring is stretched per angle onto [k, 1]:
    r = k + (1 − k)(rho − k)/(rho_rim(θ) − k), ``rho_rim`` the rim's raw radius interpolated
    periodically and linearly in angle between the rim vertices (``rim_theta`` increasing).
    Monotone in rho at every angle, so the map stays one-to-one wherever the wall is a radial
    graph about the centre curve (a tilted or wavy rim no longer collapses onto the circle).
    Where the rim dips below 2/3 + 0.05 (not seen on the data) the knee moves down to keep the
    stretch monotone. Without a rim (not reached: closed LVs are cut first) r = rho clipped to
    [0, 1]."""
    r = np.clip(np.asarray(rho, dtype=np.float64), 0.0, None)
    if rim_theta.size < 3:
        return np.clip(r, 0.0, 1.0)
    k = min(aha.RING_EDGES[1], float(rim_rho.min()) - 0.05)
    rho_rim = np.interp(theta, rim_theta, rim_rho, period=2 * np.pi)
    up = r > k
    r[up] = k + (1.0 - k) * (r[up] - k) / (rho_rim[up] - k)
    return r


def _warn_folds(flipped, F, r):
    """One warning naming where the folded triangles are and the likely cause."""
    rf = r[F[flipped]].mean(axis=1)
    n_base = int((rf > 0.9).sum())
    n_apex = int((rf < 0.1).sum())
    n_mid = int(flipped.sum()) - n_base - n_apex
    parts = []
    if n_base:
        parts.append(
            f"{n_base} at the base (r > 0.9): the basal rim is not a radial graph about the centre"
            " curve (it turns back, or a valve remnant overhangs the wall)"
        )
    if n_apex:
        parts.append(
            f"{n_apex} at the apex (r < 0.1): the apex is not where the centre curve meets the wall"
        )
    if n_mid:
        parts.append(
            f"{n_mid} in the wall: the centre curve bends more sharply than the LV is wide, or the"
            " surface folds over itself"
        )
    warnings.warn(
        f"the bull's-eye has {int(flipped.sum())} folded triangles of {F.shape[0]}: "
        + "; ".join(parts)
        + " (cell array bullseye_flipped marks them; 'locate --uv' refuses points on them)",
        CardiacUnfoldWarning,
        stacklevel=3,
    )


def cut_valve_cap(lv: Mesh, rv: Mesh, *, max_tilt_deg: float = 60.0) -> tuple[Mesh, int, float]:
    """Open a closed LV at its valve: remove the basal cap before the bull's-eye is computed.

    The base is the end of the long axis (PCA) with the larger area facing along the axis (normal
    within 30°, outer quarter of the length): a valve cap is flat, the apex a dome; when neither
    end has 5 % of the LV's area facing so, or the two differ by less than 2×, the RV's side
    (the RV sits basally). The cap is the edge-connected set
    of triangles, in the basal half of the LV, whose outward normal is
    within ``max_tilt_deg`` (60°) of the long axis and which holds the most basal such triangle.
    What then no longer connects to the largest remaining piece is removed with it (islands of
    noisy normals in the cap), and so are wall triangles left with two edges on the cut. The LV
    wall near the base runs nearly parallel to the axis
    (normal ≤ 30° from perpendicular on the patient data), a valve plane or a label volume's
    basal slice nearly perpendicular to it, so the threshold has room both ways.

    Returns
    -------
    mesh : Mesh
        The opened LV (vertices in input order, ``source_id`` into the input).
    n_faces : int
        Triangles removed.
    area_mm2 : float, mm²
        Their area.

    Raises
    ------
    LandmarkError
        No triangle of the basal half faces along the axis (no valve cap to cut).
    """
    V, F = lv.V, lv.F
    w = geometry.vertex_areas(V, F)
    if not w.sum() > 0:
        raise MeshError("the LV mesh has zero total area; every triangle is degenerate")
    a, mu, _ = principal_axis(V, w)
    N = geometry.face_normals(V, F)
    if geometry.signed_volume(V, F) < 0:
        N = -N
    fa = geometry.face_areas(V, F)
    z = V @ a
    cz = z[F].mean(axis=1)
    zlo, zhi = float(z[w > 0].min()), float(z[w > 0].max())
    # which end is the base: a valve plane is flat, the apex a dome, so the area facing along the
    # axis (normal within 30°) in the outer quarter is large at the base (the phantom's cap:
    # 15 % of the LV's area, its apex 0.7 %); when neither end has 5 % of the area so (a domed
    # base) or the two are alike (within 2×), the RV's side decides (the RV sits basally)
    q = 0.25 * (zhi - zlo)
    flat_hi = fa[(N @ a > np.cos(np.radians(30.0))) & (cz > zhi - q)].sum()
    flat_lo = fa[(N @ a < -np.cos(np.radians(30.0))) & (cz < zlo + q)].sum()
    big = max(flat_hi, flat_lo)
    if big > 0.05 * fa.sum() and big > 2.0 * min(flat_hi, flat_lo):
        flip = flat_lo > flat_hi
    else:
        wr = geometry.vertex_areas(rv.V, rv.F)
        flip = bool(wr.sum() > 0 and ((wr @ rv.V) / wr.sum() - mu) @ a < 0)
    if flip:
        a, z, cz = -a, -z, -cz
        zlo, zhi = -zhi, -zlo
    cand = (N @ a > np.cos(np.radians(max_tilt_deg))) & (cz > 0.5 * (zlo + zhi))
    if not cand.any():
        raise LandmarkError(
            "the LV is closed but no triangle of its basal half faces along the long axis, so its"
            " valve cap cannot be found: open it at the base (cut the mitral valve) first"
        )
    lab = topology.edge_connected_components(F, cand)
    top = int(np.flatnonzero(cand)[np.argmax(cz[cand])])
    cap = lab == lab[top]
    rest = topology.edge_connected_components(F, ~cap)
    big = np.bincount(rest[rest >= 0]).argmax()
    cap |= rest != big
    # a cut along a threshold is jagged: wall triangles with two edges on the new rim ("ears",
    # three rim vertices) map onto the rim circle and fold when the rim steps back; they join
    # the cap until none is left (a few passes)
    for _ in range(20):
        topo = topology.edge_topology(F[~cap])
        on_rim = topo.face_count[topo.half_to_edge] == 1
        ears = np.bincount(np.flatnonzero(on_rim) // 3, minlength=int((~cap).sum())) >= 2
        if not ears.any():
            break
        cap[np.flatnonzero(~cap)[ears]] = True
    area = float(geometry.face_areas(V, F)[cap].sum())
    return lv.submesh(~cap), int(cap.sum()), area


# ---------------------------------------------------------------------------------------------
# internals
def _basal_rim(V: np.ndarray, F: np.ndarray, be: np.ndarray | None = None):
    """Vertices and length-weighted centroid of the boundary loop with the longest perimeter, or
    None for a closed mesh. ``be``: the boundary edges when already known."""
    n = V.shape[0]
    be = topology.boundary_edges(F) if be is None else be
    if be.size == 0:
        return None
    G = sp.coo_matrix((np.ones(be.shape[0]), (be[:, 0], be[:, 1])), shape=(n, n))
    _, lab = connected_components(G, directed=False)
    el = np.linalg.norm(V[be[:, 1]] - V[be[:, 0]], axis=1)
    _, cinv = np.unique(lab[be[:, 0]], return_inverse=True)
    sel = cinv.ravel() == int(np.argmax(np.bincount(cinv.ravel(), el)))
    return np.unique(be[sel].ravel()), geometry.segment_centroid(V[be[sel, 0]], V[be[sel, 1]])


def _slab_angular_gap(
    kb: np.ndarray, ang: np.ndarray, n_slabs: int, n_bins: int = 24
) -> np.ndarray:
    """Largest circular run of empty angular bins (degrees, ``360/n_bins`` resolution) among the
    points of each slab; 360 for an empty slab. Vectorised over points; loops over the bins."""
    ab = np.floor((ang + np.pi) * (n_bins / (2 * np.pi))).astype(np.int64) % n_bins
    occ = np.bincount(kb * n_bins + ab, minlength=n_slabs * n_bins).reshape(n_slabs, n_bins) > 0
    empty = np.concatenate([~occ, ~occ], axis=1)
    run = np.zeros(n_slabs, dtype=np.int64)
    cur = np.zeros(n_slabs, dtype=np.int64)
    for j in range(2 * n_bins):
        cur = np.where(empty[:, j], cur + 1, 0)
        run = np.maximum(run, cur)
    return np.minimum(run, n_bins) * (360.0 / n_bins)


def _group_argextreme(
    bins: np.ndarray, vals: np.ndarray, n_bins: int
) -> tuple[np.ndarray, np.ndarray]:
    """Index of the largest and of the smallest value (``vals`` in [−π, π]) in each bin; −1 for
    empty bins. One sort of a combined key ``bin·8 + (val + π)``."""
    imax = np.full(n_bins, -1, dtype=np.int64)
    imin = np.full(n_bins, -1, dtype=np.int64)
    if bins.size:
        o = np.argsort(bins * 8.0 + (vals + np.pi))
        b = bins[o]
        first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        last = np.r_[first[1:] - 1, b.size - 1]
        imin[b[first]] = o[first]
        imax[b[last]] = o[last]
    return imax, imin


def _robust_quadratic(
    x: np.ndarray, y: np.ndarray, *, min_tol: float, iters: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Robust quadratic fit ``y(x)`` (Tukey-bisquare IRLS): the inliers, points within
    ``max(3·σ, min_tol)`` of the fit (σ the MAD-based residual scale), and the fitted values at
    ``x``. Fewer than 5 points: all are inliers and the fit is the data."""
    if y.size < 5:
        return np.ones(y.size, dtype=bool), y.copy()
    X = np.vander((x - x.mean()) / max(np.ptp(x), 1e-12), 3)
    w = np.ones_like(y)
    scale = min_tol
    for _ in range(iters):
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        r = y - X @ coef
        scale = max(1.4826 * float(np.median(np.abs(r - np.median(r)))), min_tol / 4)
        u = r / (4.685 * scale)
        w = np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0)
        if w.sum() < 3:
            break
    return np.abs(r) <= max(3 * scale, min_tol), X @ coef


def _check_options(
    lv, rv, segments, radius, n_sections, median_window, min_section_points, max_rv_gap_mm
):
    for name, m in (("lv", lv), ("rv", rv)):
        if not isinstance(m, Mesh):
            raise MeshError(
                f"{name} is a {type(m).__name__}; expected a cardiac_unfold Mesh"
                " (read it with cardiac_unfold.read_mesh)"
            )
    aha.check_segments(segments)
    if radius not in RADIUS_MODES:
        raise OptionError(f"radius={radius!r}; expected one of {', '.join(RADIUS_MODES)}")
    if (
        isinstance(n_sections, bool)
        or not isinstance(n_sections, int | np.integer)
        or not 6 <= n_sections <= 1000
    ):
        raise OptionError(f"n_sections={n_sections!r}; expected an integer in [6, 1000]")
    if (
        isinstance(median_window, bool)
        or not isinstance(median_window, int | np.integer)
        or median_window < 1
        or median_window % 2 == 0
    ):
        raise OptionError(f"median_window={median_window!r}; expected an odd integer ≥ 1")
    if (
        isinstance(min_section_points, bool)
        or not isinstance(min_section_points, int | np.integer)
        or min_section_points < 3
    ):
        raise OptionError(f"min_section_points={min_section_points!r}; expected an integer ≥ 3")
    if not np.isfinite(max_rv_gap_mm) or max_rv_gap_mm <= 0:
        raise OptionError(f"max_rv_gap_mm={max_rv_gap_mm!r}; expected a positive distance in mm")


def _check_scale(V: np.ndarray, name: str) -> None:
    if V.shape[0] == 0:
        raise MeshError(f"the {name} mesh has no triangle of non-zero area")
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    if diag < 1.0:
        raise MeshError(
            f"the {name} mesh is only {diag:.3g} units across; a ventricle is tens of mm: if its"
            " coordinates are in metres pass --units m (or scale V by 1000)"
        )


@dataclass(frozen=True, eq=False)
class _Insertions:
    """RV insertion angles (radians) of the usable slabs ``vidx`` (filtered ``va``/``vi`` and their
    robust quadratic fits), per-slab arrays for the result, and the landmark points."""

    vidx: np.ndarray
    va: np.ndarray
    vi: np.ndarray
    fit_a: np.ndarray
    fit_i: np.ndarray
    valid: np.ndarray
    th_ant: np.ndarray
    th_inf: np.ndarray
    ins_pts: np.ndarray


def _rv_insertions(
    VR, wr, used_r, ax: _Axis, cv: _Curve, *, n_sections, min_section_points, median_window,
    max_rv_gap_mm,
) -> _Insertions:
    """Step 3 of :func:`bullseye`: the two RV insertion landmarks of every slab (see the module
    docstring), with the plausibility checks that raise :class:`LandmarkError`."""
    apex, frame = ax.apex, ax.frame
    cf, H, dz, zk, lv_ok, lv_rad = cv.cf, cv.H, cv.dz, cv.zk, cv.lv_ok, cv.lv_rad
    QR = (VR - apex) @ frame
    kr = np.floor(QR[:, 2] / dz).astype(np.int64)
    idx_r = np.flatnonzero(used_r & (kr >= 0) & (kr < n_sections))
    kr = kr[idx_r]
    if idx_r.size == 0:
        raise LandmarkError(
            "the RV does not touch the LV's side: no RV vertex lies between the LV's apex and base"
            " levels; are both meshes from the same case, in the same coordinates and units?"
        )
    Ck = bezier_points(cf, zk / H)  # LV centre of each slab: the curve point at its height
    cnt_r = np.bincount(kr, minlength=n_sections)
    wrk = wr[idx_r]
    wr_sum = np.maximum(np.bincount(kr, wrk, minlength=n_sections), 1e-300)
    rx = np.bincount(kr, wrk * QR[idx_r, 0], minlength=n_sections) / wr_sum
    ry = np.bincount(kr, wrk * QR[idx_r, 1], minlength=n_sections) / wr_sum
    gam = np.arctan2(ry - Ck[:, 1], rx - Ck[:, 0])  # each slab's reference line LV → RV centre
    drx = QR[idx_r, 0] - Ck[kr, 0]
    dry = QR[idx_r, 1] - Ck[kr, 1]
    alpha = np.mod(np.arctan2(dry, drx) - gam[kr] + np.pi, 2 * np.pi) - np.pi
    rho = np.hypot(drx, dry)
    # radial distance of each RV vertex outside the LV wall (mean radius of its slab); a cheap
    # stand-in for the RV–LV distance, exact for circular sections
    wall = np.interp(zk, zk[lv_ok], lv_rad[lv_ok])[kr]
    gap_mm = float((rho - wall).min())
    if gap_mm > max_rv_gap_mm:
        raise LandmarkError(
            f"the RV does not touch the LV's side: it is {gap_mm:.1f} mm from the LV wall at the"
            f" nearest (allowed: max_rv_gap_mm = {max_rv_gap_mm:g} mm); are both meshes from the"
            " same case, in the same coordinates and units?"
        )
    inside = rho < 0.8 * wall
    if idx_r.size and inside.mean() > 0.5:
        raise LandmarkError(
            f"{100 * inside.mean():.0f} % of the RV vertices lie inside the LV cavity: LV and RV"
            " swapped, or an RV that is not beside the LV"
        )
    imax, imin = _group_argextreme(kr, alpha, n_sections)
    ok_r = cnt_r >= min_section_points
    a_max = np.where(ok_r, alpha[np.maximum(imax, 0)] if idx_r.size else 0.0, np.nan)
    a_min = np.where(ok_r, alpha[np.maximum(imin, 0)] if idx_r.size else 0.0, np.nan)
    span = a_max - a_min
    surround = ok_r & (span >= np.radians(330.0))
    if ok_r.any() and surround[ok_r].mean() > 0.5:
        raise LandmarkError(
            "the RV surrounds the LV in most cross-sections (no free wall left): pass the RV"
            " surface, not a biventricular or epicardial surface"
        )
    cand = ok_r & ~surround & (span > np.radians(10.0))
    if not cand.any():
        raise LandmarkError(
            f"no cross-section has ≥ {min_section_points} RV vertices beside the LV, so the RV"
            " insertions cannot be found: does the RV overlap the LV along its long axis?"
        )
    # the RV's tip (and any partial basal section) is not a crescent: its angular extremes are
    # not the insertions; such slabs count as beyond the RV (their angles are held)
    valid = cand & (span >= 0.5 * np.median(span[cand]))
    vidx = np.flatnonzero(valid)
    va = np.unwrap(gam[vidx] + a_max[vidx])
    vi = np.unwrap(gam[vidx] + a_min[vidx])
    va += 2 * np.pi * np.round((np.pi / 3 - np.median(va)) / (2 * np.pi))
    vi += 2 * np.pi * np.round((-np.pi / 3 - np.median(vi)) / (2 * np.pi))
    keep_a, fit_a = _robust_quadratic(zk[vidx], va, min_tol=np.radians(10.0))
    keep_i, fit_i = _robust_quadratic(zk[vidx], vi, min_tol=np.radians(10.0))
    keep = keep_a & keep_i
    vidx, va, vi, fit_a, fit_i = vidx[keep], va[keep], vi[keep], fit_a[keep], fit_i[keep]
    if median_window > 1 and va.size > 2:
        wdw = min(median_window, va.size if va.size % 2 else va.size - 1)
        va = median_filter(va, size=wdw, mode="nearest")
        vi = median_filter(vi, size=wdw, mode="nearest")
    ok_span = (va - vi > np.radians(10.0)) & (va - vi < np.radians(350.0))
    if not ok_span.any():
        raise LandmarkError("the RV insertion angles are inconsistent in every cross-section")
    vidx, va, vi = vidx[ok_span], va[ok_span], vi[ok_span]
    fit_a, fit_i = fit_a[ok_span], fit_i[ok_span]
    valid = np.zeros(n_sections, dtype=bool)
    valid[vidx] = True
    th_ant = np.full(n_sections, np.nan)
    th_inf = np.full(n_sections, np.nan)
    th_ant[vidx], th_inf[vidx] = va, vi
    ins_pts = np.full((n_sections, 2, 3), np.nan)
    ins_pts[vidx, 0] = VR[idx_r[imax[vidx]]]
    ins_pts[vidx, 1] = VR[idx_r[imin[vidx]]]
    return _Insertions(vidx, va, vi, fit_a, fit_i, valid, th_ant, th_inf, ins_pts)


@dataclass(frozen=True, eq=False)
class _Axis:
    """Step 1 of :func:`bullseye`: the long axis ``a`` (apex → base), the apex, the septal and
    anterior directions, the frame (columns: septal, anterior, axis) and every vertex's
    coordinates in it (``x``, ``y``; ``z`` height above the apex, mm); ``septal_offset_mm``: the
    RV centroid's distance from the axis; ``rim``: :func:`_basal_rim`."""

    a: np.ndarray
    apex_idx: int
    apex: np.ndarray
    s: np.ndarray
    ant: np.ndarray
    frame: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    septal_offset_mm: float
    rim: tuple | None


def _long_axis(V, F, w, used, VR, wr, used_r, be) -> _Axis:
    """Step 1 of :func:`bullseye`: long axis, its sign, apex, septal direction."""
    # 1. long axis, its sign, apex --------------------------------------------------------------
    a, mu, _ = principal_axis(V, w)  # unreferenced vertices weigh 0
    mu_rv = (wr[used_r, None] * VR[used_r]).sum(axis=0) / wr[used_r].sum()
    rim = _basal_rim(V, F, be)
    if (rim[1] - mu) @ a < 0 if rim is not None else (mu_rv - mu) @ a < 0:
        a = -a
    h = V @ a
    apex_idx = int(np.flatnonzero(used)[np.argmin(h[used])])
    if rim is not None:
        # the AHA long axis runs from the apex to the mitral centre: a tilted rim tilts the PCA
        # axis (19° for a rim tilted by 30° on the phantom, which then lost 3 % of its segments),
        # the apex–mitral line hardly (1°). Refined from the PCA start: the lowest vertex along
        # the line, the line from it to the rim centroid, until the apex stays put (2–3 passes).
        for _ in range(8):
            a_new = rim[1] - V[apex_idx]
            a_new /= np.linalg.norm(a_new)
            h = V @ a_new
            nxt = int(np.flatnonzero(used)[np.argmin(h[used])])
            a = a_new
            if nxt == apex_idx:
                break
            apex_idx = nxt
        h = V @ a
    apex = V[apex_idx].copy()
    z = h - h[apex_idx]  # height above the apex along a, mm
    sv = (mu_rv - mu) - ((mu_rv - mu) @ a) * a
    ns = float(np.linalg.norm(sv))
    ref = np.eye(3)[int(np.argmin(np.abs(a)))]
    s = sv / ns if ns > 0 else np.cross(a, ref) / np.linalg.norm(np.cross(a, ref))
    ant = np.cross(a, s)
    frame = np.stack([s, ant, a], axis=1)  # columns: septal, anterior, axis
    x, y = ((V - apex) @ frame[:, :2]).T

    return _Axis(a=a, apex_idx=apex_idx, apex=apex, s=s, ant=ant, frame=frame, x=x, y=y, z=z,
                 septal_offset_mm=ns, rim=rim)


@dataclass(frozen=True, eq=False)
class _Curve:
    """Step 2 of :func:`bullseye`: the slabs (height ``dz``, centres ``zk`` mm, usable ``lv_ok``,
    mean LV radius ``lv_rad`` mm), the Bézier centre curve (``ctrl`` in mm, ``cf`` in the axis
    frame), its samples ``ts`` with the bull's-eye radius ``rad_of_t`` of each, apex-to-base
    height ``H`` and curve length ``L`` (mm)."""

    base_center: np.ndarray
    H: float
    dz: float
    zk: np.ndarray
    lv_ok: np.ndarray
    lv_rad: np.ndarray
    ctrl: np.ndarray
    cf: np.ndarray
    ts: np.ndarray
    rad_of_t: np.ndarray
    L: float


def _centre_curve(V, F, w, used, ax: _Axis, *, n_sections, min_section_points, radius) -> _Curve:
    """Step 2 of :func:`bullseye`: sections and Bézier control points."""
    apex, apex_idx, frame, rim, a = ax.apex, ax.apex_idx, ax.frame, ax.rim, ax.a
    x, y, z = ax.x, ax.y, ax.z
    # sections and Bézier control points --------------------------------------------------
    if rim is not None:
        base_center = rim[1]
    else:
        zmax = float(z[used].max())
        top = used & (z >= zmax * (1.0 - 1.0 / n_sections))
        base_center = (w[top, None] * V[top]).sum(axis=0) / w[top].sum()
    H = float((base_center - apex) @ a)
    Fs = F[:: max(1, F.shape[0] // 20000)]  # a sample of edges is enough for a length scale
    edge_mm = float(np.median(np.linalg.norm(V[Fs[:, 1]] - V[Fs[:, 0]], axis=1)))
    if not H > 3 * edge_mm:
        raise LandmarkError(
            f"the LV is too short along its long axis ({H:.3g} mm from apex to base, median edge"
            f" {edge_mm:.3g} mm): no cross-sections can be cut; is this a whole LV surface?"
        )
    dz = H / n_sections
    kbin = np.floor(z / dz).astype(np.int64)
    inb = used & (kbin >= 0) & (kbin < n_sections)
    kb = kbin[inb]
    wb, xb, yb = w[inb], x[inb], y[inb]
    cnt = np.bincount(kb, minlength=n_sections)
    wsum = np.maximum(np.bincount(kb, wb, minlength=n_sections), 1e-300)
    cx = np.bincount(kb, wb * xb, minlength=n_sections) / wsum
    cy = np.bincount(kb, wb * yb, minlength=n_sections) / wsum
    dxb, dyb = xb - cx[kb], yb - cy[kb]
    gap = _slab_angular_gap(kb, np.arctan2(dyb, dxb), n_sections)
    lv_ok = (cnt >= min_section_points) & (gap < 90.0)
    if lv_ok.sum() < 2:
        raise LandmarkError(
            f"only {int(lv_ok.sum())} of {n_sections} cross-sections of the LV could be cut (a"
            f" section needs ≥ {min_section_points} vertices all around the axis); the LV is too"
            " short or too coarse: refine the mesh or pass fewer sections"
        )
    lv_rad = np.bincount(kb, np.hypot(dxb, dyb), minlength=n_sections) / np.maximum(cnt, 1)
    zk = (np.arange(n_sections) + 0.5) * dz
    ctrl = _control_points(
        V, used, apex_idx, base_center, frame, H, zk[lv_ok], cx[lv_ok], cy[lv_ok]
    )
    cf = (ctrl - apex) @ frame  # control points in the (s, ant, a) frame; heights ~0, H/3, 2H/3, H
    ts = np.linspace(0.0, 1.0, _N_CURVE_SAMPLES)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(bezier_points(cf, ts), axis=0), axis=1))]
    L = float(arc[-1])
    rad_of_t = arc / L if radius == "arclength" else ts

    return _Curve(base_center=base_center, H=H, dz=dz, zk=zk, lv_ok=lv_ok, lv_rad=lv_rad,
                  ctrl=ctrl, cf=cf, ts=ts, rad_of_t=rad_of_t, L=L)


def _polar_map(F, ax: _Axis, cv: _Curve, ins: _Insertions, r_k, *, radius):
    """Steps 4 and 5 of :func:`bullseye`: the transform and each vertex's bull's-eye position;
    with per-slab insertion angles, else (when those fold the map) their quadratic fit, which is
    then written into ``ins.th_ant``/``ins.th_inf``. Returns ``(tr, r_v, phi, xy, flipped,
    insertion_model)``."""
    x, y, z, apex, frame, rim = ax.x, ax.y, ax.z, ax.apex, ax.frame, ax.rim
    cf, rad_of_t, L, H = cv.cf, cv.rad_of_t, cv.L, cv.H
    vidx, va, vi, fit_a, fit_i = ins.vidx, ins.va, ins.vi, ins.fit_a, ins.fit_i
    th_ant, th_inf = ins.th_ant, ins.th_inf
    # per-vertex polar coordinates -------------------------------------------------
    # the insertion angles are known per slab at its raw radius r_k (below the basal ring it is
    # the bull's-eye radius; within it the rim stretch moves it, slightly, per angle; the slab's
    # radius is used as it is). A steep jump between two slabs can fold thin triangles; then the
    # map is made again with the robust quadratic fit of the angles along the axis (smooth),
    # and `insertion_model` says which was used.
    Q = np.stack([x, y, z], axis=1)
    rho, theta = _curve_coordinates(cf, Q, t0=z / H, rad_of_t=rad_of_t, length_mm=L, mode=radius)
    rim_idx = rim[0] if rim is not None else np.zeros(0, dtype=np.int64)
    order = np.argsort(theta[rim_idx], kind="stable")
    tr = BullseyeTransform(
        origin=apex,
        frame=frame,
        curve=cf,
        radius_table=rad_of_t,
        height_mm=H,
        curve_length_mm=L,
        radius_mode=radius,
        rim_theta=theta[rim_idx][order],
        rim_rho=rho[rim_idx][order],
        insertion_radius=r_k[vidx],
        anterior_rad=va,
        inferior_rad=vi,
    )
    insertion_model = "per-slab"
    for model, (ia, ii) in (("per-slab", (va, vi)), ("quadratic fit", (fit_a, fit_i))):
        insertion_model = model
        tr = replace(tr, anterior_rad=ia, inferior_rad=ii)
        r_v, phi = tr.polar_from_curve(rho, theta)
        r_v[rim_idx] = 1.0
        xy = np.stack([r_v * np.cos(phi), r_v * np.sin(phi)], axis=1)
        flipped = geometry.flipped_faces(xy, F)
        if not flipped.any():
            break
        th_ant[vidx], th_inf[vidx] = fit_a, fit_i
    return tr, r_v, phi, xy, flipped, insertion_model


# ---------------------------------------------------------------------------------------------
def bullseye(
    lv: Mesh,
    rv: Mesh,
    *,
    segments: int = 16,
    radius: str = "arclength",
    n_sections: int = 24,
    apex_cap: float = aha.DEFAULT_APEX_CAP,
    max_rv_gap_mm: float = 30.0,
    median_window: int = 5,
    min_section_points: int = 6,
) -> Bullseye:
    """Map an LV surface onto the AHA bull's-eye (Ma et al. 2012, §2.1) and label its segments.

    Parameters
    ----------
    lv : Mesh
        LV surface (endocardial or epicardial), mm, open at the base or closed.
    rv : Mesh
        RV surface, mm, separate from ``lv`` (only its vertices, area-weighted, are used).
    segments : {16, 17}
        AHA model; 17 adds the apical cap (``r < apex_cap``) as segment 17.
    radius : {"arclength", "bezier_t"}
        Bull's-eye radius: normalised arc length from the apex along the centre curve (AHA rings
        are equal thirds of the long axis), or the raw Bézier parameter (the paper; with the
        control points used here it equals the normalised height along the axis).
    n_sections : int
        Number of slabs cut perpendicular to the long axis between apex and base.
    apex_cap : float
        Radius of segment 17 in normalised radius (default 1/16, ≈ 5 mm on an 80–90 mm LV: the
        apical cap beyond the cavity is about one wall thickness).
    max_rv_gap_mm : float, mm
        Some RV vertex must come within this distance of the LV wall (measured radially: from
        the centre curve, minus the mean LV radius of its slab). Endocardial surfaces are one
        septum apart (~10 mm, up to ~30 mm in hypertrophy); farther means the surfaces do not
        belong together.
    median_window : int
        Odd window of the median filter applied to the insertion angles across slabs (1 = off).
    min_section_points : int
        A slab needs this many LV (RV) vertices to give a centre (insertion landmarks).

    Returns
    -------
    Bullseye
        The LV mesh with ``aha_segment`` (n,) int64 and ``bullseye`` (n, 2) float64 (unit disc;
        apex (0, 0), base radius 1, anterior +y, septum −x, inferior −y, lateral +x), plus the
        landmarks, centre curve, insertion angles per slab and ``mm_per_unit``.

    Raises
    ------
    MeshError
        Not a Mesh, no triangle of non-zero area, or a mesh under one unit across (metres).
    OptionError
        Bad ``segments``, ``radius``, ``n_sections``, ``median_window``, ``min_section_points``,
        ``apex_cap`` or ``max_rv_gap_mm``.
    LandmarkError
        LV too short/coarse to cut sections; RV too far from the LV; RV inside the LV or
        surrounding it; no slab with usable RV insertions.

    References
    ----------
    Ma Y, et al. Cardiac unfold. IPCAI 2012, LNCS 7330, §2.1 (bull's-eye) and §4.1 (mm scale).
    Cerqueira MD, et al. Circulation 105:539–542, 2002 (AHA 17-segment model).

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.lv_rv(n_vertices=1500)
    >>> res = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    >>> bool((res.aha_segment == ph.true_segments_17)[~ph.near_border].all())
    True
    >>> round(res.mm_per_unit, 1)
    75.0
    """
    _check_options(
        lv, rv, segments, radius, n_sections, median_window, min_section_points, max_rv_gap_mm
    )
    apex_cap = aha.check_apex_cap(apex_cap)  # validated even when 16 segments ignore it
    cap_faces, cap_area = 0, 0.0
    be = topology.boundary_edges(lv.F)  # one edge sort (0.14 s at 100k vertices), used twice
    if be.size == 0:  # closed: cut at the valve first
        lv, cap_faces, cap_area = cut_valve_cap(lv, rv)
        be = topology.boundary_edges(lv.F)
    V, F, VR = lv.V, lv.F, rv.V
    w = geometry.vertex_areas(V, F)
    wr = geometry.vertex_areas(VR, rv.F)
    used, used_r = w > 0, wr > 0
    _check_scale(V[used], "LV")
    _check_scale(VR[used_r], "RV")

    # 1. long axis, its sign, apex --------------------------------------------------------------
    ax = _long_axis(V, F, w, used, VR, wr, used_r, be)
    a, s, ant = ax.a, ax.s, ax.ant

    # 2. sections and Bézier control points --------------------------------------------------
    cv = _centre_curve(V, F, w, used, ax, n_sections=n_sections,
                       min_section_points=min_section_points, radius=radius)
    H, zk, lv_ok, lv_rad, ts, rad_of_t = cv.H, cv.zk, cv.lv_ok, cv.lv_rad, cv.ts, cv.rad_of_t
    ctrl, base_center, L, ns = cv.ctrl, cv.base_center, cv.L, ax.septal_offset_mm

    # RV plausibility ----------------------------------------------------------------------------
    lv_med_rad = float(np.median(lv_rad[lv_ok]))
    if ns < 0.25 * lv_med_rad:
        raise LandmarkError(
            f"the RV centroid lies on the LV long axis ({ns:.1f} mm from it, LV radius"
            f" {lv_med_rad:.1f} mm): the RV is inside the LV or surrounds it; pass the RV surface"
            " (not a biventricular or epicardial one) and check that LV and RV are not swapped"
        )

    # 3. RV insertions per slab -----------------------------------------------------------------
    ins = _rv_insertions(VR, wr, used_r, ax, cv, n_sections=n_sections,
                         min_section_points=min_section_points, median_window=median_window,
                         max_rv_gap_mm=max_rv_gap_mm)
    valid, th_ant, th_inf, ins_pts = ins.valid, ins.th_ant, ins.th_inf, ins.ins_pts
    r_k = np.interp(zk / H, ts, rad_of_t)

    # 4. per-vertex polar coordinates, 5. segments -------------------------------------------------
    tr, r_v, phi, xy, flipped, insertion_model = _polar_map(F, ax, cv, ins, r_k, radius=radius)
    seg = aha.segments_from_polar(r_v, np.degrees(phi), segments=segments, apex_cap=apex_cap)
    if flipped.any():
        _warn_folds(flipped, F, r_v)

    out = lv.with_point_data(aha_segment=seg, bullseye=xy, source_id=lv.source_id())
    out = out.replace(cell_data={**out.cell_data, "bullseye_flipped": flipped.astype(np.uint8)})
    return Bullseye(
        mesh=out,
        apex=ctrl[0].copy(),
        base_center=np.asarray(base_center, dtype=np.float64),
        axis=a,
        septal_dir=s,
        anterior_dir=ant,
        bezier_control_points=ctrl,
        section_height_mm=zk,
        section_radius=r_k,
        section_valid=valid,
        anterior_insertion_deg=np.degrees(th_ant),
        inferior_insertion_deg=np.degrees(th_inf),
        insertion_points=ins_pts,
        mm_per_unit=H,
        curve_length_mm=L,
        segments=int(segments),
        radius_mode=radius,
        apex_cap=float(apex_cap),
        n_flipped=int(flipped.sum()),
        insertion_model=insertion_model,
        transform=tr,
        valve_cap_faces=cap_faces,
        valve_cap_area_mm2=cap_area,
    )
