"""Scar figures: DE-MRI on the unfold and in 3D, with the PV rings and their gaps.

* :func:`array_style` — the colour scale of a DE array by its name: ``*_sd`` (SDs above the
  blood-pool mean; grey below the scar threshold, yellow at it, dark red 4 SD above it), ``*_iir``
  (the same on the intensity ratio), ``*scar`` (0/1: grey healthy, red scar);
* :func:`plot_scar_map` — the unfold with that scale, holes outlined and named, the rings drawn
  (black where scar closes them) and every gap drawn thick in blue and numbered;
* :func:`render_scar_views` — posterior, anterior and left-lateral 3D views (off-screen VTK) with
  the same scale, rings and gaps.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import require

#: gap colour (blue: apart from the yellow→red scale)
GAP_COLOUR = "#1f5fd6"


@dataclass(frozen=True)
class ArrayStyle:
    """How to colour a DE array: colormap, limits, colour-bar label and ticks."""

    cmap: object
    vmin: float
    vmax: float
    label: str
    ticks: tuple[float, ...] | None = None


def _scar_cmap(frac: float):
    from matplotlib.colors import LinearSegmentedColormap

    frac = float(np.clip(frac, 0.05, 0.95))
    return LinearSegmentedColormap.from_list(
        "de_scar_scale",
        [
            (0.0, "#d9d9d9"),
            (0.85 * frac, "#efefe0"),
            (frac, "#ffe119"),
            (frac + 0.45 * (1 - frac), "#f58220"),
            (1.0, "#9e0000"),
        ],
    )


def array_style(name: str, values=None, *, threshold: float | None = None) -> ArrayStyle | None:
    """The colour scale for a DE array by its name, or None for other arrays.

    ``*_sd``: 0 to threshold + 4 SD rounded up to an even number (default threshold 3.3: 0 to
    8 SD), yellow from the threshold up;
    ``*_iir``: 0.5 to threshold + 0.8 (default 1.32); ``scar``/``*_scar``: 0/1.
    """
    from matplotlib.colors import ListedColormap

    if name.endswith("_sd"):
        t = 3.3 if threshold is None else float(threshold)
        vmax = 2.0 * np.ceil((t + 4.0) / 2.0)  # an even number of SD: round colour-bar labels
        ticks = tuple(sorted({0.0, round(t, 2), *np.arange(2.0, vmax + 1e-9, 2.0).tolist()}))
        return ArrayStyle(
            _scar_cmap(t / vmax),
            0.0,
            vmax,
            f"DE intensity (SD above blood-pool mean; scar ≥ {t:g} SD)",
            ticks,
        )
    if name.endswith("_iir"):
        t = 1.32 if threshold is None else float(threshold)
        lo, hi = 0.5, t + 0.8
        return ArrayStyle(
            _scar_cmap((t - lo) / (hi - lo)),
            lo,
            hi,
            f"image-intensity ratio (× blood-pool mean; scar ≥ {t:g})",
        )
    if name == "scar" or name.endswith("_scar"):
        return ArrayStyle(
            ListedColormap(["#d9d9d9", "#d7301f"]),
            -0.5,
            1.5,
            f"{name} (0 healthy, 1 scar)",
            (0.0, 1.0),
        )
    return None


def _draw_rings(ax, rings, *, label_size: float = 9) -> None:
    for r in rings:
        if r.uv is None:
            continue
        for p in np.unique(r.piece):
            on = np.flatnonzero(r.piece == p)
            U = r.uv[on]
            closed = r.closed[p]
            if closed:
                U = np.vstack([U, U[:1]])
            ax.plot(U[:, 0], U[:, 1], color="k", lw=0.6, ls=(0, (2, 2)), alpha=0.8)
    k = 0
    for r in rings:
        if r.uv is None:
            continue
        for g in r.gaps:
            k += 1
            sv = _gap_indices(r, g, np.flatnonzero(r.piece == g.piece))
            U = r.uv[sv]
            ax.plot(U[:, 0], U[:, 1], color=GAP_COLOUR, lw=3.2, solid_capstyle="round")
            d = g.centre_uv - r.uv[r.piece == g.piece].mean(axis=0)  # away from the veins
            d = 11.0 * d / max(float(np.linalg.norm(d)), 1e-12)
            ax.annotate(
                f"G{k}",
                g.centre_uv,
                xytext=(d[0], d[1]),
                ha="center",
                va="center",
                textcoords="offset points",
                color=GAP_COLOUR,
                fontsize=label_size,
                weight="bold",
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
            )


def _gap_indices(ring, gap, on: np.ndarray) -> np.ndarray:
    """Ring-sample indices of a gap, in order along the ring (wrapping through the seam)."""
    S = ring.s[on]
    a, b = gap.s_mm
    if a <= b:
        return on[(S >= a - 1e-9) & (S <= b + 1e-9)]
    return np.r_[on[S >= a - 1e-9], on[S <= b + 1e-9]]


def _hatch_missing(ax, uv, F, values) -> None:
    """Hatch the triangles with a NaN vertex (no image there: outside the field of view), so
    that missing data is never read as a value."""
    from matplotlib.collections import PolyCollection

    values = np.asarray(values, dtype=np.float64)
    if values.shape[0] != uv.shape[0]:
        return
    bad = ~np.isfinite(values)[F].all(axis=1)
    if bad.any():
        ax.add_collection(
            PolyCollection(
                uv[F[bad]],
                facecolors="white",
                edgecolors="0.55",
                hatch="////",
                linewidths=0.0,
                label="no image data",
            )
        )
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)


def gap_table(rings) -> list[str]:
    """One line per gap: ``G1  left  7.5 mm  roof``."""
    lines, k = [], 0
    for r in rings:
        for g in r.gaps:
            k += 1
            where = g.region or ""
            lines.append(
                f"G{k}  {r.name:<5} {g.length_mm:5.1f} mm  {where}"
                f"{'  (at a hole / no data)' if g.at_boundary else ''}"
            )
    return lines


def plot_scar_map(
    uv,
    F,
    path,
    *,
    values,
    style: ArrayStyle,
    loops=(),
    loop_names=(),
    rings=(),
    title: str = "",
    zoom: bool | None = None,
    dpi: int = 150,
) -> Path:
    """The unfold coloured by a DE array (:func:`array_style`), holes named, rings and gaps drawn,
    a legend listing each ring's scar fraction and gaps; written as a PNG atomically.

    ``zoom`` (default: when the rings span less than half the map) adds a second panel enlarged
    on the rings: the veins of a real LA are drawn small on the unfold (README, "Veins are small on the map"), so
    their rings and gaps need it to be read.
    """
    plt = require("matplotlib.pyplot", "render", "drawing a scar map")
    from cardiac_unfold.render import save_figure
    from cardiac_unfold.render.maps import draw_map, hole_label

    uv = np.asarray(uv, dtype=np.float64)
    ring_uv = [r.uv for r in rings if r.uv is not None]
    if ring_uv:
        P = np.vstack(ring_uv)
        small = float(np.ptp(P, axis=0).max()) < 0.5 * float(np.ptp(uv, axis=0).max())
    zoom = bool(ring_uv) and (small if zoom is None else bool(zoom))
    if zoom:
        fig, (ax, az) = plt.subplots(1, 2, figsize=(15.5, 7.2), constrained_layout=True)
    else:
        fig, ax = plt.subplots(figsize=(8.6, 7.0), constrained_layout=True)
    kw = dict(
        values=np.asarray(values, dtype=np.float64),
        cmap=style.cmap,
        vmin=style.vmin,
        vmax=style.vmax,
        loops=loops,
        loop_names=loop_names,
        loop_width=1.4,
        label_size=10,
    )
    pc = draw_map(ax, uv, F, **kw)
    _hatch_missing(ax, uv, F, kw["values"])
    cb = fig.colorbar(pc, ax=ax if not zoom else [ax, az], shrink=0.75, ticks=style.ticks)
    cb.set_label(style.label)
    if rings:
        _draw_rings(ax, rings)
        txt = []
        for r in rings:
            seen = (
                f" of {100 * r.measured_length_mm / r.length_mm:.0f} % measured"
                if r.measured_length_mm < r.length_mm - 1e-6
                else ""
            )
            txt.append(
                f"{r.name} ring ({'+'.join(r.veins)}): scar {100 * r.scar_fraction:.0f} %{seen},"
                f" {len(r.gaps)} gap{'s' if len(r.gaps) != 1 else ''}"
            )
        txt += gap_table(rings)
        ax.text(
            0.01,
            0.99,
            "\n".join(txt),
            transform=ax.transAxes,
            va="top",
            ha="left",
            fontsize=8,
            family="monospace",
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.6", "alpha": 0.9},
        )
    if zoom:
        lo, hi = P.min(axis=0), P.max(axis=0)
        half = 0.5 * float(max(hi - lo)) * 1.2
        mid = 0.5 * (lo + hi)
        draw_map(az, uv, F, **{**kw, "loop_names": ()})
        _hatch_missing(az, uv, F, kw["values"])
        _draw_rings(az, rings, label_size=12)
        # enlarged, every hole is big enough to carry its name at its centre
        for lp, nm in zip(loops, loop_names):
            c = uv[lp].mean(axis=0)
            if nm and (np.abs(c - mid) < half).all():
                hole_label(az, c, nm, fontsize=12, clip_on=True)
        az.set_xlim(mid[0] - half, mid[0] + half)
        az.set_ylim(mid[1] - half, mid[1] + half)
        az.set_title("enlarged on the PV rings (dashed: ring; blue: gaps)")
        ax.add_patch(
            plt.Rectangle(mid - half, 2 * half, 2 * half, fill=False, ec="0.3", lw=0.8, ls="--")
        )
    if title:
        ax.set_title(title)
    return save_figure(fig, path, dpi=dpi)


#: the three views of Karim et al. Fig. 14: (name, camera direction, up) in frame axes
VIEWS = (
    ("posterior", "posterior", "superior"),
    ("anterior", "-posterior", "superior"),
    ("left lateral", "left", "superior"),
)


def render_scar_views(
    mesh,
    path,
    *,
    scalars: str,
    style: ArrayStyle,
    axes: dict,
    rings=(),
    labels: dict | None = None,
    mirror: bool = False,
    title: str = "",
    window_size=(1500, 560),
) -> Path:
    """Posterior, anterior and left-lateral views side by side (off-screen VTK), written as a PNG.

    ``axes``: unit vectors ``posterior``, ``left``, ``superior`` of the patient in the mesh's
    coordinates (e.g. LPS: (0, 1, 0), (1, 0, 0), (0, 0, 1); or an :class:`AtrialFrame`'s). The
    camera of the posterior view sits behind the patient, looking forward. ``labels``: names
    written just outside the surface at 3D points (e.g. the veins' ostium centroids); gaps are
    numbered G1… as in :func:`plot_scar_map`; both are hidden where the surface is in front of
    them. ``mirror``: the mesh is in a mirrored (left-handed) frame (``AtrialFrame.handedness``
    "left"): it is reflected across the plane normal to ``left`` before drawing, so that the views
    show the anatomy as in a right-handed patient frame.
    """
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    pv = require("pyvista", "render", "3D views")
    from cardiac_unfold.mesh import geometry
    from cardiac_unfold.mesh.io import to_pyvista
    from cardiac_unfold.render.views import save_screenshot

    ax = {k: np.asarray(v, float) / np.linalg.norm(v) for k, v in axes.items()}
    c = mesh.V.mean(axis=0)

    def place(X):
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        if not mirror:
            return X
        return X - 2.0 * ((X - c) @ ax["left"])[:, None] * ax["left"]

    if mirror:
        ax["left"] = -ax["left"]  # the reflected mesh has the named left veins on this side

    def axis(key: str) -> np.ndarray:
        return -ax[key[1:]] if key.startswith("-") else ax[key]

    shown = mesh.replace(V=place(mesh.V))
    poly = to_pyvista(shown)
    vals = np.asarray(mesh.point_data[scalars], dtype=np.float64)
    poly.point_data["_shown"] = vals  # NaN (no image data) drawn white
    pl = pv.Plotter(off_screen=True, shape=(1, 3), window_size=list(window_size), border=False)
    r = float(np.linalg.norm(np.ptp(mesh.V, axis=0)))
    # back faces culled: the inside of the far wall does not show through the openings (the MV,
    # the veins), which stay openings; a mesh whose faces point inward has its front culled
    cull = "back" if geometry.signed_volume(shown.V, shown.F) >= 0 else "front"
    binary = style.ticks == (0.0, 1.0)

    def outward(X, mm):  # just outside the surface, away from the chamber's centre
        X = place(X)
        d = X - c
        return X + mm * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)

    gaps = [g for ring in rings for g in ring.gaps]
    for k, (name, look_from, up) in enumerate(VIEWS):
        pl.subplot(0, k)
        pl.set_background("white")
        pl.add_mesh(
            poly,
            culling=cull,
            scalars="_shown",
            nan_color="white",
            cmap=style.cmap,
            clim=(0.0, 1.0) if binary else (style.vmin, style.vmax),
            smooth_shading=True,
            show_scalar_bar=k == 2,
            scalar_bar_args={
                "title": style.label.split(";")[0].split("(")[0].strip()
                + (" (SD)" if "SD" in style.label else ""),
                "color": "black",
                "n_labels": 2 if binary else 5,
                "fmt": "%.0f" if binary else "%.1f",
                "vertical": True,
                "position_x": 0.82,
                "position_y": 0.1,
                "height": 0.8,
                "width": 0.08,
            },
        )
        for ring in rings:
            for p in np.unique(ring.piece):
                X = place(ring.xyz[ring.piece == p])
                if ring.closed[p]:
                    X = np.vstack([X, X[:1]])
                pl.add_mesh(pv.lines_from_points(X), color="black", line_width=1.5)
            for g in ring.gaps:
                X = place(ring.xyz[_gap_indices(ring, g, np.flatnonzero(ring.piece == g.piece))])
                if X.shape[0] >= 2:
                    pl.add_mesh(pv.lines_from_points(X), color=GAP_COLOUR, line_width=7)
        for pts, names, colour in (
            (list((labels or {}).values()), list(labels or {}), "black"),
            ([g.centre_xyz for g in gaps], [f"G{i + 1}" for i in range(len(gaps))], GAP_COLOUR),
        ):
            if names:
                pl.add_point_labels(
                    outward(pts, 6.0 if colour == "black" else 2.5),
                    names,
                    font_size=14,
                    text_color=colour,
                    shape_color="white",
                    shape_opacity=0.7,
                    point_size=1,
                    show_points=False,
                )
        d = axis(look_from)
        pl.camera_position = [tuple(c + 2.0 * r * d), tuple(c), tuple(axis(up))]
        pl.add_text(name, font_size=12, color="black", position="upper_edge")
    if not np.isfinite(vals).all():
        title = f"{title}   (white: no image data)".strip()
    if title:
        pl.subplot(0, 0)
        pl.add_text(title, font_size=9, color="black", position="lower_left")
    return save_screenshot(pl, path)
