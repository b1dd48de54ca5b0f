"""Edge weights of the linear parameterizations: cotangent, authalic (χ), mean-value, uniform.

Every weight set here is *directed*: the equation of vertex ``i`` is

.. math:: \\sum_{j \\in N(i)} w_{ij} (\\mathbf u_i - \\mathbf u_j) = 0,

and the weights are returned per triangle, six directed pairs per triangle, aligned with
:func:`halfedge_pairs` (row ``i``, column ``j``). Summing the contributions of the two triangles
that share an edge gives the weight of that edge; :func:`weight_matrix` and :func:`laplacian` do
it with one sparse conversion. Storing per-triangle contributions keeps every kernel a handful
of vectorised array operations over triangles and lets the weight sets be mixed entry by entry.

The cotangents come from :func:`cardiac_unfold.mesh.geometry.corner_cotangents` and the edge
lengths from :func:`~cardiac_unfold.mesh.geometry.edge_lengths` (one implementation of each
kernel in the project).

References
----------
.. [1] Desbrun M, Meyer M, Alliez P. Intrinsic parameterizations of surface meshes. Computer
   Graphics Forum 21(3):209-218, 2002 (cotangent and authalic weights).
.. [2] Floater MS. Mean value coordinates. Computer Aided Geometric Design 20(1):19-27, 2003.
.. [3] Tutte WT. How to draw a graph. Proc. London Math. Soc. 13:743-768, 1963.
.. [4] Karim R, et al. Surface flattening of the human left atrium and proof-of-concept
   clinical applications. Comput. Med. Imaging Graph. 38(4):251-266, 2014 (eqs. 2-7).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.mesh import geometry

#: corner pairs (row corner, column corner) of the six directed entries of a triangle, and the
#: third corner of each pair (the corner opposite the edge)
_ROW = np.array([0, 1, 2, 1, 2, 0])
_COL = np.array([1, 2, 0, 0, 1, 2])
_THIRD = 3 - _ROW - _COL


def halfedge_pairs(F: np.ndarray, *, dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the six directed entries of every triangle.

    Parameters
    ----------
    F : (m, 3) int64
    dtype : integer dtype of the result (int32 halves the memory traffic of large assemblies)

    Returns
    -------
    rows, cols : (6m,) int64 (or ``dtype``)
        Block ``b`` (entries ``b*m .. (b+1)*m - 1``) holds, for every triangle, the pair
        ``(F[:, _ROW[b]], F[:, _COL[b]])``. Every weight function returns values in this order.
    """
    F = np.asarray(F).astype(dtype, copy=False)
    return F[:, _ROW].T.ravel(), F[:, _COL].T.ravel()


def _blocks(values: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """``values[:, corner[b]]`` for each block b, flattened block-major: ``(6m,)``."""
    return np.ascontiguousarray(values[:, corner].T).ravel()


def cotangent_weights(
    V: np.ndarray, F: np.ndarray, *, cot: np.ndarray | None = None, half: bool = False
) -> np.ndarray:
    """Dirichlet-energy (harmonic) weights: ``cot α_ij + cot β_ij`` once summed over an edge.

    In triangle (i, j, k) the pair (i, j) gets ``cot θ_k``, the cotangent of the angle opposite
    the edge, so an interior edge ends with the two opposite angles of Karim et al. eq. (2).
    Symmetric (``w_ij = w_ji``); dimensionless; may be negative on obtuse triangles.

    Parameters
    ----------
    V : (n, 3) or (n, 2) float64, mm
    F : (m, 3) int64
    cot : (m, 3) float64, optional
        ``geometry.corner_cotangents(V, F)`` if already computed.
    half : bool
        Return only blocks 0–2 (one direction of each triangle edge): the weights are symmetric,
        so blocks 3–5 repeat them; what an upper-triangle assembly reads.

    Returns
    -------
    w : (6m,) float64 (``(3m,)`` with ``half``), aligned with :func:`halfedge_pairs`

    References
    ----------
    Desbrun, Meyer & Alliez 2002, eq. (3); Karim et al. 2014, eqs. (2)-(3).
    """
    cot = geometry.corner_cotangents(V, F) if cot is None else cot
    return _blocks(cot, _THIRD[:3] if half else _THIRD)


def authalic_weights(V: np.ndarray, F: np.ndarray, *, cot: np.ndarray | None = None) -> np.ndarray:
    """Authalic (χ) weights: ``(cot γ_ij + cot δ_ij) / |x_i − x_j|²`` once summed over an edge.

    γ_ij and δ_ij are the angles **at the neighbour** ``x_j`` in the two triangles sharing the edge
    (i, j): in triangle (i, j, k) the pair (i, j) gets ``cot θ_j / |x_i − x_j|²``. With this choice
    ``Σ_j w_ij (x_j − x_i)`` is the gradient, with respect to ``x_i``, of the total angle at
    ``x_i`` (Karim et al. eq. 5): it vanishes for every interior vertex of a flat mesh, which is
    the linear precision the tests check. (Taking the angles at ``x_i`` instead does not have it.)
    Not symmetric; units 1/mm²; may be negative on obtuse triangles.

    Parameters
    ----------
    V : (n, 3) or (n, 2) float64, mm
    F : (m, 3) int64
    cot : (m, 3) float64, optional
        ``geometry.corner_cotangents(V, F)`` if already computed.

    Returns
    -------
    w : (6m,) float64, 1/mm², aligned with :func:`halfedge_pairs`

    References
    ----------
    Desbrun, Meyer & Alliez 2002, §4 (χ-weights); Karim et al. 2014, eqs. (4)-(6).
    """
    if cot is None:
        cot = geometry.corner_cotangents(V, F)
    L = geometry.edge_lengths(V, F)  # column k: the edge opposite corner k
    with np.errstate(divide="ignore"):
        inv_l2 = np.where(L > 0, 1.0 / (L * L), 0.0)
    return _blocks(cot, _COL) * _blocks(inv_l2, _THIRD)


def _tan_half(cot: np.ndarray) -> np.ndarray:
    """tan(θ/2) from cot θ for θ in (0, π), without cancellation at either end."""
    s = np.sqrt(1.0 + cot * cot)  # = 1 / sin θ
    with np.errstate(divide="ignore"):
        return np.where(cot >= 0, 1.0 / (s + cot), s - cot)


def mean_value_weights(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Floater's mean-value weights: ``(tan(α⁻/2) + tan(α⁺/2)) / |x_i − x_j|`` over an edge.

    α⁻, α⁺ are the angles **at x_i** of the two triangles sharing the edge (i, j): in triangle
    (i, j, k) the pair (i, j) gets ``tan(θ_i / 2) / |x_i − x_j|``. Always positive, so with a
    convex fixed boundary the map is one-to-one (Floater 2003). Not symmetric; units 1/mm.

    Parameters
    ----------
    V : (n, 3) or (n, 2) float64, mm
    F : (m, 3) int64

    Returns
    -------
    w : (6m,) float64, 1/mm, aligned with :func:`halfedge_pairs`

    References
    ----------
    Floater MS. Mean value coordinates. CAGD 20(1):19-27, 2003, eq. (5.1).
    """
    th = _tan_half(geometry.corner_cotangents(V, F))
    L = geometry.edge_lengths(V, F)
    with np.errstate(divide="ignore"):
        inv_l = np.where(L > 0, 1.0 / L, 0.0)
    return _blocks(th, _ROW) * _blocks(inv_l, _THIRD)


def uniform_weights(F: np.ndarray) -> np.ndarray:
    """Tutte's uniform weights: 1 per interior edge (½ from each of its two triangles).

    Symmetric, positive: the barycentric (Tutte) embedding, one-to-one with a convex boundary,
    but without linear precision.

    Returns
    -------
    w : (6m,) float64, aligned with :func:`halfedge_pairs`
    """
    return np.full(6 * np.asarray(F).shape[0], 0.5)


def weight_matrix(n: int, F: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    """Sum the per-triangle entries into the sparse ``(n, n)`` matrix ``W[i, j] = w_ij``."""
    rows, cols = halfedge_pairs(F)
    return sp.csr_matrix((w, (rows, cols)), shape=(n, n))


def laplacian(n: int, F: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    """The ``(n, n)`` operator ``(L u)_i = Σ_j w_ij (u_i − u_j)``, i.e. ``diag(W 1) − W``."""
    W = weight_matrix(n, F, w)
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


WEIGHTS = {
    "cotangent": cotangent_weights,
    "authalic": authalic_weights,
    "mvc": mean_value_weights,
}

__all__ = [
    "halfedge_pairs",
    "cotangent_weights",
    "authalic_weights",
    "mean_value_weights",
    "uniform_weights",
    "weight_matrix",
    "laplacian",
]
