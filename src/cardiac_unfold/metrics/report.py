"""One case's faithfulness report: every number (JSON), the figures (PNG), an HTML page tying them
together, and the unfold with the distortion arrays added (``unfold_metrics.vtp``).

:func:`metrics_report` measures; :func:`write_report` writes. What is measured (each documented in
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

import html
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError, MeshError
from cardiac_unfold.mesh import write_atomic, write_mesh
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


# ---------------------------------------------------------------------------------------------
# writing
def _loops(rep: MetricsReport):
    loops = [rep.openings.rim] + [h.vertices for h in rep.openings.holes]
    names = [""] + [h.name or "" for h in rep.openings.holes]  # the MV rim is the outer border
    return loops, names


def write_figures(rep: MetricsReport, outdir: Path, *, title: str = "") -> dict[str, Path]:
    """Every PNG of the report into ``outdir``; returns name → path."""
    from cardiac_unfold.render import metrics_plots as mp

    outdir = Path(outdir)
    loops, names = _loops(rep)
    uv, F = rep.uv, rep.mesh.F
    figs: dict[str, Path] = {}
    ring_uv = np.concatenate([r.uv for r in rep.rings]) if rep.rings else None
    figs["distortion_map"] = mp.distortion_map_png(
        uv,
        F,
        rep.distortion.edge_ratio,
        outdir / "distortion_map.png",
        loops=loops,
        loop_names=names,
        points=ring_uv,
        points_label=f"lesion points ({rep.options['ring_mm']:g} mm)"
        if ring_uv is not None
        else "",
        title=f"{title}: distortion map (Karim 2014)\n2D/3D ratio of the mean distance to"
        " adjacent vertices; outer border = MV rim",
        label="2D/3D ratio (log scale): blue shrunk, red stretched",
    )
    figs["area_map"] = mp.distortion_map_png(
        uv,
        F,
        rep.distortion.area_ratio_normalised,
        outdir / "area_map.png",
        loops=loops,
        loop_names=names,
        title=f"{title}: area ratio A2D/A3D per triangle\n(total 2D area = total 3D area;"
        " outer border = MV rim)",
        label="A2D/A3D (log scale): blue shrunk, red enlarged",
    )
    if rep.regions is not None:
        fl = reg.face_regions(F, rep.mesh.point_data["region"])
        view, up, vname, mirror = _view(rep)
        figs["regions"] = mp.regions_png(
            uv,
            F,
            fl,
            outdir / "regions.png",
            names=list(reg.REGIONS),
            loops=loops,
            loop_names=names,
            landmarks={r.name: r.landmarks for r in rep.regions},
            title=f"{title}: regions defined from the veins and the MV (outer border of the"
            " map = MV rim)" + (_MIRROR_NOTE if mirror else ""),
            mesh3d=Mesh(rep.mesh.V, F),
            labels3d=_labels3d(rep),
            view_direction=view,
            view_up=up,
            view_name=vname,
            mirror=mirror,
        )
        panels = [
            (r.name, r.distances.d3_mm, r.distances.d2_mm, r.distances.fit)
            for r in rep.regions
            if r.distances is not None
        ]
        figs["scatter_distances"] = mp.scatter_grid_png(
            panels,
            outdir / "scatter_distances.png",
            xlabel="geodesic distance in 3D (mm)",
            ylabel="distance on the map (mm)",
            title=f"{title}: landmark pairs per region, 2D vs 3D distance (cf. Fig. 10)",
        )
        panels = [
            (r.name, r.areas.a3_mm2, r.areas.a2_mm2, r.areas.fit)
            for r in rep.regions
            if r.areas is not None
        ]
        figs["scatter_areas"] = mp.scatter_grid_png(
            panels,
            outdir / "scatter_areas.png",
            xlabel="surface area in 3D (mm²)",
            ylabel="area on the map (mm²)",
            title=f"{title}: landmark triangles per region, 2D vs 3D area (cf. Fig. 10)",
        )
    if rep.rings:
        figs["lesion_rings"] = mp.lesion_ratio_png(
            rep.rings,
            outdir / "lesion_rings.png",
            paper=reg.PAPER_LESION_RATIOS,
            title=f"{title}: lesion points {rep.options['ring_mm']:g} mm from each ostium"
            " (cf. Fig. 13)",
        )
    for g, c in rep.landmarks.items():
        figs[f"landmarks_{g}"] = mp.scatter_grid_png(
            [(g, c.d3_mm, c.d2_mm, c.fit)],
            outdir / f"landmarks_{_slug(g)}.png",
            ncols=1,
            xlabel="geodesic distance in 3D (mm)",
            ylabel="distance on the map (mm)",
            title=f"{title}: landmarks '{g}'",
        )
    figs["textures"] = _texture_figure(rep, outdir / "textures.png", title=title)
    return figs


def _texture_figure(rep: MetricsReport, path: Path, *, title: str) -> Path:
    from cardiac_unfold.render import metrics_plots as mp

    V, F = rep.mesh.V, rep.mesh.F
    levels = int(np.clip(np.ceil(np.log(max(60000 / F.shape[0], 1.0)) / np.log(4.0)), 0, 2))
    V2, F2, uv2 = tex.subdivide(V, F, rep.uv, levels=levels)
    p = rep.options["texture_period_mm"]
    fine = {
        "stripes": tex.face_texture(
            V2,
            F2,
            "stripes",
            period_mm=p,
            direction=(rep.frame.superior if rep.frame else (0.0, 0.0, 1.0)),
        ),
        "checkerboard": tex.face_texture(V2, F2, "checkerboard", period_mm=p),
        "spots": tex.face_texture(V2, F2, "spots", spacing_mm=p, radius_mm=p / 4.0),
    }
    # subdivision keeps the original vertices first, so the loops keep their vertex numbers
    loops, names = _loops(rep)
    view, up, vname, mirror = _view(rep)
    return mp.texture_pairs_png(
        Mesh(V2, F2),
        uv2,
        fine,
        path,
        loops=loops,
        loop_names=names,
        labels3d=_labels3d(rep),
        view_direction=view,
        view_up=up,
        view_name=vname,
        mirror=mirror,
        title=f"{title}: textures defined in 3D (period {p:g} mm)"
        + (_MIRROR_NOTE if mirror else ""),
    )


_MIRROR_NOTE = (
    "\n* 3D views mirrored left-right: the mesh's coordinates form a left-handed frame,"
    " so the mirror image is the anatomical one"
)


def _view(rep: MetricsReport):
    """Camera for 3D views: posterior view (looking anteriorly, superior up) when the frame is
    known; mirrored when the vein names say the mesh's frame is left-handed."""
    if rep.frame is None:
        return (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), "view along +y", False
    if rep.frame.handedness == "left":
        return -rep.frame.posterior, rep.frame.superior, "posterior view, mirrored*", True
    return -rep.frame.posterior, rep.frame.superior, "posterior view", False


def _labels3d(rep: MetricsReport) -> dict:
    return {h.name: np.asarray(h.centroid_mm) for h in rep.openings.holes if h.name}


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in s)[:40] or "group"


def _fmt(x, nd=3) -> str:
    try:
        return f"{float(x):.{nd}f}"
    except (TypeError, ValueError):
        return "–"


def html_page(rep: MetricsReport, figs: Mapping[str, Path], *, title: str, files: Mapping) -> str:
    """The HTML page of a report (figures by relative path)."""
    d = rep.distortion.summary()
    e = html.escape
    rows = []
    for key, lab in (
        ("edge_ratio", "2D/3D mean adjacent distance (paper's map)"),
        ("area_ratio_normalised", "A2D/A3D, normalised"),
        ("conformal", "σ1/σ2 (angle distortion)"),
    ):
        s = d[key]
        rows.append(
            f"<tr><td>{e(lab)}</td><td>{_fmt(s['mean'])}</td><td>{_fmt(s['median'])}</td>"
            f"<td>{_fmt(s['p5'])} – {_fmt(s['p95'])}</td><td>{_fmt(s['max'])}</td>"
            f"<td>{_fmt(s['mean_abs_log2'])}</td></tr>"
        )
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{e(title)}</title><style>body{{font-family:sans-serif;max-width:1100px;"
        "margin:2em auto;color:#222}} table{{border-collapse:collapse;margin:0.5em 0 1.5em}}"
        " td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}"
        " td:first-child,th:first-child{{text-align:left}} img{{max-width:100%;"
        "border:1px solid #eee;margin:0.5em 0}} .note{{color:#8a4b00}}</style></head><body>",
        f"<h1>{e(title)}</h1>",
        f"<p>{rep.mesh.n_vertices} vertices, {rep.mesh.n_faces} triangles;"
        f" {d['n_flipped']} flipped triangles; area scale Σ|A2D|/ΣA3D = {_fmt(d['area_scale'])}."
        f" Holes named by <b>{e(rep.openings.naming)}</b>: "
        + e(", ".join(h.name or "unnamed" for h in rep.openings.holes))
        + ".</p>",
    ]
    for n in rep.notes:
        parts.append(f"<p class='note'>Note: {e(n)}</p>")
    parts += [
        "<h2>Local distortion</h2><table><tr><th>measure</th><th>mean</th><th>median</th>"
        "<th>p5 – p95</th><th>max</th><th>mean |log2|</th></tr>",
        *rows,
        "</table>",
        "<p>Weights: 3D area. Ratios are 2D/3D: 1 is faithful; mean |log2| 1 means a factor of"
        " two on average.</p>",
    ]
    for k in ("distortion_map", "area_map"):
        if k in figs:
            parts.append(f"<img src='{figs[k].name}' alt='{k}'>")
    if rep.regions is not None:
        parts.append(
            "<h2>Regions (Karim 2014, Fig. 10)</h2><table><tr><th>region</th>"
            "<th>3D area (mm²)</th><th>2D/3D area</th><th>R distances</th>"
            "<th>slope</th><th>R areas</th><th>paper</th></tr>"
        )
        for r in rep.regions:
            paper = (
                "R &gt; 0.9"
                if r.name in ("roof", "anterior", "posterior")
                else ("more stretched" if r.name in ("left", "right") else "not analysed")
            )
            rd = r.distances.fit if r.distances else None
            ra = r.areas.fit if r.areas else None
            parts.append(
                f"<tr><td>{r.name}</td><td>{r.area3_mm2:.0f}</td>"
                f"<td>{_fmt(r.area2_mm2 / r.area3_mm2 if r.area3_mm2 else np.nan)}</td>"
                f"<td>{_fmt(rd.r if rd else np.nan)}</td><td>{_fmt(rd.slope if rd else np.nan)}"
                f"</td><td>{_fmt(ra.r if ra else np.nan)}</td><td>{paper}</td></tr>"
            )
        parts.append("</table>")
        for k in ("regions", "scatter_distances", "scatter_areas"):
            if k in figs:
                parts.append(f"<img src='{figs[k].name}' alt='{k}'>")
    if rep.rings:
        s = reg.lesion_summary(rep.rings)
        parts.append(
            f"<h2>Lesion rings ({rep.options['ring_mm']:g} mm from each ostium;"
            " Fig. 13)</h2><table><tr><th>side</th><th>2D/3D mean ± SD</th>"
            "<th>÷ local scale, mean ± SD</th><th>paper</th></tr>"
        )
        for side in ("left", "right"):
            if side in s:
                a, b = s[side], s[side + "_over_local_scale"]
                p = reg.PAPER_LESION_RATIOS[side]
                parts.append(
                    f"<tr><td>{side} ({', '.join(a['veins'])})</td>"
                    f"<td>{_fmt(a['mean'])} ± {_fmt(a['sd'])}</td>"
                    f"<td>{_fmt(b['mean'])} ± {_fmt(b['sd'])}</td>"
                    f"<td>{p['mean']:.3f} ± {p['sd']:.3f}</td></tr>"
                )
        parts.append("</table>")
        if "lesion_rings" in figs:
            parts.append(f"<img src='{figs['lesion_rings'].name}' alt='lesion rings'>")
    if rep.tradeoff is not None:
        c = rep.tradeoff
        parts.append(
            "<h2>Angle/area trade-off over λ (default method, unfolded again)</h2><table>"
            "<tr><th>λ</th><th>mean |log2 A2D/A3D|</th><th>mean σ1/σ2</th><th>flipped</th></tr>"
            + "".join(
                f"<tr><td>{lam:g}</td><td>{_fmt(a)}</td><td>{_fmt(g)}</td><td>{int(f)}</td></tr>"
                for lam, a, g, f in zip(c.lam, c.area_error, c.angle_error, c.n_flipped)
            )
            + f"</table><p>monotone: {'yes' if c.monotone else 'no'}</p>"
        )
    if rep.antra:
        radii = rep.antra[0].radius_mm
        parts.append(
            "<h2>Antrum share (map share / 3D share of the wall within R mm of each ostium;"
            " 1 = the antrum gets its area)</h2><table><tr><th>ostium</th>"
            + "".join(f"<th>{r:g} mm</th>" for r in radii)
            + "</tr>"
        )
        for a in rep.antra:
            parts.append(
                f"<tr><td>{e(a.name)}</td>" + "".join(f"<td>{_fmt(x)}</td>" for x in a.ratio) + "</tr>"
            )
        parts.append("</table>")
    if rep.landmarks:
        parts.append(
            "<h2>Landmarks</h2><table><tr><th>group</th><th>n</th><th>R</th>"
            "<th>slope</th><th>2D/3D mean ± SD</th></tr>"
        )
        for g, c in rep.landmarks.items():
            parts.append(
                f"<tr><td>{e(g)}</td><td>{c.vertices.size}</td><td>{_fmt(c.fit.r)}</td>"
                f"<td>{_fmt(c.fit.slope)}</td><td>{_fmt(c.ratio['mean'])} ±"
                f" {_fmt(c.ratio['sd'])}</td></tr>"
            )
        parts.append("</table>")
        for k, p in figs.items():
            if k.startswith("landmarks_"):
                parts.append(f"<img src='{p.name}' alt='{e(k)}'>")
    if "textures" in figs:
        parts.append(
            f"<h2>Textures (Figs. 8, 12)</h2><img src='{figs['textures'].name}' alt='textures'>"
        )
    parts.append(
        "<h2>Files</h2><ul>"
        + "".join(
            f"<li><a href='{Path(p).name}'>{Path(p).name}</a> — {e(what)}</li>"
            for what, p in files.items()
        )
        + "</ul>"
    )
    parts.append(
        "<p>Definitions: docs/validation.md and the cardiac_unfold.metrics modules."
        "</p></body></html>"
    )
    return "\n".join(parts)


def write_report(
    rep: MetricsReport,
    outdir,
    *,
    title: str = "LA unfold",
    figures: bool = True,
    source: str | None = None,
) -> dict[str, Path]:
    """Write ``metrics.json``, ``unfold_metrics.vtp``, the PNGs and ``index.html`` into ``outdir``
    (created if its parent exists). Each file is written atomically.

    Returns
    -------
    dict of name to Path
    """
    outdir = Path(outdir)
    if not outdir.parent.exists():
        raise InputFileError(
            f"cannot create '{outdir}': its folder '{outdir.parent}' does not exist"
        )
    outdir.mkdir(exist_ok=True)
    files: dict[str, Path] = {}
    files["unfold with distortion arrays"] = write_mesh(rep.mesh, outdir / "unfold_metrics.vtp")
    d = {"input": source, "title": title, **rep.to_dict()}
    text = json.dumps(d, indent=2, default=_jsonable) + "\n"
    files["every number (JSON)"] = write_atomic(
        outdir / "metrics.json", lambda tmp: tmp.write_text(text, encoding="utf-8")
    )
    figs = write_figures(rep, outdir, title=title) if figures else {}
    for k, p in figs.items():
        files[f"figure: {k}"] = p
    page = html_page(
        rep, figs, title=title, files={k: v for k, v in files.items() if not k.startswith("figure")}
    )

    files["report (HTML)"] = write_atomic(
        outdir / "index.html", lambda tmp: tmp.write_text(page, encoding="utf-8")
    )
    return files


def _jsonable(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer | np.floating | np.bool_):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def load_json(path) -> dict:
    """Read a metrics.json back (for scripts and tests)."""
    return json.loads(Path(path).read_text())


__all__ = [
    "MetricsReport",
    "metrics_report",
    "write_report",
    "write_figures",
    "html_page",
    "unfold_uv",
    "load_json",
]
