"""Regular textures defined on the 3D surface, to show how the map deforms them (Karim 2014,
Figs. 4, 8, 12).

Each texture is a function of 3D position (mm), not of the mesh grid, so it is the same pattern on
any triangulation of the surface: stripes are slabs between parallel planes, the checkerboard is the
parity of a 3D cubic grid, spots are balls around the points of a cubic lattice. Evaluate them at
triangle centroids (:func:`face_texture`) and draw the triangles flat: the pattern is then exact up
to one triangle, on the 3D view and on the map alike (the paper's textures followed the mesh
vertices and broke up where the mesh was irregular, §3.3).

Examples
--------
>>> import numpy as np
>>> P = np.array([[0.5, 0, 0], [1.5, 0, 0], [2.5, 0, 0]])
>>> stripes(P, period_mm=2.0, direction=(1, 0, 0)).tolist()
[1.0, 0.0, 1.0]
"""

from __future__ import annotations

import numpy as np

from cardiac_unfold.errors import OptionError

TEXTURES = ("stripes", "checkerboard", "spots")


def _period(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"{name}={value!r}; expected a positive length in mm") from exc
    if not (np.isfinite(v) and v > 0):
        raise OptionError(f"{name}={value!r}; expected a positive length in mm")
    return v


def _points(P) -> np.ndarray:
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise OptionError(f"points have shape {P.shape}; expected (k, 3) in mm")
    return P


def stripes(P, *, period_mm: float = 8.0, direction=(1.0, 0.0, 0.0), origin=(0.0, 0.0, 0.0)):
    """Stripes: 1 where ``floor((P − origin)·d / (period/2))`` is even, else 0.

    The stripes are slabs of width ``period_mm / 2`` between planes perpendicular to the unit
    direction ``d``: on a surface of revolution about z, ``direction=(1, 0, 0)`` gives stripes
    along the axis and ``(0, 0, 1)`` rings around it.

    Parameters
    ----------
    P : (k, 3) float64, mm
    period_mm : float, mm
        One light and one dark stripe.
    direction : (3,) float
    origin : (3,) float, mm

    Returns
    -------
    (k,) float64 in {0, 1}
    """
    P = _points(P)
    w = _period(period_mm, "period_mm") / 2.0
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3,) or not np.linalg.norm(d) > 0:
        raise OptionError(f"direction={direction!r}; expected a non-zero 3D vector")
    s = (P - np.asarray(origin, dtype=np.float64)) @ (d / np.linalg.norm(d))
    return (np.floor(s / w) % 2 == 0).astype(np.float64)


def checkerboard(P, *, period_mm: float = 8.0, origin=(0.0, 0.0, 0.0)):
    """3D checkerboard: parity of the cell of a cubic grid with side ``period_mm / 2``.

    Returns
    -------
    (k,) float64 in {0, 1}
    """
    P = _points(P)
    w = _period(period_mm, "period_mm") / 2.0
    c = np.floor((P - np.asarray(origin, dtype=np.float64)) / w).astype(np.int64)
    return (c.sum(axis=1) % 2 == 0).astype(np.float64)


def spots(P, *, spacing_mm: float = 10.0, radius_mm: float = 2.5, origin=(0.0, 0.0, 0.0)):
    """Spots: 1 within ``radius_mm`` of the nearest point of a cubic lattice (spacing
    ``spacing_mm``), else 0. Where the surface cuts a ball it shows a round spot.

    Returns
    -------
    (k,) float64 in {0, 1}
    """
    P = _points(P)
    s = _period(spacing_mm, "spacing_mm")
    r = _period(radius_mm, "radius_mm")
    if r >= s / 2:
        raise OptionError(
            f"radius_mm={r:g} must be below half the spacing ({s / 2:g} mm) so spots stay apart"
        )
    Q = P - np.asarray(origin, dtype=np.float64)
    d = np.linalg.norm(Q - s * np.round(Q / s), axis=1)
    return (d <= r).astype(np.float64)


def texture(name: str, P, **options) -> np.ndarray:
    """Evaluate texture ``name`` (one of :data:`TEXTURES`) at points ``P (k, 3)`` mm."""
    funcs = {"stripes": stripes, "checkerboard": checkerboard, "spots": spots}
    if name not in funcs:
        raise OptionError(f"unknown texture {name!r}; use one of {', '.join(TEXTURES)}")
    return funcs[name](P, **options)


def face_texture(V, F, name: str, **options) -> np.ndarray:
    """Texture ``name`` evaluated at each triangle's centroid, ``(m,) float64`` in {0, 1}."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    C = (V[F[:, 0]] + V[F[:, 1]] + V[F[:, 2]]) / 3.0
    return texture(name, C, **options)


def subdivide(V, F, uv=None, *, levels: int = 1):
    """Midpoint subdivision (each triangle into 4, ``levels`` times), for drawing textures finer
    than the mesh. Edge midpoints are shared, so the result is a proper mesh; the map is affine on
    every triangle, so ``uv`` of the new vertices is exact.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    uv : (n, 2) float64, optional
    levels : int, ≥ 0

    Returns
    -------
    V2 : (n', 3) float64, F2 : (4^levels·m, 3) int64, uv2 : (n', 2) float64 or None
        The original vertices come first; sub-triangle 4f..4f+3 lie in triangle f (per level).
    """
    from cardiac_unfold.mesh.topology import edge_topology

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    U = None if uv is None else np.asarray(uv, dtype=np.float64)
    for _ in range(int(levels)):
        topo = edge_topology(F)
        n = V.shape[0]
        E = topo.edges
        V = np.concatenate([V, 0.5 * (V[E[:, 0]] + V[E[:, 1]])])
        if U is not None:
            U = np.concatenate([U, 0.5 * (U[E[:, 0]] + U[E[:, 1]])])
        mid = n + topo.half_to_edge.reshape(-1, 3)  # midpoint of edges (v0v1, v1v2, v2v0)
        a, b, c = F[:, 0], F[:, 1], F[:, 2]
        ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
        F = np.stack(
            [
                np.stack([a, ab, ca], 1),
                np.stack([ab, b, bc], 1),
                np.stack([ca, bc, c], 1),
                np.stack([ab, bc, ca], 1),
            ],
            axis=1,
        ).reshape(-1, 3)
    return V, F, U


def auto_period_mm(V, F, *, n_periods: float = 8.0) -> float:
    """A texture period that puts about ``n_periods`` periods across the surface: its bounding-box
    diagonal / n_periods, rounded to 0.5 mm."""
    V = np.asarray(V, dtype=np.float64)
    diag = float(np.linalg.norm(np.ptp(V[np.unique(np.asarray(F))], axis=0)))
    return max(0.5, round(2.0 * diag / n_periods) / 2.0)


__all__ = [
    "TEXTURES",
    "stripes",
    "checkerboard",
    "spots",
    "texture",
    "face_texture",
    "subdivide",
    "auto_period_mm",
]
