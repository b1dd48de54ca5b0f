"""Standard layout: the named veins land in their quadrants, whatever the rigid motion or the
handedness of the coordinate frame."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh import CardiacUnfoldWarning, read_mesh
from cardiac_unfold.prepare.cut import Plane, open_la
from cardiac_unfold.unfold.layout import hole_names, unfold_la_standard


@pytest.fixture(scope="module")
def opened():
    ph = phantoms.la(closed=True, edge_mm=2.0)
    return ph, open_la(ph.mesh, labels=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))


def _expected_quadrants(lay, view):
    sign = -1 if view == "epi" else 1  # left veins at -u seen from outside, +u from inside
    c = np.mean([lay.vein_uv_mm[v] for v in ("LSPV", "LIPV", "RSPV", "RIPV")], axis=0)
    rel = {k: np.asarray(v) - c for k, v in lay.vein_uv_mm.items()}
    return (
        sign * rel["LSPV"][0] > 0
        and rel["LSPV"][1] > 0
        and sign * rel["LIPV"][0] > 0
        and rel["LIPV"][1] < 0
        and sign * rel["RSPV"][0] < 0
        and rel["RSPV"][1] > 0
        and sign * rel["RIPV"][0] < 0
        and rel["RIPV"][1] < 0
    )


@pytest.mark.parametrize("boundary", ["square", "disc"])
@pytest.mark.parametrize("view", ["epi", "endo"])
def test_phantom_veins_in_their_quadrants(opened, boundary, view):
    _, op = opened
    res, lay = unfold_la_standard(op.mesh, boundary=boundary, view=view)
    assert lay.quadrants_ok and _expected_quadrants(lay, view)
    assert not lay.frame_mirrored  # the phantom is built in a right-handed LPS frame
    assert abs(lay.rotation_residual_deg) < 5.0
    assert sorted(n for n in hole_names(res) if n) == ["LAA", "LIPV", "LSPV", "RIPV", "RSPV"]
    # the chosen start is a rim vertex and the unfold is one-to-one
    assert res.start_vertex in set(res.rim.tolist()) and res.n_flipped == 0


def test_layout_is_invariant_under_rigid_motion(opened):
    _, op = opened
    res0, lay0 = unfold_la_standard(op.mesh)
    R = Rotation.from_euler("xyz", [30, -50, 110], degrees=True).as_matrix()  # fixed, seeded
    moved = op.mesh.replace(V=op.mesh.V @ R.T + [12.0, -40.0, 7.0])
    res1, lay1 = unfold_la_standard(moved)
    assert lay1.quadrants_ok
    # same start vertex (chosen from the anatomy, not the coordinates) → the same map
    assert lay1.start_vertex == lay0.start_vertex
    np.testing.assert_allclose(res1.uv, res0.uv, atol=1e-6 * res0.scale)


def test_mirrored_frame_follows_the_names(opened):
    _, op = opened
    mirrored = op.mesh.replace(V=op.mesh.V * [-1.0, 1.0, 1.0], F=op.mesh.F[:, ::-1])
    with pytest.warns(CardiacUnfoldWarning, match="mirrored"):
        res, lay = unfold_la_standard(mirrored)
    assert lay.frame_mirrored and lay.quadrants_ok


def test_layout_needs_named_veins(opened):
    _, op = opened
    anon = op.mesh.replace(
        point_data={k: v for k, v in op.mesh.point_data.items() if k != "ostium"}
    )
    anon = anon.replace(point_data={**anon.point_data, "autolabels": np.full(anon.n_vertices, 36)})
    # unnamed holes are named from their geometry (prepare/naming.py): same layout as named
    res_anon, lay_anon = unfold_la_standard(anon)
    res, lay = unfold_la_standard(op.mesh)
    assert lay_anon.quadrants_ok and lay.quadrants_ok
    for k, uv in lay.vein_uv_mm.items():
        assert np.allclose(lay_anon.vein_uv_mm[k], uv, atol=1e-6), k
    # too few holes to name: the error says what to do
    disc = phantoms.hemisphere(n_vertices=500)
    with pytest.raises(LandmarkError, match="needs the four pulmonary veins"):
        unfold_la_standard(disc)
    with pytest.raises(LandmarkError, match="do not also give --start"):
        unfold_la_standard(op.mesh, start_xyz=[0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("rel", "mv"),
    [
        (
            "lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp",
            "lasc2013_b002/data/mri/testing/b002/mitralplane.csv",
        ),
        ("la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp", None),
    ],
)
def test_real_las_in_standard_layout(shared_data, rel, mv):
    from cardiac_unfold.prepare.mitral import read_mitral_plane

    mesh = read_mesh(shared_data(rel))
    plane = read_mitral_plane(shared_data(mv)) if mv else None
    op = open_la(mesh, labels=True, mv_plane=plane)
    with warnings.catch_warnings():
        # both data sets are in mirrored (image-like) frames: the layout warns and mirrors
        warnings.simplefilter("ignore", CardiacUnfoldWarning)
        res, lay = unfold_la_standard(op.mesh)
    assert lay.quadrants_ok, lay.vein_uv_mm
    assert res.n_flipped == 0
    assert sorted(n for n in hole_names(res) if n) == ["LAA", "LIPV", "LSPV", "RIPV", "RSPV"]


def test_inward_faces_still_converge(opened):
    # faces pointing inward mirror the map (epi view kept); moving the start must then turn it the
    # other way, or the rotation never converges (found on the shape-cohort LAs)
    _, op = opened
    inward = op.mesh.replace(F=op.mesh.F[:, ::-1])
    res, lay = unfold_la_standard(inward)
    _, lay_out = unfold_la_standard(op.mesh)
    assert res.orientation == "inward"
    # as close as the outward mesh gets (the square is nearly, not exactly, a rotation of the
    # start: both stop within a few degrees); before the fix the inward one ended ~90° off
    assert lay.quadrants_ok
    assert abs(lay.rotation_residual_deg) <= abs(lay_out.rotation_residual_deg) + 1.0
