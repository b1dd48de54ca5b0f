"""Compiled closest-point search: a bounding-volume hierarchy traversed by numba (extra ``fast``).

The tree is built in NumPy: triangles sorted along a Morton (Z-order) curve of their centroids,
cut into leaves of :data:`LEAF` consecutive triangles, and the leaves are the bottom level of a
complete binary tree in heap order (node ``i`` has children ``2i`` and ``2i + 1``; root 1; leaf
``j`` is node ``P + j``, ``P`` a power of two). Each node stores the axis-aligned box of its
triangles; padding leaves have empty boxes (lo = +inf, hi = −inf), which are infinitely far.

A query walks the tree nearer child first and skips every node whose box is at least as far as
the best triangle found so far. Every point of a triangle lies in the box of each node above it,
so a skipped node cannot hold a closer point: the answer is the exact closest point (Ericson's
region test in float64, the same regions and precedence as
:func:`cardiac_unfold.mapping.locate._ericson`), not an approximation. Queries run in parallel
over chunks of the batch (the compiled kernel releases the GIL).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from cardiac_unfold.mapping import THREADS as _THREADS
from cardiac_unfold.mesh.geometry import corners

#: triangles per leaf
LEAF = 4
#: smallest batch of queries per thread
_CHUNK = 4096
_STACK = 128


def _morton(P: np.ndarray) -> np.ndarray:
    """30-bit Morton codes of points in their bounding box (10 bits per axis)."""
    lo = P.min(axis=0)
    span = np.maximum(P.max(axis=0) - lo, 1e-300)
    q = np.minimum(((P - lo) / span * 1023.0).astype(np.int64), 1023)
    code = np.zeros(P.shape[0], dtype=np.int64)
    for bit in range(10):
        for ax in range(3):
            code |= ((q[:, ax] >> bit) & 1) << (3 * bit + (2 - ax))
    return code


class TriangleBVH:
    """The hierarchy over the triangles of ``table`` (a ``_TriangleTable``) with corners ``V[F]``.

    ``nearest(Q, best0)`` returns (face, v, w, dist2) per query, with face −1 where nothing is
    closer than ``sqrt(best0)``; (v, w) are the parameters of the table's closest-point kernel.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, cols: tuple[np.ndarray, ...]):
        m = F.shape[0]
        a, b, c = corners(V, F)
        tlo = np.minimum(np.minimum(a, b), c)
        thi = np.maximum(np.maximum(a, b), c)
        nleaf = max(1, -(-m // LEAF))
        P = 1 << int(np.ceil(np.log2(nleaf))) if nleaf > 1 else 1
        cen = (a + b + c) / 3.0
        order = _median_split_order(cen, np.argsort(_morton(cen), kind="stable"), P)
        pad = P * LEAF - m
        lo = np.concatenate([np.take(tlo, order, axis=0), np.full((pad, 3), np.inf)])
        hi = np.concatenate([np.take(thi, order, axis=0), np.full((pad, 3), -np.inf)])
        nlo = np.empty((2 * P, 3))
        nhi = np.empty((2 * P, 3))
        nlo[P:] = lo.reshape(P, LEAF, 3).min(axis=1)
        nhi[P:] = hi.reshape(P, LEAF, 3).max(axis=1)
        s = P
        while s > 1:  # one level up: parents s/2 .. s-1 of children s .. 2s-1
            h = s // 2
            nlo[h:s] = np.minimum(nlo[s : 2 * s : 2], nlo[s + 1 : 2 * s : 2])
            nhi[h:s] = np.maximum(nhi[s : 2 * s : 2], nhi[s + 1 : 2 * s : 2])
            s = h
        nlo[0] = np.inf  # unused slot
        nhi[0] = -np.inf
        self.order = order
        self.P = P
        self.m = m
        # box as (lo, hi) interleaved per node: one cache line per node
        self.box = np.ascontiguousarray(np.concatenate([nlo, nhi], axis=1))
        # the 13 kernel constants of each triangle, contiguous in tree order
        self.tri = np.ascontiguousarray(np.stack([np.take(col, order) for col in cols], axis=1))

    def nearest(self, Q: np.ndarray, best0: float):
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        n = Q.shape[0]
        face = np.full(n, -1, dtype=np.int64)
        v = np.zeros(n)
        w = np.zeros(n)
        d2 = np.full(n, np.inf)
        if n and self.m:
            args = (Q, self.box, self.tri, self.P, self.m, float(best0), face, v, w, d2)
            step = max(_CHUNK, -(-n // (4 * _THREADS)))  # a few chunks per thread: load balance
            starts = range(0, n, step)
            if _THREADS > 1 and len(starts) > 1:
                with ThreadPoolExecutor(_THREADS) as pool:
                    list(pool.map(lambda s: _nearest(*args, s, min(n, s + step)), starts))
            else:
                _nearest(*args, 0, n)
        hit = face >= 0
        face[hit] = self.order[face[hit]]
        return face, v, w, d2


@njit(cache=True)
def _median_split_order(cen, order, P):
    """Top-down build in the complete-tree layout: each node's triangles (a fixed slice of
    ``order``) are sorted along the longest axis of their centroids' box, and the first half (the
    left subtree's capacity) goes left. Starts from the Morton order (ties stay local)."""
    m = order.shape[0]
    span = P
    while span > 1:
        cap = span * LEAF
        for s in range(0, m, cap):
            e = min(s + cap, m)
            mid = s + cap // 2
            if mid >= e:
                continue
            seg = order[s:e].copy()
            lo0 = hi0 = cen[seg[0], 0]
            lo1 = hi1 = cen[seg[0], 1]
            lo2 = hi2 = cen[seg[0], 2]
            for t in seg:
                lo0 = min(lo0, cen[t, 0])
                hi0 = max(hi0, cen[t, 0])
                lo1 = min(lo1, cen[t, 1])
                hi1 = max(hi1, cen[t, 1])
                lo2 = min(lo2, cen[t, 2])
                hi2 = max(hi2, cen[t, 2])
            ax = 0
            if hi1 - lo1 > hi0 - lo0:
                ax = 1
            if hi2 - lo2 > max(hi0 - lo0, hi1 - lo1):
                ax = 2
            key = np.empty(seg.shape[0])
            for i in range(seg.shape[0]):
                key[i] = cen[seg[i], ax]
            order[s:e] = seg[np.argsort(key, kind="mergesort")]
        span //= 2
    return order


@njit(cache=True, inline="always")
def _box_d2(box, node, qx, qy, qz):
    dx = max(box[node, 0] - qx, 0.0, qx - box[node, 3])
    dy = max(box[node, 1] - qy, 0.0, qy - box[node, 4])
    dz = max(box[node, 2] - qz, 0.0, qz - box[node, 5])
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always")
def _closest(tri, t, qx, qy, qz):
    """Ericson §5.1.5 on stored triangle t: (v, w, dist2), point = a + v ab + w ac."""
    apx = qx - tri[t, 0]
    apy = qy - tri[t, 1]
    apz = qz - tri[t, 2]
    abx, aby, abz = tri[t, 3], tri[t, 4], tri[t, 5]
    acx, acy, acz = tri[t, 6], tri[t, 7], tri[t, 8]
    aa, abac, acac, ig = tri[t, 9], tri[t, 10], tri[t, 11], tri[t, 12]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:  # vertex A
        v = 0.0
        w = 0.0
    else:
        d3 = d1 - aa
        d4 = d2 - abac
        if d3 >= 0.0 and d4 <= d3:  # vertex B
            v = 1.0
            w = 0.0
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge AB
                v = d1 / (d1 - d3)
                w = 0.0
            else:
                d5 = d1 - abac
                d6 = d2 - acac
                if d6 >= 0.0 and d5 <= d6:  # vertex C
                    v = 0.0
                    w = 1.0
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge AC
                        v = 0.0
                        w = d2 / (d2 - d6)
                    else:
                        va = d3 * d6 - d5 * d4
                        e43 = d4 - d3
                        e56 = d5 - d6
                        if va <= 0.0 and e43 >= 0.0 and e56 >= 0.0:  # edge BC
                            tt = e43 / (e43 + e56)
                            v = 1.0 - tt
                            w = tt
                        else:  # interior
                            v = vb * ig
                            w = vc * ig
    dx = apx - v * abx - w * acx
    dy = apy - v * aby - w * acy
    dz = apz - v * abz - w * acz
    return v, w, dx * dx + dy * dy + dz * dz


@njit(nogil=True, cache=True)
def _nearest(Q, box, tri, P, m, best0, face, vout, wout, d2out, q0, q1):
    """Queries ``q0 .. q1 - 1``; without the GIL, so that threads can share the batch."""
    stack = np.empty(_STACK, dtype=np.int64)
    sdist = np.empty(_STACK)
    if True:
        for qi in range(q0, q1):
            qx, qy, qz = Q[qi, 0], Q[qi, 1], Q[qi, 2]
            best = best0
            bt = -1
            bv = 0.0
            bw = 0.0
            stack[0] = 1
            sdist[0] = _box_d2(box, 1, qx, qy, qz)
            sp = 1
            while sp > 0:
                sp -= 1
                if sdist[sp] >= best:
                    continue
                node = stack[sp]
                if node >= P:
                    t0 = (node - P) * LEAF
                    for t in range(t0, min(t0 + LEAF, m)):
                        v, w, d = _closest(tri, t, qx, qy, qz)
                        if d < best:
                            best = d
                            bt = t
                            bv = v
                            bw = w
                else:
                    left = 2 * node
                    dl = _box_d2(box, left, qx, qy, qz)
                    dr = _box_d2(box, left + 1, qx, qy, qz)
                    near, dn, far, df = left, dl, left + 1, dr
                    if dr < dl:
                        near, dn, far, df = left + 1, dr, left, dl
                    if df < best:  # pushed first: the nearer child is taken next
                        stack[sp] = far
                        sdist[sp] = df
                        sp += 1
                    if dn < best:
                        stack[sp] = near
                        sdist[sp] = dn
                        sp += 1
            face[qi] = bt
            vout[qi] = bv
            wout[qi] = bw
            d2out[qi] = best if bt >= 0 else np.inf
