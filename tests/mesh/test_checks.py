"""inspect_mesh / repair / topology: each defect found, counted and reported; repairs keep order."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import TopologyError
from cardiac_unfold.mesh import Mesh, topology
from cardiac_unfold.mesh.checks import inspect_mesh, repair


def grid(n=5, spacing=2.0):
    x, y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)] * spacing
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            F += [(a, b, c), (a, c, d)]
    return V, np.asarray(F)


def octahedron():
    V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]) * 10
    F = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    return V, F


def test_grid_report_area_loop_and_euler():
    V, F = grid(5, 2.0)
    r = inspect_mesh(Mesh(V, F))
    assert r.area_mm2 == pytest.approx(64.0, rel=1e-12)  # 8 mm × 8 mm
    assert r.n_components == 1 and r.euler_characteristic == 1
    assert len(r.loops) == 1
    assert r.loops[0].n_vertices == 16 and r.loops[0].length_mm == pytest.approx(32.0)
    assert r.n_nonmanifold_edges == r.n_inconsistent_edges == r.n_degenerate_faces == 0


def test_closed_surface_has_no_loops_and_euler_two():
    V, F = octahedron()
    r = inspect_mesh(Mesh(V, F))
    assert r.loops == () and r.euler_characteristic == 2


def test_boundary_loop_follows_face_orientation():
    V, F = grid(4)
    (loop,) = topology.boundary_loops(F)
    P = V[loop, :2]
    signed = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    assert signed > 0  # faces are CCW seen from +z, so the outer loop runs CCW


def test_defects_are_counted():
    V, F = grid(4)
    F2 = np.vstack([F, F[:1], [[0, 0, 1]]])  # a duplicate and a degenerate triangle
    F2[3] = F2[3, ::-1]  # one flipped triangle
    r = inspect_mesh(Mesh(V, F2))
    assert r.n_duplicate_faces == 1
    assert r.n_degenerate_faces >= 1
    assert r.n_inconsistent_edges > 0


def test_repair_removes_duplicates_and_orients_consistently():
    V, F = grid(4)
    F2 = np.vstack([F, F[:1]])
    F2[3] = F2[3, ::-1]
    res = repair(Mesh(V, F2))
    assert res.mesh.n_faces == F.shape[0]
    assert any("duplicate" in a for a in res.actions) and any("flipped 1" in a for a in res.actions)
    _, consistent = topology.face_adjacency(res.mesh.F)
    assert consistent.all()
    np.testing.assert_array_equal(res.mesh.point_data["source_id"], np.arange(V.shape[0]))


def test_orient_faces_on_a_randomly_flipped_closed_surface():
    V, F = octahedron()
    rng = np.random.default_rng(3)
    flip = rng.random(F.shape[0]) < 0.5
    F2 = F.copy()
    F2[flip] = F2[flip][:, ::-1]
    F3, n = topology.orient_faces(F2)
    _, consistent = topology.face_adjacency(F3)
    assert consistent.all()
    assert n in (int(flip.sum()), F.shape[0] - int(flip.sum()))


def test_non_orientable_surface_raises():
    # a Möbius strip: a band of 6 quads (bottom ring 0-5, top ring 6-11) closed with a twist;
    # orientation is purely combinatorial, so no coordinates are needed
    F = []
    for i in range(6):
        j = (i + 1) % 6
        a, b, c, d = i, j, 6 + j, 6 + i
        if j == 0:  # the twist: connect bottom to top
            c, b = 0, 6
        F += [(a, b, c), (a, c, d)]
    with pytest.raises(TopologyError, match="non-orientable"):
        topology.orient_faces(np.asarray(F))


def test_nonmanifold_edge_raises_with_fix():
    V, F = grid(3)
    V2 = np.vstack([V, [[2.0, 2.0, 5.0]]])
    F2 = np.vstack([F, [[0, 4, V.shape[0]]]])  # third triangle on edge (0, 4)
    r = inspect_mesh(Mesh(V2, F2))
    assert r.n_nonmanifold_edges == 1
    with pytest.raises(TopologyError, match="non-manifold edges.*MeshLab"):
        repair(Mesh(V2, F2))


def test_bowtie_vertex_is_reported():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]]) * 5
    F = np.array([[0, 1, 2], [0, 3, 4]])
    r = inspect_mesh(Mesh(V, F))
    assert r.n_nonmanifold_vertices == 1
    with pytest.raises(TopologyError, match="non-manifold vertices"):
        topology.boundary_loops(F)


def test_components_keep_largest_with_index_map():
    V, F = grid(4)
    V2 = np.vstack([V, V[[0, 1, 4]] + [100.0, 0, 0]])
    F2 = np.vstack([F, [[16, 17, 18]]])
    with pytest.raises(TopologyError, match="2 connected components.*--keep-largest"):
        repair(Mesh(V2, F2))
    res = repair(Mesh(V2, F2), keep_largest=True)
    assert res.mesh.n_vertices == 16
    np.testing.assert_array_equal(res.mesh.point_data["source_id"], np.arange(16))
    np.testing.assert_array_equal(res.face_index, np.arange(F.shape[0]))


def test_boundary_edges_match_boundary_loops():
    from cardiac_unfold import phantoms

    m = phantoms.hemisphere(n_vertices=1500)
    be = topology.boundary_edges(m.F)
    (lp,) = topology.boundary_loops(m.F, m.n_vertices)
    ref = np.sort(np.stack([lp, np.roll(lp, -1)], axis=1), axis=1)
    assert {tuple(e) for e in be.tolist()} == {tuple(e) for e in ref.tolist()}
    topo = topology.edge_topology(m.F)
    # Euler: V - E + F = 1 for a disc
    assert m.n_vertices - topo.edges.shape[0] + m.n_faces == 1
    he = topology.directed_edges(m.F)
    np.testing.assert_array_equal(np.sort(he, axis=1), topo.edges[topo.half_to_edge])


def _halfedge_set(bh):
    return {tuple(e) for e in np.asarray(bh).tolist()}


def test_oriented_boundary_matches_the_general_edge_topology():
    from cardiac_unfold import phantoms

    for m in (
        phantoms.hemisphere(n_vertices=1500),
        phantoms.la(edge_mm=3.0).mesh,
        Mesh(*grid(6)),
    ):
        fast = topology.oriented_boundary(m.F, m.n_vertices)
        assert fast is not None
        assert _halfedge_set(fast) == _halfedge_set(topology.boundary_halfedges(m.F))
    V, F = octahedron()  # closed: no boundary at all
    assert topology.oriented_boundary(F, 6).shape == (0, 2)


def test_oriented_boundary_refuses_what_it_cannot_prove():
    V, F = grid(5)
    flipped = F.copy()
    flipped[7] = flipped[7, ::-1]  # one triangle against its neighbours
    assert topology.oriented_boundary(flipped, 25) is None
    assert topology.oriented_boundary(np.r_[F, F[:1]], 25) is None  # duplicate triangle
    # a third triangle on the interior edge (0, 6): whichever way it turns, it repeats one of the
    # two directions already there (the key test needs no face count)
    for fin in ([0, 6, 25], [6, 0, 25]):
        assert topology.oriented_boundary(np.r_[F, [fin]], 26) is None
    # the general path still gives the loops of the consistent parts and reports the rest
    with pytest.raises(TopologyError):
        topology.boundary_loops(flipped, 25)


def test_boundary_loops_do_not_depend_on_the_order_of_the_triangles():
    from cardiac_unfold import phantoms

    m = phantoms.la(edge_mm=3.0).mesh
    ref = topology.boundary_loops(m.F, m.n_vertices)
    assert len(ref) >= 5 and all(int(lp[0]) == int(lp.min()) for lp in ref)
    perm = np.random.default_rng(3).permutation(m.n_faces)
    rolled = np.roll(m.F[perm], 1, axis=1)  # same triangles, other first corner
    got = topology.boundary_loops(rolled, m.n_vertices)
    assert len(got) == len(ref)
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


def test_edge_connected_components_join_faces_through_edges_only():
    V, F = grid(3)  # 8 triangles, one piece
    assert (topology.edge_connected_components(F) == 0).all()
    # two triangles touching at one vertex are two components (one piece through vertices)
    bow = np.array([[0, 1, 2], [0, 3, 4]])
    assert topology.edge_connected_components(bow).tolist() == [0, 1]
    assert (topology.connected_face_components(bow, 5) == 0).all()
    # faces outside the mask are -1 and do not connect the others
    mask = np.ones(F.shape[0], dtype=bool)
    mask[[2, 3, 4, 5]] = False  # two diagonal quads of the 2 x 2 grid stay: they share a vertex
    lab = topology.edge_connected_components(F, mask, pairs=topology.interior_halfedge_pairs(F))
    assert (lab[~mask] == -1).all()
    assert np.unique(lab[mask]).size == 2
