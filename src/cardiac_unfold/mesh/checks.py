"""Checks and repairs: what is wrong with a mesh, said precisely, and the fixes we make openly.

:func:`inspect_mesh` measures everything (never raises for topology); :func:`check_surface` raises a
:class:`~cardiac_unfold.errors.TopologyError` naming the problem and the fix; :func:`repair`
performs the safe repairs (drop duplicate/degenerate triangles, orient consistently, keep the
largest component when asked) and returns an index map back to the input.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from cardiac_unfold.errors import TopologyError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh


@dataclass(frozen=True)
class LoopInfo:
    """One boundary loop: vertex count, perimeter (mm), centroid (mm)."""

    n_vertices: int
    length_mm: float
    centroid_mm: tuple[float, float, float]
    vertices: np.ndarray = field(repr=False, compare=False)


@dataclass(frozen=True)
class MeshReport:
    """Everything :func:`inspect_mesh` measured. Areas in mm², lengths in mm."""

    n_vertices: int
    n_faces: int
    area_mm2: float
    bbox_min_mm: tuple[float, float, float]
    bbox_max_mm: tuple[float, float, float]
    n_components: int
    component_faces: tuple[int, ...]
    n_unreferenced_vertices: int
    n_degenerate_faces: int
    n_duplicate_faces: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_inconsistent_edges: int
    loops: tuple[LoopInfo, ...]
    euler_characteristic: int
    point_arrays: dict
    cell_arrays: dict

    def to_dict(self) -> dict:
        d = asdict(self)
        d["loops"] = [{k: v for k, v in asdict(lp).items() if k != "vertices"} for lp in self.loops]
        return d


def degenerate_faces(
    V: np.ndarray, F: np.ndarray, *, rel_area: float = geometry.DEGENERATE_REL_AREA,
    areas: np.ndarray | None = None
) -> np.ndarray:
    """Boolean mask of zero-area triangles: a repeated index, or an area below ``rel_area`` times
    the mean triangle area (scale-free, so the test means the same in mm, cm or m; the one
    threshold of :data:`cardiac_unfold.mesh.geometry.DEGENERATE_REL_AREA`, as for 2D maps).
    ``areas``: the triangle areas (any common factor, e.g. ``2 × area``) when already computed."""
    rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    A = geometry.face_areas(V, F) if areas is None else np.asarray(areas)
    scale = float(A.mean()) if A.size else 1.0
    return rep | (A <= rel_area * scale)


def duplicate_faces(F: np.ndarray) -> np.ndarray:
    """Boolean mask of triangles using the same three vertices as an earlier triangle."""
    key = np.sort(F, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    mask = np.ones(F.shape[0], dtype=bool)
    mask[first] = False
    return mask


def nonmanifold_vertices(F: np.ndarray, n_vertices: int) -> np.ndarray:
    """Vertices whose triangle fan is not a single disc or half-disc (e.g. bowties), ``(k,)``.

    A manifold vertex with f incident faces has f interior-or-boundary edges forming one fan:
    #edges around it = f (closed fan) or f + 1 (open fan). Two fans touching at the vertex give
    more boundary edges than one fan can have (≥ 4 boundary half-edges at the vertex)."""
    topo = topology.edge_topology(F)
    bnd = topo.edges[topo.face_count == 1]
    cnt = np.bincount(bnd.ravel(), minlength=n_vertices)
    return np.flatnonzero(cnt > 2)


def _array_summary(arrays) -> dict:
    out = {}
    for k, v in arrays.items():
        v = np.asarray(v)
        finite = v[np.isfinite(v)] if v.dtype.kind == "f" else v
        out[k] = {
            "dtype": str(v.dtype),
            "shape": list(v.shape),
            "min": float(finite.min()) if finite.size else None,
            "max": float(finite.max()) if finite.size else None,
        }
        if v.dtype.kind == "f":
            out[k]["n_nan"] = int(np.isnan(v).sum())
    return out


def inspect_mesh(mesh: Mesh) -> MeshReport:
    """Measure a mesh: counts, area, bounding box, components, loops, defects. Never raises."""
    V, F = mesh.V, mesh.F
    topo = topology.edge_topology(F)
    comp = topology.connected_face_components(F, mesh.n_vertices)
    comp_sizes = np.bincount(comp)
    used = np.zeros(mesh.n_vertices, dtype=bool)
    used[F.ravel()] = True
    _, consistent = topology.face_adjacency(F, topo)
    nm_v = nonmanifold_vertices(F, mesh.n_vertices)
    loops: list[LoopInfo] = []
    try:
        for lp in topology.boundary_loops(F, mesh.n_vertices):
            loops.append(
                LoopInfo(
                    int(lp.size),
                    topology.loop_length(V, lp),
                    tuple(float(c) for c in V[lp].mean(axis=0)),
                    lp,
                )
            )
    except TopologyError:
        loops = []
    chi = int(used.sum()) - int(topo.edges.shape[0]) + int(F.shape[0])
    return MeshReport(
        n_vertices=mesh.n_vertices,
        n_faces=mesh.n_faces,
        area_mm2=geometry.surface_area(V, F),
        bbox_min_mm=tuple(float(x) for x in V.min(axis=0)),
        bbox_max_mm=tuple(float(x) for x in V.max(axis=0)),
        n_components=int(comp_sizes.size),
        component_faces=tuple(int(c) for c in comp_sizes),
        n_unreferenced_vertices=int((~used).sum()),
        n_degenerate_faces=int(degenerate_faces(V, F).sum()),
        n_duplicate_faces=int(duplicate_faces(F).sum()),
        n_nonmanifold_edges=int((topo.face_count > 2).sum()),
        n_nonmanifold_vertices=int(nm_v.size),
        n_inconsistent_edges=int((~consistent).sum()),
        loops=tuple(loops),
        euler_characteristic=chi,
        point_arrays=_array_summary(mesh.point_data),
        cell_arrays=_array_summary(mesh.cell_data),
    )


@dataclass(frozen=True)
class RepairResult:
    """Outcome of :func:`repair`.

    Attributes
    ----------
    mesh : Mesh
        Repaired mesh. Its ``source_id`` maps every vertex to the input's vertex index.
    face_index : (m',) int64
        Index of each output triangle in the input.
    actions : tuple of str
        Human-readable list of what was changed (empty when nothing was).
    """

    mesh: Mesh
    face_index: np.ndarray
    actions: tuple[str, ...]


#: A connected piece with less than this share of the surface area is a speck: dropped with a
#: warning. Real pieces are far above it: the only stray piece in the real atria of
#: ``../shared/data`` is one triangle (0.005 % of the area, ``lsprior_la_shapes`` case 3), while a
#: genuine second piece (the other atrium, a detached vein) holds percents of the area.
SPECK_AREA_FRACTION = 0.002


def repair(mesh: Mesh, *, keep_largest: bool = False, orient: bool = True) -> RepairResult:
    """Safe repairs, each reported: drop duplicate and degenerate triangles, make orientation
    consistent, optionally keep only the largest connected component; unreferenced vertices are
    dropped. Vertex order is kept (a subsequence of the input), ``source_id`` maps back.

    Raises
    ------
    TopologyError
        Non-manifold edges (cannot be repaired safely), or several components without
        ``keep_largest``.
    """
    V, F = mesh.V, mesh.F
    actions = []
    keep = np.ones(mesh.n_faces, dtype=bool)
    dup = duplicate_faces(F)
    if dup.any():
        actions.append(f"removed {int(dup.sum())} duplicate triangles")
    deg = degenerate_faces(V, F) & ~dup
    if deg.any():
        actions.append(f"removed {int(deg.sum())} zero-area triangles")
    keep &= ~(dup | deg)
    Fk = F[keep]
    nm = topology.nonmanifold_edges(Fk)
    if nm.size:
        raise TopologyError(
            f"the mesh has {nm.shape[0]} non-manifold edges (shared by more than two triangles,"
            f" e.g. between vertices {nm[0].tolist()}); repair it in a mesh editor (e.g. MeshLab"
            " 'Repair non manifold edges') before unfolding"
        )
    comp = topology.connected_face_components(Fk, mesh.n_vertices)
    ncomp = int(comp.max()) + 1
    if ncomp > 1:
        # specks: stray pieces under SPECK_AREA_FRACTION of the surface are dropped, not a user's
        # problem (e.g. a one-triangle island a segmentation pipeline left behind)
        a = np.bincount(comp, weights=geometry.face_areas(V, Fk), minlength=ncomp)
        speck = a < SPECK_AREA_FRACTION * a.sum()
        speck[0] = False
        if speck.any():
            idx = np.flatnonzero(keep)
            keep[idx[speck[comp]]] = False
            nt = np.bincount(comp, minlength=ncomp)[speck]
            actions.append(
                f"dropped {int(speck.sum())} stray speck{'s' if speck.sum() > 1 else ''} of"
                f" {', '.join(map(str, nt[:6].tolist()))} triangle(s), {a[speck].sum():.2g} mm²"
                f" ({100 * a[speck].sum() / a.sum():.2g}% of the area)"
            )
            Fk = F[keep]
            comp = topology.connected_face_components(Fk, mesh.n_vertices)
            ncomp = int(comp.max()) + 1
    # small pieces hanging on the surface by a lone vertex (a non-manifold vertex, e.g. a blob a
    # mapping system leaves where the catheter touched) are specks too; detached specks are gone
    ec = topology.edge_connected_components(Fk)
    if ec.max() > 0:
        a = np.bincount(ec, weights=geometry.face_areas(V, Fk))
        hang = a < SPECK_AREA_FRACTION * a.sum()
        hang[np.argmax(a)] = False
        if hang[ec].any():
            idx = np.flatnonzero(keep)
            keep[idx[hang[ec]]] = False
            actions.append(
                f"dropped {int(hang.sum())} piece(s) of {int(hang[ec].sum())} triangle(s) hanging"
                f" on a non-manifold vertex ({a[hang].sum():.2g} mm²)"
            )
            Fk = F[keep]
            comp = topology.connected_face_components(Fk, mesh.n_vertices)
            ncomp = int(comp.max()) + 1
    if ncomp > 1:
        if not keep_largest:
            sizes = np.bincount(comp)
            raise TopologyError(
                f"the mesh has {ncomp} connected components ({', '.join(map(str, sizes[:6]))} triangles"
                f"{', ...' if ncomp > 6 else ''}); pass --keep-largest to keep only the largest"
            )
        idx = np.flatnonzero(keep)
        keep[idx[comp != 0]] = False
        actions.append(f"kept the largest of {ncomp} components")
    face_index = np.flatnonzero(keep)
    out = mesh.submesh(face_index)
    if out.n_vertices != mesh.n_vertices and not actions:
        actions.append(f"dropped {mesh.n_vertices - out.n_vertices} unreferenced vertices")
    if orient:
        F2, nflip = topology.orient_faces(out.F)
        if nflip:
            # keep the orientation of the majority of faces
            if nflip > out.n_faces / 2:
                F2 = F2[:, ::-1]
                nflip = out.n_faces - nflip
            actions.append(f"flipped {nflip} triangles to make the orientation consistent")
            out = out.replace(F=F2)
    return RepairResult(out, face_index, tuple(actions))
