"""Sparse mapping points → values on every vertex of a surface, as mapping systems colour their maps.

A CARTO or EnSite study records a few hundred to a few thousand catheter points, each with a
bipolar and unipolar voltage (mV) and a local activation time (ms); the system colours its shell by
interpolating them. Three interpolants, all on a KD-tree of the points (scipy's ``cKDTree``; no
dense vertex × point matrix):

* ``nearest``: the value of the nearest point (a Voronoi colouring; exact at each point).
* ``idw``: inverse-distance weighting (Shepard) over the ``k`` nearest points within
  ``max_distance_mm``, weights 1/d^``power``; a vertex on a point takes its value. Reproduces
  constants exactly, stays within the range of its neighbours, does not reproduce linear fields.
* ``rbf``: a thin-plate-spline radial basis function with a linear polynomial term over the ``k``
  nearest points (scipy's ``RBFInterpolator``); interpolates every point exactly and reproduces
  linear fields exactly.

A vertex farther than ``max_distance_mm`` from every (valid) point gets NaN: no data, on purpose
(shown grey on the voltage maps). Points whose value is NaN (CARTO −10000) are ignored for that
array only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mesh.core import as_points

__all__ = ["PointData", "interpolate_points", "METHODS"]

METHODS = ("nearest", "idw", "rbf")


@dataclass(frozen=True)
class PointData:
    """Values interpolated onto the vertices.

    Attributes
    ----------
    values : (n,) or (n, c) float64
        In the points' unit; NaN beyond ``max_distance_mm`` or where no valid point exists.
    distance_mm : (n,) float64
        Distance from each vertex to its nearest point (any value), mm.
    method : str
    max_distance_mm : float
    """

    values: np.ndarray
    distance_mm: np.ndarray
    method: str
    max_distance_mm: float


def interpolate_points(
    V,
    points,
    values,
    *,
    method: str = "idw",
    max_distance_mm: float = 10.0,
    k: int = 8,
    power: float = 2.0,
) -> PointData:
    """Interpolate values given at sparse 3D points onto the vertices ``V``.

    Parameters
    ----------
    V : (n, 3) float64, mm
        Where to interpolate (the surface's vertices).
    points : (p, 3) float64, mm
        Mapping-point positions.
    values : (p,) or (p, c) float64
        Their values (NaN = no value, ignored per column).
    method : {"nearest", "idw", "rbf"}
    max_distance_mm : float
        Vertices farther than this from every valid point get NaN (> 0; ``inf`` for none).
    k : int
        Neighbours used by ``idw`` and ``rbf`` (≥ 1; ``rbf`` needs ≥ 4 valid points).
    power : float
        IDW exponent (> 0).

    Returns
    -------
    PointData

    Examples
    --------
    >>> import numpy as np
    >>> P = np.array([[0.0, 0, 0], [10, 0, 0]])
    >>> interpolate_points([[2.0, 0, 0], [50, 0, 0]], P, [1.0, 2.0], method="nearest").values
    array([ 1., nan])
    """
    from scipy.spatial import cKDTree

    V = as_points(V, name="V", rows="n")
    P = as_points(points, name="points", rows="p")
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim not in (1, 2) or vals.shape[0] != P.shape[0]:
        raise MeshError(
            f"values has shape {vals.shape}; expected ({P.shape[0]},) or ({P.shape[0]}, c): one row per point"
        )
    if method not in METHODS:
        raise OptionError(f"method '{method}' is unknown; expected one of {', '.join(METHODS)}")
    if not max_distance_mm > 0:
        raise OptionError(f"max_distance_mm={max_distance_mm}; expected > 0 mm (inf for no limit)")
    if int(k) != k or k < 1:
        raise OptionError(f"k={k}; expected an integer >= 1")
    if not power > 0:
        raise OptionError(f"power={power}; expected > 0")
    if P.shape[0] == 0:
        raise MeshError("points is empty: no mapping points to interpolate")
    cols = vals.reshape(vals.shape[0], -1)
    d_any, _ = cKDTree(P).query(V, k=1)
    out = np.full((V.shape[0], cols.shape[1]), np.nan)
    for j in range(cols.shape[1]):
        ok = np.isfinite(cols[:, j])
        if ok.any():
            out[:, j] = _one(
                V, P[ok], cols[ok, j], method, float(max_distance_mm), int(k), float(power)
            )
    return PointData(
        out.reshape((V.shape[0],) + vals.shape[1:]), d_any, method, float(max_distance_mm)
    )


def _one(V, P, f, method, dmax, k, power) -> np.ndarray:
    from scipy.spatial import cKDTree

    tree = cKDTree(P)
    kk = min(k, P.shape[0]) if method != "nearest" else 1
    d, i = tree.query(V, k=kk)
    d = d.reshape(V.shape[0], kk)
    i = i.reshape(V.shape[0], kk)
    far = d[:, 0] > dmax
    if method == "nearest":
        res = f[i[:, 0]]
    elif method == "idw":
        # neighbours beyond dmax do not vote; a vertex on a point takes that point's value
        with np.errstate(divide="ignore"):
            w = np.where(d <= dmax, 1.0 / d**power, 0.0)
        on = d[:, 0] == 0
        w[on] = 0.0
        w[on, 0] = 1.0
        s = w.sum(axis=1)
        res = (w * f[i]).sum(axis=1) / np.where(s > 0, s, 1.0)
    else:
        from scipy.interpolate import RBFInterpolator

        if P.shape[0] < 4:
            raise OptionError(
                f"rbf needs at least 4 valid points (a linear term in 3D); got {P.shape[0]}: use idw"
            )
        rbf = RBFInterpolator(
            P,
            f,
            neighbors=max(kk, 4) if P.shape[0] > kk else None,
            kernel="thin_plate_spline",
            degree=1,
        )
        res = np.full(V.shape[0], np.nan)
        if (~far).any():
            res[~far] = rbf(V[~far])
    return np.where(far, np.nan, res)
