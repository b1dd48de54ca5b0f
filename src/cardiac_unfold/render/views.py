"""3D views rendered off-screen with VTK (pyvista), written as PNG atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cardiac_unfold.mesh import Mesh, write_atomic
from cardiac_unfold.mesh.io import to_pyvista


def render_surface(
    mesh: Mesh,
    path,
    *,
    scalars: str | None = None,
    cmap: str = "viridis",
    categorical: bool = False,
    others: tuple[tuple[Mesh, str], ...] = (),
    view_up=(0.0, 0.0, 1.0),
    view_direction=(0.0, -1.0, 0.0),
    title: str = "",
    scalar_bar_title: str | None = None,
    window_size=(900, 800),
) -> Path:
    """Render ``mesh`` (optionally coloured by a point array) and ``others`` (mesh, colour) pairs.

    ``view_direction`` is the direction the camera looks along (patient frame, mm), e.g. the
    default (0, −1, 0) looks from anterior... for LPS (+y posterior) it looks from the front.
    """
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    pl = pv.Plotter(off_screen=True, window_size=list(window_size))
    pl.set_background("white")
    poly = to_pyvista(mesh)
    kw = {}
    if scalars is not None:
        kw = dict(
            scalars=scalars,
            cmap=cmap,
            categories=categorical,
            scalar_bar_args={
                "title": scalar_bar_title or scalars,
                "color": "black",
                "n_labels": 5 if not categorical else 0,
            },
        )
        if categorical:
            kw["n_colors"] = int(len(np.unique(mesh.point_data[scalars])))
    else:
        kw = dict(color="lightgray")
    pl.add_mesh(poly, smooth_shading=True, **kw)
    for other, color in others:
        pl.add_mesh(to_pyvista(other), color=color, opacity=0.45, smooth_shading=True)
    c = mesh.V.mean(axis=0)
    d = np.asarray(view_direction, dtype=float)
    d /= np.linalg.norm(d)
    r = float(np.linalg.norm(np.ptp(mesh.V, axis=0)))
    pl.camera_position = [tuple(c - 2.2 * r * d), tuple(c), tuple(view_up)]
    if title:
        pl.add_text(title, font_size=11, color="black")

    return save_screenshot(pl, path)


def save_screenshot(pl, path) -> Path:
    """Write an off-screen pyvista plotter's picture as a PNG atomically, then close it."""

    def writer(tmp: Path) -> None:
        pl.screenshot(str(tmp))

    try:
        return write_atomic(Path(path), writer)
    finally:
        pl.close()
