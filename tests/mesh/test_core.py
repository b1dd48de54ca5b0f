"""Validation of the Mesh type at the entry point."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import MeshError
from cardiac_unfold.mesh import Mesh

V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
F = np.array([[0, 1, 2], [1, 3, 2]])


@pytest.mark.parametrize(
    ("V_", "F_", "match"),
    [
        (V[:, :2], F, r"V has shape \(4, 2\); expected \(n, 3\)"),
        (np.empty((0, 3)), F, "no vertices"),
        (np.where(np.eye(4, 3, dtype=bool), np.nan, V), F, "NaN or inf"),
        (np.where(np.eye(4, 3, dtype=bool), np.inf, V), F, "NaN or inf"),
        ([["a", "b", "c"]] * 4, F, "not numeric"),
        (V, np.array([[0, 1, 2, 3]]), "triangulate the mesh first"),
        (V, np.empty((0, 3), dtype=int), "no triangles"),
        (V, np.array([[0, 1, 4]]), "refers to vertex 4 but the mesh has only 4"),
        (V, np.array([[0, -1, 2]]), "negative vertex index -1"),
        (V, np.array([[0.0, 1.5, 2.0]]), "expected integer"),
    ],
)
def test_bad_arrays_raise_mesh_error(V_, F_, match):
    with pytest.raises(MeshError, match=match):
        Mesh(V_, F_)


def test_arrays_must_match_counts():
    with pytest.raises(MeshError, match="point array 't' has 3 rows; expected 4"):
        Mesh(V, F, point_data={"t": [1, 2, 3]})
    with pytest.raises(MeshError, match="cell array 'c' has 1 rows; expected 2"):
        Mesh(V, F, cell_data={"c": [1]})


def test_mesh_copies_and_freezes_inputs():
    Vin = V.copy()
    m = Mesh(Vin, F, point_data={"t": np.arange(4.0)})
    Vin[0, 0] = 99.0
    assert m.V[0, 0] == 0.0  # a copy, not a view of the caller's array
    with pytest.raises(ValueError):
        m.point_data["t"][0] = 1.0


def test_derived_meshes_share_unchanged_arrays_and_check_new_ones():
    # replace / with_point_data share what they pass on (read-only, so no caller can change it)
    # and still copy, freeze and check every new array
    m = Mesh(V, F, point_data={"t": np.arange(4.0)}, cell_data={"c": [1, 2]})
    new = np.arange(4.0) * 2
    d = m.with_point_data(u=new)
    assert d.V is m.V and d.F is m.F and d.point_data["t"] is m.point_data["t"]
    assert d.cell_data is m.cell_data
    new[0] = 7.0
    assert d.point_data["u"][0] == 0.0  # the new array was copied
    with pytest.raises(ValueError):
        d.point_data["u"][1] = 1.0
    with pytest.raises(MeshError, match="point array 'u' has 3 rows; expected 4"):
        m.with_point_data(u=[1, 2, 3])
    with pytest.raises(MeshError, match="cell array 'c' has 1 rows; expected 2"):
        m.with_cell_data(c=[1])
    moved = m.replace(V=V + 1.0)  # new vertices: a full check and copies
    assert moved.V is not m.V and moved.point_data["t"] is not m.point_data["t"]


def test_submesh_keeps_order_and_source_id():
    m = Mesh(V, F, point_data={"t": np.arange(4.0) * 10})
    s = m.submesh(np.array([1]))
    np.testing.assert_array_equal(s.point_data["source_id"], [1, 2, 3])
    np.testing.assert_array_equal(s.point_data["t"], [10, 20, 30])
    np.testing.assert_array_equal(s.V, V[[1, 2, 3]])
    # composing: a submesh of a submesh still points at the original input
    s2 = s.submesh(np.array([0]))
    np.testing.assert_array_equal(s2.point_data["source_id"], [1, 2, 3])
