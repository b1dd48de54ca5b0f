"""Figures: matplotlib maps and bull's-eye plots (needs the ``render`` extra), 3D views (VTK)."""

import os

# Without a display, render 3D views off-screen through EGL instead of failing on X11 first.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
