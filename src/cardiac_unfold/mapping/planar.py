"""Which triangle of a 2D map contains a 2D point, with barycentric coordinates
(:class:`PlanarLocator`, one-off :func:`locate_planar`).

Moved from :mod:`cardiac_unfold.mapping.locate` (which re-exports every name).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mapping import THREADS as _THREADS
from cardiac_unfold.mesh.core import as_faces, as_points, as_uv
from cardiac_unfold.mesh.geometry import face_areas


@dataclass(frozen=True)
class PlanarHit:
    """Triangles of a 2D map containing 2D points.

    Attributes
    ----------
    face : (k,) int64
        Triangle containing the point; −1 outside the map (outside its boundary or in a hole).
    bary : (k, 3) float64
        Barycentric coordinates in ``F[face]``; NaN where ``face`` is −1.
    """

    face: np.ndarray
    bary: np.ndarray


# ------------------------------------------------------------------------------------------------
class PlanarLocator:
    """Which triangle of a 2D map contains each 2D point, with barycentric coordinates.

    A uniform grid of square buckets over the map's bounding box; each bucket lists the triangles
    whose bounding box overlaps it (CSR arrays, built vectorised). A query is tested against the
    triangles of its bucket only. Triangles of either orientation are accepted; triangles of zero
    area in 2D are skipped (they contain no point uniquely).

    Parameters
    ----------
    uv : (n, 2) float64
        Map coordinates of each vertex (any unit).
    F : (m, 3) int64
    tol : float
        A point is in a triangle when every barycentric coordinate is ≥ −tol (dimensionless), so
        points on a shared edge or a vertex are found despite rounding. Default 1e-12.

    Examples
    --------
    >>> import numpy as np
    >>> uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    >>> loc = PlanarLocator(uv, [[0, 1, 2], [1, 3, 2]])
    >>> hit = loc.locate([[0.25, 0.25], [0.9, 0.8], [2.0, 0.0]])
    >>> hit.face.tolist()
    [0, 1, -1]
    >>> hit.bary[0].round(12).tolist()
    [0.5, 0.25, 0.25]
    """

    def __init__(self, uv, F, *, tol: float = 1e-12, bucket_factor: float = 2.0):
        try:
            n = int(np.shape(uv)[0]) if np.ndim(uv) == 2 else -1
        except (TypeError, ValueError):
            n = -1
        uv = as_uv(uv, n if n >= 0 else 0)
        F = as_faces(F, n)
        if not (tol >= 0):
            raise OptionError(f"tol={tol!r}; expected a small non-negative number such as 1e-12")
        self.uv = uv
        self.F = F
        self.tol = float(tol)
        area = face_areas(uv, F)  # signed, 2D (positive = counter-clockwise)
        keep = np.isfinite(area) & (area != 0)  # zero-area triangles contain no point uniquely
        fid = np.flatnonzero(keep)
        a, b, c = uv[F[fid, 0]], uv[F[fid, 1]], uv[F[fid, 2]]
        e1, e2 = b - a, c - a
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        # (l1, l2) = M (p - a),  M = inverse of [e1 e2]
        self._cols = tuple(
            np.ascontiguousarray(x)
            for x in (
                a[:, 0],
                a[:, 1],
                e2[:, 1] / det,
                -e2[:, 0] / det,
                -e1[:, 1] / det,
                e1[:, 0] / det,
            )
        )
        self._fid = fid
        tri = np.stack([a, b, c], axis=1)
        lo = tri.min(axis=1)
        hi = tri.max(axis=1)
        if fid.size == 0:
            raise MeshError(
                "the 2D map has no triangle of non-zero area; is the uv array all zeros?"
            )
        self._origin = lo.min(axis=0)
        ext = np.maximum(hi.max(axis=0) - self._origin, 1e-300)
        # about ``bucket_factor`` buckets per triangle: with the usual triangles of similar size a
        # bucket then overlaps a few triangle bounding boxes
        nb = max(1.0, bucket_factor * fid.size)
        h = float(np.sqrt(ext[0] * ext[1] / nb)) if ext.min() > 0 else float(ext.max() / nb)
        h = max(h, float(ext.max()) / 4096.0, 1e-300)
        self._h = h
        self._shape = (int(ext[0] // h) + 1, int(ext[1] // h) + 1)
        i0 = self._cell(lo)
        i1 = self._cell(hi)
        wx = i1[:, 0] - i0[:, 0] + 1
        wy = i1[:, 1] - i0[:, 1] + 1
        cnt = wx * wy
        tot = int(cnt.sum())
        tri_of = np.repeat(np.arange(fid.size), cnt)
        start = np.cumsum(cnt) - cnt
        t = np.arange(tot) - np.repeat(start, cnt)
        cx = i0[tri_of, 0] + t % wx[tri_of]
        cy = i0[tri_of, 1] + t // wx[tri_of]
        cell = cx * self._shape[1] + cy
        order = np.argsort(cell, kind="stable")
        self._items = tri_of[order].astype(np.int64)
        counts = np.bincount(cell, minlength=self._shape[0] * self._shape[1])
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def _cell(self, P: np.ndarray) -> np.ndarray:
        ij = np.floor((P - self._origin) / self._h).astype(np.int64)
        return np.minimum(np.maximum(ij, 0), np.array(self._shape) - 1)

    def locate(self, uv_points) -> PlanarHit:
        """Triangle containing each 2D point and its barycentric coordinates.

        Parameters
        ----------
        uv_points : (k, 2) float64
            In the unit of the map.

        Returns
        -------
        PlanarHit
            ``face`` −1 (and NaN barycentrics) for points outside the map or in a hole.
        """
        P = as_points(uv_points, 2, name="uv_points")
        k = P.shape[0]
        face = np.full(k, -1, dtype=np.int64)
        bary = np.full((k, 3), np.nan)
        chunk = 1 << 15

        def work(s: int) -> None:
            sl = slice(s, min(k, s + chunk))
            face[sl], bary[sl] = self._locate_chunk(P[sl])

        starts = range(0, k, chunk)
        if _THREADS > 1 and len(starts) > 1:
            with ThreadPoolExecutor(_THREADS) as pool:  # numpy releases the GIL; disjoint rows
                list(pool.map(work, starts))
        else:
            for s in starts:
                work(s)
        return PlanarHit(face=face, bary=bary)

    def _locate_chunk(self, P: np.ndarray):
        n = P.shape[0]
        face = np.full(n, -1, dtype=np.int64)
        bary = np.full((n, 3), np.nan)
        nx, ny = self._shape
        gx = (P[:, 0] - self._origin[0]) / self._h
        gy = (P[:, 1] - self._origin[1]) / self._h
        # inside the grid; a point exactly on its far edge belongs to the last bucket
        q = np.flatnonzero((gx >= 0) & (gy >= 0) & (gx <= nx) & (gy <= ny))
        if q.size == 0:
            return face, bary
        ix = np.minimum(np.take(gx, q).astype(np.int64), nx - 1)
        iy = np.minimum(np.take(gy, q).astype(np.int64), ny - 1)
        cell = ix * ny + iy
        st = np.take(self._indptr, cell)
        cnt = np.take(self._indptr, cell + 1) - st
        has = cnt > 0
        if not has.all():
            q, st, cnt = q[has], st[has], cnt[has]
        if q.size == 0:
            return face, bary
        # (query, triangle) pairs of each query's bucket, queries in order
        tot = int(cnt.sum())
        seg = np.cumsum(cnt) - cnt
        pq = np.repeat(np.arange(q.size), cnt)
        item = np.take(self._items, np.arange(tot) + np.repeat(st - seg, cnt))
        ax, ay, m00, m01, m10, m11 = (np.take(col, item) for col in self._cols)
        px = np.take(np.take(P[:, 0], q), pq) - ax
        py = np.take(np.take(P[:, 1], q), pq) - ay
        l1 = m00 * px
        l1 += m01 * py
        l2 = m10 * px
        l2 += m11 * py
        l0 = 1.0 - l1 - l2
        mn = np.minimum(np.minimum(l0, l1), l2)
        pos = np.flatnonzero(mn >= -self.tol)
        if pos.size == 0:
            return face, bary
        wq = np.take(pq, pos)
        dup = wq[1:] == wq[:-1]
        if dup.any():
            # on a shared edge or vertex (within tol) several triangles contain the point: keep
            # the one it is deepest inside, the first such on ties
            starts = np.flatnonzero(np.r_[True, ~dup])
            m = np.take(mn, pos)
            best = np.maximum.reduceat(m, starts)
            keep = m == np.repeat(best, np.diff(np.r_[starts, pos.size]))
            pos, wq = pos[keep], wq[keep]
            first = np.r_[True, wq[1:] != wq[:-1]]
            pos, wq = pos[first], wq[first]
        L = np.stack([np.take(l0, pos), np.take(l1, pos), np.take(l2, pos)], axis=1)
        # points within tol outside the triangle are snapped onto it
        np.maximum(L, 0.0, out=L)
        L /= L.sum(axis=1, keepdims=True)
        rows = np.take(q, wq)
        face[rows] = np.take(self._fid, np.take(item, pos))
        bary[rows] = L
        return face, bary


def locate_planar(uv, F, uv_points) -> PlanarHit:
    """Triangle of a 2D map containing each 2D point, one-off (see :class:`PlanarLocator`).

    Examples
    --------
    >>> import numpy as np
    >>> uv = np.array([[0, 0], [1, 0], [0, 1]], float)
    >>> locate_planar(uv, [[0, 1, 2]], [[0.2, 0.3]]).bary.round(12).tolist()
    [[0.5, 0.2, 0.3]]
    """
    return PlanarLocator(uv, F).locate(uv_points)
