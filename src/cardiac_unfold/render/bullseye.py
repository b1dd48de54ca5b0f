"""Bull's-eye plots (matplotlib) and a 3D view of the segmented LV (pyvista), for
:func:`cardiac_unfold.unfold.lv.bullseye` results.

Both use the same segment palette :data:`SEGMENT_COLORS` so a reader can match the 2D plot to the
3D view: the hue follows the wall (anterior blue, anteroseptal violet, inferoseptal magenta,
inferior red/orange, inferolateral yellow/green, anterolateral teal), the lightness the ring
(basal dark, mid medium, apical light); the apex (17) is grey.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.errors import MeshError, OptionError, require
from cardiac_unfold.unfold import aha

#: hue (degrees) of each basal/mid sector 1..6 and of the apical segments 13..16
_SECTOR_HUE = {1: 215.0, 2: 270.0, 3: 320.0, 4: 15.0, 5: 55.0, 6: 165.0}
_APICAL_HUE = {13: 215.0, 14: 295.0, 15: 15.0, 16: 110.0}


def _hsl(h: float, s: float, l: float) -> tuple[float, float, float]:
    import colorsys

    r, g, b = colorsys.hls_to_rgb(h / 360.0, l, s)
    return (r, g, b)


#: RGB (0–1) colour of each AHA segment 1–17
SEGMENT_COLORS: dict[int, tuple[float, float, float]] = {
    **{k: _hsl(h, 0.75, 0.38) for k, h in _SECTOR_HUE.items()},
    **{k + 6: _hsl(h, 0.70, 0.58) for k, h in _SECTOR_HUE.items()},
    **{k: _hsl(h, 0.65, 0.78) for k, h in _APICAL_HUE.items()},
    17: (0.6, 0.6, 0.6),
}

_ORIENTATION = (
    ("Anterior", (0.0, 1.13), "center", "bottom"),
    ("Inferior", (0.0, -1.13), "center", "top"),
    ("Septal", (-1.13, 0.0), "right", "center"),
    ("Lateral", (1.13, 0.0), "left", "center"),
)


def segment_outline_paths(
    *, segments: int = 16, apex_cap: float = aha.DEFAULT_APEX_CAP, n: int = 181
) -> list[np.ndarray]:
    """Polylines (k, 2) of the AHA segment borders on the unit disc: circles and sector rays."""
    segments = aha.check_segments(segments)
    t = np.linspace(0.0, 2 * np.pi, n)
    paths = [np.stack([r * np.cos(t), r * np.sin(t)], axis=1) for r in (*aha.RING_EDGES, 1.0)]
    r_in = aha.check_apex_cap(apex_cap) if segments == 17 else 0.0
    if segments == 17:
        paths.append(np.stack([r_in * np.cos(t), r_in * np.sin(t)], axis=1))
    for deg in aha.BASAL_MID_BOUNDARIES_DEG:
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        paths.append(np.array([[aha.RING_EDGES[0] * c, aha.RING_EDGES[0] * s], [c, s]]))
    for deg in aha.APICAL_BOUNDARIES_DEG:
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        paths.append(
            np.array([[r_in * c, r_in * s], [aha.RING_EDGES[0] * c, aha.RING_EDGES[0] * s]])
        )
    return paths


def plot_bullseye(
    result,
    path=None,
    *,
    values=None,
    values_label: str | None = None,
    title: str | None = None,
    cmap: str = "viridis",
    vmin=None,
    vmax=None,
    show_mesh_outline: bool = True,
    dpi: int = 150,
    veins=None,
    scar=None,
    leads=None,
):
    """Draw the AHA bull's-eye of a :class:`~cardiac_unfold.unfold.lv.Bullseye` result.

    Parameters
    ----------
    result : Bullseye
    path : str or Path, optional
        Write the figure there (PNG/PDF/SVG by suffix, written atomically); else return it.
    values : (n,) float, optional
        Per-vertex scalar to shade smoothly (Gouraud) on the bull's-eye; triangles touching a NaN
        value are left blank. Without it the map is coloured by AHA segment.
    values_label : str, optional
        Colour-bar label (name and unit of ``values``).
    title : str, optional
    cmap, vmin, vmax : matplotlib colour-map name and limits for ``values``.
    show_mesh_outline : bool
        Draw the outer border of the mapped surface (the basal rim) as a thin line.
    dpi : int
    veins : VeinMap, optional
        Coronary veins (:func:`cardiac_unfold.mapping.lv_overlays.map_veins`): the 2D vein mesh
        filled and the centrelines drawn in blue, clipped at the rim.
    scar : ScarOverlay, optional
        The 2D scar mesh, translucent white with a dark outline.
    leads : LeadMap, optional
        Electrodes as crosses with their ids; leads flagged far from the surface in red.

    With any overlay and no ``values`` the segments are drawn in paler colours, so that blue
    veins and white scar stand out; a legend names what is drawn.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (already closed when written to ``path``).

    Raises
    ------
    MissingDependencyError
        matplotlib is not installed (extra ``render``).
    MeshError
        ``values`` does not have one entry per LV vertex.
    """
    plt = require("matplotlib.pyplot", "render", "drawing the bull's-eye plot")
    from matplotlib.colors import ListedColormap
    from matplotlib.tri import Triangulation

    mesh = result.mesh
    xy = np.asarray(mesh.point_data["bullseye"], dtype=np.float64)
    F = mesh.F
    segments = int(result.segments)
    fig, ax = plt.subplots(figsize=(6.4, 6.0), dpi=dpi)
    tri = Triangulation(xy[:, 0], xy[:, 1], F)
    if values is None:
        # each triangle takes the segment of its 2D centroid: the borders follow the model exactly
        cen = xy[F].mean(axis=1)
        fseg = aha.segments_from_bullseye(cen, segments=segments, apex_cap=result.apex_cap)
        pale = 0.55 if (veins is not None or scar is not None or leads is not None) else 0.0
        colors = ListedColormap(
            [tuple(pale + (1 - pale) * c for c in SEGMENT_COLORS[k]) for k in range(1, 18)]
        )
        ax.tripcolor(
            tri,
            facecolors=fseg.astype(np.float64),
            cmap=colors,
            vmin=0.5,
            vmax=17.5,
            shading="flat",
            edgecolors="none",
        )
    else:
        x = np.asarray(values, dtype=np.float64)
        if x.shape != (mesh.n_vertices,):
            raise MeshError(
                f"values have shape {x.shape}; expected ({mesh.n_vertices},), one per LV vertex"
            )
        bad = ~np.isfinite(x)
        mask = bad[F].any(axis=1)
        if mask.all():
            raise OptionError("values has no finite entry on any triangle: nothing to draw")
        tri.set_mask(mask)
        xf = np.where(bad, np.nanmean(np.where(bad, np.nan, x)), x)
        pc = ax.tripcolor(tri, xf, shading="gouraud", cmap=cmap, vmin=vmin, vmax=vmax)
        cb = fig.colorbar(pc, ax=ax, shrink=0.78, pad=0.08)
        cb.set_label(values_label or "value")
    handles = _draw_overlays(ax, result, xy, F, veins=veins, scar=scar, leads=leads)
    for p in segment_outline_paths(segments=segments, apex_cap=result.apex_cap):
        ax.plot(p[:, 0], p[:, 1], color="black", lw=1.2, solid_capstyle="round")
    import matplotlib.patheffects as pe

    for k, (cx, cy) in aha.segment_centres(segments=segments, apex_cap=result.apex_cap).items():
        ax.text(
            cx,
            cy,
            str(k),
            ha="center",
            va="center",
            fontsize=11 if k <= 12 else (9.5 if k < 17 else 8),
            fontweight="bold",
            color="black",
            path_effects=[pe.withStroke(linewidth=2.5, foreground="white")],
        )
    for text, (tx, ty), ha, va in _ORIENTATION:
        ax.text(tx, ty, text, ha=ha, va=va, fontsize=11, fontweight="bold", color="#222222")
    if leads is not None:
        _draw_leads(ax, leads, handles)
    if handles:
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, 0.0),
            ncol=2,
            fontsize=8.5,
            frameon=False,
        )
    ax.set_aspect("equal")
    ax.set_xlim(-1.55, 1.55)
    ax.set_ylim(-1.62, 1.32)
    ax.axis("off")
    model = f"AHA {segments}-segment model"
    ax.set_title(title or f"LV bull's-eye ({model})", fontsize=12)
    ax.text(
        0.0,
        -1.61,
        f"seen from the apex; apex at centre, base at rim\nradius 1 = {result.mm_per_unit:.1f} mm"
        f" (apex–mitral, {result.radius_mode})",
        ha="center",
        va="bottom",
        fontsize=8,
        color="#444444",
    )
    if path is None:
        return fig
    _save(fig, path, dpi)  # writes atomically and closes the figure
    return fig


def _draw_overlays(ax, result, xy, F, *, veins, scar, leads) -> list:
    """Scar (translucent white, dark outline) and veins (blue mesh and centrelines, clipped at
    the rim); returns the legend handles."""
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    from cardiac_unfold.mesh.topology import boundary_edges

    handles = []
    rim = Circle((0.0, 0.0), 1.0, transform=ax.transData)
    if scar is not None and scar.faces.any():
        Fs = F[scar.faces]
        ax.add_collection(
            PolyCollection(xy[Fs], facecolors=(1, 1, 1, 0.62), edgecolors="none", zorder=3)
        )
        be = boundary_edges(Fs)
        ax.add_collection(LineCollection(xy[be], colors="#333333", linewidths=0.9, zorder=3.1))
        handles.append(
            Patch(
                facecolor=(1, 1, 1, 0.62),
                edgecolor="#333333",
                label=f"scar ({scar.area_mm2:.0f} mm², {scar.percent:.1f} %)",
            )
        )
    elif scar is not None:
        handles.append(Patch(facecolor="none", edgecolor="#333333", label="scar: none"))
    if veins is not None:
        blue = "#1f4fd8"
        if veins.triangles.size:
            # opaque enough, and edged, that a narrow vein footprint stays visible
            pc = PolyCollection(
                veins.uv[veins.triangles],
                facecolors=(0.12, 0.31, 0.85, 0.8),
                edgecolors=blue,
                linewidths=0.5,
                zorder=4,
            )
            pc.set_clip_path(rim)
            ax.add_collection(pc)
        seg = veins.centreline_segments() if veins.lines else np.zeros((0, 2), dtype=np.int64)
        if seg.size:
            lc = LineCollection(
                veins.uv[seg], colors=blue, linewidths=2.4, zorder=4.2, capstyle="round"
            )
            lc.set_clip_path(rim)
            ax.add_collection(lc)
        handles.append(Line2D([], [], color=blue, lw=2.4, label="coronary veins"))
    return handles


def _draw_leads(ax, leads, handles) -> None:
    import matplotlib.patheffects as pe
    from matplotlib.lines import Line2D

    halo = [pe.withStroke(linewidth=4, foreground="white")]
    r = np.hypot(leads.uv[:, 0], leads.uv[:, 1])
    ids = np.asarray(leads.ids, dtype=object)
    off_plot = leads.far & ~(r <= 1.2)  # flagged and beyond the figure: named, not drawn
    if off_plot.any():
        names = ", ".join(
            f"{n} ({d:.0f} mm)" for n, d in zip(ids[off_plot], leads.distance_mm[off_plot])
        )
        handles.append(Line2D([], [], ls="none", label=f"off the LV, not drawn: {names}"))
    for far, color in ((False, "black"), (True, "#d62728")):
        sel = (leads.far == far) & np.isfinite(r) & ~off_plot
        if not sel.any():
            continue
        uv = leads.uv[sel]
        ax.plot(uv[:, 0], uv[:, 1], "x", ms=9, mew=2.4, color=color, zorder=6, path_effects=halo)
        for (u, v), name in zip(uv, ids[sel]):
            ax.annotate(
                str(name),
                (u, v),
                xytext=(5, 4),
                textcoords="offset points",
                fontsize=8.5,
                fontweight="bold",
                color=color,
                zorder=6.1,
                path_effects=halo,
            )
        label = "lead electrode" if not far else f"lead > {leads.far_mm:g} mm from the LV (flagged)"
        handles.append(
            Line2D([], [], marker="x", ls="none", ms=8, mew=2.2, color=color, label=label)
        )


def _save(fig, path, dpi):
    from cardiac_unfold.render import save_figure

    save_figure(fig, path, dpi=dpi, tight=True)


def render_3d(
    result,
    rv=None,
    path=None,
    *,
    window_size=(1800, 620),
    title: str | None = None,
    rv_opacity: float = 0.3,
    labels: bool = True,
):
    """Four 3D views (anterior, lateral, inferior, septal) of the LV coloured by AHA segment, with
    the RV (translucent), the Bézier centre curve (black), apex (black ball), mitral centre
    (white ball), the RV-insertion landmarks (red: anterior, orange: inferior) and the segment
    numbers. The base is up in every view.

    Needs pyvista with an off-screen OpenGL (on a headless machine set
    ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``). Returns the image (h, w, 3) uint8 and
    writes it as PNG (atomically) when ``path`` is given.
    """
    import pyvista as pv

    from cardiac_unfold.mesh.io import to_pyvista, write_atomic
    from cardiac_unfold.unfold.lv import bezier_points

    mesh = result.mesh
    seg = np.asarray(mesh.point_data["aha_segment"])
    lvp = to_pyvista(mesh.replace(point_data={}, cell_data={}))
    rgb = np.array([SEGMENT_COLORS[int(k)] for k in range(18) if k > 0])[seg - 1]
    lvp.point_data["rgb"] = (255 * rgb).astype(np.uint8)
    a, s, ant = result.axis, result.septal_dir, result.anterior_dir
    centre = 0.5 * (result.apex + result.base_center)
    L = float(result.mm_per_unit)
    curve = bezier_points(result.bezier_control_points, np.linspace(0, 1, 100))
    ins = result.insertion_points
    ok = np.isfinite(ins).all(axis=(1, 2))
    # one label per segment at its most central vertex, pushed outwards (away from the axis)
    lab_pts, lab_dir, lab_txt = [], [], []
    for k in np.unique(seg):
        idx = np.flatnonzero(seg == k)
        c = mesh.V[idx].mean(axis=0)
        j = idx[np.argmin(np.linalg.norm(mesh.V[idx] - c, axis=1))]
        rad = mesh.V[j] - result.apex
        rad = rad - (rad @ a) * a
        nr = np.linalg.norm(rad)
        rad = rad / nr if nr > 1e-9 else -a
        lab_pts.append(mesh.V[j] + 0.04 * L * rad)
        lab_dir.append(rad)
        lab_txt.append(str(int(k)))
    lab_pts, lab_dir = np.asarray(lab_pts), np.asarray(lab_dir)
    views = (
        ("Anterior view", ant),
        ("Lateral view", -s),
        ("Inferior view", -ant),
        ("Septal view (through the RV)", s),
    )
    pl = pv.Plotter(off_screen=True, shape=(1, len(views)), window_size=window_size, border=False)
    for i, (name, view_dir) in enumerate(views):
        pl.subplot(0, i)
        pl.add_mesh(lvp, scalars="rgb", rgb=True, smooth_shading=True, show_scalar_bar=False)
        if rv is not None:
            pl.add_mesh(
                to_pyvista(rv.replace(point_data={}, cell_data={})),
                color="#c8a27a",
                opacity=rv_opacity,
                smooth_shading=True,
            )
        pl.add_mesh(pv.Spline(curve, 100), color="black", line_width=4)
        pl.add_mesh(pv.Sphere(radius=0.025 * L, center=result.apex), color="black")
        pl.add_mesh(pv.Sphere(radius=0.025 * L, center=result.base_center), color="white")
        if ok.any():
            pl.add_mesh(
                pv.PolyData(ins[ok, 0]), color="red", point_size=10, render_points_as_spheres=True
            )
            pl.add_mesh(
                pv.PolyData(ins[ok, 1]),
                color="orange",
                point_size=10,
                render_points_as_spheres=True,
            )
        facing = lab_dir @ view_dir > 0.35
        if labels and facing.any():
            pl.add_point_labels(
                lab_pts[facing],
                [t for t, f in zip(lab_txt, facing) if f],
                font_size=18,
                bold=True,
                text_color="black",
                shape_color="white",
                shape_opacity=0.7,
                show_points=False,
                always_visible=True,
            )
        pl.camera_position = [tuple(centre + 3.0 * L * view_dir), tuple(centre), tuple(a)]
        pl.reset_camera()
        pl.camera.zoom(1.6)
        pl.add_text(name, position="lower_edge", font_size=11, color="black")
    pl.set_background("white")
    if title:
        pl.subplot(0, 0)
        pl.add_text(title, position="lower_left", font_size=9, color="black")
    img = pl.screenshot(return_img=True)
    pl.close()
    # crop the blank rows the bounding-sphere camera fit leaves above and below (10 px margin)
    rows = np.flatnonzero((np.abs(img.astype(np.int16) - 255) > 8).any(axis=(1, 2)))
    if rows.size:
        img = np.ascontiguousarray(img[max(rows[0] - 10, 0) : rows[-1] + 11])
    if path is not None:

        def writer(tmp):
            plt = require("matplotlib.pyplot", "render", "writing the 3D view")
            plt.imsave(tmp, img, format="png")

        write_atomic(Path(path), writer)
    return img
