"""2D maps of an unfold (matplotlib, Agg): a scalar or label field on the uv triangles, the map's
boundary and its holes outlined and named, axes in millimetres.

* :func:`draw_map` — the one map-drawing implementation, into a given matplotlib axes (used by
  :func:`plot_map` and by every map panel of :mod:`cardiac_unfold.render.metrics_plots`);
* :func:`plot_map` — a single map with its colour bar and marked points, written as a PNG;
* :func:`compare_maps` — several maps of one atrium side by side, coloured by the area ratio.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.anatomy import LASC_NAMES
from cardiac_unfold.errors import require

#: above this many triangles an uncoloured map is filled instead of drawn as a wireframe (at the
#: figure's resolution the edges of a 100k-triangle map are a grey moiré, and slow to draw)
WIREFRAME_MAX_TRIANGLES = 30_000


def draw_map(
    ax,
    uv,
    F,
    *,
    values=None,
    cmap="viridis",
    vmin=None,
    vmax=None,
    loops=(),
    loop_names=(),
    edgecolor=None,
    loop_width: float = 1.0,
    label_size: float = 8,
):
    """Draw per-vertex (Gouraud) or per-triangle (flat) values on the map into ``ax``.

    Returns the matplotlib mappable (None when ``values`` is None: the triangulation is drawn in
    light grey, or, above :data:`WIREFRAME_MAX_TRIANGLES`, the map filled in light grey). Non-finite per-vertex values are shown as the median. Loops are outlined in black
    (``loop_width`` points) and named (``label_size`` points) at their 2D centroid, small holes
    beside it with a leader line (:func:`label_positions`).
    """
    import matplotlib.tri as mtri

    uv = np.asarray(uv, dtype=np.float64)
    F = np.asarray(F)
    tri = mtri.Triangulation(uv[:, 0], uv[:, 1], F)
    pc = None
    if values is None and F.shape[0] <= WIREFRAME_MAX_TRIANGLES:
        ax.triplot(tri, color="0.7", lw=0.2)
    elif values is None:  # edges finer than the pixels only draw a moiré: fill the map instead
        from matplotlib.colors import ListedColormap

        ax.tripcolor(tri, facecolors=np.zeros(F.shape[0]), cmap=ListedColormap(["0.85"]))
    else:
        values = np.asarray(values, dtype=np.float64)
        if values.shape[0] == uv.shape[0] and values.shape[0] != F.shape[0]:
            v = np.where(np.isfinite(values), values, np.nanmedian(values))
            pc = ax.tripcolor(tri, v, shading="gouraud", cmap=cmap, vmin=vmin, vmax=vmax)
        else:
            pc = ax.tripcolor(
                tri,
                facecolors=values,
                cmap=cmap,
                vmin=vmin,
                vmax=vmax,
                edgecolors="none" if edgecolor is None else edgecolor,
            )
    for lp in loops or ():
        P = uv[np.r_[lp, lp[:1]]]
        ax.plot(P[:, 0], P[:, 1], color="k", lw=loop_width)
    _label_loops(ax, uv, loops or (), loop_names or (), fontsize=label_size)
    ax.set_aspect("equal")
    ax.set_xlabel("u (mm)")
    ax.set_ylabel("v (mm)")
    return pc


def label_positions(centres: np.ndarray, sizes: np.ndarray, extent: float) -> np.ndarray:
    """Where to write the names of holes on a map: at the hole if it is large, else pushed out
    from the middle of the named holes (and from each other) so that small, close holes stay
    readable. ``centres (k, 2)``, ``sizes (k,)`` (2D diameters), ``extent`` the map's size."""
    C = np.asarray(centres, dtype=np.float64)
    if C.shape[0] == 0:
        return C
    pos = C.copy()
    small = np.asarray(sizes) < 0.1 * extent
    mid = C.mean(axis=0)
    for i in np.flatnonzero(small):
        d = C[i] - mid
        n = np.linalg.norm(d)
        d = d / n if n > 1e-9 * extent else np.array([0.0, 1.0])
        pos[i] = C[i] + 0.08 * extent * d
    dmin = 0.065 * extent
    for _ in range(20):
        moved = False
        for i in range(len(pos)):
            for j in range(i + 1, len(pos)):
                d = pos[j] - pos[i]
                n = np.linalg.norm(d)
                if n < dmin:
                    d = d / n if n > 1e-12 else np.array([0.0, 1.0])
                    pos[i] -= 0.5 * (dmin - n) * d
                    pos[j] += 0.5 * (dmin - n) * d
                    moved = True
        if not moved:
            break
    return pos


def _label_loops(ax, uv, loops, names, *, fontsize: float = 8):
    named = [(lp, nm) for lp, nm in zip(loops, names) if nm]
    if not named:
        return
    extent = float(np.ptp(uv, axis=0).max())
    C = np.array([uv[lp].mean(axis=0) for lp, _ in named])
    size = np.array([float(np.ptp(uv[lp], axis=0).max()) for lp, _ in named])
    pos = label_positions(C, size, extent)
    for (_, nm), c, p in zip(named, C, pos):
        if np.linalg.norm(p - c) > 1e-9:
            ax.plot([c[0], p[0]], [c[1], p[1]], color="k", lw=0.6)
        hole_label(ax, p, nm, fontsize=fontsize)


def hole_label(ax, xy, name: str, *, fontsize: float = 8, **kw):
    """A hole's name in the maps' style: bold, centred on ``xy``, in a white rounded box."""
    return ax.text(
        xy[0],
        xy[1],
        name,
        ha="center",
        va="center",
        fontsize=fontsize,
        weight="bold",
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "0.5", "lw": 0.5, "alpha": 0.9},
        **kw,
    )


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
        Boundary loops (vertex indices) to outline; names are written at the loop centroid (beside
        it for small holes, see :func:`draw_map`).
    categorical : bool
        Treat ``values`` as labels (discrete colours, no colour bar gradient).
    points_uv : (k, 2) float, mm, optional
        Points to mark (catheter tips, landmarks), drawn as numbered crosses; ``points_label``
        names them in the legend.
    """
    plt = require("matplotlib.pyplot", "render", "drawing a map")

    uv = np.asarray(uv, dtype=np.float64)
    F = np.asarray(F)
    fig, ax = plt.subplots(figsize=(7.2, 6.4), constrained_layout=True)
    vmin = vmax = None
    if values is not None and categorical:
        values = np.asarray(values, dtype=np.float64)
        labels, inv = np.unique(values[np.isfinite(values)], return_inverse=True)
        cmap = plt.get_cmap("tab10", max(len(labels), 1))
        v = np.full(values.shape, np.nan)
        v[np.isfinite(values)] = inv
        values = np.nanmax(v[F], axis=1) if v.shape[0] == uv.shape[0] else v  # per triangle
        vmin, vmax = -0.5, len(labels) - 0.5
    pc = draw_map(ax, uv, F, values=values, cmap=cmap, vmin=vmin, vmax=vmax, loops=loops or (),
                  loop_names=loop_names or (), loop_width=1.2, label_size=10)
    if pc is not None:
        if categorical:
            cb = fig.colorbar(pc, ax=ax, ticks=np.arange(len(labels)), shrink=0.8)
            cb.ax.set_yticklabels([LASC_NAMES.get(int(x), str(int(x))) for x in labels])
        else:
            cb = fig.colorbar(pc, ax=ax, shrink=0.8)
        if colorbar_label:
            cb.set_label(colorbar_label)
        if edges:
            import matplotlib.tri as mtri

            ax.triplot(mtri.Triangulation(uv[:, 0], uv[:, 1], F), color="k", lw=0.1, alpha=0.3)
    if points_uv is not None and len(points_uv):
        P = np.asarray(points_uv, dtype=np.float64)
        ok = np.isfinite(P).all(axis=1)
        ax.plot(P[ok, 0], P[ok, 1], "x", color="red", ms=8, mew=2, label=points_label or None)
        for i in np.flatnonzero(ok):
            ax.annotate(str(i + 1), P[i], xytext=(4, 4), textcoords="offset points", color="red",
                        fontsize=8, weight="bold")
        if points_label:
            ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    if title:
        ax.set_title(title)

    from cardiac_unfold.render import save_figure

    return save_figure(fig, path, dpi=dpi)


def compare_maps(panels, path, *, title: str = "", max_factor: float = 8.0, dpi: int = 150) -> Path:
    """Several maps of the same surface side by side, coloured by log2 of the area ratio.

    Parameters
    ----------
    panels : sequence of (str, LAUnfold-like, list of str or None)
        Title, an object with ``V``, ``F``, ``uv`` (mm), ``rim`` and ``holes`` (each with
        ``vertices``), and the holes' names.
    path : str or Path
        Output ``.png``.
    max_factor : float
        The colour scale spans 1/max_factor … max_factor (2D area / 3D area of each triangle,
        normalised so that the total areas match; 1 = white).
    """
    plt = require("matplotlib.pyplot", "render", "drawing a map")
    from cardiac_unfold.mesh.geometry import face_areas

    lim = float(np.log2(max_factor))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels) + 1.0, 5.4),
                             constrained_layout=True, squeeze=False)
    pc = None
    for ax, (name, res, names) in zip(axes[0], panels):
        a3 = face_areas(res.V, res.F)
        a2 = np.abs(face_areas(res.uv, res.F))
        r = (a2 / a2.sum()) / np.where(a3 > 0, a3 / a3.sum(), np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            lv = np.clip(np.log2(r), -lim, lim)
        lv = np.where(np.isfinite(lv), lv, -lim)
        within = float(a3[(r >= 0.8) & (r <= 1.25)].sum() / a3.sum())
        loops = [res.rim, *[h.vertices for h in res.holes]]
        pc = draw_map(ax, res.uv, res.F, values=lv, cmap="RdBu_r", vmin=-lim, vmax=lim,
                      loops=loops, loop_names=["", *[n or "" for n in (names or [])]],
                      loop_width=1.0, label_size=10)
        ax.set_title(f"{name}\n{within:.0%} of the wall within area ratio [0.8, 1.25]",
                     fontsize=10)
    if pc is not None:
        ticks = np.arange(-lim, lim + 1)
        cb = fig.colorbar(pc, ax=axes[0].tolist(), shrink=0.8, ticks=ticks)
        cb.ax.set_yticklabels([f"{2.0 ** t:g}" for t in ticks])
        cb.set_label("2D area / 3D area (per triangle)")
    if title:
        fig.suptitle(title)
    from cardiac_unfold.render import save_figure

    return save_figure(fig, path, dpi=dpi)
