"""Figures: matplotlib maps and bull's-eye plots (needs the ``render`` extra), 3D views (VTK)."""

import os

# Without a display, render 3D views off-screen through EGL instead of failing on X11 first.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def save_figure(fig, path, *, dpi: int = 150, tight: bool = False):
    """Write a matplotlib figure atomically (format from the suffix, PNG by default) and close it.

    The one place figures are written: a failure leaves no partial file."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    from cardiac_unfold.mesh import write_atomic

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    kw = {"bbox_inches": "tight"} if tight else {}
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi, **kw))
    finally:
        plt.close(fig)
