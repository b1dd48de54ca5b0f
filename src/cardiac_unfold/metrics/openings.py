"""The openings of an unfolded LA: the MV rim and the named holes (:func:`find_openings`).

Moved from :mod:`cardiac_unfold.metrics.regions` (which re-exports every name); the rules are
in that module's docstring, section *Openings*.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from cardiac_unfold.anatomy import LASC_NAMES, OSTIUM_CODES
from cardiac_unfold.errors import InputFileError, LandmarkError, TopologyError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.prepare.hole_names import name_holes
from cardiac_unfold.unfold.boundary import ring_label

PV_NAMES = ("LSPV", "LIPV", "RSPV", "RIPV")
OPENING_NAMES = (*PV_NAMES, "LAA")
#: ``autolabels`` value -> opening name (LASC'13 convention, without the body)
LASC_CODES = {k: v for k, v in LASC_NAMES.items() if v in OPENING_NAMES}
#: ``ostium`` code (cardiac-unfold prepare) -> opening name
OSTIUM_NAMES = {v: k for k, v in OSTIUM_CODES.items() if k in OPENING_NAMES}
SIDES = {"LSPV": "left", "LIPV": "left", "RSPV": "right", "RIPV": "right"}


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
