"""The real meshes in ../shared/data load with the counts its README gives (skipped when absent)."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.checks import inspect_mesh

# (path, vertices, boundary loops) — vertex counts and loop counts from ../shared/data/README.md;
# loop counts for the two closed meshes are 0 by the README's description ("closed").
CASES = [
    ("vampy_lasc_b003/models/atrium/atrium.vtp", 10516, 5),
    ("la_pvi_gap_nunez/data/mesh.vtk", 25546, 0),
    ("sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk", None, 6),
    ("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp", None, 6),  # MV + 4 PVs + 11-vertex hole
    ("lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp", None, 0),
]


@pytest.mark.parametrize(("rel", "n_vertices", "n_loops"), CASES)
def test_real_meshes_load_with_documented_counts(shared_data, rel, n_vertices, n_loops):
    m = read_mesh(shared_data(rel))
    r = inspect_mesh(m)
    if n_vertices is not None:
        assert m.n_vertices == n_vertices
    assert len(r.loops) == n_loops
    assert r.n_nonmanifold_edges == 0


def test_lasc_std_mesh_has_the_documented_11_vertex_hole(shared_data):
    r = inspect_mesh(read_mesh(shared_data("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp")))
    assert 11 in [lp.n_vertices for lp in r.loops]


def test_sum_atlas_and_its_disk_share_connectivity(shared_data):
    a = read_mesh(shared_data("sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk"))
    d = read_mesh(shared_data("sum_tobon_gomez/atlas/disk_basedon3d_regions_new_origin.vtp"))
    # same triangles (the disk file starts each triangle at another corner)
    assert a.n_vertices == d.n_vertices
    assert (np.sort(a.F, axis=1) == np.sort(d.F, axis=1)).all()


def test_biventricle_classes(shared_data):
    m = read_mesh(shared_data("cobiveco_biv/examples/geo1/heart.vtp"))
    assert set(m.point_data["class"].astype(int).tolist()) == {1, 2, 3, 4}
