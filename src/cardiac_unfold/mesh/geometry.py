"""Geometric kernels shared by every module: one implementation of each.

All functions take ``V (n, 3) float64`` (mm, or 2D ``(n, 2)`` where stated) and ``F (m, 3) int64``
and are vectorised over faces.
"""

from __future__ import annotations

import numpy as np


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (about 2× faster than ``np.cross`` here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def corners(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three corner positions of every triangle, each ``(m, d)``: ``V[F[:, k]]`` for k = 0, 1, 2.

    ``np.take`` along axis 0 rather than fancy indexing: the same rows, about twice as fast on
    large meshes (measured: 2M triangles, 0.19 s instead of 0.40 s for the face normals)."""
    return tuple(np.take(V, F[:, k], axis=0) for k in range(3))


def face_normals(V: np.ndarray, F: np.ndarray, *, unit: bool = True) -> np.ndarray:
    """Face normals ``(m, 3)``; unnormalised ones have length twice the triangle area (mm²)."""
    a, e1, e2 = corners(V, F)
    e1 -= a
    e2 -= a
    N = _cross(e1, e2)
    if unit:
        ln = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.divide(N, ln, out=np.zeros_like(N), where=ln > 0)
    return N


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Triangle areas ``(m,)`` in mm² (3D) or signed areas for 2D ``V (n, 2)`` (positive = CCW)."""
    if V.shape[1] == 2:
        a, b, c = corners(V, F)
        b -= a
        c -= a
        return 0.5 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    return 0.5 * np.linalg.norm(face_normals(V, F, unit=False), axis=1)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(n, 3)``."""
    Nf = face_normals(V, F, unit=False)
    N = np.zeros_like(V, dtype=np.float64)
    for k in range(3):
        np.add.at(N, F[:, k], Nf)
    ln = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, ln, out=np.zeros_like(N), where=ln > 0)


def _cotangents(e: tuple[np.ndarray, ...], twice_area: np.ndarray) -> np.ndarray:
    """Corner cotangents from the edge vectors ``e_k`` opposite each corner and ``|a×b|``."""
    cots = np.empty((twice_area.shape[0], 3), dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            dot = np.einsum("ij,ij->i", e[(k + 1) % 3], e[(k + 2) % 3])
            np.divide(-dot, twice_area, out=cots[:, k])
    bad = ~(twice_area > 0)
    if bad.any():  # 0/0 -> 0, ±x/0 -> ±1e8
        cots[bad] = np.nan_to_num(cots[bad], nan=0.0, posinf=1e8, neginf=-1e8)
    np.clip(cots, -1e8, 1e8, out=cots)
    return cots


def corner_cotangents(
    V: np.ndarray, F: np.ndarray, *, twice_area: np.ndarray | None = None
) -> np.ndarray:
    """Cotangent of each triangle's interior angle at each corner, ``(m, 3)``.

    Column k is the angle at vertex ``F[:, k]``, i.e. the angle *opposite* the edge
    ``(F[:, k+1], F[:, k+2])``. ``cot = (a·b) / |a×b|`` with ``|a×b|`` = twice the triangle's
    area at every corner, so one cross product per triangle serves all three: with the edge
    vectors ``e_k`` opposite corner k (``e0 = P2 − P1``, ``e1 = P0 − P2``, ``e2 = P1 − P0``) the
    corner k has ``a·b = −e_{k+1}·e_{k+2}``. ``twice_area``: ``|a×b|`` per triangle (the norms of
    :func:`face_normals` with ``unit=False``) when already known, which saves the cross product;
    :func:`normals_and_cotangents` gives both from one gather of the corners.
    Degenerate triangles give large values clipped to ``±1e8`` so that a single sliver cannot
    poison a linear system with inf.
    """
    P0, P1, P2 = corners(V, F)
    e = (P2 - P1, P0 - P2, P1 - P0)
    if twice_area is not None:
        twice_area = np.asarray(twice_area, dtype=np.float64)
    elif V.shape[1] == 2:
        twice_area = np.abs(e[1][:, 0] * e[2][:, 1] - e[1][:, 1] * e[2][:, 0])
    else:
        twice_area = np.linalg.norm(_cross(e[1], e[2]), axis=1)
    return _cotangents(e, twice_area)


def normals_and_cotangents(
    V: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`face_normals` (``unit=False``), their norms (twice the areas, mm²) and
    :func:`corner_cotangents` of a 3D mesh from one gather of the triangles' corners (the
    same numbers as the two functions called apart, for about half the memory traffic).

    Returns
    -------
    N : (m, 3) float64, mm², length twice the triangle area
    twice_area : (m,) float64, mm²
    cot : (m, 3) float64
    """
    P0, P1, P2 = corners(V, F)
    e2 = P1 - P0  # the edges opposite corners 2, 1, 0 (as in corner_cotangents)
    e1 = P0 - P2
    e0 = P2 - P1
    N = _cross(e2, -e1)  # (P1 − P0) × (P2 − P0), as face_normals
    twice_area = np.linalg.norm(N, axis=1)
    return N, twice_area, _cotangents((e0, e1, e2), twice_area)


def edge_lengths(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Length of each triangle's edge opposite each corner, ``(m, 3)`` in mm."""
    P = corners(V, F)
    L = np.empty(F.shape, dtype=np.float64)
    for k in range(3):
        d = P[(k + 2) % 3] - P[(k + 1) % 3]
        L[:, k] = np.sqrt(np.einsum("ij,ij->i", d, d))
    return L


def surface_area(V: np.ndarray, F: np.ndarray) -> float:
    """Total area in mm²."""
    return float(face_areas(V, F).sum())


def vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas ``(n,)`` in mm²: one third of each incident triangle's area."""
    A = face_areas(V, F) / 3.0
    n = V.shape[0]
    return np.bincount(F[:, 0], A, n) + np.bincount(F[:, 1], A, n) + np.bincount(F[:, 2], A, n)


def signed_volume(V: np.ndarray, F: np.ndarray, ref=None) -> float:
    """Signed volume (mm³) of the cones from ``ref`` (default: the vertex mean) over the
    triangles; for a closed surface it is the enclosed volume, > 0 for outward normals."""
    o = V.mean(axis=0) if ref is None else np.asarray(ref, dtype=np.float64)
    a, b, c = (P - o for P in corners(V, F))
    return float(np.einsum("ij,ij->i", a, _cross(b, c)).sum() / 6.0)


def segment_centroid(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Centroid of the segments ``A[j]–B[j]`` as a wire (each weighted by its length), ``(d,)``;
    the mean of the end points when every segment has zero length."""
    ln = np.linalg.norm(B - A, axis=1)
    if ln.sum() <= 0:
        return A.mean(axis=0)
    return ((A + B) * 0.5 * ln[:, None]).sum(axis=0) / ln.sum()


def loop_centroid(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Centroid of a closed polyline (each edge weighted by its length), ``(3,)`` mm.

    Independent of how densely the loop is sampled, and rigid-motion equivariant; for a planar
    loop it lies in the loop's plane.
    """
    P = V[loop]
    return segment_centroid(P, np.roll(P, -1, axis=0))


def area_centroid(V: np.ndarray, F: np.ndarray, areas: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted centroid of the triangles ``F`` (the surface as a thin shell), ``(3,)`` mm.

    ``Σ_f A_f (a_f + b_f + c_f) / 3 / Σ_f A_f``, summed per vertex (each vertex weighted by a third
    of the area of its triangles: one ``bincount`` instead of gathering the three corners, ~10×
    faster at 1M triangles). ``areas``: :func:`face_areas` of ``F`` when already known."""
    A = face_areas(V, F) if areas is None else np.asarray(areas, dtype=np.float64)
    F = np.asarray(F)
    w = np.bincount(F.ravel(), np.repeat(A, 3), minlength=V.shape[0])
    # einsum, not w @ V: no BLAS call (its threads' start-up costs more than this sum)
    return np.einsum("i,ij->j", w, V) / (3.0 * max(float(A.sum()), np.finfo(float).tiny))


#: A 2D triangle whose |signed area| is at most this fraction of the mean |area| is degenerate:
#: it has no orientation, so it is neither a fold nor counted as one. Relative, so it means the
#: same in mm or on the unit square. Why 1e-12: the rounding error of a signed area computed
#: from coordinates of size L for a triangle of edge h is about eps·L·h, i.e. eps·sqrt(m) of the
#: mean area over m triangles (2e-13 at a million triangles); 1e-12 stays above rounding up to
#: ~2e7 triangles, whereas 1e-14 (used before) was below it from ~4 000 triangles on.
DEGENERATE_REL_AREA = 1e-12


def degenerate_faces_2d(uv: np.ndarray, F: np.ndarray, *, areas: np.ndarray | None = None) -> np.ndarray:
    """Triangles of (numerically) zero area in a 2D map ``uv (n, 2)``: ``(m,) bool``, True where
    ``|signed area| <= DEGENERATE_REL_AREA × mean |signed area|``. ``areas``: the signed 2D
    areas (:func:`face_areas` of ``uv``) when already computed."""
    a2 = face_areas(uv, F) if areas is None else np.asarray(areas)
    m = max(a2.shape[0], 1)
    mean = float(np.abs(a2).sum()) / m
    return np.abs(a2) <= DEGENERATE_REL_AREA * max(mean, np.finfo(float).tiny)


def flipped_faces(
    uv: np.ndarray, F: np.ndarray, *, orientation: float | None = None, areas: np.ndarray | None = None
) -> np.ndarray:
    """Folded triangles of a 2D map ``uv (n, 2)``: ``(m,) bool``. The one definition of a flip,
    used by every unfold's ``n_flipped`` and by :mod:`cardiac_unfold.metrics.distortion`.

    A triangle is flipped when its signed area is against the map's orientation and it is not
    degenerate (:func:`degenerate_faces_2d`: zero area has no orientation). The map's orientation
    is ``orientation`` (+1 counter-clockwise, -1 clockwise) or, by default, the sign of the total
    signed area, so a map mirrored as a whole (the endocardial view) has no folds. For a map of a
    disc whose boundary is drawn as a simple closed curve (every unfold here: the rim fixed to a
    square or a circle), the total signed area is the area the rim encloses minus the holes'
    (Green's theorem), so the default is the boundary's orientation, however many triangles fold.

    ``areas``: the signed 2D areas (:func:`face_areas` of ``uv``) when already computed.
    """
    a2 = face_areas(uv, F) if areas is None else np.asarray(areas)
    if orientation is None:
        orientation = 1.0 if a2.sum() >= 0 else -1.0
    return (a2 * orientation < 0) & ~degenerate_faces_2d(uv, F, areas=a2)


def unit(v, *, what: str | None = None, error: type[Exception] = ValueError, dim: int = 3,
         hint: str = "give a non-zero direction") -> np.ndarray:
    """``v`` scaled to unit length (along the last axis: each row of a ``(k, d)`` array).

    The one normalisation of the package. A zero or non-finite vector becomes zeros, unless
    ``what`` names it (a direction a user gave): then it must be ``dim`` finite numbers of
    non-zero length, else ``error("{what} [...] has zero length ...; {hint}")``."""
    a = np.asarray(v, dtype=np.float64)
    if what is not None:
        a = a.ravel()
        n = float(np.linalg.norm(a)) if a.shape == (dim,) and np.isfinite(a).all() else 0.0
        if not n > 1e-12:
            raise error(f"{what} {np.asarray(v).tolist()!r} has zero length or is not {dim} finite"
                        f" numbers; {hint}")
        return a / n
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=np.isfinite(n) & (n > 1e-12))


def polygon_signed_area(P: np.ndarray) -> float:
    """Signed area (shoelace) of a closed 2D polygon ``P (k, 2)``, positive when counter-clockwise."""
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def nearest_on_segments(P: np.ndarray, A: np.ndarray, B: np.ndarray):
    """Exact nearest point on a set of line segments ``A[j]–B[j]`` to each point ``P[i]``.

    Works in any dimension d. A KD-tree over the segment midpoints gives, for each point, the
    distance ``d0`` to the nearest midpoint; every segment within ``d0 + h_max`` of the point
    (``h_max`` the largest half-length) is then evaluated exactly, so no segment can be missed
    (a segment's points are within its half-length of its midpoint).

    Parameters
    ----------
    P : (k, d) float64
    A, B : (s, d) float64
        Segment ends (zero-length segments are points).

    Returns
    -------
    distance : (k,) float64
    segment : (k,) int64
        Index of the nearest segment.
    t : (k,) float64
        Position on it, 0 at ``A``, 1 at ``B``.
    """
    from scipy.spatial import cKDTree

    P = np.asarray(P, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    mid = 0.5 * (A + B)
    half = 0.5 * np.linalg.norm(B - A, axis=1)
    tree = cKDTree(mid)
    d0, _ = tree.query(P)
    cand = tree.query_ball_point(P, d0 + half.max() + 1e-12)
    cnt = np.array([len(c) for c in cand], dtype=np.int64)
    qi = np.repeat(np.arange(P.shape[0]), cnt)
    sj = np.concatenate([np.asarray(c, dtype=np.int64) for c in cand]) if qi.size else qi
    AB = B[sj] - A[sj]
    ab2 = np.einsum("ij,ij->i", AB, AB)
    t = np.clip(np.einsum("ij,ij->i", P[qi] - A[sj], AB) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(P[qi] - A[sj] - t[:, None] * AB, axis=1)
    order = np.lexsort((dist, qi))
    first = order[np.r_[True, qi[order][1:] != qi[order][:-1]]]
    return dist[first], sj[first], t[first]


def hole_fans(V: np.ndarray, loops: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Temporary fillings: one virtual vertex per loop at its centroid and a triangle fan to it.

    The fan triangles traverse each loop edge against the loop's direction, so they are oriented
    like the surface and the filled mesh is a consistently oriented topological disc (given that
    the holes were its only other boundaries). A planar hole that is star-shaped with respect to
    its centroid is filled without overlap, which keeps linear precision on flat meshes.

    Parameters
    ----------
    V : (n, 3) float64, mm
    loops : list of (k_i,) int64
        Boundary loops in surface orientation (as returned by
        :func:`cardiac_unfold.mesh.topology.boundary_loops`).

    Returns
    -------
    centres : (h, 3) float64, mm
        Virtual vertices; they get indices ``n, n + 1, ...`` in the filled mesh.
    fans : (Σ k_i, 3) int64
        Fan triangles ``(loop[i+1], loop[i], centre)``.
    """
    n = V.shape[0]
    if not loops:
        return np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)
    centres = np.array([loop_centroid(V, lp) for lp in loops])
    fans = np.concatenate(
        [
            np.stack([np.roll(lp, -1), lp, np.full(lp.size, n + h)], axis=1)
            for h, lp in enumerate(loops)
        ]
    )
    return centres, fans.astype(np.int64)
