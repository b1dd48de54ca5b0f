"""Data transfer between a surface and points located on it (barycentric interpolation)."""

from __future__ import annotations

import numpy as np

from cardiac_unfold.errors import MeshError

__all__ = ["interpolate"]


def interpolate(values, F, face, bary) -> np.ndarray:
    """Barycentric interpolation of per-vertex values at points located in triangles.

    Linear fields are reproduced exactly (up to rounding): if ``values = V @ A + b`` then the result
    is ``point @ A + b`` for the point with these barycentrics.

    Parameters
    ----------
    values : (n, ...) array
        One row per vertex (scalars, vectors such as ``uv`` or ``V``); converted to float64.
    F : (m, 3) int64
        Triangles.
    face : (k,) int64
        Triangle of each point, −1 for a missing point (from :class:`~.locate.SurfaceLocator` or
        :class:`~.locate.PlanarLocator`).
    bary : (k, 3) float64
        Barycentric coordinates in ``F[face]``.

    Returns
    -------
    (k, ...) float64
        NaN rows where ``face`` is −1 (missing on purpose).

    Examples
    --------
    >>> import numpy as np
    >>> bary = [[0.5, 0.25, 0.25], [1, 0, 0]]
    >>> interpolate([0.0, 10.0, 20.0], [[0, 1, 2]], [0, -1], bary).tolist()
    [7.5, nan]
    """
    values = np.asarray(values, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    face = np.asarray(face, dtype=np.int64)
    bary = np.asarray(bary, dtype=np.float64)
    if values.ndim == 0:
        raise MeshError("values is a scalar; expected one row per vertex, shape (n, ...)")
    if F.ndim != 2 or F.shape[1] != 3:
        raise MeshError(f"F has shape {F.shape}; expected (m, 3) triangle indices")
    if face.ndim != 1 or bary.shape != (face.shape[0], 3):
        raise MeshError(
            f"face has shape {face.shape} and bary {bary.shape}; expected (k,) and (k, 3)"
        )
    if F.size and (F.min() < 0 or F.max() >= values.shape[0]):
        raise MeshError(
            f"F refers to vertex {int(F.max())} but values has only {values.shape[0]} rows"
        )
    if face.size and (face.max() >= F.shape[0] or face.min() < -1):
        raise MeshError(f"face has indices outside [-1, {F.shape[0]}); it does not belong to F")
    ok = face >= 0
    k = face.shape[0]
    fs = np.where(ok, face, 0)
    idx = [np.take(np.ascontiguousarray(F[:, j]), fs) for j in range(3)]
    w = [np.where(ok, bary[:, j], 0.0) for j in range(3)]
    flat = values.reshape(values.shape[0], -1)
    if flat.shape[1] <= 8:
        # a few components: 1D gathers per component are several times faster than row gathers
        out = np.empty((k, flat.shape[1]))
        for c in range(flat.shape[1]):
            col = np.ascontiguousarray(flat[:, c])
            o = np.take(col, idx[0]) * w[0]
            o += np.take(col, idx[1]) * w[1]
            o += np.take(col, idx[2]) * w[2]
            out[:, c] = o
    else:
        out = np.take(flat, idx[0], axis=0) * w[0][:, None]
        for j in (1, 2):
            out += np.take(flat, idx[j], axis=0) * w[j][:, None]
    out = out.reshape((k, *values.shape[1:]))
    if not ok.all():
        out[~ok] = np.nan
    return out
