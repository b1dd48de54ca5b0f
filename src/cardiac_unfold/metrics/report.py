"""One case's faithfulness report: every number (JSON), the figures (PNG), an HTML page tying them
together, and the unfold with the distortion arrays added (``unfold_metrics.vtp``).

:func:`metrics_report` measures; :func:`cardiac_unfold.render.report.write_report` writes
(figures, HTML, JSON: it draws, so it lives in ``render``; ``metrics`` never imports ``render``). What is measured (each documented in
its module): local distortion (:mod:`.distortion`), per-region geodesic against map distances and
areas (:mod:`.regions`, :mod:`.geodesic`), lesion rings around the veins, and user landmarks.

Examples
--------
>>> from cardiac_unfold import phantoms
>>> from cardiac_unfold.unfold.la import unfold_la
>>> ph = phantoms.la(edge_mm=2.5)
>>> res = unfold_la(ph.mesh)
>>> rep = metrics_report(res.mesh, ostia={k: o.center for k, o in ph.ostia.items()})
>>> sorted(rep.to_dict()["lesion_rings"]["summary"])[:2]
['left', 'left_over_local_scale']
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import MeshError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics import distortion as dist
from cardiac_unfold.metrics import regions as reg
from cardiac_unfold.metrics import textures as tex
from cardiac_unfold.metrics.antrum import antrum_shares
from cardiac_unfold.metrics.geodesic import (
    DistanceComparison,
    HeatGeodesics,
    Landmarks,
    compare_distances,
)
from cardiac_unfold.metrics.tradeoff import tradeoff_curve


def unfold_uv(mesh: Mesh, uv_array: str = "uv") -> np.ndarray:
    """The ``uv`` map of an unfold, or a :class:`MeshError` that says how to make one."""
    if uv_array not in mesh.point_data:
        have = ", ".join(mesh.point_data) or "none"
        raise MeshError(
            f"the mesh has no point array '{uv_array}' (its point arrays: {have}), so it is not an"
            " LA unfold: run 'cardiac-unfold la MESH -o UNFOLD.vtp' first and measure UNFOLD.vtp"
        )
    uv = np.asarray(mesh.point_data[uv_array], dtype=np.float64)
    if uv.shape != (mesh.n_vertices, 2):
        raise MeshError(
            f"point array '{uv_array}' has shape {uv.shape}; expected ({mesh.n_vertices}, 2) (mm)"
        )
    return uv


@dataclass(frozen=True, eq=False)
class MetricsReport:
    """Everything measured on one unfold.

    Attributes
    ----------
    mesh : Mesh
        The unfold with the distortion arrays, the point array ``region`` (index into
        :data:`~cardiac_unfold.metrics.regions.REGIONS`, −1 when regions are unknown) and cell
        arrays ``texture_stripes``, ``texture_checkerboard``, ``texture_spots``.
    uv : (n, 2) float64, mm
    distortion : Distortion
    openings : AtrialOpenings
    frame : AtrialFrame or None
    regions : tuple of RegionStats or None
    rings : tuple of LesionRing or None
    tradeoff : TradeOff or None
        The angle/area curve over λ (``tradeoff=True``; :mod:`cardiac_unfold.metrics.tradeoff`).
    antra : tuple of AntrumShare or None
        Share ratio of the wall within 5, 10, 15 mm of each named ostium
        (:mod:`cardiac_unfold.metrics.antrum`).
    landmarks : mapping of group name to DistanceComparison
        From ``--landmarks``.
    landmark_snap_mm : (k,) float64, mm
        Distance of each given landmark point to the vertex it was snapped to.
    notes : tuple of str
        What was skipped and why.
    options, timings : dict
    """

    mesh: Mesh = field(repr=False)
    uv: np.ndarray = field(repr=False)
    distortion: dist.Distortion = field(repr=False)
    openings: reg.AtrialOpenings
    frame: reg.AtrialFrame | None
    regions: tuple | None = field(repr=False)
    rings: tuple | None = field(repr=False)
    landmarks: Mapping[str, DistanceComparison] = field(repr=False)
    landmark_snap_mm: np.ndarray = field(repr=False)
    notes: tuple[str, ...]
    options: dict
    timings: dict
    textures: Mapping[str, np.ndarray] = field(repr=False, default_factory=dict)
    antra: tuple | None = field(repr=False, default=None)
    tradeoff: object | None = field(repr=False, default=None)

    def to_dict(self, *, arrays: bool = True) -> dict:
        """Every number, JSON-ready (lengths mm, areas mm², times s)."""
        out: dict = {
            "units": {
                "length": "mm",
                "area": "mm^2",
                "time": "s",
                "ratios": "2D / 3D (1 = faithful)",
            },
            "options": self.options,
            "n_vertices": self.mesh.n_vertices,
            "n_faces": self.mesh.n_faces,
            "distortion": self.distortion.summary(),
            "openings": self.openings.to_dict(),
            "frame": self.frame.to_dict() if self.frame else None,
            "notes": list(self.notes),
            "timings_s": self.timings,
        }
        if self.regions is not None:
            out["regions"] = {
                "definition": "see cardiac_unfold.metrics.regions (docs/validation.md)",
                "stats": [r.to_dict(arrays=arrays) for r in self.regions],
                "paper": "Karim et al. 2014 §3.3: distances well preserved in the roof, posterior"
                " and anterior regions (R > 0.9); left and right more stretched",
            }
        if self.rings is not None:
            out["lesion_rings"] = {
                "ring_mm": self.options.get("ring_mm"),
                "summary": reg.lesion_summary(self.rings),
                "rings": [r.to_dict(arrays=arrays) for r in self.rings],
            }
        if self.tradeoff is not None:
            out["tradeoff"] = self.tradeoff.to_dict()
        if self.antra is not None:
            out["antrum_share"] = {
                "definition": "wall within R mm (geodesic) of each ostium: map share / 3D share",
                "veins": {a.name: a.to_dict() for a in self.antra},
            }
        if self.landmarks:
            out["landmarks"] = {
                "snap_distance_mm": summary_stats(self.landmark_snap_mm),
                "groups": {g: c.to_dict(arrays=arrays) for g, c in self.landmarks.items()},
            }
        return out


def summary_stats(x) -> dict:
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "mean": float(x.mean()), "max": float(x.max())}


def metrics_report(
    mesh: Mesh,
    *,
    uv_array: str = "uv",
    landmarks: Landmarks | None = None,
    ostia: Mapping[str, np.ndarray] | None = None,
    left_dir=None,
    superior_dir=None,
    ring_mm: float = 5.0,
    ring_points: int = 24,
    region_landmarks: int = 8,
    method: str = "heat",
    texture_period_mm: float | None = None,
    tradeoff: bool = False,
) -> MetricsReport:
    """Measure how faithful an LA unfold is.

    Parameters
    ----------
    mesh : Mesh
        An output of ``cardiac-unfold la`` (point array ``uv``, mm).
    landmarks : Landmarks, optional
        Extra landmarks (:func:`~cardiac_unfold.metrics.geodesic.read_landmarks_csv`), compared
        pairwise per group.
    ostia : mapping of name to (3,) mm, optional
        Names and centroids of the ostia (sidecar); otherwise ``autolabels`` or positions name them.
    left_dir, superior_dir : (3,) float, optional
        Patient directions for naming four unlabelled holes by position.
    ring_mm : float, mm
        Lesion-ring distance from each ostium.
    ring_points, region_landmarks : int
        Lesion points per vein; landmarks per region.
    method : {"heat", "exact"}
        Geodesics between landmarks (rings always use the heat method).
    texture_period_mm : float, mm, optional
        Period of the textures (default: ~10 periods across the surface).
    tradeoff : bool
        Also unfold the surface again at λ = 1, 0.75, 0.5, 0.25, 0 and measure the angle/area
        trade-off (:func:`cardiac_unfold.metrics.tradeoff.tradeoff_curve`).

    Returns
    -------
    MetricsReport

    Raises
    ------
    MeshError
        No ``uv`` array (the message says to run ``cardiac-unfold la`` first).
    LandmarkError
        Inconsistent ostia or landmarks.
    """
    t0 = time.perf_counter()
    uv = unfold_uv(mesh, uv_array)
    V, F = mesh.V, mesh.F
    timings: dict[str, float] = {}
    notes: list[str] = []
    d = dist.distortion(V, F, uv)
    timings["distortion"] = time.perf_counter() - t0
    t = time.perf_counter()
    openings = reg.find_openings(
        mesh, uv, named=ostia, left_dir=left_dir, superior_dir=superior_dir
    )
    notes.extend(openings.notes)
    frame = regions = rings = None
    labels = np.full(mesh.n_vertices, -1, dtype=np.int64)
    hg = None
    if openings.missing_veins():
        notes.append(
            f"regions and lesion rings skipped: {', '.join(openings.missing_veins())} not named"
            f" (naming: {openings.naming}); pass --ostia JSON with the veins' centroids, or"
            " --left-dir/--superior-dir to name four unlabelled holes by position"
        )
    else:
        frame = reg.atrial_frame(V, F, openings)
        if frame.handedness == "left":
            notes.append(
                "the vein names and the MV give a left-handed frame (superior = posterior × left):"
                " the mesh's coordinates are mirrored (e.g. image-index axes) or two names are"
                " swapped; regions follow the names"
            )
        labels = reg.region_labels(V, frame)
        hg = HeatGeodesics(V, F)
        regions = reg.region_statistics(
            V, F, uv, labels, per_region=region_landmarks, method=method, geodesics=hg
        )
        timings["regions"] = time.perf_counter() - t
        t = time.perf_counter()
        rings = reg.lesion_rings(
            V, F, uv, openings, ring_mm=ring_mm, n_points=ring_points, geodesics=hg
        )
        timings["lesion_rings"] = time.perf_counter() - t
    named = [o for o in openings.holes if o.name]
    antra = None
    if named:
        t = time.perf_counter()
        hg = hg or HeatGeodesics(V, F)
        antra = antrum_shares(
            V, F, uv, [o.vertices for o in named], [o.name for o in named], geodesics=hg
        )
        timings["antrum_share"] = time.perf_counter() - t
    curve = None
    if tradeoff:
        t = time.perf_counter()
        curve = tradeoff_curve(mesh.replace(point_data={}))
        timings["tradeoff"] = time.perf_counter() - t
    t = time.perf_counter()
    groups: dict[str, DistanceComparison] = {}
    snap = np.zeros(0)
    if landmarks is not None:
        verts, snap = landmarks.resolve(V)
        for g in dict.fromkeys(landmarks.groups.tolist()):
            sel = verts[landmarks.groups == g]
            if np.unique(sel).size < 2:
                notes.append(f"landmark group '{g}' has fewer than 2 distinct vertices; skipped")
                continue
            groups[str(g)] = compare_distances(
                V, F, uv, sel, method=method, geodesics=hg or HeatGeodesics(V, F)
            )
        timings["landmarks"] = time.perf_counter() - t
    period = texture_period_mm or tex.auto_period_mm(V, F, n_periods=10.0)
    textures = {
        "stripes": tex.face_texture(
            V,
            F,
            "stripes",
            period_mm=period,
            direction=frame.superior if frame else (0.0, 0.0, 1.0),
        ),
        "checkerboard": tex.face_texture(V, F, "checkerboard", period_mm=period),
        "spots": tex.face_texture(V, F, "spots", spacing_mm=period, radius_mm=period / 4.0),
    }
    out_mesh = dist.add_distortion_arrays(mesh, d).with_point_data(region=labels)
    out_mesh = out_mesh.with_cell_data(**{f"texture_{k}": v for k, v in textures.items()})
    timings["total"] = time.perf_counter() - t0
    options = {
        "uv_array": uv_array,
        "ring_mm": float(ring_mm),
        "ring_points": int(ring_points),
        "region_landmarks": int(region_landmarks),
        "geodesic_method": method,
        "texture_period_mm": float(period),
        "left_dir": None if left_dir is None else list(map(float, left_dir)),
        "superior_dir": None if superior_dir is None else list(map(float, superior_dir)),
    }
    return MetricsReport(
        mesh=out_mesh,
        uv=uv,
        distortion=d,
        openings=openings,
        frame=frame,
        regions=regions,
        rings=rings,
        antra=antra,
        tradeoff=curve,
        landmarks=groups,
        landmark_snap_mm=snap,
        notes=tuple(notes),
        options=options,
        timings=timings,
        textures=textures,
    )


__all__ = ["MetricsReport", "metrics_report", "summary_stats", "unfold_uv"]
