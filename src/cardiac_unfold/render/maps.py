"""2D maps of an unfold (matplotlib, Agg): a scalar or label field on the uv triangles, the map's
boundary and its holes outlined and named, axes in millimetres."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.anatomy import LASC_NAMES
from cardiac_unfold.errors import require


def plot_map(
    uv: np.ndarray,
    F: np.ndarray,
    path,
    *,
    values: np.ndarray | None = None,
    loops: list[np.ndarray] | None = None,
    loop_names: list[str] | None = None,
    title: str = "",
    colorbar_label: str = "",
    cmap: str = "viridis",
    categorical: bool = False,
    edges: bool = False,
    points_uv: np.ndarray | None = None,
    points_label: str = "",
    dpi: int = 150,
) -> Path:
    """Draw a 2D map and write it as a PNG atomically.

    Parameters
    ----------
    uv : (n, 2) float64, mm
        Map coordinates.
    F : (m, 3) int64
        Triangles (the real surface triangles; holes stay empty).
    path : str or Path
        Output ``.png``.
    values : (n,) or (m,) float, optional
        Per-vertex values are Gouraud-shaded; per-triangle values are flat. ``None`` draws the
        triangulation in light grey.
    loops, loop_names : optional
        Boundary loops (vertex indices) to outline; names are written at the loop centroid.
    categorical : bool
        Treat ``values`` as labels (discrete colours, no colour bar gradient).
    points_uv : (k, 2) float, mm, optional
        Points to mark (catheter tips, landmarks), drawn as numbered crosses; ``points_label``
        names them in the legend.
    """
    plt = require("matplotlib.pyplot", "render", "drawing a map")
    import matplotlib.tri as mtri

    uv = np.asarray(uv, dtype=np.float64)
    tri = mtri.Triangulation(uv[:, 0], uv[:, 1], np.asarray(F))
    fig, ax = plt.subplots(figsize=(7.2, 6.4), constrained_layout=True)
    if values is None:
        ax.triplot(tri, color="0.75", lw=0.2)
    else:
        values = np.asarray(values, dtype=np.float64)
        if categorical:
            labels, inv = np.unique(values[np.isfinite(values)], return_inverse=True)
            cm = plt.get_cmap("tab10", max(len(labels), 1))
            v = np.full(values.shape, np.nan)
            v[np.isfinite(values)] = inv
            fvals = np.nanmax(v[np.asarray(F)], axis=1) if v.shape[0] == uv.shape[0] else v
            pc = ax.tripcolor(tri, facecolors=fvals, cmap=cm, vmin=-0.5, vmax=len(labels) - 0.5)
            cb = fig.colorbar(pc, ax=ax, ticks=np.arange(len(labels)), shrink=0.8)
            cb.ax.set_yticklabels([LASC_NAMES.get(int(x), str(int(x))) for x in labels])
        else:
            shading = "gouraud" if values.shape[0] == uv.shape[0] else "flat"
            kw = {"shading": shading} if shading == "gouraud" else {"facecolors": values}
            pc = (
                ax.tripcolor(tri, values, cmap=cmap, **kw)
                if shading == "gouraud"
                else ax.tripcolor(tri, cmap=cmap, **kw)
            )
            cb = fig.colorbar(pc, ax=ax, shrink=0.8)
        if colorbar_label:
            cb.set_label(colorbar_label)
        if edges:
            ax.triplot(tri, color="k", lw=0.1, alpha=0.3)
    extent = float(np.ptp(uv, axis=0).max()) or 1.0
    named = [i for i, lp in enumerate(loops or []) if loop_names and i < len(loop_names) and loop_names[i]]
    centre_all = np.mean([uv[loops[i]].mean(axis=0) for i in named], axis=0) if named else None
    for i, lp in enumerate(loops or []):
        P = uv[np.r_[lp, lp[:1]]]
        ax.plot(P[:, 0], P[:, 1], color="k", lw=1.2)
        if i in named:
            c = uv[lp].mean(axis=0)
            r = float(np.linalg.norm(uv[lp] - c, axis=1).max())
            at = c
            if r < 0.04 * extent:  # a small hole: put its name beside it, with a leader line
                d = c - centre_all
                d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([0.0, 1.0])
                at = c + d * (r + 0.05 * extent)
                ax.plot([c[0], at[0]], [c[1], at[1]], color="k", lw=0.6)
            ax.text(at[0], at[1], loop_names[i], ha="center", va="center", fontsize=10, weight="bold",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    if points_uv is not None and len(points_uv):
        P = np.asarray(points_uv, dtype=np.float64)
        ok = np.isfinite(P).all(axis=1)
        ax.plot(P[ok, 0], P[ok, 1], "x", color="red", ms=8, mew=2, label=points_label or None)
        for i in np.flatnonzero(ok):
            ax.annotate(str(i + 1), P[i], xytext=(4, 4), textcoords="offset points", color="red",
                        fontsize=8, weight="bold")
        if points_label:
            ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("u (mm)")
    ax.set_ylabel("v (mm)")
    if title:
        ax.set_title(title)

    from cardiac_unfold.render import save_figure

    return save_figure(fig, path, dpi=dpi)
