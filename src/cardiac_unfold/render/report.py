"""Writing one case's faithfulness report: the figures (PNG), an HTML page tying them together,
every number (JSON) and the unfold with the distortion arrays added (``unfold_metrics.vtp``).

The numbers come from :func:`cardiac_unfold.metrics.report.metrics_report`; this module only
draws and writes them. It lives in ``render`` because it draws: ``metrics`` measures and never
imports ``render`` (the layering of the package's ``__init__``).
"""

from __future__ import annotations

import html
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.mesh import write_atomic, write_mesh
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics import regions as reg
from cardiac_unfold.metrics import textures as tex
from cardiac_unfold.metrics.report import MetricsReport


# ---------------------------------------------------------------------------------------------
# writing
def _loops(rep: MetricsReport):
    loops = [rep.openings.rim] + [h.vertices for h in rep.openings.holes]
    names = [""] + [h.name or "" for h in rep.openings.holes]  # the MV rim is the outer border
    return loops, names


def write_figures(rep: MetricsReport, outdir: Path, *, title: str = "") -> dict[str, Path]:
    """Every PNG of the report into ``outdir``; returns name → path."""
    from cardiac_unfold.render import metrics_plots as mp  # matplotlib: only when drawing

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
    from cardiac_unfold.render import metrics_plots as mp  # matplotlib: only when drawing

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


__all__ = ["write_report", "write_figures", "html_page", "load_json"]
