"""Open a closed LA surface at the mitral valve, the pulmonary veins and the appendage.

Karim et al. (2014, §2.1.4) cut each LA by hand in MeshLab: around the mitral valve annulus (the
outer boundary of the unfold) and at each vein and the appendage (holes in the unfold). Here the
cuts are automatic. :func:`open_la` removes each vein and the appendage by one of

* **labels** — the point array ``autolabels`` (LASC convention: 37 LAA, 76 RIPV, 77 RSPV, 78 LIPV,
  79 LSPV): every triangle with a vertex of that label is removed (the largest connected patch of
  it, so stray labelled vertices elsewhere do not make holes); the hole rim is the label border;
* **planes** — ``Plane(point, normal)`` per name: the triangles whose centroid lies on the side the
  normal points to, *only the connected part of that side whose cut ring is nearest the point*
  (so a plane at a vein's ostium does not cut the far side of the body);
* **points** — one point on or in each vein / the appendage: the ostium is found by geodesic rings
  (:mod:`cardiac_unfold.prepare.ostia`) and cut by the plane fitted to its ring, removing the part
  on the vein's side (falls back to the geodesic ring itself if that plane would take more than
  the vein);

and the mitral valve by a plane (given, e.g. LASC's ``mitralplane.csv``, or found automatically by
:func:`cardiac_unfold.prepare.mitral.auto_mitral_plane`).

Then the cut is cleaned (:func:`prune_cut`: ears, dangling triangles and bowtie fans are removed
until every hole is a simple loop; only the largest piece is kept), holes that belong to no cut and
are shorter than ``fill_holes_below_mm`` are filled, and the vertices on plane cuts are moved onto
their plane (``snap``; a vertex moves by at most 0.75 edge lengths and never flips a triangle).

The result keeps the input's vertices, in order, that remain (``source_id`` maps back) and every
point array, and adds ``ostium`` (int32): the code of the loop a vertex lies on, 0 elsewhere
(:data:`OSTIUM_CODES`: 1 MV, 2 LSPV, 3 LIPV, 4 RSPV, 5 RIPV, 6 LAA, 7 other defects).

References
----------
Karim R et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 38(4):251–266, 2014.
Tobon-Gomez C et al. Benchmark for algorithms segmenting the left atrium from 3D CT and MRI
datasets. IEEE TMI 34(7), 2015 (labels, ``mitralplane.csv``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.anatomy import LASC_LABELS, OPENING_NAMES, OSTIUM_CODES
from cardiac_unfold.errors import LandmarkError, MeshError, OptionError, TopologyError
from cardiac_unfold.mesh.checks import degenerate_faces, repair
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import (
    area_centroid,
    face_areas,
    face_normals,
    loop_centroid,
    polygon_signed_area,
)
from cardiac_unfold.mesh.io import CardiacUnfoldWarning
from cardiac_unfold.mesh.topology import (
    EdgeTopology,
    boundary_loops,
    connected_face_components,
    directed_edges,
    edge_connected_components,
    edge_topology,
    face_adjacency,
    interior_halfedge_pairs,
    loop_length,
)
from cardiac_unfold.prepare.landmarks import (  # re-exported: the public API stays here
    Plane,
    parse_named_plane,
    parse_named_point,
)
from cardiac_unfold.prepare.mitral import auto_mitral_plane  # no cycle: mitral needs landmarks only

__all__ = [
    "LASC_LABELS",
    "OSTIUM_CODES",
    "OPENING_NAMES",
    "Plane",
    "CutLoop",
    "OpenedLA",
    "open_la",
    "plane_region",
    "label_region",
    "prune_cut",
    "ring_cut_region",
    "fill_hole",
    "parse_named_point",
    "parse_named_plane",
]



#: Openings zero-click may add besides :data:`OPENING_NAMES`: common trunks and middle veins
#: (``ostium`` code 7, named in the sidecar).
EXTRA_NAMES = ("LCPV", "RCPV", "LMPV", "RMPV")


@dataclass(frozen=True, eq=False)
class CutLoop:
    """One boundary loop of an opened LA.

    Attributes
    ----------
    name : str
        ``MV``, ``LSPV``, ``LIPV``, ``RSPV``, ``RIPV``, ``LAA`` or ``DEFECT<k>``.
    code : int
        Its value in the ``ostium`` point array (:data:`OSTIUM_CODES`).
    vertices : (k,) int64
        Output-mesh vertex indices, in loop order (surface on the left, normals up).
    centroid : (3,) float64, mm
        Length-weighted centroid of the loop.
    normal : (3,) float64, unit
        Normal of the loop's best-fit plane, pointing out of the LA body into what was removed
        (the vein, the appendage, the ventricle).
    perimeter_mm : float, mm
    radius_mm : float, mm
        Equivalent radius, perimeter / 2π.
    method : str
        How the opening was made: ``labels``, ``plane``, ``point``, ``ring`` (a point-mode cut along
        the geodesic ring), ``auto`` / ``auto-ring`` (zero-click, :mod:`~cardiac_unfold.prepare.auto`),
        ``mv-plane``, ``mv-auto`` or ``defect``.
    confidence : float
        How sure the name is, in [0, 1]: 1 for what the user or the labels named, the naming
        confidence (:mod:`~cardiac_unfold.prepare.naming`) for zero-click openings.
    """

    name: str
    code: int
    vertices: np.ndarray = field(repr=False)
    centroid: np.ndarray
    normal: np.ndarray
    perimeter_mm: float
    radius_mm: float
    method: str
    confidence: float = 1.0

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "code": int(self.code),
            "n_vertices": int(self.vertices.size),
            "centroid_mm": [float(x) for x in self.centroid],
            "normal": [float(x) for x in self.normal],
            "perimeter_mm": float(self.perimeter_mm),
            "radius_mm": float(self.radius_mm),
            "method": self.method,
            "confidence": round(float(self.confidence), 3),
            "vertices": [int(v) for v in self.vertices],
        }


@dataclass(frozen=True, eq=False)
class OpenedLA:
    """An LA surface opened at the mitral valve with one hole per vein and the appendage.

    Attributes
    ----------
    mesh : Mesh
        The opened surface. Vertices are a subsequence of the input's (point array ``source_id``,
        int64, maps each to its input index); every input point array is kept; ``ostium`` (int32)
        holds the loop code of loop vertices (:data:`OSTIUM_CODES`), 0 elsewhere.
    loops : mapping of str to (k,) int64
        Loop name → its vertex indices (output mesh), in loop order.
    info : mapping of str to CutLoop
        Loop name → centroid, normal, perimeter and how it was cut. The MV comes first.
    mv_plane : Plane or None
        The plane the MV was cut with.
    actions : tuple of str
        What was done, in words (repairs, fills, fallbacks).
    """

    mesh: Mesh
    loops: Mapping[str, np.ndarray]
    info: Mapping[str, CutLoop]
    mv_plane: Plane | None
    actions: tuple[str, ...]

    def __post_init__(self):
        object.__setattr__(self, "loops", MappingProxyType(dict(self.loops)))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))

    @property
    def mv(self) -> CutLoop:
        """The mitral-valve rim."""
        return self.info["MV"]

    def to_dict(self) -> dict:
        """JSON-ready summary (the sidecar of ``cardiac-unfold prepare --json``)."""
        return {
            "n_vertices": self.mesh.n_vertices,
            "n_faces": self.mesh.n_faces,
            "loops": {k: v.to_dict() for k, v in self.info.items()},
            "mv_plane": None if self.mv_plane is None else self.mv_plane.to_dict(),
            "mv_is_longest": bool(
                max(self.info.values(), key=lambda c: c.perimeter_mm).name == "MV"
            ),
            "ostium_codes": dict(OSTIUM_CODES),
            "actions": list(self.actions),
        }


# ---------------------------------------------------------------------------------------------
# regions


def _shared(F: np.ndarray, topo: EdgeTopology | None,
            pairs: np.ndarray | None) -> tuple[EdgeTopology, np.ndarray]:
    """The edge topology and the interior half-edge pairs of ``F``: computed once by
    :func:`open_la` and shared by the cutting steps, or here when a step is called alone."""
    topo = topo if topo is not None else edge_topology(F)
    return topo, pairs if pairs is not None else interior_halfedge_pairs(F, topo)


def plane_region(mesh: Mesh, plane: Plane, *, exclude=None, prefer=None,
                 _topo: EdgeTopology | None = None, _pairs: np.ndarray | None = None) -> np.ndarray:
    """Faces removed by a plane cut: the connected part of the far side that the cut is about.

    The far side is the faces whose centroid has ``plane.signed_distance > 0``. Of its connected
    parts (through shared edges), the one chosen is the one with the largest area in ``prefer``
    when given, otherwise the one whose cut ring (the edges it shares with the near side) has its
    centroid nearest ``plane.point``.

    Parameters
    ----------
    mesh : Mesh
    plane : Plane
    exclude : (m,) bool, optional
        Faces that are never removed (e.g. already in another opening).
    prefer : (m,) bool, optional

    Returns
    -------
    (m,) bool
        Empty (all False) when no face lies beyond the plane.
    """
    V, F = mesh.V, mesh.F
    topo, ph = _shared(F, _topo, _pairs)
    s = plane.signed_distance(V[F].mean(axis=1))
    beyond = s > 0
    if exclude is not None:
        beyond &= ~np.asarray(exclude, dtype=bool)
    if not beyond.any():
        return beyond
    lab = edge_connected_components(F, beyond, pairs=ph)
    ids = np.unique(lab[beyond])
    if ids.size == 1:
        return beyond
    A = face_areas(V, F)
    if prefer is not None:
        prefer = np.asarray(prefer, dtype=bool)
        score = np.bincount(lab[beyond & prefer], weights=A[beyond & prefer],
                            minlength=int(lab.max()) + 1)
        best = int(np.argmax(score))
        if score[best] > 0:
            return lab == best
    pairs = ph // 3
    a, b = lab[pairs[:, 0]], lab[pairs[:, 1]]
    cut = (a >= 0) != (b >= 0)
    comp = np.where(a[cut] >= 0, a[cut], b[cut])
    mid = V[topo.edges[topo.half_to_edge[ph[cut, 0]]]].mean(axis=1)
    n = int(lab.max()) + 1
    cnt = np.bincount(comp, minlength=n)
    cen = np.stack([np.bincount(comp, weights=mid[:, k], minlength=n) for k in range(3)], axis=1)
    ok = cnt > 0
    dist = np.full(n, np.inf)
    dist[ok] = np.linalg.norm(cen[ok] / cnt[ok, None] - plane.point, axis=1)
    return lab == int(np.argmin(dist))


def label_region(mesh: Mesh, label: int, *, array: str = "autolabels",
                 _pairs: np.ndarray | None = None) -> np.ndarray:
    """Faces with at least one vertex of ``label``: the largest connected patch of them.

    Returns
    -------
    (m,) bool
        All False when no vertex has the label.
    """
    lab = np.rint(np.asarray(mesh.point_data[array], dtype=np.float64)).astype(np.int64)
    hit = (lab == int(label))[mesh.F].any(axis=1)
    if not hit.any():
        return hit
    comp = edge_connected_components(mesh.F, hit, pairs=_pairs)
    sizes = np.bincount(comp[hit])
    return comp == int(np.argmax(sizes))


def prune_cut(F: np.ndarray, keep, n_vertices: int, *, max_iter: int = 500,
              _topo: EdgeTopology | None = None) -> np.ndarray:
    """Clean a face selection so that its boundary is a set of simple loops on one piece.

    Repeats until nothing changes: removes triangles with two or three boundary edges (ears and
    dangling triangles) and the fans around bowtie vertices (a vertex where two boundary loops
    touch), then keeps only the largest connected piece (through shared vertices).

    Parameters
    ----------
    F : (m, 3) int64
    keep : (m,) bool
        Faces kept before cleaning.
    n_vertices : int

    Returns
    -------
    (m,) bool
        Faces kept after cleaning (a subset of ``keep``).

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> m = phantoms.hemisphere(n_vertices=300)
    >>> keep = np.ones(m.n_faces, bool)
    >>> keep[::7] = False                      # punch scattered holes
    >>> bool(prune_cut(m.F, keep, m.n_vertices).sum() < keep.sum())
    True
    """
    topo = _topo if _topo is not None else edge_topology(F)
    half = directed_edges(F)
    keep = np.asarray(keep, dtype=bool).copy()
    hface = np.arange(3 * F.shape[0]) // 3
    for _ in range(max_iter):
        if not keep.any():
            return keep
        hk = keep[hface]
        kept_count = np.bincount(topo.half_to_edge[hk], minlength=topo.edges.shape[0])
        on_b = hk & (kept_count[topo.half_to_edge] == 1)
        bad = keep & (on_b.reshape(-1, 3).sum(axis=1) >= 2)
        bow = np.bincount(half[on_b, 0], minlength=n_vertices) > 1
        bad |= keep & bow[F].any(axis=1)
        if not bad.any():
            idx = np.flatnonzero(keep)
            comp = connected_face_components(F[idx], n_vertices)
            if (comp == 0).all():
                return keep
            bad = np.zeros_like(keep)
            bad[idx[comp != 0]] = True
        keep[bad] = False
    raise TopologyError(  # pragma: no cover - each pass removes at least one face
        "cleaning the cut did not converge; the surface is badly tangled near the cuts"
    )


def _orient2d(p, q, r):
    """Twice the signed area of the 2D triangles (p, q, r), broadcast over leading axes
    (positive = counter-clockwise): :func:`~cardiac_unfold.mesh.geometry.face_areas`' kernel."""
    p, q, r = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (p, q, r)))
    shape = p.shape[:-1]
    n = int(np.prod(shape, dtype=np.int64))
    P = np.concatenate([p.reshape(n, 2), q.reshape(n, 2), r.reshape(n, 2)])
    return 2.0 * face_areas(P, np.arange(3 * n).reshape(3, n).T).reshape(shape)


def _crossing_edges(Q: np.ndarray, tol: float) -> tuple[int, int] | None:
    """First pair (i, j) of non-adjacent edges of the closed polygon ``Q`` that cross or touch.

    Edge i runs from ``Q[i]`` to ``Q[i + 1]``; ``tol`` is the orientation (twice an area) below
    which three points count as collinear. All k(k − 3)/2 pairs at once: for holes only."""
    k = Q.shape[0]
    A, B = Q, np.roll(Q, -1, axis=0)
    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))  # the closing edge is adjacent to edge 0
    i, j = i[keep], j[keep]

    def side(p, q, r):
        o = _orient2d(p, q, r)
        return np.where(np.abs(o) <= tol, 0, np.sign(o))

    def on(p, q, r):  # r, collinear with p and q, lies on the segment pq
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        return ((r >= lo) & (r <= hi)).all(axis=-1)

    s1, s2 = side(A[i], B[i], A[j]), side(A[i], B[i], B[j])
    s3, s4 = side(A[j], B[j], A[i]), side(A[j], B[j], B[i])
    hit = (s1 * s2 < 0) & (s3 * s4 < 0)
    hit |= (s1 == 0) & on(A[i], B[i], A[j])
    hit |= (s2 == 0) & on(A[i], B[i], B[j])
    hit |= (s3 == 0) & on(A[j], B[j], A[i])
    hit |= (s4 == 0) & on(A[j], B[j], B[i])
    if not hit.any():
        return None
    c = int(np.argmax(hit))
    return int(i[c]), int(j[c])


def fill_hole(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Triangulate a boundary loop with its own vertices (ear clipping in its best-fit plane).

    The loop is projected onto its best-fit plane (least squares through its vertices). When that
    projection is a simple polygon, ear clipping triangulates it exactly: a simple polygon always
    has an ear (Meisters' two-ears theorem), a corner is an ear when it is convex and no other
    loop vertex lies in or on its triangle, and clipping an ear leaves a simple polygon. The
    triangles then cover the projected polygon once, so the fill never overlaps itself or folds.
    When the projection is not simple (the loop folds over itself seen along the plane's normal,
    e.g. a slit curled around a ridge) no flat fill without overlaps exists and the hole is
    refused rather than filled with overlapping triangles. A 3-vertex loop is returned as its
    own triangle.

    Parameters
    ----------
    V : (n, 3) float64, mm
    loop : (k,) int64
        A boundary loop as returned by :func:`~cardiac_unfold.mesh.topology.boundary_loops`
        (surface on the left).

    Returns
    -------
    (k − 2, 3) int64
        New triangles, oriented consistently with the surrounding surface.

    Raises
    ------
    MeshError
        The loop's projection onto its best-fit plane is not a simple polygon (or has no area),
        so it cannot be filled flat without overlapping triangles.

    References
    ----------
    G. H. Meisters, "Polygons have ears", Amer. Math. Monthly 82 (1975) 648–651.
    """
    loop = np.asarray(loop, dtype=np.int64)[::-1]  # fill on the other side of the boundary
    k = loop.size
    if k < 3:
        return np.empty((0, 3), dtype=np.int64)
    if k == 3:  # the only closing with its own vertices, even when it is a sliver (a repaired
        return loop[None, :]  # zero-area triangle leaves such a hole)
    P = V[loop]
    c = P.mean(axis=0)
    _, U = np.linalg.eigh((P - c).T @ (P - c))
    Q = np.stack([(P - c) @ U[:, 2], (P - c) @ U[:, 1]], axis=1)  # the loop's best-fit plane
    # round-off of a 2D cross product of coordinates of size s is ~1e-16·s²: 1e-12·s² is far
    # above it and far below any corner a mesh would have (an angle of 1e-12 rad at s)
    s = float(np.ptp(Q, axis=0).max())
    tol = 1e-12 * s * s
    area2 = 2.0 * polygon_signed_area(Q)  # twice the signed area, as the cross products below

    def refuse(why: str):
        per = float(np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).sum())
        x, y, z = c
        return MeshError(
            f"cannot fill the {k}-vertex hole ({per:.1f} mm around, centred at ({x:.1f}, {y:.1f},"
            f" {z:.1f}) mm): {why}, so a flat fill would overlap itself; lower"
            f" --fill-holes-below under {per:.1f} mm to keep it as a defect, or repair the"
            " surface around it"
        )

    if abs(area2) <= tol:
        raise refuse("its loop encloses no area seen along its best-fit plane's normal")
    if area2 < 0:
        Q[:, 1] = -Q[:, 1]
    if _crossing_edges(Q, tol) is not None:
        raise refuse("its loop crosses itself seen along its best-fit plane's normal")
    idx = np.arange(k)
    tris = []
    while idx.size > 3:  # small holes only: a loop over the clipped corners is fine here
        p0, p1, p2 = Q[np.roll(idx, 1)], Q[idx], Q[np.roll(idx, -1)]
        convex = _orient2d(p0, p1, p2) > tol
        ear = -1
        for a in np.flatnonzero(convex):
            others = np.delete(idx, [(a - 1) % idx.size, a, (a + 1) % idx.size])
            X = Q[others]
            # closed test: a vertex on the triangle's boundary blocks the ear too
            inside = (
                (_orient2d(p0[a], p1[a], X) >= -tol)
                & (_orient2d(p1[a], p2[a], X) >= -tol)
                & (_orient2d(p2[a], p0[a], X) >= -tol)
            )
            if not inside.any():
                ear = int(a)
                break
        if ear < 0:  # only round-off on a near-degenerate simple polygon gets here
            raise refuse("no corner of its loop is a clean ear (near-degenerate outline)")
        m = idx.size
        tris.append((idx[ear - 1], idx[ear], idx[(ear + 1) % m]))
        idx = np.delete(idx, ear)
    tris.append(tuple(idx))
    return loop[np.asarray(tris, dtype=np.int64)]


# ---------------------------------------------------------------------------------------------
# the pipeline


def _loop_frame(V: np.ndarray, loop: np.ndarray, towards) -> tuple[np.ndarray, np.ndarray, float]:
    P = V[loop]
    Q = np.roll(P, -1, axis=0)
    w = np.linalg.norm(Q - P, axis=1)
    mid = 0.5 * (P + Q)
    c = loop_centroid(V, loop)
    X = (mid - c) * np.sqrt(w)[:, None]
    _, U = np.linalg.eigh(X.T @ X)
    n = U[:, 0]
    if n @ (np.asarray(towards) - c) < 0:
        n = -n
    return c, n, float(w.sum())


def _snap(V: np.ndarray, F: np.ndarray, verts: np.ndarray, plane: Plane,
          max_move_mm: float) -> np.ndarray:
    """Move ``verts`` onto ``plane`` (along its normal) where that moves them by at most
    ``max_move_mm`` and flips no triangle."""
    s = plane.signed_distance(V[verts])
    ok = np.abs(s) <= max_move_mm
    verts, s = verts[ok], s[ok]
    if verts.size == 0:
        return V
    W = V.copy()
    W[verts] -= s[:, None] * plane.normal
    touched = np.zeros(V.shape[0], dtype=bool)
    touched[verts] = True
    fsel = np.flatnonzero(touched[F].any(axis=1))
    for _ in range(5):
        n0 = face_normals(V, F[fsel], unit=False)
        n1 = face_normals(W, F[fsel], unit=False)
        flip = np.einsum("ij,ij->i", n0, n1) <= 0.1 * np.einsum("ij,ij->i", n0, n0)
        if not flip.any():
            break
        back = np.unique(F[fsel[flip]])
        W[back] = V[back]
    return W


def _prepared(mesh: Mesh) -> tuple[Mesh, EdgeTopology, np.ndarray, list]:
    """Check the input is a closed sphere-like surface; repair only when something needs it.

    Returns the mesh, its edge topology, its interior half-edge pairs and the repair actions."""
    topo = edge_topology(mesh.F)
    if (topo.face_count == 1).any():
        loops = boundary_loops(mesh.F, mesh.n_vertices)
        raise TopologyError(
            f"the LA mesh is already open ({len(loops)} boundary loops, the longest"
            f" {loop_length(mesh.V, loops[0]):.0f} mm): flatten it with 'cardiac-unfold la'"
            " directly; 'prepare' opens closed surfaces only"
        )
    F = mesh.F
    consistent = bool(face_adjacency(F, topo)[1].all())
    srt = np.sort(F, axis=1)
    o = np.lexsort(srt.T[::-1])
    dup = bool((srt[o[1:]] == srt[o[:-1]]).all(axis=1).any())
    clean = (consistent and not dup and not (topo.face_count > 2).any()
             and np.unique(F).size == mesh.n_vertices
             and not degenerate_faces(mesh.V, F).any()
             and bool((connected_face_components(F, mesh.n_vertices) == 0).all()))
    if clean:
        return (mesh, *_shared(F, topo, None), [])
    rep = repair(mesh, keep_largest=True)
    return (rep.mesh, *_shared(rep.mesh.F, None, None), list(rep.actions))


def open_la(mesh: Mesh, *, labels: bool = False, planes: Mapping[str, Plane] | None = None,
            points: Mapping | None = None, mv_plane: Plane | None = None, mv_near=None,
            label_array: str = "autolabels", fill_holes_below_mm: float = 15.0,
            max_distance_mm: float = 15.0, snap: bool = True, auto: bool = False,
            mirrored_frame: bool = False, mv_fraction: float = 0.70) -> OpenedLA:
    """Open a closed LA surface at the mitral valve, the veins and the appendage.

    Parameters
    ----------
    mesh : Mesh
        Closed, manifold LA surface (mm).
    labels : bool
        Cut the veins and the appendage at their label borders (point array ``label_array``,
        LASC convention :data:`LASC_LABELS`).
    planes : mapping of str to Plane, optional
        Name (``LSPV``, ``LIPV``, ``RSPV``, ``RIPV``, ``LAA``) → cutting plane (normal into the vein).
    points : mapping of str to (3,) float, optional
        Name → a point on or in that vein / the appendage (mm); its ostium is found automatically.
        ``planes`` and ``points`` can be combined (different names); ``labels`` cannot.
    mv_plane : Plane, optional
        The MV plane, normal pointing into the ventricle. Default: automatic
        (:func:`cardiac_unfold.prepare.mitral.auto_mitral_plane`, needs at least one vein cut).
    mv_near : (3,) float, optional
        For the automatic MV: a point on or near the valve (mm) that sets the plane's direction.
    label_array : str
        Point array holding the labels (default ``autolabels``).
    fill_holes_below_mm : float, mm
        Holes that belong to no cut and are shorter than this are filled (default 15 mm).
    max_distance_mm : float, mm
        Points mode: how far a vein point may be from the surface (default 15 mm).
    snap : bool
        Move the vertices of plane cuts onto their plane (default True).
    auto : bool
        Zero-click: find and name the veins and the appendage from the shape alone
        (:func:`cardiac_unfold.prepare.auto.find_openings`); not with ``labels``/``points``/``planes``.
    mirrored_frame : bool
        Zero-click naming: the coordinates are a mirrored (left-handed) frame, so superior and
        inferior swap (:mod:`cardiac_unfold.prepare.naming`).
    mv_fraction : float
        Automatic MV: where the plane starts, as a fraction of the body's extent opposite the
        veins (:func:`cardiac_unfold.prepare.mitral.auto_mitral_plane`; 0.70, leave-one-out in
        ``docs/prepare.md``).

    Returns
    -------
    OpenedLA

    Raises
    ------
    TopologyError
        The mesh is already open, non-manifold, or not a sphere topologically (handles).
    OptionError
        No vein cut requested, unknown names, or conflicting modes.
    LandmarkError
        No labels in the mesh, a vein point that is not on a vein, no MV found, or the MV cut
        runs into a vein opening.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.la(closed=True, edge_mm=2.5)
    >>> mv = Plane(ph.mv.center, ph.mv.normal)
    >>> op = open_la(ph.mesh, labels=True, mv_plane=mv)
    >>> sorted(op.loops)
    ['LAA', 'LIPV', 'LSPV', 'MV', 'RIPV', 'RSPV']
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"expected a Mesh, got {type(mesh).__name__}")
    planes = dict(planes or {})
    points = dict(points or {})
    _check_modes(labels, planes, points, auto, mv_fraction, fill_holes_below_mm)
    ctx = _Cutting.start(mesh)
    if labels:
        _cut_by_labels(ctx, label_array)
    _cut_by_planes(ctx, planes)
    if auto:
        points = _zero_click(ctx, mirrored_frame=mirrored_frame, mv_plane=mv_plane)
    if points:
        _cut_by_points(ctx, points, auto=auto, max_distance_mm=max_distance_mm)
    vein_union = _separate(ctx)
    mvp = _cut_mv(ctx, vein_union, mv_plane=mv_plane, mv_near=mv_near, mv_fraction=mv_fraction)
    return _remove_and_name(ctx, mvp, snap=snap, fill_holes_below_mm=fill_holes_below_mm)


@dataclass(eq=False)
class _Cutting:
    """The state :func:`open_la` passes from step to step (one closed surface being cut)."""

    base: Mesh
    topo: EdgeTopology
    ph: np.ndarray  # interior half-edge pairs
    A: np.ndarray  # face areas, mm²
    mean_edge: float
    actions: list
    regions: dict = field(default_factory=dict)  # name -> removed faces
    methods: dict = field(default_factory=dict)
    confidence: dict = field(default_factory=dict)
    cut_planes: dict = field(default_factory=dict)
    taken: np.ndarray | None = None
    finder: object = None

    @classmethod
    def start(cls, mesh: Mesh) -> _Cutting:
        base, topo, ph, actions = _prepared(mesh)
        V, F = base.V, base.F
        chi = base.n_vertices - topo.edges.shape[0] + base.n_faces
        if chi != 2 and not (topo.face_count == 1).any():
            raise TopologyError(
                f"the closed LA surface has {(2 - chi) // 2} handle(s) (Euler characteristic {chi},"
                " expected 2): a tunnel in the segmentation; close it (e.g. morphological closing of"
                " the label volume) before opening the LA"
            )
        mean_edge = float(np.linalg.norm(V[topo.edges[:, 0]] - V[topo.edges[:, 1]], axis=1).mean())
        return cls(base, topo, ph, face_areas(V, F), mean_edge, actions,
                   taken=np.zeros(base.n_faces, dtype=bool))

    def get_finder(self):
        from cardiac_unfold.prepare.ostia import OstiumFinder

        if self.finder is None:
            self.finder = OstiumFinder(self.base)
        return self.finder


def _check_modes(labels, planes, points, auto, mv_fraction, fill_holes_below_mm) -> None:
    for nm in [*planes, *points]:
        if nm not in OPENING_NAMES:
            raise OptionError(f"unknown vein name '{nm}'; use one of {', '.join(OPENING_NAMES)}")
    both = sorted(set(planes) & set(points))
    if both:
        raise OptionError(f"{', '.join(both)} given both as a plane (--cut) and a point (--pv)")
    if labels and (planes or points):
        raise OptionError("--labels cuts every vein by its label; do not combine it with --cut/--pv")
    if auto and (labels or planes or points):
        raise OptionError("zero-click finds every vein itself; do not combine it with --labels,"
                          " --pv or --cut")
    if not (labels or planes or points or auto):
        raise OptionError(
            "say where the veins are: --labels (point array 'autolabels'), --pv NAME:X,Y,Z or"
            " --cut NAME:PX,PY,PZ:NX,NY,NZ"
        )
    if not (np.isfinite(mv_fraction) and 0.0 < mv_fraction < 0.92):
        raise OptionError(f"mv_fraction={mv_fraction}; expected 0 < mv_fraction < 0.92")
    if not (np.isfinite(fill_holes_below_mm) and fill_holes_below_mm >= 0):
        raise OptionError(f"fill_holes_below_mm={fill_holes_below_mm}; expected >= 0 mm")


def _cut_by_labels(ctx: _Cutting, label_array: str) -> None:
    base = ctx.base
    if label_array not in base.point_data:
        raise LandmarkError(
            f"the mesh has no point array '{label_array}' (arrays:"
            f" {', '.join(base.point_data) or 'none'}); use --pv NAME:X,Y,Z or --cut instead"
        )
    for nm in OPENING_NAMES:
        reg = label_region(base, LASC_LABELS[nm], array=label_array, _pairs=ctx.ph)
        if reg.any():
            ctx.regions[nm] = reg
            ctx.methods[nm] = "labels"
    if not ctx.regions:
        vals = np.unique(np.rint(np.asarray(base.point_data[label_array], dtype=float)))
        raise LandmarkError(
            f"'{label_array}' holds {vals[:10].tolist()} but none of the vein/appendage labels"
            " (LASC: 37 LAA, 76 RIPV, 77 RSPV, 78 LIPV, 79 LSPV); use --pv or --cut instead"
        )
    missing = [nm for nm in OPENING_NAMES[:4] if nm not in ctx.regions]
    if missing:
        ctx.actions.append(f"no {', '.join(missing)} label: not cut")


def _cut_by_planes(ctx: _Cutting, planes: dict) -> None:
    A = ctx.A
    for nm, pl in planes.items():
        reg = plane_region(ctx.base, pl, exclude=ctx.taken, _topo=ctx.topo, _pairs=ctx.ph)
        if not reg.any():
            raise LandmarkError(
                f"the {nm} plane (--cut {nm}:...) has no surface on its normal's side; the normal"
                " must point from the body into the vein"
            )
        if A[reg].sum() > 0.5 * A.sum():
            raise LandmarkError(
                f"the {nm} plane would remove {100 * A[reg].sum() / A.sum():.0f}% of the surface;"
                " its normal must point from the body into the vein (flip NX,NY,NZ?)"
            )
        ctx.regions[nm], ctx.methods[nm], ctx.cut_planes[nm] = reg, "plane", pl
        ctx.taken |= reg


def _zero_click(ctx: _Cutting, *, mirrored_frame: bool, mv_plane) -> dict:
    """Find and name the openings from the shape; name → ring, for :func:`_cut_by_points`."""
    from cardiac_unfold.prepare.auto import find_openings

    zc = find_openings(ctx.base, mirrored_frame=mirrored_frame, finder=ctx.get_finder(),
                       mv_plane=mv_plane)
    # every opening found is cut; a common trunk (LCPV/RCPV) or a middle vein (LMPV/RMPV)
    # gets 'ostium' code 7 (other hole) and keeps its name in the sidecar
    points = {o.name: o.ring for o in zc.openings}
    ctx.confidence.update({o.name: o.confidence for o in zc.openings})
    for o in zc.openings:
        if o.name not in OPENING_NAMES:
            ctx.actions.append(f"zero-click: {o.name} found and cut ({o.reason})")
    for r in zc.rejected:
        ctx.actions.append(f"zero-click: {r}")
    trunks = {"LCPV": ("LSPV", "LIPV"), "RCPV": ("RSPV", "RIPV")}
    stood_for = {v for t, pair in trunks.items() if t in points for v in pair}
    missing = [nm for nm in OPENING_NAMES if nm not in points and nm not in stood_for]
    if missing:
        ctx.actions.append(f"zero-click: no {', '.join(missing)} found")
    return points


def _cut_by_points(ctx: _Cutting, points: dict, *, auto: bool, max_distance_mm: float) -> None:
    """Each vein by the plane of its ostium ring (or the ring itself), bounded (docs/prepare.md)."""
    from cardiac_unfold.prepare.auto import protrusion_rings, ring_for_point
    from cardiac_unfold.prepare.gate import MAX_OSTIUM_AREA_FRACTION, MAX_OSTIUM_PERIMETER_MM

    base, A, topo, ph = ctx.base, ctx.A, ctx.topo, ctx.ph
    finder = ctx.get_finder()
    candidates = None
    for nm, p in points.items():
        if hasattr(p, "vein_faces"):
            ring = p
        else:
            if candidates is None:  # the veins' own rings, once for all the points
                candidates = protrusion_rings(base, finder)[:2]
            ring, found = ring_for_point(base, finder, p, name=nm,
                                         max_distance_mm=max_distance_mm, candidates=candidates)
            if found == "point":
                ctx.actions.append(f"{nm}: ostium grown from the given point (no vein-like"
                                   " protrusion holds it)")
        per = 2 * np.pi * ring.radius_mm
        if per > MAX_OSTIUM_PERIMETER_MM:
            raise LandmarkError(
                f"the {nm} ostium found from its point is {per:.0f} mm around (a vein or"
                f" appendage ostium is at most {MAX_OSTIUM_PERIMETER_MM:g} mm): the rings left the"
                f" {nm} before they found its ostium (e.g. a point at the end of a short stub);"
                f" give a point farther inside the {nm}, or cut it with --cut {nm}:PX,PY,PZ:NX,NY,NZ"
            )
        taken = ctx.taken
        reg, pl = ring_cut_region(base, ring, taken, A=A, mean_edge=ctx.mean_edge, _topo=topo,
                                  _pairs=ph)
        how = "auto" if auto else "point"
        if pl is None:
            ctx.methods[nm] = f"{how}-ring" if auto else "ring"
            ctx.actions.append(f"{nm}: cut along the geodesic ring (its plane reaches the body)")
        else:
            ctx.methods[nm] = how
            ctx.cut_planes[nm] = pl
        share = float(A[reg].sum() / A.sum())
        if share > MAX_OSTIUM_AREA_FRACTION:
            raise LandmarkError(
                f"the {nm} cut would remove {100 * share:.0f}% of the LA surface (a vein or the"
                f" appendage is at most {100 * MAX_OSTIUM_AREA_FRACTION:g}%): it reaches into the"
                f" body; give a point farther inside the {nm}, or cut it with"
                f" --cut {nm}:PX,PY,PZ:NX,NY,NZ"
            )
        ctx.regions[nm] = reg
        ctx.taken |= reg


def ring_cut_region(mesh: Mesh, ring, taken=None, *, A: np.ndarray | None = None,
                    mean_edge: float | None = None, _topo: EdgeTopology | None = None,
                    _pairs: np.ndarray | None = None) -> tuple[np.ndarray, Plane | None]:
    """Faces removed to cut a vein (or the appendage) off at its ostium ring.

    The plane of the ring (its centroid and normal) cuts the connected part of its far side that
    overlaps the ring's vein side most (:func:`plane_region`). The plane must cut this vein only:
    not much more area than the ring's vein side (1.5 × + 10 mean edges²), and a rim not much
    longer than the ring (a plane through a shared antrum also cuts the neighbouring vein: its rim
    runs around both, ~2×; a rim along mesh edges zig-zags up to ~1.3× the smooth ring, hence
    1.6 ×). Otherwise the cut follows the geodesic ring itself (``ring.vein_faces``).

    Parameters
    ----------
    mesh : Mesh
        The surface the ring was found on, mm.
    ring : OstiumRing
    taken : (m,) bool, optional
        Faces already in another opening (never removed again).

    Returns
    -------
    region : (m,) bool
        Faces to remove.
    plane : Plane or None
        The cutting plane, or None when the cut follows the ring.
    """
    topo, ph = _shared(mesh.F, _topo, _pairs)
    A = A if A is not None else face_areas(mesh.V, mesh.F)
    if mean_edge is None:
        e = topo.edges
        mean_edge = float(np.linalg.norm(mesh.V[e[:, 0]] - mesh.V[e[:, 1]], axis=1).mean())
    taken = np.zeros(mesh.n_faces, dtype=bool) if taken is None else np.asarray(taken, bool)
    pl = Plane(ring.centroid, ring.normal)
    reg = plane_region(mesh, pl, exclude=taken, prefer=ring.vein_faces & ~taken, _topo=topo,
                       _pairs=ph)
    a_reg, a_ring = A[reg].sum(), A[ring.vein_faces].sum()
    too_long = reg.any() and (_region_rim_length(mesh, reg, topo, ph)
                              > 1.6 * 2 * np.pi * ring.radius_mm)
    if not reg.any() or a_reg > 1.5 * a_ring + 10 * mean_edge**2 or too_long:
        return ring.vein_faces & ~taken, None
    return reg, pl


def _separate(ctx: _Cutting) -> np.ndarray:
    """Keep the openings at least one ring of triangles apart; the union of the vein cuts."""
    F, n = ctx.base.F, ctx.base.n_vertices
    vein_union = np.zeros(ctx.base.n_faces, dtype=bool)
    for nm in list(ctx.regions):
        reg = ctx.regions[nm] & ~_dilate(F, vein_union, n)
        ctx.regions[nm] = reg
        vein_union |= reg
    return vein_union


def _cut_mv(ctx: _Cutting, vein_union: np.ndarray, *, mv_plane, mv_near, mv_fraction: float):
    """The MV cut (given plane or automatic); adds it first to the regions. Returns its plane."""
    base, topo, ph, A = ctx.base, ctx.topo, ctx.ph, ctx.A
    F = base.F
    regions = ctx.regions
    if mv_plane is not None:
        mvp = mv_plane
        mv_method = "mv-plane"
        mv_reg = plane_region(base, mvp, exclude=_dilate(F, vein_union, base.n_vertices, 2),
                              _topo=topo, _pairs=ph)
        if not mv_reg.any():
            raise LandmarkError(
                "no surface lies beyond the MV plane (on its normal's side): check --mv-plane"
                " (the normal points from the atrium into the ventricle)"
            )
    else:
        pv = [nm for nm in (*OPENING_NAMES[:4], *EXTRA_NAMES) if nm in regions]
        cents = np.asarray([_region_rim_centroid(base, regions[nm], topo, ph)
                            for nm in pv]).reshape(-1, 3)
        mv_method = "mv-auto"
        mvp, mv_reg = None, None
        for frac in np.arange(mv_fraction, 0.92, 0.03):
            cand = auto_mitral_plane(base, vein_union, cents, mv_near=mv_near, fraction=float(frac))
            reg = plane_region(base, cand, exclude=vein_union, _topo=topo, _pairs=ph)
            if not reg.any():
                break
            if not (_dilate(F, reg, base.n_vertices, 2) & vein_union).any():
                mvp, mv_reg = cand, reg
                if frac > mv_fraction:
                    ctx.actions.append(f"automatic MV plane moved out to {frac:.2f} of the body"
                                       " extent to clear the vein openings")
                break
        if mvp is None:
            raise LandmarkError(
                "no mitral valve found automatically: the plane opposite the veins runs into a vein"
                " or appendage opening; give the valve with --mv-plane PX,PY,PZ:NX,NY,NZ (or a"
                " mitralplane.csv file)"
            )
    body_area = A[~vein_union].sum()
    if A[mv_reg].sum() > 0.5 * body_area:
        raise LandmarkError(
            f"the MV cut would remove {100 * A[mv_reg].sum() / body_area:.0f}% of the LA body; the MV"
            " plane normal must point from the atrium into the ventricle"
        )
    ctx.regions = {"MV": mv_reg, **regions}
    ctx.methods["MV"] = mv_method
    ctx.cut_planes["MV"] = mvp
    return mvp


def _remove_and_name(ctx: _Cutting, mvp, *, snap: bool, fill_holes_below_mm: float) -> OpenedLA:
    """Remove the cuts, clean the rims, name each loop by the cut around it, fill small
    leftovers, snap plane rims, and build the :class:`OpenedLA`."""
    base, topo, A = ctx.base, ctx.topo, ctx.A
    V, F = base.V, base.F
    regions, methods, actions = ctx.regions, ctx.methods, ctx.actions
    region_id = np.full(base.n_faces, -1, dtype=np.int64)
    names = list(regions)
    for i, nm in enumerate(names):
        region_id[regions[nm] & (region_id < 0)] = i
    keep = prune_cut(F, region_id < 0, base.n_vertices, _topo=topo)
    out = base.submesh(keep)
    vid = np.unique(F[keep])  # base index of each output vertex (submesh keeps the order)

    # which cut each loop belongs to: votes of the removed faces around its vertices
    loops = boundary_loops(out.F, out.n_vertices)
    rm_faces = np.flatnonzero(~keep)
    vf_rows = np.repeat(rm_faces, 3)
    vf_cols = F[rm_faces].ravel()
    owner = region_id[vf_rows]
    has = owner >= 0
    VR = sp.coo_matrix((np.ones(int(has.sum())), (vf_cols[has], owner[has])),
                       shape=(base.n_vertices, len(names))).tocsr()
    assigned: dict[str, list] = {nm: [] for nm in names}
    unowned = []
    for lp in loops:
        votes = np.asarray(VR[vid[lp]].sum(axis=0)).ravel()
        if votes.sum() == 0:
            unowned.append(lp)
            continue
        order = np.argsort(-votes)
        owner_nm = names[order[0]]
        if votes.size > 1 and votes[order[1]] > 0.2 * votes[order[0]]:
            other = names[order[1]]
            if "MV" in (owner_nm, other):
                raise LandmarkError(
                    f"the MV cut runs into the {other if owner_nm == 'MV' else owner_nm} opening;"
                    " give the valve with --mv-plane (or move it away from the veins)"
                )
            actions.append(f"the {owner_nm} and {other} openings merged into one hole")
        assigned[owner_nm].append(lp)

    Vout = np.array(out.V)
    Fout = out.F
    fills = []
    info: dict[str, CutLoop] = {}
    loops_out: dict[str, np.ndarray] = {}
    centre = area_centroid(V, F, A)
    n_defect = 0
    extra = []
    for nm in names:
        lps = sorted(assigned[nm], key=lambda lp: -loop_length(Vout, lp))
        if not lps:
            if nm == "MV":
                raise LandmarkError("the MV cut left no rim; check --mv-plane")
            actions.append(f"the {nm} cut left no hole (too small?)")
            continue
        extra += lps[1:]
        lp = lps[0]
        if snap and ctx.cut_planes.get(nm) is not None:
            Vout = _snap(Vout, Fout, lp, ctx.cut_planes[nm], 0.75 * ctx.mean_edge)
        towards = V[F[regions[nm]]].mean(axis=(0, 1))
        c, n, per = _loop_frame(Vout, lp, towards)
        code = OSTIUM_CODES.get(nm, OSTIUM_CODES["DEFECT"])  # trunks, middle veins: 7
        info[nm] = CutLoop(nm, code, lp, c, n, per, per / (2 * np.pi), methods[nm],
                           ctx.confidence.get(nm, 1.0))
        loops_out[nm] = lp
    for lp in [*extra, *unowned]:
        per = loop_length(Vout, lp)
        if per < fill_holes_below_mm:
            fills.append(fill_hole(Vout, lp))
            actions.append(f"filled a {lp.size}-vertex hole ({per:.1f} mm)")
        else:
            n_defect += 1
            nm = f"DEFECT{n_defect}"
            c, n, per = _loop_frame(Vout, lp, 2 * Vout[lp].mean(axis=0) - centre)
            info[nm] = CutLoop(nm, OSTIUM_CODES["DEFECT"], lp, c, n, per, per / (2 * np.pi),
                               "defect")
            loops_out[nm] = lp
            warnings.warn(
                f"an unexplained {per:.0f} mm hole remains after opening the LA ({nm}); raise"
                " --fill-holes-below to fill it",
                CardiacUnfoldWarning,
                stacklevel=3,
            )
    cd = dict(out.cell_data)
    if fills:
        T = np.vstack(fills)
        # new triangles take the cell values of a triangle sharing their first vertex
        first = np.full(out.n_vertices, -1, dtype=np.int64)
        first[Fout[:, 0]] = np.arange(out.n_faces)
        first[Fout[:, 1]] = np.arange(out.n_faces)
        first[Fout[:, 2]] = np.arange(out.n_faces)
        src = first[T[:, 0]]
        cd = {k: np.concatenate([v, v[src]]) for k, v in cd.items()}
        Fout = np.vstack([Fout, T])
    code_arr = np.zeros(out.n_vertices, dtype=np.int32)
    for c in info.values():
        code_arr[c.vertices] = c.code
    result = Mesh(Vout, Fout, point_data={**out.point_data, "ostium": code_arr}, cell_data=cd)
    order = ["MV", *[k for k in OPENING_NAMES if k in info],
             *[k for k in EXTRA_NAMES if k in info],
             *sorted(k for k in info if k.startswith("DEFECT"))]
    info = {k: info[k] for k in order}
    loops_out = {k: loops_out[k] for k in order}
    return OpenedLA(result, loops_out, info, mvp, tuple(actions))


def _dilate(F: np.ndarray, faces: np.ndarray, n_vertices: int, rings: int = 1) -> np.ndarray:
    """Faces sharing a vertex with ``faces``, grown ``rings`` times."""
    out = np.asarray(faces, dtype=bool).copy()
    for _ in range(rings):
        vmask = np.zeros(n_vertices, dtype=bool)
        vmask[F[out].ravel()] = True
        out = vmask[F].any(axis=1)
    return out


def _region_rim_length(mesh: Mesh, region: np.ndarray, topo: EdgeTopology,
                       ph: np.ndarray) -> float:
    """Length (mm) of the edges between a face region and the rest (its cut ring)."""
    pf = ph // 3
    rim = region[pf[:, 0]] != region[pf[:, 1]]
    e = topo.edges[topo.half_to_edge[ph[rim, 0]]]
    return float(np.linalg.norm(mesh.V[e[:, 0]] - mesh.V[e[:, 1]], axis=1).sum())


def _region_rim_centroid(mesh: Mesh, region: np.ndarray, topo: EdgeTopology,
                         ph: np.ndarray) -> np.ndarray:
    """Centroid of the edges between a face region and the rest (its cut ring), mm; ``ph``: the
    interior half-edge pairs."""
    pf = ph // 3
    rim = region[pf[:, 0]] != region[pf[:, 1]]
    if not rim.any():
        return mesh.V[mesh.F[region]].mean(axis=(0, 1))
    return mesh.V[topo.edges[topo.half_to_edge[ph[rim, 0]]]].mean(axis=(0, 1))
