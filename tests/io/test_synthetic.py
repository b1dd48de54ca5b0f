"""The synthetic mapping study: its faults are real faults, and the repair removes exactly them."""

from __future__ import annotations

import numpy as np

from cardiac_unfold.io.synthetic import mapping_la
from cardiac_unfold.mesh.checks import degenerate_faces, duplicate_faces, repair
from cardiac_unfold.mesh.geometry import face_areas
from cardiac_unfold.mesh.topology import connected_face_components, edge_connected_components


def test_rough_faults_and_repair():
    smooth, rough = mapping_la(), mapping_la(rough=True)
    F = rough.mesh.F
    assert rough.n_faults == {"zero_area": 3, "duplicate": 1, "non_manifold_vertex": 1}
    assert duplicate_faces(F).sum() == 1
    assert degenerate_faces(rough.mesh.V, F).sum() == 3  # exactly zero area in memory
    # the tetrahedron: one piece by shared vertices, two by shared edges (a lone shared vertex;
    # mesh.checks.nonmanifold_vertices sees open bowties only, not two closed fans)
    Fu = F[~duplicate_faces(F)]
    assert connected_face_components(Fu, rough.mesh.n_vertices).max() == 0
    assert edge_connected_components(Fu).max() == 1
    r = repair(rough.mesh, keep_largest=True)
    assert any("hanging on a non-manifold vertex" in a for a in r.actions)
    assert edge_connected_components(r.mesh.F).max() == 0
    # removed: the duplicate, the 3 zero-area triangles and the 4 of the tetrahedron
    assert r.mesh.n_faces == F.shape[0] - 1 - 3 - 4
    # the shell's area is unchanged by the faults (splits and slivers add no area)
    np.testing.assert_allclose(
        face_areas(r.mesh.V, r.mesh.F).sum(),
        face_areas(smooth.mesh.V, smooth.mesh.F).sum(),
        rtol=1e-12,
    )


def test_fields_are_the_documented_ones():
    s = mapping_la()
    V, pd = s.mesh.V, s.mesh.point_data
    d = np.linalg.norm(V - s.patch_centre, axis=1)
    np.testing.assert_allclose(pd["bipolar_mV"][d <= 8], 0.2)
    np.testing.assert_allclose(pd["bipolar_mV"][d >= 16], 3.0)
    np.testing.assert_allclose(pd["unipolar_mV"], 1.5 * pd["bipolar_mV"] + 2.0)
    assert pd["lat_ms"].min() == 0.0  # the activation origin is a vertex
    assert len(s.points) == 400 and s.trace.shape == (40, 3)
