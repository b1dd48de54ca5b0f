"""Curved slices for the B-spline LA engine: level sets of a harmonic "height" between two poles.

The paper's contours are plane sections (:mod:`.bspline`). On an atrium whose appendage or long
vein stumps bulge across every plane of a direction (SUM's mock LA), some plane gives two loops
and the surface of curves cannot be built. The level sets of a function with exactly one minimum
and one maximum on the capped (closed, genus-0) LA are always single loops, and a harmonic
function gives that by construction:

* ``f`` solves the Laplace equation ``L f = 0`` on the capped surface with ``f = 0`` on the bottom
  (the bottom pole vertex, or the MV rim when the valve is the first contour) and ``f = 1`` on the
  top pole vertex;
* the edge weights are the cotangent weights clamped at 0 (plus 1e-6 of their mean, so the graph
  stays connected): non-negative weights make every free value a convex combination of its
  neighbours' (the discrete maximum principle), so no free vertex is a local minimum or maximum;
* a piecewise-linear function on a triangulated sphere with one minimum and one maximum has no
  saddle (Morse: #min − #saddle + #max = 2), so every level set ``f = c`` (c not a vertex value)
  is exactly one closed curve. On the disc (the MV rim as bottom) the same holds with the rim as
  the minimum.

The plane contours are the level sets of the height ``x · d``; these bend away from the bulges
instead. Levels are placed evenly by the *mean separation* of the level sets: by the coarea
formula the area between the level sets ``f`` and ``f + df`` is ``∫_{f} 1/|∇f| dl · df``, and
dividing by the level set's length ``L(f) = ∫_{f} dl`` gives the mean distance between them,
``dh = (dA/df) / (∫|∇f| dA / df) · df`` — computed from the triangles binned by their mean ``f``
(``height_table``). ``h`` runs from 0 at the bottom to ``H`` (mm) at the top, like the plane
heights it replaces.
"""

from __future__ import annotations

import numpy as np

from cardiac_unfold.errors import TopologyError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.unfold import solvers, weights

__all__ = ["harmonic_height", "height_table", "local_extrema"]

#: bins of f for the mean-separation table
_BINS = 512


def harmonic_height(V: np.ndarray, F: np.ndarray, bottom: np.ndarray, top: np.ndarray) -> np.ndarray:
    """``f`` (n,) in [0, 1]: harmonic on the closed surface ``(V, F)`` (clamped cotangent
    weights), 0 on the vertices ``bottom``, 1 on ``top`` (module docstring)."""
    n = V.shape[0]
    w = np.maximum(weights.cotangent_weights(V, F), 0.0)
    w += 1e-6 * max(float(w.mean()), 1e-12)
    L = weights.laplacian(n, F, w)
    fixed = np.zeros(n, dtype=bool)
    bottom, top = np.asarray(bottom, np.int64), np.asarray(top, np.int64)
    fixed[bottom] = fixed[top] = True
    f = np.zeros(n)
    f[top] = 1.0
    free = np.flatnonzero(~fixed)
    A = L[free][:, free]
    b = -(L[free][:, np.flatnonzero(fixed)] @ f[fixed])
    f[free] = solvers.solve(A, b, symmetric=True).X.ravel()
    return np.clip(f, 0.0, 1.0)


def local_extrema(F: np.ndarray, f: np.ndarray, n: int) -> np.ndarray:
    """Vertices whose value is strictly below, or strictly above, all their neighbours'."""
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, E[:, 0], f[E[:, 1]])
    np.minimum.at(lo, E[:, 1], f[E[:, 0]])
    np.maximum.at(hi, E[:, 0], f[E[:, 1]])
    np.maximum.at(hi, E[:, 1], f[E[:, 0]])
    return np.flatnonzero((f < lo) | (f > hi))


def height_table(V: np.ndarray, F: np.ndarray, f: np.ndarray):
    """``(f_levels, h_mm)``: the mean-separation height ``h(f)`` (mm, increasing from 0) at
    ``_BINS + 1`` values of f (module docstring)."""
    area = geometry.face_areas(V, F)
    N = geometry.face_normals(V, F)
    safe = np.where(area > 0, area, np.inf)[:, None]
    # gradient of the linear interpolant on each triangle: Σ_k f_k (N × e_k) / (2A)
    g = sum(f[F[:, k], None] * np.cross(N, V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]])
            for k in range(3)) / (2.0 * safe)
    gn = np.linalg.norm(g, axis=1)
    fm = f[F].mean(axis=1)
    edges = np.linspace(0.0, 1.0, _BINS + 1)
    b = np.clip(np.searchsorted(edges, fm, side="right") - 1, 0, _BINS - 1)
    dA = np.bincount(b, area, _BINS)
    dG = np.bincount(b, area * gn, _BINS)
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.where(dG > 0, dA / dG, 0.0) * np.diff(edges)
    h = np.r_[0.0, np.cumsum(step)]
    if not h[-1] > 0:
        raise TopologyError("the harmonic height is constant: the LA surface is degenerate")
    return edges, h
