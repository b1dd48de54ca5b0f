"""Helpers shared by the tests: CLI assertions, independent truths, figure content (importable:
pytest puts ``tests/`` on the path)."""

from __future__ import annotations


def one_error_line(capsys) -> str:
    """The CLI contract for user errors: exactly one stderr line, starting ``error: ``."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: "), err
    return err[0]


# ---------------------------------------------------------------------------------------------
# independent truths
# Cerqueira et al. 2002 (Circulation 105:539), Fig. 1, in the bull's-eye display: base at
# radius 1, rings cut at 1/3 and 2/3, anterior at 12 o'clock, septum at 9, inferior at 6,
# lateral at 3; angles in degrees counter-clockwise from 3 o'clock. Basal and mid rings: six 60°
# sectors, segment 1/7 (anterior) from 60° to 120°; apical ring: four 90° sectors, segment 13
# (anterior) from 45° to 135°. Written out by hand from the paper, not from the module.
AHA_PAPER = {  # segment: (r_min, r_max, phi_start, phi_end)
    1: (2 / 3, 1.0, 60, 120),  # basal anterior
    2: (2 / 3, 1.0, 120, 180),  # basal anteroseptal
    3: (2 / 3, 1.0, 180, 240),  # basal inferoseptal
    4: (2 / 3, 1.0, 240, 300),  # basal inferior
    5: (2 / 3, 1.0, 300, 360),  # basal inferolateral
    6: (2 / 3, 1.0, 0, 60),  # basal anterolateral
    7: (1 / 3, 2 / 3, 60, 120),  # mid anterior
    8: (1 / 3, 2 / 3, 120, 180),  # mid anteroseptal
    9: (1 / 3, 2 / 3, 180, 240),  # mid inferoseptal
    10: (1 / 3, 2 / 3, 240, 300),  # mid inferior
    11: (1 / 3, 2 / 3, 300, 360),  # mid inferolateral
    12: (1 / 3, 2 / 3, 0, 60),  # mid anterolateral
    13: (0.0, 1 / 3, 45, 135),  # apical anterior
    14: (0.0, 1 / 3, 135, 225),  # apical septal
    15: (0.0, 1 / 3, 225, 315),  # apical inferior
    16: (0.0, 1 / 3, 315, 405),  # apical lateral
}
AHA_CAP = 1 / 16  # the 17-segment apex cap radius the tests use (the module's default)


def aha_paper(segments: int) -> dict:
    """The table for 16 or 17 segments: in the 17-segment model the apical ring starts at the
    cap and segment 17 (apex) is the disc r < cap."""
    if segments == 16:
        return dict(AHA_PAPER)
    t = {k: ((AHA_CAP, *v[1:]) if k >= 13 else v) for k, v in AHA_PAPER.items()}
    t[17] = (0.0, AHA_CAP, 0, 360)
    return t


# ---------------------------------------------------------------------------------------------
# figure content: what a reader of the PNG sees at a point of the data


def capture_figures(monkeypatch) -> list:
    """Record ``(figure, dpi, tight)`` of every figure written through
    :func:`cardiac_unfold.render.save_figure` (the one place figures are written), so a test can
    map data coordinates to pixels of the PNG that was actually written."""
    import cardiac_unfold.render as render

    seen = []
    original = render.save_figure

    def spy(fig, path, *, dpi=150, tight=False):
        seen.append((fig, dpi, tight))
        return original(fig, path, dpi=dpi, tight=tight)

    monkeypatch.setattr(render, "save_figure", spy)
    return seen


def png_rgb(path):
    """The PNG as an (h, w, 3) int array of 0–255 RGB."""
    import numpy as np
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).astype(int)


def canvas_rgb(fig):
    """The figure drawn by Agg at its own dpi, as an (h, w, 3) int array (no cropping)."""
    import numpy as np

    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)


def pixels_at(img, ax, xy, *, scale: float = 1.0):
    """RGB of ``img`` at data points ``xy`` (k, 2) of ``ax``. ``img`` is the figure drawn at
    ``scale`` × its dpi without cropping (a PNG written at dpi d of a figure of dpi f: d / f)."""
    import numpy as np

    d = ax.transData.transform(np.atleast_2d(np.asarray(xy, dtype=float))) * scale
    h, w = img.shape[:2]
    col = np.clip(np.floor(d[:, 0]).astype(int), 0, w - 1)
    row = np.clip(np.floor(h - d[:, 1]).astype(int), 0, h - 1)
    return img[row, col]


def rgb255(colour):
    """A matplotlib colour (name, hex or RGB(A) floats) as 0–255 RGB ints."""
    import numpy as np
    from matplotlib.colors import to_rgb

    return np.round(np.asarray(to_rgb(colour)) * 255).astype(int)


def close_to(pixels, colour, tol: int = 6):
    """Per pixel: every channel within ``tol`` (0–255) of ``colour`` (broadcast, (k, 3) or (3,))."""
    import numpy as np

    return (np.abs(np.asarray(pixels) - np.asarray(colour)) <= tol).all(axis=-1)
