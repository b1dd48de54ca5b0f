"""Electroanatomical maps on the unfold in the colours cardiologists read on CARTO and EnSite.

Conventions (the mapping systems' defaults, as used in clinical LA voltage mapping):

* **bipolar voltage** (``bipolar_mV``, ``micro_bipolar_mV``): fixed thresholds 0.5 mV (below:
  red, "scar/low voltage") and 1.5 mV (above: purple, "healthy"); between them the rainbow red →
  yellow → green → cyan → blue → purple. Colour bar with both ends marked.
* **unipolar voltage** (``unipolar_mV``): the same rainbow over the 5th–95th percentile of the
  map (no single clinical threshold for the LA), ends saturated red / purple.
* **LAT** (``lat_ms``): rainbow red = earliest → purple = latest over the map's range, with
  isochrones every ``isochrone_ms`` (default 10 ms) drawn as thin black lines.
* **no data** (NaN: CARTO −10000, or beyond the interpolation distance): grey. A triangle with a
  vertex without data is grey; the others are Gouraud-shaded.
* PV / LAA / MV loops outlined in black and named (reusing :mod:`cardiac_unfold.render.maps`).
* Catheter positions: markers (filled in contact, hollow otherwise) and the trace as a line that
  fades from transparent (oldest) to opaque (newest).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import OptionError, require

__all__ = [
    "ClinicalScale",
    "clinical_scale",
    "draw_clinical_map",
    "plot_clinical_map",
    "CLINICAL_ARRAYS",
    "draw_traces",
    "BIPOLAR_LOW_MV",
    "BIPOLAR_HIGH_MV",
]

BIPOLAR_LOW_MV = 0.5
BIPOLAR_HIGH_MV = 1.5
NO_DATA_GREY = "0.62"
#: point arrays with a clinical colour convention
CLINICAL_ARRAYS = ("bipolar_mV", "micro_bipolar_mV", "unipolar_mV", "lat_ms")


@dataclass(frozen=True)
class ClinicalScale:
    """How one array is coloured: ``vmin``/``vmax`` in the array's unit, the label, isochrone step
    (ms, LAT only; 0 = none) and ``kind`` (``bipolar``, ``unipolar``, ``lat``)."""

    kind: str
    vmin: float
    vmax: float
    label: str
    isochrone_ms: float = 0.0


def clinical_scale(
    name: str,
    values,
    *,
    low_mV: float = BIPOLAR_LOW_MV,
    high_mV: float = BIPOLAR_HIGH_MV,
    isochrone_ms: float = 10.0,
) -> ClinicalScale:
    """The clinical colour scale of point array ``name`` (one of :data:`CLINICAL_ARRAYS`)."""
    v = np.asarray(values, dtype=np.float64)
    fin = v[np.isfinite(v)]
    if name in ("bipolar_mV", "micro_bipolar_mV"):
        if not 0 <= low_mV < high_mV:
            raise OptionError(f"bipolar thresholds {low_mV}/{high_mV} mV; expected 0 <= low < high")
        return ClinicalScale(
            "bipolar",
            low_mV,
            high_mV,
            f"bipolar voltage (mV); < {low_mV:g} red, > {high_mV:g} purple",
        )
    if name == "unipolar_mV":
        lo, hi = np.percentile(fin, [5, 95]) if fin.size else (0.0, 1.0)
        return ClinicalScale(
            "unipolar", float(lo), float(max(hi, lo + 1e-6)), "unipolar voltage (mV)"
        )
    if name == "lat_ms":
        lo, hi = (fin.min(), fin.max()) if fin.size else (0.0, 1.0)
        return ClinicalScale(
            "lat",
            float(lo),
            float(max(hi, lo + 1e-6)),
            f"LAT (ms), red early → purple late; isochrones {isochrone_ms:g} ms",
            isochrone_ms,
        )
    raise OptionError(f"no clinical colour scale for '{name}'; known: {', '.join(CLINICAL_ARRAYS)}")


def _rainbow():
    """Red → yellow → green → cyan → blue → purple (gist_rainbow up to 0.86, violet), grey for NaN."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    rgba = colormaps["gist_rainbow"](np.linspace(0.0, 0.86, 256))
    return ListedColormap(rgba, name="clinical").with_extremes(
        under=rgba[0], over=rgba[-1], bad=NO_DATA_GREY
    )


def draw_clinical_map(
    ax, uv, F, values, scale: ClinicalScale | None, *, loops=(), loop_names=(), traces=()
):
    """Draw ``values`` (per vertex) on the map into ``ax`` with ``scale``; returns the mappable
    (None when ``scale`` is None: the map is drawn light grey, e.g. under catheter traces).

    ``traces``: catheter traces for :func:`draw_traces`.
    """
    import matplotlib.tri as mtri
    from matplotlib.colors import ListedColormap

    from cardiac_unfold.render.maps import _label_loops

    uv = np.asarray(uv, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    v = np.full(uv.shape[0], np.nan) if values is None else np.asarray(values, dtype=np.float64)
    ok_f = np.isfinite(v[F]).all(axis=1) if scale is not None else np.zeros(F.shape[0], bool)
    nodata = NO_DATA_GREY if scale is not None else "0.88"  # no scale: a plain light-grey map
    cmap = _rainbow()
    if (~ok_f).any():
        ax.tripcolor(
            mtri.Triangulation(uv[:, 0], uv[:, 1], F[~ok_f]),
            facecolors=np.zeros((~ok_f).sum()),
            cmap=ListedColormap([nodata]),
            edgecolors="none",
        )
    pc = None
    if ok_f.any():
        tri = mtri.Triangulation(uv[:, 0], uv[:, 1], F[ok_f])
        vv = np.where(np.isfinite(v), v, 0.0)  # only finite triangles are drawn
        pc = ax.tripcolor(tri, vv, shading="gouraud", cmap=cmap, vmin=scale.vmin, vmax=scale.vmax)
        if scale.isochrone_ms > 0:
            levels = np.arange(
                np.ceil(scale.vmin / scale.isochrone_ms) * scale.isochrone_ms,
                scale.vmax,
                scale.isochrone_ms,
            )
            if levels.size:
                ax.tricontour(tri, vv, levels=levels, colors="k", linewidths=0.5)
    if (
        pc is None and scale is not None
    ):  # nothing to colour: a mappable for the colour bar all the same
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        pc = ScalarMappable(norm=Normalize(scale.vmin, scale.vmax), cmap=cmap)
    for lp in loops or ():
        P = uv[np.r_[lp, lp[:1]]]
        ax.plot(P[:, 0], P[:, 1], color="k", lw=1.4)
    _label_loops(ax, uv, loops or (), loop_names or (), fontsize=10)
    if traces:
        draw_traces(ax, traces)
    ax.set_aspect("equal")
    ax.set_xlabel("u (mm)")
    ax.set_ylabel("v (mm)")
    return pc


def draw_traces(ax, traces):
    """Catheter traces on the map: each ``(uv (k, 2), in_contact (k,) bool)`` in time order, a line
    fading from transparent (oldest) to black (newest), filled markers where in contact, hollow
    where not, a star at each trace's latest position."""
    from matplotlib.collections import LineCollection

    first = True
    for tuv, contact in traces:
        P = np.asarray(tuv, dtype=np.float64)
        c = np.asarray(contact, dtype=bool)
        ok = np.isfinite(P).all(axis=1)
        P, c = P[ok], c[ok]
        if not len(P):
            continue
        if len(P) >= 2:
            seg = np.stack([P[:-1], P[1:]], axis=1)
            colors = np.zeros((len(seg), 4))
            colors[:, 3] = np.linspace(0.1, 1.0, len(seg))
            ax.add_collection(LineCollection(seg, colors=colors, linewidths=1.6))
        lab = first
        ax.plot(
            P[c, 0],
            P[c, 1],
            "o",
            ms=5,
            mfc="k",
            mec="w",
            mew=0.8,
            ls="none",
            label="catheter, in contact" if lab else None,
        )
        ax.plot(
            P[~c, 0],
            P[~c, 1],
            "o",
            ms=5,
            mfc="none",
            mec="k",
            mew=1.0,
            ls="none",
            label="catheter, not in contact" if lab else None,
        )
        ax.plot(
            *P[-1],
            marker="*",
            ms=14,
            mfc="w",
            mec="k",
            ls="none",
            label="latest position" if lab else None,
        )
        first = False


def plot_clinical_map(
    uv,
    F,
    path,
    *,
    values,
    name: str | None,
    loops=(),
    loop_names=(),
    traces=(),
    title: str = "",
    low_mV: float = BIPOLAR_LOW_MV,
    high_mV: float = BIPOLAR_HIGH_MV,
    isochrone_ms: float = 10.0,
    zoom_mm: float | None = None,
    dpi: int = 150,
) -> Path:
    """Draw a clinical map of point array ``name`` (see the module docstring) and write a PNG
    atomically. ``uv`` (n, 2) mm, ``F`` (m, 3), ``values`` (n,) in the array's unit; ``name``
    None draws the map grey (catheter traces only); ``zoom_mm`` crops the view to the traces'
    extent plus this margin (mm)."""
    plt = require("matplotlib.pyplot", "render", "drawing a voltage map")
    scale = None
    if name is not None:
        scale = clinical_scale(
            name, values, low_mV=low_mV, high_mV=high_mV, isochrone_ms=isochrone_ms
        )
    fig, ax = plt.subplots(figsize=(7.6, 6.4), constrained_layout=True)
    pc = draw_clinical_map(
        ax, uv, F, values, scale, loops=loops, loop_names=loop_names, traces=traces
    )
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    if scale is not None:
        cb = fig.colorbar(
            pc, ax=ax, shrink=0.8, extend="both" if scale.kind != "lat" else "neither"
        )
        cb.set_label(scale.label)
        handles.append(Patch(color=NO_DATA_GREY, label="no data"))
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.85)
    pts = [np.asarray(t[0], dtype=np.float64) for t in traces]
    pts = np.concatenate(pts) if pts else np.empty((0, 2))
    pts = pts[np.isfinite(pts).all(axis=1)]
    if zoom_mm is not None and len(pts):
        lo, hi = pts.min(axis=0) - zoom_mm, pts.max(axis=0) + zoom_mm
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        for txt in ax.texts:  # hole names outside the zoomed view are not drawn
            txt.set_clip_on(True)
    if title:
        ax.set_title(title)
    from cardiac_unfold.render import save_figure

    return save_figure(fig, path, dpi=dpi)
