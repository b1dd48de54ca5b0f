"""The standard layout: every LA unfold comes out the same way.

Karim et al. (2014, §5.1) cut by hand and name the operator's choice of cut and orientation as a
limitation: the PV ostia should lie centrally and symmetrically on the unfold. With the ostia
named (from :mod:`cardiac_unfold.prepare` or from ``autolabels``), the layout is chosen
automatically:

**Convention** (documented choice; the classic electrophysiology posterior–anterior view):
the map is seen from outside the atrium (``view="epi"``) looking at the posterior wall, so

* the left veins (LSPV, LIPV) are on the left (−u), the right veins (RSPV, RIPV) on the right (+u);
* the superior veins are up (+v), the inferior veins down (−v); the roof lies between the
  superior veins, the posterior wall in the middle, the LAA and the anterior wall towards the
  MV rim (the map's boundary), left.

With ``view="endo"`` (seen from inside) left and right swap, as they do for the eye.

**How**: the unfold's orientation is fixed by the face orientation; what can still move is the
rotation, set by which rim vertex is the start. One unfold with the default start gives the 2D
positions of the four vein ostia; the rotation ``φ`` that best turns their right→left vector
onto −u and their inferior→superior vector onto +v (length-weighted circular mean) is applied by
moving the start along the rim by the arc fraction ``−φ / 2π``: on the disc this rotates the map
exactly (the boundary data rotate, the solution is linear in them); on the square it is nearly a
rotation, so the step is repeated until the residual is below ``tol_deg`` (at most
``max_iter`` unfolds).

**Balance** (§5.1) is reported, not forced (the boundary is fixed): the offset of the four
ostia's centre from the domain centre and the left/right and superior/inferior distances of the
vein pairs from the midlines, in mm.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh
from cardiac_unfold.mesh.topology import loop_length
from cardiac_unfold.prepare.hole_names import (  # noqa: F401  (MIN_OPENING_PERIMETER_MM re-exported)
    MIN_OPENING_PERIMETER_MM,
    VEINS,
    name_holes,
)


def _names_and_confidence(unfold, geometry: bool, mirrored_frame: bool):
    r = name_holes(unfold.mesh, unfold.rim, unfold.holes, geometry=geometry,
                   mirrored_frame=mirrored_frame)
    return list(r.names), list(r.confidences)


def geometric_names(unfold, *, mirrored_frame: bool = False):
    """Name the holes of an unfold from their geometry (:mod:`cardiac_unfold.prepare.hole_names`).

    Returns
    -------
    list of (str or None, float)
        Name and confidence per hole (``(None, 0.0)`` for small defects), or None when the holes
        cannot be named (fewer than three openings besides the MV).
    """
    r = name_holes(unfold.mesh, unfold.rim, unfold.holes, geometry=True,
                   mirrored_frame=mirrored_frame)
    return list(zip(r.names, r.confidences)) if r.source == "geometry" else None


def hole_names(unfold, *, geometry: bool = False, mirrored_frame: bool = False) -> list[str | None]:
    """Name of each hole of an :class:`~cardiac_unfold.unfold.la.LAUnfold` (``None`` if unknown).

    The one rule of :func:`cardiac_unfold.prepare.hole_names.name_holes` (also used by the
    metrics): from the ``ostium`` point array of an opened LA (the code most common on the hole's
    vertices), else from the hole's ``autolabels`` ring label (LASC convention); when these do not
    name the four veins (an LA opened by another tool), or with ``geometry=True``, from the
    holes' geometry."""
    return _names_and_confidence(unfold, geometry, mirrored_frame)[0]


def hole_confidences(unfold, *, geometry: bool = False, mirrored_frame: bool = False) -> list[float]:
    """Confidence in [0, 1] of each name of :func:`hole_names` (1 for stored names)."""
    return _names_and_confidence(unfold, geometry, mirrored_frame)[1]


@dataclass(frozen=True)
class Layout:
    """What the standard layout chose and how balanced the result is (lengths in mm).

    Attributes
    ----------
    start_vertex : int
        Output vertex at the start of the 2D boundary.
    start_xyz_mm : (3,) float
    rotation_residual_deg : float
        Angle still between the measured vein axes and the convention after the last unfold.
    n_unfolds : int
    vein_uv_mm : dict name → (u, v), the 2D centroid of each named ostium.
    centre_offset_mm : (2,) float
        Centre of the four vein ostia minus the domain centre.
    balance : dict
        ``left_mm``/``right_mm``: distance of the left/right vein pair's centre from the vertical
        midline; ``superior_mm``/``inferior_mm``: of the superior/inferior pair from the horizontal
        midline; ``lr_ratio``, ``si_ratio`` (1 = symmetric).
    frame_mirrored : bool
        The named veins are arranged as in a mirrored (left-handed) frame; the map was mirrored
        to follow the names (a warning says so).
    quadrants_ok : bool
        LSPV upper-left, LIPV lower-left, RSPV upper-right, RIPV lower-right of the centre of the
        four ostia (left/right swapped for ``view="endo"``).
    """

    start_vertex: int
    start_xyz_mm: tuple[float, float, float]
    rotation_residual_deg: float
    n_unfolds: int
    vein_uv_mm: dict
    centre_offset_mm: tuple[float, float]
    balance: dict
    quadrants_ok: bool
    frame_mirrored: bool = False

    def to_dict(self) -> dict:
        return {
            "convention": "posterior view from outside: left veins -u, right veins +u, superior +v"
            " (left/right swapped for view=endo)",
            "start_vertex": self.start_vertex,
            "start_xyz_mm": list(self.start_xyz_mm),
            "rotation_residual_deg": self.rotation_residual_deg,
            "n_unfolds": self.n_unfolds,
            "vein_uv_mm": {k: list(v) for k, v in self.vein_uv_mm.items()},
            "centre_offset_mm": list(self.centre_offset_mm),
            "balance": self.balance,
            "quadrants_ok": self.quadrants_ok,
            "frame_mirrored": self.frame_mirrored,
        }


def _domain_centre(unfold) -> np.ndarray:
    return np.array([0.5, 0.5]) * unfold.scale if unfold.boundary == "square" else np.zeros(2)


_TRUNKS = {"LCPV": ("LSPV", "LIPV"), "RCPV": ("RSPV", "RIPV")}


def _vein_uv(unfold, mirrored_frame: bool = False) -> dict:
    """2D centroid of each named vein ostium; a common trunk (LCPV/RCPV) stands for both veins of
    its side."""
    out = {}
    for h, name in zip(unfold.holes, hole_names(unfold, mirrored_frame=mirrored_frame)):
        if name in VEINS and name not in out:
            out[name] = unfold.uv[h.vertices].mean(axis=0)
        elif name in _TRUNKS:
            for v in _TRUNKS[name]:
                out.setdefault(v, unfold.uv[h.vertices].mean(axis=0))
    return out


def _trunk_sides(vuv: dict) -> set:
    """Sides ('L', 'R') whose two veins are one trunk (the same 2D position)."""
    return {side for side in ("L", "R")
            if f"{side}SPV" in vuv and np.array_equal(vuv[f"{side}SPV"], vuv[f"{side}IPV"])}


def _chirality(vuv: dict) -> float:
    """Sign of cross(right→left, inferior→superior) in the map."""
    a = (vuv["LSPV"] + vuv["LIPV"]) / 2 - (vuv["RSPV"] + vuv["RIPV"]) / 2
    b = (vuv["LSPV"] + vuv["RSPV"]) / 2 - (vuv["LIPV"] + vuv["RIPV"]) / 2
    return float(np.sign(a[0] * b[1] - a[1] * b[0]))


def _rotation_needed(vuv: dict, view: str) -> float:
    """Angle (rad, CCW) that best turns right→left onto −u (+u for endo) and inferior→superior
    onto +v."""
    left = (vuv["LSPV"] + vuv["LIPV"]) / 2
    right = (vuv["RSPV"] + vuv["RIPV"]) / 2
    sup = (vuv["LSPV"] + vuv["RSPV"]) / 2
    inf = (vuv["LIPV"] + vuv["RIPV"]) / 2
    a = left - right
    b = sup - inf
    target_a = np.pi if view == "epi" else 0.0
    phi_a = target_a - np.arctan2(a[1], a[0])
    phi_b = np.pi / 2 - np.arctan2(b[1], b[0])
    z = np.linalg.norm(a) * np.exp(1j * phi_a) + np.linalg.norm(b) * np.exp(1j * phi_b)
    return float(np.angle(z))


def _rim_vertex_at_fraction(V: np.ndarray, rim: np.ndarray, fraction: float) -> int:
    P = V[rim]
    seg = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    s = np.r_[0.0, np.cumsum(seg)[:-1]] / seg.sum()
    f = fraction % 1.0
    d = np.abs(s - f)
    d = np.minimum(d, 1.0 - d)
    return int(rim[int(np.argmin(d))])


def unfold_la_standard(mesh: Mesh, *, tol_deg: float = 3.0, max_iter: int = 4,
                       mirrored_frame: bool = False, **unfold_kw):
    """Unfold an opened LA in the standard layout (see the module docstring).

    Parameters
    ----------
    mesh : Mesh
        Opened LA whose holes can be named: an ``ostium`` point array (from
        :func:`cardiac_unfold.prepare.cut.open_la`) or ``autolabels`` around the holes.
    tol_deg : float, degrees
        Stop when the remaining rotation is below this.
    max_iter : int
        At most this many unfolds.
    mirrored_frame : bool
        Holes named from their geometry: the coordinates are a left-handed frame.
    **unfold_kw
        Passed to :func:`cardiac_unfold.unfold.la.unfold_la` (``boundary``, ``lam``, ``method``,
        ``view``, ...); ``start_xyz`` is chosen here and must not be given.

    Returns
    -------
    (LAUnfold, Layout)

    Raises
    ------
    LandmarkError
        The four veins cannot be named on the mesh.
    """
    from cardiac_unfold.unfold.la import unfold_la

    if "start_xyz" in unfold_kw and unfold_kw["start_xyz"] is not None:
        raise LandmarkError("--layout standard chooses the start itself; do not also give --start")
    unfold_kw.pop("start_xyz", None)
    view = unfold_kw.pop("view", "epi")
    res = unfold_la(mesh, view=view, **unfold_kw)
    vuv = _vein_uv(res, mirrored_frame)
    missing = [v for v in VEINS if v not in vuv]
    if missing:
        raise LandmarkError(
            f"--layout standard needs the four pulmonary veins named on the mesh; {', '.join(missing)}"
            " not found among its holes: open the LA with --pv NAME:X,Y,Z / --labels (or run"
            " 'cardiac-unfold prepare'), or use --start instead"
        )
    # Chirality: seen from outside in a right-handed patient frame, right→left and
    # inferior→superior turn clockwise (cross < 0); from inside, anticlockwise. If the named veins
    # say otherwise, the coordinates are a mirrored (left-handed) frame, as image voxel
    # coordinates often are: the layout follows the anatomy (the names) and mirrors the map.
    solve_view = view
    mirrored = _chirality(vuv) != (-1.0 if view == "epi" else 1.0)
    if mirrored:
        solve_view = "endo" if view == "epi" else "epi"
        warnings.warn(
            "the vein names are arranged as in a mirrored (left-handed) coordinate frame, e.g."
            " image voxel coordinates; the standard layout follows the names, so the map is"
            f" mirrored relative to the geometric {view} view",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
        res = unfold_la(mesh, view=solve_view, **unfold_kw)
        vuv = _vein_uv(res, mirrored_frame)
    n = 1 + int(mirrored)
    phi = _rotation_needed(vuv, view)
    while abs(np.degrees(phi)) > tol_deg and n < max_iter + int(mirrored):
        # a mirrored map (the endo view, or faces pointing inward) turns the other way when the
        # start moves along the rim
        flipped = (res.orientation == "inward") != (solve_view == "endo")
        turn = phi if flipped else -phi
        start = _rim_vertex_at_fraction(res.V, res.rim, turn / (2 * np.pi))
        res = unfold_la(mesh, start_xyz=res.V[start], view=solve_view, **unfold_kw)
        n += 1
        vuv = _vein_uv(res, mirrored_frame)
        phi = _rotation_needed(vuv, view)
    c = _domain_centre(res)
    rel = {k: v - c for k, v in vuv.items()}
    sign = -1.0 if view == "epi" else 1.0  # where the left veins should be along u
    left_u = (rel["LSPV"][0] + rel["LIPV"][0]) / 2
    right_u = (rel["RSPV"][0] + rel["RIPV"][0]) / 2
    sup_v = (rel["LSPV"][1] + rel["RSPV"][1]) / 2
    inf_v = (rel["LIPV"][1] + rel["RIPV"][1]) / 2
    # quadrants about the centre of the four ostia: the arrangement (rotation and chirality);
    # how central that centre is on the domain is reported as centre_offset_mm
    centre = np.mean([rel[v] for v in VEINS], axis=0)
    rel = {k: v - centre for k, v in rel.items()}
    trunk = _trunk_sides(vuv)  # a trunk side has no superior/inferior to check
    quadrants = (
        sign * rel["LSPV"][0] > 0
        and sign * rel["LIPV"][0] > 0
        and ("L" in trunk or (rel["LSPV"][1] > 0 and rel["LIPV"][1] < 0))
        and sign * rel["RSPV"][0] < 0
        and sign * rel["RIPV"][0] < 0
        and ("R" in trunk or (rel["RSPV"][1] > 0 and rel["RIPV"][1] < 0))
    )
    lm, rm, sm, im = abs(left_u), abs(right_u), abs(sup_v), abs(inf_v)
    balance = {
        "left_mm": float(lm),
        "right_mm": float(rm),
        "superior_mm": float(sm),
        "inferior_mm": float(im),
        "lr_ratio": float(lm / rm) if rm > 0 else None,
        "si_ratio": float(sm / im) if im > 0 else None,
        "rim_perimeter_mm": loop_length(res.V, res.rim),
    }
    layout = Layout(
        start_vertex=res.start_vertex,
        start_xyz_mm=tuple(float(x) for x in res.V[res.start_vertex]),
        rotation_residual_deg=float(np.degrees(phi)),
        n_unfolds=n,
        vein_uv_mm={k: (float(v[0]), float(v[1])) for k, v in vuv.items()},
        centre_offset_mm=(float(centre[0]), float(centre[1])),
        balance=balance,
        quadrants_ok=bool(quadrants),
        frame_mirrored=bool(mirrored),
    )
    return res, layout
