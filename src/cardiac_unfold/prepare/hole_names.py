"""The names of the holes of an opened LA: one rule, used by ``la`` and by the metrics.

:func:`name_holes` is called by :func:`cardiac_unfold.unfold.layout.hole_names` (the names in
``la``'s sidecar, the standard layout, the template) and by
:func:`cardiac_unfold.metrics.regions.find_openings` (regions, lesion rings, gaps), so that a hole
has the same name in the unfold and in its measurements.

The rule, in order:

1. **Stored names** — what the mesh carries: the ``ostium`` code most common among the hole's
   vertices (codes > 0, :data:`~cardiac_unfold.anatomy.OSTIUM_CODES`, written by ``prepare``),
   else the hole's ``autolabels`` ring label (LASC convention). ``body``, ``MV`` and ``DEFECT``
   name no opening. A name carried by several holes stays with the longest (the others are
   defects beside it and stay unnamed, with a note).
2. **Geometry** — when the stored names do not name the four veins (an LA opened by another
   tool), or with ``geometry=True``: the holes of perimeter ≥ :data:`MIN_OPENING_PERIMETER_MM`
   named from their centroids by :func:`cardiac_unfold.prepare.naming.name_openings` (the MV is
   the rim; an appendage kept on the surface is found by
   :func:`cardiac_unfold.prepare.auto.find_appendage`). Smaller holes are defects (no name).
3. When geometry cannot name them (fewer than three openings besides the MV), the stored names,
   however incomplete.

Not the same job as :func:`cardiac_unfold.prepare.auto.find_openings`, which *finds* the openings
of a closed LA (zero-click) before any cut; it names them with the same geometric rules
(:func:`cardiac_unfold.prepare.naming.name_openings`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.anatomy import LASC_NAMES, OSTIUM_CODES
from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh.geometry import loop_centroid

__all__ = ["HoleNames", "MIN_OPENING_PERIMETER_MM", "VEINS", "name_holes", "stored_names"]

VEINS = ("LSPV", "LIPV", "RSPV", "RIPV")
#: Holes shorter than this (mm) are defects, not openings, when holes are named from their
#: geometry (the same bound as the opening's ``fill_holes_below_mm``).
MIN_OPENING_PERIMETER_MM = 15.0
_CODE_NAMES = {v: k for k, v in OSTIUM_CODES.items()}
_NOT_OPENINGS = ("body", "DEFECT", "MV")


@dataclass(frozen=True)
class HoleNames:
    """Names of the holes of an opened LA (:func:`name_holes`).

    Attributes
    ----------
    names : tuple of (str or None)
        One per hole, in the order given; None for a defect or an unknown hole.
    confidences : tuple of float
        In [0, 1]; 1 for a stored name, 0 for no name.
    source : str
        ``"ostium"`` or ``"autolabels"`` (stored names), ``"geometry"``, or ``"none"``.
    notes : tuple of str
    """

    names: tuple
    confidences: tuple
    source: str
    notes: tuple = ()


def stored_names(mesh, holes: Sequence) -> tuple[list, str, list[str]]:
    """Step 1 of the module's rule: ``(names, source, notes)``; ``holes`` have ``vertices``,
    ``perimeter_mm`` and ``label`` (:class:`~cardiac_unfold.unfold.boundary.Hole`,
    :class:`~cardiac_unfold.metrics.regions.Opening`)."""
    ost = mesh.point_data.get("ostium")
    names: list = []
    from_code = False
    for h in holes:
        name = None
        if ost is not None:
            codes = np.asarray(ost)[np.asarray(h.vertices)].astype(np.int64)
            codes = codes[codes > 0]
            if codes.size:
                name = _CODE_NAMES.get(int(np.bincount(codes).argmax()))
                from_code |= name not in (None, *_NOT_OPENINGS)
        if name is None and h.label is not None:
            name = LASC_NAMES.get(int(h.label))
        names.append(name if name not in _NOT_OPENINGS else None)
    notes = []
    seen: set = set()
    for i in sorted(range(len(holes)), key=lambda i: -holes[i].perimeter_mm):
        if names[i] is None:
            continue
        if names[i] in seen:
            notes.append(f"hole {i} ({holes[i].perimeter_mm:.1f} mm) is also labelled {names[i]};"
                         " kept unnamed (a defect)")
            names[i] = None
        seen.add(names[i])
    source = "ostium" if from_code else "autolabels" if seen else "none"
    return names, source, notes


_GEOMETRIC_CACHE: dict = {}


def _geometric(mesh, rim, holes, mirrored_frame: bool):
    """Step 2: ``[(name, confidence)]`` per hole, or None when the holes cannot be named."""
    from cardiac_unfold.prepare.auto import find_appendage
    from cardiac_unfold.prepare.naming import name_openings

    idx = [i for i, h in enumerate(holes) if h.perimeter_mm >= MIN_OPENING_PERIMETER_MM]
    if len(idx) < 3:
        # name_openings needs three openings whatever the appendage: skip the appendage search
        # (geodesic rings, ~35 s on a 200k-vertex surface) whose answer would be thrown away
        return None
    # the names depend on the 3D surface only: one search per surface (a layout unfolds the same
    # mesh several times)
    key = (hashlib.sha1(np.ascontiguousarray(mesh.V).tobytes()).hexdigest(),
           hashlib.sha1(np.ascontiguousarray(mesh.F).tobytes()).hexdigest(),
           hashlib.sha1(np.ascontiguousarray(rim, dtype=np.int64).tobytes()).hexdigest(),
           bool(mirrored_frame))
    if key in _GEOMETRIC_CACHE:
        return _GEOMETRIC_CACHE[key]
    if len(_GEOMETRIC_CACHE) > 8:
        _GEOMETRIC_CACHE.clear()
    C = np.array([holes[i].centroid_mm for i in idx], dtype=np.float64).reshape(-1, 3)
    # an appendage kept on the surface (a lobe, not a hole) tells left from right, and that every
    # hole is a vein
    laa = find_appendage(mesh)
    try:
        named = name_openings(loop_centroid(mesh.V, rim), C, mirrored_frame=mirrored_frame,
                              appendage=None if laa is None else laa.centroid)
    except LandmarkError:
        out = None
    else:
        out = [(None, 0.0)] * len(holes)
        for i, o in zip(idx, named):
            out[i] = (o.name, o.confidence)
    _GEOMETRIC_CACHE[key] = out
    return out


def name_holes(mesh, rim, holes: Sequence, *, geometry: bool = False,
               mirrored_frame: bool = False) -> HoleNames:
    """Name the holes of an opened LA by the module's rule.

    Parameters
    ----------
    mesh : Mesh
        The opened LA (its ``ostium`` and ``autolabels`` arrays are read).
    rim : (k,) int64
        The MV rim loop.
    holes : sequence of Hole or Opening
        The other boundary loops (``vertices``, ``centroid_mm`` in mm, ``perimeter_mm`` in mm,
        ``label``).
    geometry : bool
        Name from the geometry even when the stored names name the four veins.
    mirrored_frame : bool
        The coordinates are a mirrored (left-handed) frame (:mod:`cardiac_unfold.prepare.naming`).

    Returns
    -------
    HoleNames
    """
    stored, source, notes = stored_names(mesh, holes)
    if not geometry and all(v in stored for v in VEINS):
        return HoleNames(tuple(stored), tuple(1.0 if n else 0.0 for n in stored), source,
                         tuple(notes))
    geo = _geometric(mesh, rim, holes, mirrored_frame)
    if geo is None:
        return HoleNames(tuple(stored), tuple(1.0 if n else 0.0 for n in stored), source,
                         tuple(notes))
    return HoleNames(tuple(g[0] for g in geo), tuple(g[1] for g in geo), "geometry",
                     ("holes named from their geometry"
                      f" ({'mirrored' if mirrored_frame else 'right-handed'} frame assumed):"
                      + ",".join(f" {g[0]} {g[1]:.2f}" for g in geo if g[0]),))
