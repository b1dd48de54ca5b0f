"""Done-when checks on the real data in ../shared/data (skipped when absent).

Reference loops: LASC's standardised cut ``gt_std_mesh.vtp`` (its MV rim and four PV stumps;
the LASC standardisation clips each vein some millimetres *beyond* its ostium, so PV holes are
compared by name, not position) and Nuñez et al.'s own MV/PV clip ``mesh_clipped_mitral.vtk``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.checks import inspect_mesh
from cardiac_unfold.mesh.topology import boundary_loops
from cardiac_unfold.prepare.cut import OPENING_NAMES, open_la
from cardiac_unfold.prepare.mitral import read_mitral_plane
from cardiac_unfold.prepare.volume import surface_from_labels

B002 = "lasc2013_b002/data/mri/testing/b002/"
NUNEZ = "la_pvi_gap_nunez/data/"
SUM = "sum_tobon_gomez/data/lat/"
CODE_TO_NAME = {79: "LSPV", 78: "LIPV", 77: "RSPV", 76: "RIPV", 37: "LAA"}  # LASC convention


def _reference_loops(mesh):
    """Open reference mesh → {name: centroid}: the longest loop is MV, the others are named by
    the vein label around them (4 mm); unlabelled small holes are skipped."""
    lab = np.rint(mesh.point_data["autolabels"]).astype(int)
    tree = cKDTree(mesh.V)
    out = {}
    for i, lp in enumerate(boundary_loops(mesh.F, mesh.n_vertices)):
        c = mesh.V[lp].mean(axis=0)
        if i == 0:
            out["MV"] = (c, lp)
            continue
        near = np.unique(np.concatenate(tree.query_ball_point(mesh.V[lp], 4.0)))
        vals = lab[near][lab[near] != 36]
        if vals.size:
            u, n = np.unique(vals, return_counts=True)
            out[CODE_TO_NAME[int(u[np.argmax(n)])]] = (c, lp)
    return out


def _loop_normal(V, lp):
    X = V[lp] - V[lp].mean(axis=0)
    return np.linalg.eigh(X.T @ X)[1][:, 0]


def _check_names_against(op, ref):
    """Every opening's nearest reference loop carries the same name."""
    names = list(ref)
    cents = np.asarray([ref[n][0] for n in names])
    for nm, c in op.info.items():
        if nm in names:
            assert names[int(np.argmin(np.linalg.norm(cents - c.centroid, axis=1)))] == nm, nm


def _check_topology(op, n_loops):
    r = inspect_mesh(op.mesh)
    assert len(r.loops) == n_loops and r.n_components == 1
    assert r.euler_characteristic == 2 - n_loops
    assert r.n_nonmanifold_edges == 0 and r.n_nonmanifold_vertices == 0
    assert max(op.info.values(), key=lambda c: c.perimeter_mm).name == "MV"


@pytest.fixture
def b002_ref(shared_data):
    return _reference_loops(read_mesh(shared_data(B002 + "gt_std_mesh.vtp")))


def test_b002_labelled_mesh_with_lasc_mitral_plane(shared_data, b002_ref):
    m = read_mesh(shared_data(B002 + "gt_noclip_mesh.vtp"))
    op = open_la(m, labels=True, mv_plane=read_mitral_plane(shared_data(B002 + "mitralplane.csv")))
    _check_topology(op, 6)
    assert sorted(op.loops) == sorted(["MV", *OPENING_NAMES])
    # Same plane as LASC's standardisation: measured 0.7 mm between the MV rim centroids.
    assert np.linalg.norm(op.info["MV"].centroid - b002_ref["MV"][0]) < 2.0
    assert sorted(b002_ref) == ["LIPV", "LSPV", "MV", "RIPV", "RSPV"]  # gt_std keeps the LAA
    _check_names_against(op, b002_ref)


def test_b002_label_volume_alone_with_lasc_mitral_plane(shared_data, b002_ref):
    mesh = surface_from_labels(shared_data(B002 + "gt_noclip.mhd"), edge_mm=1.0)
    op = open_la(mesh, labels=True,
                 mv_plane=read_mitral_plane(shared_data(B002 + "mitralplane.csv")))
    _check_topology(op, 6)
    assert sorted(op.loops) == sorted(["MV", *OPENING_NAMES])
    assert np.linalg.norm(op.info["MV"].centroid - b002_ref["MV"][0]) < 2.0  # measured 1.2 mm
    _check_names_against(op, b002_ref)


def test_b002_automatic_mitral_valve(shared_data, b002_ref):
    m = read_mesh(shared_data(B002 + "gt_noclip_mesh.vtp"))
    op = open_la(m, labels=True)
    _check_topology(op, 6)
    lasc = read_mitral_plane(shared_data(B002 + "mitralplane.csv"))
    # Measured: rim centroid 2.8 mm from LASC's, normal 12.5° from mitralplane.csv.
    assert np.linalg.norm(op.info["MV"].centroid - b002_ref["MV"][0]) < 5.0
    assert op.info["MV"].normal @ lasc.normal > np.cos(np.radians(15))


def test_nunez_autolabels_mesh_with_automatic_mitral_valve(shared_data):
    m = read_mesh(shared_data(NUNEZ + "output_example/mesh_autolabels.vtp"))
    ref_mesh = read_mesh(shared_data(NUNEZ + "output_example/mesh_clipped_mitral.vtk"))
    ref = _reference_loops(ref_mesh)
    op = open_la(m, labels=True)
    _check_topology(op, 6)
    assert sorted(op.loops) == sorted(["MV", *OPENING_NAMES]) == sorted(ref)
    # Measured: 2.7 mm from Nuñez et al.'s MV clip, normal 3° off.
    assert np.linalg.norm(op.info["MV"].centroid - ref["MV"][0]) < 5.0
    n_ref = _loop_normal(ref_mesh.V, ref["MV"][1])
    assert abs(op.info["MV"].normal @ n_ref) > np.cos(np.radians(10))
    _check_names_against(op, ref)
    # the scar and LGE arrays ride along with the vertices
    sid = op.mesh.point_data["source_id"]
    np.testing.assert_array_equal(op.mesh.point_data["scar"], m.point_data["scar"][sid])
    np.testing.assert_array_equal(op.mesh.point_data["scalars"], m.point_data["scalars"][sid])


def test_sum_closed_la_with_its_four_pv_seeds(shared_data):
    import pyvista as pv

    m = read_mesh(shared_data(SUM + "mock_lat.vtk"))
    seeds = pv.read(str(shared_data(SUM + "mock_latseeds.vtp")))
    labels = np.asarray(seeds.point_data["GTLabels"]).astype(int)
    assert sorted(labels.tolist()) == [76, 77, 78, 79]  # the four PVs, LASC convention
    points = {CODE_TO_NAME[c]: np.asarray(p) for c, p in zip(labels, seeds.points)}
    op = open_la(m, points=points)
    _check_topology(op, 5)
    assert sorted(op.loops) == sorted(["MV", "LSPV", "LIPV", "RSPV", "RIPV"])
    # each hole is nearest to its own seed (the seeds sit at the far ends of the veins)
    names = list(points)
    P = np.asarray([points[n] for n in names])
    for nm in names:
        d = np.linalg.norm(P - op.info[nm].centroid, axis=1)
        assert names[int(np.argmin(d))] == nm
        assert op.info[nm].method in ("point", "ring")
    for arr in ("CS_LAT", "HRA_LAT"):
        sid = op.mesh.point_data["source_id"]
        np.testing.assert_array_equal(op.mesh.point_data[arr], m.point_data[arr][sid])
