"""Catheter positions → wall, contact and unfold: exact answers on a plane and the LA phantom."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mapping.catheter import CatheterMapper, map_catheter
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import Mesh
from cardiac_unfold.mesh.geometry import vertex_normals
from cardiac_unfold.unfold.la import unfold_la


def plane():
    g = np.linspace(0, 20, 11)
    X, Y = np.meshgrid(g, g)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(121)]
    F = []
    for i in range(10):
        for j in range(10):
            a = 11 * i + j
            F += [[a, a + 1, a + 12], [a, a + 12, a + 11]]
    return Mesh(V, F, point_data={"uv": V[:, :2] * 0.5 + 3})


def test_plane_distance_contact_and_uv_exact():
    m = plane()
    rng = np.random.default_rng(7)  # seed 7
    xy = rng.uniform(1, 19, (50, 2))
    h = rng.uniform(-6, 6, 50)
    t = map_catheter(m, np.c_[xy, h], contact_mm=2.5)
    np.testing.assert_allclose(t.distance_mm, np.abs(h), atol=1e-12)
    np.testing.assert_allclose(t.wall_xyz, np.c_[xy, np.zeros(50)], atol=1e-12)
    np.testing.assert_allclose(t.uv, xy * 0.5 + 3, atol=1e-12)  # uv is linear on the plane
    np.testing.assert_array_equal(t.in_contact, np.abs(h) <= 2.5)


def test_phantom_round_trip_and_one_locator():
    res = unfold_la(phantoms.la(edge_mm=3.0).mesh)
    m = res.mesh
    um = UnfoldMap.from_mesh(m)
    mapper = CatheterMapper(um)
    N = vertex_normals(m.V, m.F)
    idx = np.arange(0, m.n_vertices, 37)
    X = m.V[idx] - 2.0 * N[idx]  # 2 mm into the blood pool along the vertex normal
    t = mapper.map(X)
    # the closest wall point of a point 2 mm along a vertex normal is within 2 mm and, on this
    # smooth 3 mm mesh, lands within one edge of the vertex (the normal is not exactly the face's)
    assert np.all(t.distance_mm <= 2.0 + 1e-9) and np.all(t.distance_mm > 1.5)
    assert t.in_contact.all()
    back = um.to_xyz(t.uv).xyz
    np.testing.assert_allclose(back, t.wall_xyz, atol=1e-6)  # 3D→2D→3D returns the wall point
    assert mapper.map_ is um and mapper.map(X[:3]).face.shape == (3,)
    assert um.__dict__.get("surface") is not None  # built once, on first use, and kept


def test_max_distance_and_errors():
    m = plane()
    t = map_catheter(m, [[5, 5, 1.0], [5, 5, 50.0]], max_distance_mm=10)
    assert t.face[1] == -1 and np.isnan(t.uv[1]).all() and not t.in_contact[1]
    with pytest.raises(OptionError, match="contact_mm=0"):
        CatheterMapper(m, contact_mm=0)
    with pytest.raises(MeshError, match="no point array 'uv'"):
        CatheterMapper(m.replace(point_data={}))
    with pytest.raises(MeshError, match="catheter positions has shape"):
        map_catheter(m, [[1.0, 2.0]])
