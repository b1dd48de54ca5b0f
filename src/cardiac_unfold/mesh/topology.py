"""Combinatorial topology: edges, boundary loops, components, manifoldness, orientation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components

from cardiac_unfold.errors import TopologyError


def directed_edges(F: np.ndarray) -> np.ndarray:
    """Half-edges ``(3m, 2)``: for face f, rows 3f..3f+2 are (v0,v1), (v1,v2), (v2,v0)."""
    return np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)


@dataclass(frozen=True)
class EdgeTopology:
    """Undirected edges and their incidence with faces.

    Attributes
    ----------
    edges : (e, 2) int64, sorted pairs (i < j)
    half_to_edge : (3m,) int64, undirected edge of each half-edge (see :func:`directed_edges`)
    face_count : (e,) int64, number of faces using each edge (1 boundary, 2 interior, >2 non-manifold)
    """

    edges: np.ndarray
    half_to_edge: np.ndarray
    face_count: np.ndarray


def edge_topology(F: np.ndarray) -> EdgeTopology:
    """Undirected edges of ``F`` and their face counts.

    One sort of a 1-D key ``i·n + j`` (i < j) rather than a row-wise ``np.unique``: ~50× faster
    on large meshes (100k vertices: ~20 ms instead of ~1 s)."""
    he = directed_edges(F)
    n = np.int64(int(F.max()) + 1 if F.size else 1)
    lo = np.minimum(he[:, 0], he[:, 1]).astype(np.int64)
    hi = np.maximum(he[:, 0], he[:, 1]).astype(np.int64)
    key = lo * n + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.r_[True, ks[1:] != ks[:-1]]
    edge_id_sorted = np.cumsum(start) - 1
    inv = np.empty_like(edge_id_sorted)
    inv[order] = edge_id_sorted
    uk = ks[start]
    counts = np.diff(np.r_[np.flatnonzero(start), ks.size])
    edges = np.stack([uk // n, uk % n], axis=1)
    return EdgeTopology(edges.astype(np.int64), inv.astype(np.int64), counts.astype(np.int64))


def boundary_edges(F: np.ndarray) -> np.ndarray:
    """Undirected boundary edges ``(b, 2)`` (used by exactly one triangle), i < j."""
    topo = edge_topology(F)
    return topo.edges[topo.face_count == 1]


def unique_edges(F: np.ndarray) -> np.ndarray:
    """Undirected edges ``(e, 2)`` with i < j."""
    return edge_topology(F).edges


def boundary_halfedges(F: np.ndarray, topo: EdgeTopology | None = None) -> np.ndarray:
    """Half-edges on the boundary ``(b, 2)``, oriented as in their face."""
    topo = topo or edge_topology(F)
    he = directed_edges(F)
    return he[topo.face_count[topo.half_to_edge] == 1]


def nonmanifold_edges(F: np.ndarray, topo: EdgeTopology | None = None) -> np.ndarray:
    """Edges shared by more than two triangles ``(k, 2)``."""
    topo = topo or edge_topology(F)
    return topo.edges[topo.face_count > 2]


def oriented_boundary(F: np.ndarray, n_vertices: int | None = None) -> np.ndarray | None:
    """Boundary half-edges ``(b, 2)`` of an edge-manifold, consistently oriented surface, or
    ``None`` when it is not one (some directed edge occurs twice: an edge with more than two
    triangles, two neighbours traversing their edge the same way, or a duplicate triangle).

    One ``np.sort`` of 1-D keys ``2 (lo·n + hi) + [i > j]``, no argsort: with every directed edge
    unique, each undirected edge occurs once (boundary) or twice (interior, once per direction),
    so the boundary half-edges are the keys whose edge differs from both neighbours' and the
    direction bit gives back (i, j). On a 1M-vertex mesh about 4× faster than
    :func:`edge_topology` + :func:`boundary_halfedges`, which the fallbacks use.
    """
    F = np.asarray(F)
    if F.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    n = np.int64(int(n_vertices) if n_vertices is not None else int(F.max()) + 1)
    if n > 2**31:  # 2 (n² − 1) + 1 must fit in int64
        raise TopologyError(f"{int(n)} vertices: meshes above 2^31 vertices are not supported")
    i = F.ravel().astype(np.int64)
    j = F[:, [1, 2, 0]].ravel().astype(np.int64)
    rev = i > j
    key = np.where(rev, j, i) * n + np.where(rev, i, j)
    key <<= 1
    key |= rev
    key.sort()
    if (key[1:] == key[:-1]).any():
        return None
    e = key >> 1
    lone = np.ones(e.size, dtype=bool)
    same = e[1:] == e[:-1]
    lone[1:] &= ~same
    lone[:-1] &= ~same
    k = key[lone]
    lo, hi = np.divmod(k >> 1, n)
    back = (k & 1).astype(bool)
    return np.stack([np.where(back, hi, lo), np.where(back, lo, hi)], axis=1)


def boundary_loops(
    F: np.ndarray, n_vertices: int | None = None, *, halfedges: np.ndarray | None = None
) -> list[np.ndarray]:
    """Ordered boundary loops, each an int64 array of vertex indices.

    Each loop follows the orientation of its faces (the surface lies to the left when walking a
    loop with the normal pointing up) and starts at its smallest vertex index. Loops are sorted
    by vertex count, longest first (ties: by that first vertex), so the result depends on the
    surface and its vertex numbering, not on the order of the triangles. ``halfedges``: the
    boundary half-edges when already known (:func:`oriented_boundary`).

    Raises
    ------
    TopologyError
        A boundary vertex has more than one outgoing boundary edge (non-manifold "bowtie" vertex) or
        the boundary edges are inconsistently oriented.
    """
    n = int(n_vertices) if n_vertices is not None else (int(F.max()) + 1 if F.size else 0)
    bh = oriented_boundary(F, n) if halfedges is None else np.asarray(halfedges)
    proven = bh is not None  # edge-manifold and consistently oriented
    if not proven:  # the general path: boundary edges are those with one triangle
        bh = boundary_halfedges(F)
    if bh.size == 0:
        return []
    out_count = np.bincount(bh[:, 0], minlength=n)
    if out_count.max() > 1:
        bad = np.flatnonzero(out_count > 1)
        why = (
            "non-manifold vertices"
            if proven
            else "non-manifold vertices, or triangles there oriented against their neighbours"
        )
        raise TopologyError(
            f"{bad.size} boundary vertices have two outgoing boundary edges ({why}, first:"
            f" {bad[:5].tolist()}); repair the mesh (cardiac-unfold info shows the defects)"
        )
    in_count = np.bincount(bh[:, 1], minlength=n)
    if not np.array_equal(out_count > 0, in_count > 0):
        raise TopologyError(
            "boundary edges are inconsistently oriented; make face orientation consistent first"
        )
    nxt = np.full(n, -1, dtype=np.int64)
    nxt[bh[:, 0]] = bh[:, 1]
    visited = np.zeros(n, dtype=bool)
    loops = []
    for start in bh[:, 0]:
        if visited[start]:
            continue
        loop = [start]
        visited[start] = True
        v = nxt[start]
        while v != start:
            if v < 0 or visited[v]:
                raise TopologyError("boundary edges do not form closed loops; the mesh is corrupt")
            loop.append(v)
            visited[v] = True
            v = nxt[v]
        lp = np.asarray(loop, dtype=np.int64)
        loops.append(np.roll(lp, -int(np.argmin(lp))))
    loops.sort(key=lambda lp: (-lp.size, int(lp[0])))
    return loops


def loop_length(V: np.ndarray, loop: np.ndarray) -> float:
    """Perimeter of a closed vertex loop in mm."""
    P = V[loop]
    return float(np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).sum())


def interior_halfedge_pairs(F: np.ndarray, topo: EdgeTopology | None = None) -> np.ndarray:
    """The two half-edges (indices into :func:`directed_edges`) of every manifold interior
    edge, ``(k, 2)``, sorted by edge; ``pairs // 3`` are the two faces."""
    topo = topo or edge_topology(F)
    interior = topo.face_count[topo.half_to_edge] == 2
    hidx = np.flatnonzero(interior)
    hidx = hidx[np.argsort(topo.half_to_edge[hidx], kind="stable")]
    return np.stack([hidx[0::2], hidx[1::2]], axis=1)


def face_adjacency(
    F: np.ndarray, topo: EdgeTopology | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of faces sharing a manifold edge ``(k, 2)`` and whether each pair is consistently
    oriented ``(k,) bool`` (they traverse the shared edge in opposite directions)."""
    ph = interior_halfedge_pairs(F, topo)
    he = directed_edges(F)
    consistent = he[ph[:, 0], 0] == he[ph[:, 1], 1]
    return ph // 3, consistent


def _vertex_components(F: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Number of components and a label per vertex, vertices joined along the triangles' edges
    (a vertex graph half the size of the bipartite face-vertex graph; int32 indices below 2^31)."""
    idx = np.int32 if n_vertices < 2**31 else np.int64
    rows = np.concatenate([F[:, 0], F[:, 1]]).astype(idx, copy=False)
    cols = np.concatenate([F[:, 1], F[:, 2]]).astype(idx, copy=False)
    G = sp.csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n_vertices, n_vertices))
    return connected_components(G, directed=False)


def is_connected(F: np.ndarray, n_vertices: int) -> bool:
    """Whether the triangles form one piece (connected through shared vertices); vertices used by
    no triangle are not counted."""
    k, lab = _vertex_components(F, n_vertices)
    return k == 1 or np.unique(lab[F[:, 0]]).size == 1


def connected_face_components(F: np.ndarray, n_vertices: int) -> np.ndarray:
    """Component label per face ``(m,)``, faces connected through shared vertices; label 0 is the
    component with the most faces."""
    m = F.shape[0]
    # a face's component is that of its first vertex
    _, lab = _vertex_components(F, n_vertices)
    flab = lab[F[:, 0]]
    uniq, inv, counts = np.unique(flab, return_inverse=True, return_counts=True)
    rank = np.empty_like(counts)
    rank[np.argsort(-counts, kind="stable")] = np.arange(counts.size)
    return rank[inv.ravel()] if m else np.zeros(0, dtype=np.int64)


def orient_faces(F: np.ndarray) -> tuple[np.ndarray, int]:
    """Make face orientation consistent within each connected component.

    Within each component the orientation of its first face is kept (the caller decides the global
    sign, e.g. outward normals). Vectorised: a BFS tree over the face-adjacency graph, then the
    flip parity to the root by pointer jumping.

    Returns
    -------
    F : (m, 3) int64, consistently oriented copy
    n_flipped : int

    Raises
    ------
    TopologyError
        The surface is non-orientable (e.g. a Möbius strip).
    """
    m = F.shape[0]
    pairs, consistent = face_adjacency(F)
    if pairs.size == 0:
        return F.copy(), 0
    w = np.where(consistent, 1.0, 2.0)  # weight 2 marks "inconsistent"
    A = sp.coo_matrix(
        (np.r_[w, w], (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])),
        shape=(m, m),
    ).tocsr()
    ncomp, lab = connected_components(A, directed=False)
    pred = np.full(m, -1, dtype=np.int64)
    for c in range(ncomp):
        root = int(np.flatnonzero(lab == c)[0])
        _, p = breadth_first_order(A, root, directed=False, return_predecessors=True)
        sel = lab == c
        pred[sel] = p[sel]
        pred[root] = root
    # parity of each face with its BFS parent
    par = np.zeros(m, dtype=np.int8)
    child = np.flatnonzero(pred != np.arange(m))
    vals = np.asarray(A[child, pred[child]]).ravel()
    par[child] = (vals == 2.0).astype(np.int8)
    p = pred.copy()
    while not np.array_equal(p, p[p]):  # pointer jumping: O(log depth) vectorised passes
        par = par ^ par[p]
        p = p[p]
    out = F.copy()
    flip = par.astype(bool)
    out[flip] = out[flip][:, ::-1]
    pairs2, consistent2 = face_adjacency(out)
    if not consistent2.all():
        raise TopologyError(
            "the surface is non-orientable (no consistent face orientation exists, e.g. a Möbius strip);"
            " it cannot be unfolded"
        )
    return out, int(flip.sum())


def edge_connected_components(
    F: np.ndarray, mask: np.ndarray | None = None, *, pairs: np.ndarray | None = None
) -> np.ndarray:
    """Component label of each face ``(m,)``, faces connected through shared manifold edges
    (unlike :func:`connected_face_components`, not through a lone shared vertex); ``-1`` for the
    faces outside ``mask`` (default: all faces), which also do not connect the others.

    ``pairs``: the half-edge pairs (as from :func:`interior_halfedge_pairs`) through which faces
    connect; default: every manifold interior edge. Pass them when already known, or a subset to
    connect only through some edges."""
    m = F.shape[0]
    mask = np.ones(m, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    pf = (interior_halfedge_pairs(F) if pairs is None else pairs) // 3
    p = pf[mask[pf[:, 0]] & mask[pf[:, 1]]]
    G = sp.coo_matrix((np.ones(p.shape[0]), (p[:, 0], p[:, 1])), shape=(m, m))
    _, lab = connected_components(G, directed=False)
    out = np.full(m, -1, dtype=np.int64)
    out[mask] = lab[mask]
    return out
