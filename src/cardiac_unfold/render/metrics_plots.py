"""Figures of how faithful a map is (matplotlib, Agg; 3D views through
:func:`cardiac_unfold.render.views.render_surface`).

* :func:`distortion_map_png` — a 2D/3D ratio on the unfold on a log colour scale centred at 1
  (blue: shrunk on the map, red: stretched), the paper's Figs. 6(d), 8(d)-(f), 11;
* :func:`scatter_grid_png` — 2D against 3D distances or areas per region with the best-fit line and
  Pearson's R (Fig. 10);
* :func:`lesion_ratio_png` — lesion-ring ratios per vein on a log axis next to the paper's (Fig. 13);
* :func:`regions_png` — the atrial regions and their landmarks on the map (Fig. 7);
* :func:`texture_pairs_png` — textures on the 3D surface and on the map (Figs. 8, 12);
* :func:`shapes_figure_png` — the regular-shape reproduction (Fig. 8): one column per shape, rows
  3D texture, unfold texture, distortion map.

Every map panel is drawn by :func:`cardiac_unfold.render.maps.draw_map` (the one map-drawing
implementation, also behind :func:`~cardiac_unfold.render.maps.plot_map`); the panels here add a
shared, centred log colour scale and several maps per figure.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import require
from cardiac_unfold.mesh import Mesh
from cardiac_unfold.render.maps import draw_map

#: colours of the regions of :data:`cardiac_unfold.metrics.regions.REGIONS`
REGION_COLORS = {
    "roof": "#e6ab02",
    "anterior": "#1b9e77",
    "posterior": "#7570b3",
    "left": "#d95f02",
    "right": "#e7298a",
    "inferior": "#a6a6a6",
}
SIDE_COLORS = {"left": "#d95f02", "right": "#1f78b4"}
TEXTURE_COLORS = ("#243b6b", "#f3e7c4")


def _plt():
    return require("matplotlib.pyplot", "render", "drawing metrics figures")


def _save(fig, path, dpi: int = 150) -> Path:
    from cardiac_unfold.render import save_figure

    return save_figure(fig, path, dpi=dpi)


def auto_factor(ratio, *, lo: float = 4.0, hi: float = 16.0) -> float:
    """A power of two covering 95 % of the values of |log2 ratio|, between lo and hi."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.abs(np.log2(np.asarray(ratio, dtype=np.float64)))
    a = a[np.isfinite(a)]
    if a.size == 0:
        return lo
    return float(np.clip(2.0 ** np.ceil(np.percentile(a, 95)), lo, hi))


def _ratio_colorbar(fig, pc, ax, label: str, lim: float):
    cb = fig.colorbar(pc, ax=ax, shrink=0.85)
    ticks = np.arange(-np.floor(lim), np.floor(lim) + 1)
    cb.set_ticks(ticks)
    cb.set_ticklabels([f"{2.0**t:g}" if t >= 0 else f"1/{2.0**-t:g}" for t in ticks])
    cb.set_label(label)
    return cb


def distortion_map_png(
    uv,
    F,
    ratio,
    path,
    *,
    loops=(),
    loop_names=(),
    title="",
    label="2D/3D ratio (log scale)",
    max_factor: float | None = None,
    points=None,
    points_label: str = "",
) -> Path:
    """A ratio (1 = faithful) on the map, log colour scale from 1/max_factor to max_factor.

    Parameters
    ----------
    uv : (n, 2) float64, mm
    F : (m, 3) int64
    ratio : (n,) or (m,) float64
        E.g. ``distortion_edge_ratio`` (per vertex) or a per-triangle area ratio.
    points : (k, 2) float64, mm, optional
        Points to mark on the map (e.g. lesion-ring points), labelled ``points_label``.
    max_factor : float, optional
        The colour scale runs from 1/max_factor to max_factor (default: :func:`auto_factor`).
    """
    plt = _plt()
    lim = float(np.log2(max_factor or auto_factor(ratio)))
    with np.errstate(divide="ignore", invalid="ignore"):
        lv = np.clip(np.log2(np.asarray(ratio, dtype=np.float64)), -lim, lim)
    fig, ax = plt.subplots(figsize=(7.2, 6.2), constrained_layout=True)
    pc = draw_map(
        ax, uv, F, values=lv, cmap="RdBu_r", vmin=-lim, vmax=lim, loops=loops, loop_names=loop_names
    )
    _ratio_colorbar(fig, pc, ax, label, lim)
    if points is not None and len(points):
        P = np.asarray(points)
        ax.scatter(P[:, 0], P[:, 1], s=3, color="#00c000", zorder=5, label=points_label or None)
        if points_label:
            ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    if title:
        ax.set_title(title, fontsize=11)
    return _save(fig, path)


def scatter_grid_png(
    panels, path, *, xlabel: str, ylabel: str, title: str = "", ncols: int = 3
) -> Path:
    """Scatter plots of 2D against 3D values with the identity and best-fit lines, one per panel.

    Parameters
    ----------
    panels : list of (name, x, y, fit) with ``fit`` a
        :class:`~cardiac_unfold.metrics.geodesic.LineFit` (or None)
    """
    plt = _plt()
    n = max(len(panels), 1)
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.0 * ncols, 3.7 * nrows), constrained_layout=True, squeeze=False
    )
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    for ax, (name, x, y, fit) in zip(axes.ravel(), panels):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        color = REGION_COLORS.get(name, "#333333")
        ax.scatter(x, y, s=12, color=color, alpha=0.8, edgecolors="none")
        hi = float(max(np.nanmax(x) if x.size else 1.0, np.nanmax(y) if y.size else 1.0)) * 1.05
        ax.plot([0, hi], [0, hi], color="0.6", ls="--", lw=0.8, label="2D = 3D")
        if fit is not None and np.isfinite(fit.slope):
            xx = np.array([0.0, hi])
            ax.plot(xx, fit.slope * xx + fit.intercept, color="k", lw=1.2, label="best fit")
            ax.text(
                0.03,
                0.97,
                f"R = {fit.r:.3f}\ny = {fit.slope:.2f}x {fit.intercept:+.1f}\nn = {fit.n}",
                transform=ax.transAxes,
                va="top",
                fontsize=9,
                bbox={"fc": "white", "ec": "0.8", "alpha": 0.9},
            )
        ax.set_xlim(0, hi)
        ax.set_ylim(0, hi)
        ax.set_title(name)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(loc="lower right", fontsize=7, frameon=False)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def lesion_ratio_png(rings, path, *, paper=None, title: str = "") -> Path:
    """Lesion-ring ratios (2D/3D distance to the ostium) per vein on a log axis (Fig. 13).

    Filled dots: the ratio; open dots: the ratio divided by the vein's local map scale (the ring's
    own distortion). Each side's mean ± SD is a bar and band; the paper's mean ± SD per side is the
    grey band.
    """
    plt = _plt()
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    fig, ax = plt.subplots(figsize=(8.0, 5.2), constrained_layout=True)
    order = [r for r in rings if r.side == "left"] + [r for r in rings if r.side == "right"]
    rng = np.random.default_rng(0)
    for i, r in enumerate(order):
        c = SIDE_COLORS.get(r.side, "k")
        x = i - 0.12 + rng.uniform(-0.08, 0.08, r.ratio.size)
        ax.scatter(x, r.ratio, s=14, color=c, alpha=0.85, label="2D/3D" if i == 0 else None)
        x = i + 0.12 + rng.uniform(-0.08, 0.08, r.ratio.size)
        ax.scatter(
            x,
            r.ratio_local,
            s=14,
            facecolors="none",
            edgecolors=c,
            alpha=0.85,
            label="2D/3D ÷ local map scale" if i == 0 else None,
        )
    vals = [np.r_[r.ratio, r.ratio_local] for r in order] or [np.ones(1)]
    lo = float(min(np.nanmin(v) for v in vals))
    hi = float(max(np.nanmax(v) for v in vals))
    summary = []
    for side in ("left", "right"):
        idx = [i for i, r in enumerate(order) if r.side == side]
        if not idx:
            continue
        allr = np.concatenate([order[i].ratio for i in idx])
        loc = np.concatenate([order[i].ratio_local for i in idx])
        m, s = float(allr.mean()), float(allr.std(ddof=1)) if allr.size > 1 else 0.0
        x0, x1 = min(idx) - 0.4, max(idx) + 0.4
        ax.hlines(m, x0, x1, color=SIDE_COLORS[side], lw=2)
        ax.fill_between([x0, x1], max(m - s, 1e-3), m + s, color=SIDE_COLORS[side], alpha=0.12)
        line = (
            f"{side} ({'+'.join(order[i].name for i in idx)}): {m:.3f} ± {s:.3f};"
            f" ÷ local scale {loc.mean():.3f} ± {loc.std(ddof=1) if loc.size > 1 else 0:.3f}"
        )
        if paper and side in paper:
            pm, ps = paper[side]["mean"], paper[side]["sd"]
            ax.fill_between([x0, x1], pm - ps, pm + ps, color="0.5", alpha=0.25, lw=0)
            ax.hlines(pm, x0, x1, color="0.35", lw=1, ls="--")
            lo, hi = min(lo, pm - ps), max(hi, pm + ps)
            line += f"; paper {pm:.3f} ± {ps:.3f} (grey)"
        summary.append(line)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_yscale("log")
    ax.set_ylim(lo / 1.3, hi * 1.3)
    ticks = [t for t in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10) if lo / 1.3 <= t <= hi * 1.3]
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks(range(len(order)), [r.name for r in order])
    ax.set_xlim(-0.6, len(order) - 0.4)
    ring = order[0].ring_mm if order else float("nan")
    ax.set_xlabel("\n".join(summary), fontsize=9)
    ax.set_ylabel("2D / 3D distance to the ostium (log scale)")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or f"Lesion points {ring:g} mm (geodesic) from each vein ostium")
    return _save(fig, path)


def regions_png(
    uv,
    F,
    face_labels,
    path,
    *,
    names,
    loops=(),
    loop_names=(),
    landmarks=None,
    title: str = "",
    mesh3d: Mesh | None = None,
    labels3d=None,
    view_direction=(0.0, -1.0, 0.0),
    view_up=(0.0, 0.0, 1.0),
    view_name: str = "",
    mirror: bool = False,
) -> Path:
    """Regions (per triangle) on the map with their landmark points and a legend; with
    ``mesh3d`` also the regions on the 3D surface (one view, veins named)."""
    plt = _plt()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    face_labels = np.asarray(face_labels)
    colors = [REGION_COLORS.get(n, "#888888") for n in names]
    show3d = mesh3d is not None and np.array_equal(np.unique(face_labels), np.arange(len(names)))
    if show3d:
        fig, (ax3, ax) = plt.subplots(
            1,
            2,
            figsize=(14.0, 6.4),
            constrained_layout=True,
            gridspec_kw={"width_ratios": [1.0, 1.15]},
        )
        ws = (760, 680)
        img = _render_cells(
            mesh3d,
            face_labels.astype(np.float64),
            colors,
            view_direction=view_direction,
            view_up=view_up,
            window_size=ws,
        )
        _show_3d(ax3, img, mesh3d, labels3d, view_direction, view_up, ws, mirror=mirror)
        ax3.set_title(f"on the 3D surface ({view_name})" if view_name else "on the 3D surface")
    else:
        fig, ax = plt.subplots(figsize=(7.4, 6.2), constrained_layout=True)
    cmap = ListedColormap(colors)
    draw_map(
        ax,
        uv,
        F,
        values=face_labels.astype(np.float64),
        cmap=cmap,
        vmin=-0.5,
        vmax=len(names) - 0.5,
        loops=loops,
        loop_names=loop_names,
    )
    uv = np.asarray(uv)
    for v in (landmarks or {}).values():
        if len(v):
            ax.scatter(uv[v, 0], uv[v, 1], s=22, color="white", edgecolors="k", lw=0.8, zorder=5)
    ax.legend(
        handles=[Patch(color=c, label=n) for n, c in zip(names, colors)],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=9,
        frameon=False,
    )
    ax.set_title("on the unfold (white dots: landmarks)" if show3d else "")
    fig.suptitle(title or "Regions and their landmarks", fontsize=12)
    return _save(fig, path)


def _camera_projection(V, points, view_direction, view_up, window_size, view_angle_deg=30.0):
    """Pixel coordinates of ``points`` in a :func:`render_surface` screenshot of a mesh with
    vertices ``V`` (same camera: focal point the vertex mean, eye 2.2 diagonals back along
    ``view_direction``, VTK's default 30° vertical view angle)."""
    V = np.asarray(V, dtype=np.float64)
    c = V.mean(axis=0)
    d = np.asarray(view_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    r = float(np.linalg.norm(np.ptp(V, axis=0)))
    eye = c - 2.2 * r * d
    up = np.asarray(view_up, dtype=np.float64)
    up = up - (up @ d) * d
    up /= np.linalg.norm(up)
    right = np.cross(d, up)
    Q = np.asarray(points, dtype=np.float64) - eye
    z = Q @ d
    t = np.tan(np.radians(view_angle_deg) / 2.0)
    W, H = window_size
    x = (Q @ right) / (z * t) / (W / H)
    y = (Q @ up) / (z * t)
    return np.stack([(x + 1) / 2 * W, (1 - y) / 2 * H], axis=1)


def _crop(img, *, bar_fraction: float = 0.16, margin: int = 8):
    """Crop a white-background screenshot to its content above the scalar bar (the bottom
    ``bar_fraction`` of the image, where render_surface puts it). Returns the crop and its
    (row, column) offset."""
    h = img.shape[0]
    top = img[: int(h * (1.0 - bar_fraction))]
    ink = np.flatnonzero((top[..., :3] < 0.97).any(axis=2).any(axis=1))
    cols = np.flatnonzero((top[..., :3] < 0.97).any(axis=2).any(axis=0))
    if ink.size == 0 or cols.size == 0:
        return img, (0, 0)
    r0, r1 = max(ink[0] - margin, 0), min(ink[-1] + margin, top.shape[0])
    c0, c1 = max(cols[0] - margin, 0), min(cols[-1] + margin, img.shape[1])
    return img[r0:r1, c0:c1], (r0, c0)


def _render_cells(mesh: Mesh, values, colors, *, view_direction, view_up, window_size, title=""):
    """Screenshot (RGBA float array) of the surface coloured by per-triangle values 0..k−1 with k
    colours (every value must occur, so that each colour bin holds one value)."""
    from cardiac_unfold.render.views import render_surface

    m = mesh.replace(point_data={}, cell_data={"cells": np.asarray(values, dtype=np.float64)})
    with tempfile.TemporaryDirectory() as tmp:
        p = render_surface(
            m,
            Path(tmp) / "view.png",
            scalars="cells",
            cmap=list(colors),
            view_direction=view_direction,
            view_up=view_up,
            title=title,
            scalar_bar_title=" ",
            window_size=window_size,
        )
        import matplotlib.image as mpimg

        return mpimg.imread(str(p))


def _render_texture_3d(mesh: Mesh, values, *, view_direction, view_up, window_size, title=""):
    """Screenshot (RGBA float array) of the surface coloured by a per-triangle 0/1 texture."""
    return _render_cells(
        mesh,
        values,
        TEXTURE_COLORS,
        view_direction=view_direction,
        view_up=view_up,
        window_size=window_size,
        title=title,
    )


def _show_3d(ax, img, mesh, labels3d, view_direction, view_up, window_size, mirror=False):
    h, w = img.shape[:2]
    sx, sy = w / window_size[0], h / window_size[1]
    if mirror:
        img = img[:, ::-1]
    img, (r0, c0) = _crop(img)
    ax.imshow(img)
    ax.axis("off")
    if labels3d:
        # only the openings on the camera's side of the centre (the others are hidden)
        d = np.asarray(view_direction, dtype=np.float64)
        c = np.asarray(mesh.V).mean(axis=0)
        names = [k for k in labels3d if (np.asarray(labels3d[k]) - c) @ d < 0]
    if labels3d and names:
        P = _camera_projection(
            mesh.V, np.array([labels3d[k] for k in names]), view_direction, view_up, window_size
        )
        if mirror:
            P[:, 0] = window_size[0] - P[:, 0]
        for name, (x, y) in zip(names, P):
            ax.text(
                x * sx - c0,
                y * sy - r0,
                name,
                ha="center",
                va="center",
                fontsize=7,
                weight="bold",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
            )


def texture_pairs_png(
    mesh: Mesh,
    uv,
    textures: dict,
    path,
    *,
    loops=(),
    loop_names=(),
    labels3d=None,
    view_direction=(0.0, -1.0, 0.0),
    view_up=(0.0, 0.0, 1.0),
    view_name: str = "",
    title: str = "",
    window_size=(700, 620),
    mirror: bool = False,
) -> Path:
    """One row per texture: the surface in 3D (off-screen VTK) and the unfold, same texture.

    Parameters
    ----------
    mesh : Mesh
        The surface (3D, mm).
    uv : (n, 2) float64, mm
    textures : mapping of name to (m,) per-triangle values in {0, 1}
    labels3d : mapping of name to (3,) mm, optional
        Names written on the 3D view (e.g. vein ostia).
    mirror : bool
        Flip the 3D view left-right (for meshes in a mirrored, left-handed frame, so that the
        view looks like the anatomy).
    """
    plt = _plt()
    from matplotlib.colors import ListedColormap

    names = list(textures)
    fig, axes = plt.subplots(
        len(names), 2, figsize=(11.0, 4.9 * len(names)), constrained_layout=True, squeeze=False
    )
    cmap = ListedColormap(list(TEXTURE_COLORS))
    for row, name in enumerate(names):
        img = _render_texture_3d(
            mesh,
            textures[name],
            view_direction=view_direction,
            view_up=view_up,
            window_size=window_size,
        )
        _show_3d(
            axes[row, 0], img, mesh, labels3d, view_direction, view_up, window_size, mirror=mirror
        )
        axes[row, 0].set_title(
            f"{name} on the 3D surface" + (f" ({view_name})" if view_name else "")
        )
        draw_map(
            axes[row, 1],
            uv,
            mesh.F,
            values=textures[name],
            cmap=cmap,
            vmin=0,
            vmax=1,
            loops=loops,
            loop_names=loop_names,
        )
        axes[row, 1].set_title(f"{name} on the unfold")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def shapes_figure_png(results, path, *, max_factor: float = 4.0, title: str = "") -> Path:
    """Fig. 8 reproduction: columns = shapes; rows = texture in 3D, texture on the unfold, and the
    paper's distortion map (2D/3D mean adjacent distance) on one shared log colour scale.

    Parameters
    ----------
    results : sequence of :class:`cardiac_unfold.metrics.shapes.ShapeResult`
    """
    plt = _plt()
    from matplotlib.colors import ListedColormap

    n = len(results)
    fig, axes = plt.subplots(3, n, figsize=(4.6 * n, 13.0), constrained_layout=True, squeeze=False)
    cmap = ListedColormap(list(TEXTURE_COLORS))
    lim = float(np.log2(max_factor))
    pc = None
    for col, res in enumerate(results):
        tm = res.texture_mesh
        img = _render_texture_3d(
            tm,
            tm.cell_data["texture"],
            view_direction=res.view_direction,
            view_up=res.view_up,
            window_size=(620, 560),
        )
        _show_3d(axes[0, col], img, tm, None, res.view_direction, res.view_up, (620, 560))
        axes[0, col].set_title(f"{res.label}\n{res.texture_name} in 3D", fontsize=11)
        draw_map(
            axes[1, col],
            tm.point_data["uv"],
            tm.F,
            values=tm.cell_data["texture"],
            cmap=cmap,
            vmin=0,
            vmax=1,
        )
        axes[1, col].set_title("texture on the unfold (square)", fontsize=10)
        with np.errstate(divide="ignore", invalid="ignore"):
            lv = np.clip(np.log2(res.distortion.edge_ratio), -lim, lim)
        pc = draw_map(
            axes[2, col], res.uv, res.mesh.F, values=lv, cmap="RdBu_r", vmin=-lim, vmax=lim
        )
        s = res.distortion.summary()["edge_ratio"]
        axes[2, col].set_title(
            f"distortion map: mean |log2 ratio| {s['mean_abs_log2']:.2f} (0 = none)\n"
            f"mean ratio at the corners {res.corner_edge_ratio:.2f}, centre"
            f" {res.centre_edge_ratio:.2f}",
            fontsize=10,
        )
    if pc is not None:
        cb = fig.colorbar(pc, ax=axes[2, :].tolist(), shrink=0.8, location="bottom", aspect=40)
        ticks = np.arange(-np.floor(lim), np.floor(lim) + 1)
        cb.set_ticks(ticks)
        cb.set_ticklabels([f"{2.0**t:g}" if t >= 0 else f"1/{2.0**-t:g}" for t in ticks])
        cb.set_label(
            "2D/3D ratio of the mean distance to adjacent vertices (Karim 2014, §2.2.1);"
            " blue shrunk, red stretched"
        )
    fig.suptitle(
        title or "Regular shapes unfolded onto the square (cf. Karim et al. 2014, Fig. 8)",
        fontsize=13,
    )
    return _save(fig, path)


__all__ = [
    "REGION_COLORS",
    "distortion_map_png",
    "scatter_grid_png",
    "lesion_ratio_png",
    "regions_png",
    "texture_pairs_png",
    "shapes_figure_png",
]
