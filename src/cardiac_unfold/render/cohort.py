"""The figure of a cohort's group maps: mean, SD, frequency and coverage, side by side."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: units of the arrays the package writes (colour-bar labels); others: --units, or none
KNOWN_UNITS = {
    "scar": "0/1",
    "de_scar": "0/1",
    "de_sd": "SD above blood pool",
    "de_iir": "IIR",
    "de_intensity": "a.u.",
}


def array_unit(name: str) -> str:
    """The unit of a point array from its name: :data:`KNOWN_UNITS`, else a ``_mV``/``_ms``/``_mm``
    suffix, else ''."""
    if name in KNOWN_UNITS:
        return KNOWN_UNITS[name]
    for suffix in ("mV", "ms", "mm"):
        if name.endswith("_" + suffix):
            return suffix
    return ""


def _outline(ax, gm) -> None:
    """Holes and borders: template circles, or where fewer than half the cases cover the map;
    the AHA segments on the bull's-eye."""
    from cardiac_unfold.render.maps import hole_label

    ext = (gm.x[0], gm.x[-1], gm.y[0], gm.y[-1])
    half = gm.n >= 0.5 * gm.n_cases
    if gm.frame == "bullseye":
        from cardiac_unfold.render.bullseye import segment_outline_paths

        for p in segment_outline_paths():
            ax.plot(p[:, 0], p[:, 1], color="k", lw=0.6)
        for name, (x, y), ha in (("anterior", (0, 1.04), "center"), ("inferior", (0, -1.1), "center"),
                                 ("septal", (-1.04, 0), "right"), ("lateral", (1.04, 0), "left")):
            ax.text(x, y, name, ha=ha, va="center", fontsize=7)
        return
    ax.contour(gm.x, gm.y, half.astype(float), levels=[0.5], colors="k", linewidths=0.9,
               extent=ext)
    if gm.template:
        t = np.linspace(0, 2 * np.pi, 121)
        for (cu, cv), r in gm.template.values():
            ax.plot(cu + r * np.cos(t), cv + r * np.sin(t), color="k", lw=0.6, ls="--")
    for name, c in gm.holes.items():
        hole_label(ax, c, name, fontsize=7)
    if gm.domain == "square":
        ax.plot([0, 1, 1, 0, 0], [0, 0, 1, 1, 0], color="k", lw=1.2)


def plot_group_maps(gm, path, *, units: str | None = None, title: str | None = None,
                    dpi: int = 150) -> Path:
    """Draw a :class:`~cardiac_unfold.cohort.group.GroupMaps` as four panels (mean, SD,
    frequency in % of cases, cases covering each pixel), each with a labelled colour bar."""
    from cardiac_unfold.errors import require

    plt = require("matplotlib.pyplot", "render", "group-map figures")
    from cardiac_unfold.render import save_figure

    unit = array_unit(gm.array) if units is None else units
    u = f" ({unit})" if unit else ""
    op = "<" if gm.below else ">"
    fig, axes = plt.subplots(2, 2, figsize=(10.5, 10))
    ext = (gm.x[0] - 0.5 * (gm.x[1] - gm.x[0]), gm.x[-1] + 0.5 * (gm.x[1] - gm.x[0]),
           gm.y[0] - 0.5 * (gm.y[1] - gm.y[0]), gm.y[-1] + 0.5 * (gm.y[1] - gm.y[0]))
    binary = unit == "0/1"
    panels = (
        ("mean", gm.mean, "viridis", (0, 1) if binary else (None, None),
         f"mean {gm.array}{u}", f"cohort mean of {gm.array}"),
        ("sd", gm.sd, "magma", (0, 0.5) if binary else (0, None),
         f"SD of {gm.array}{u}", "standard deviation between cases"),
        ("frequency", 100 * gm.frequency, "YlOrRd", (0, 100),
         f"% of cases with {gm.array} {op} {gm.threshold:g}{(' ' + unit) if unit and not binary else ''}",
         f"frequency: {gm.array} {op} {gm.threshold:g}"),
        ("n", np.where(gm.n > 0, gm.n, np.nan).astype(float), "Blues", (0, gm.n_cases),
         "cases covering the point", f"coverage (of {gm.n_cases} cases)"),
    )
    for ax, (_, img, cmap, (vmin, vmax), cbl, ttl) in zip(axes.ravel(), panels):
        cm = plt.get_cmap(cmap).with_extremes(bad="0.88")
        im = ax.imshow(img, origin="lower", extent=ext, cmap=cm, vmin=vmin, vmax=vmax,
                       interpolation="nearest")
        _outline(ax, gm)
        cb = fig.colorbar(im, ax=ax, shrink=0.82)
        cb.set_label(cbl)
        ax.set_title(ttl, fontsize=10)
        ax.set_aspect("equal")
        if gm.frame == "bullseye":
            ax.set_axis_off()
        else:
            ax.set_xlabel("u (fraction of the side)" if gm.domain == "square" else "u (fraction of the radius)")
            ax.set_ylabel("v")
    where = {
        "template": "LA template layout (veins and LAA on fixed circles, dashed)",
        "standard": "LA standard layout (left veins left, superior up)\nholes outlined where fewer"
        " than half the cases have map",
        "bullseye": "LV AHA bull's-eye",
    }[gm.frame]
    fig.suptitle(
        title or f"{gm.array}: group maps of n = {gm.n_cases} cases\n{where}; seen from outside"
        f" (epi){', the border is the MV rim' if gm.frame != 'bullseye' else ''}; grey: no data"
        f" (fewer than {gm.min_cases} cases)",
        fontsize=11,
    )
    return save_figure(fig, path, dpi=dpi, tight=True)
