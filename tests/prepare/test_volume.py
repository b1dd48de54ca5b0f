"""Label volume → surface: geometry in patient mm, labels, smoothing, errors, and LASC b002."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cardiac_unfold.errors import InputFileError, LandmarkError, MissingDependencyError, OptionError
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.checks import inspect_mesh
from cardiac_unfold.mesh.geometry import edge_lengths, surface_area
from cardiac_unfold.mesh.io import to_pyvista
from cardiac_unfold.prepare.volume import (
    LabelVolume,
    is_volume_path,
    read_label_volume,
    smooth_taubin,
    surface_from_labels,
)

B002 = "lasc2013_b002/data/mri/testing/b002/"
SPACING = np.array([0.8, 1.1, 1.4])
ORIGIN = np.array([-40.0, 12.0, 100.0])
SHAPE = (60, 50, 44)


def _direction(det: int) -> np.ndarray:
    D = Rotation.from_euler("xyz", [30, -20, 50], degrees=True).as_matrix()
    if det < 0:
        D[:, 2] *= -1  # a mirrored (left-handed) voxel frame, as some scanners write
    return D


def _grid(D):
    ijk = np.indices(SHAPE).reshape(3, -1).T
    X = ORIGIN + (ijk * SPACING) @ D.T
    c = ORIGIN + (np.asarray(SHAPE) / 2 * SPACING) @ D.T
    return X, c


def _signed_volume(m, c):
    from cardiac_unfold.mesh.geometry import signed_volume

    return signed_volume(m.V, m.F, c)


@pytest.mark.parametrize("det", [1, -1])
def test_sphere_in_a_rotated_anisotropic_volume_has_the_right_size_and_place(det):
    D = _direction(det)
    X, c = _grid(D)
    R = 13.0
    lab = (np.linalg.norm(X - c, axis=1) < R).reshape(SHAPE).astype(np.uint8) * 36
    m = surface_from_labels(LabelVolume(lab, SPACING, ORIGIN, D), edge_mm=1.0)
    r = inspect_mesh(m)
    assert (r.n_components, len(r.loops), r.euler_characteristic) == (1, 0, 2)
    assert r.n_nonmanifold_edges == 0 and r.n_nonmanifold_vertices == 0
    radius = np.linalg.norm(m.V - c, axis=1)
    # The blur (σ = 0.7 mm) and Taubin smoothing shrink a 13 mm sphere by ≈ σ²/R ≈ 0.04 mm plus
    # marching-cubes bias; measured 12.93 mm: allow 1.5 % of R. Scatter is the voxel digitisation.
    assert abs(radius.mean() - R) < 0.015 * R
    assert radius.std() < 0.2
    assert abs(surface_area(m.V, m.F) / (4 * np.pi * R**2) - 1) < 0.02
    assert _signed_volume(m, c) > 0  # outward normals, also for the mirrored frame
    assert abs(edge_lengths(m.V, m.F).mean() - 1.0) < 0.1
    assert set(m.point_data["autolabels"].tolist()) == {36}


def test_ellipsoid_orientation_follows_the_direction_matrix():
    # An ellipsoid defined in patient space: if the direction matrix were ignored (or applied
    # transposed) the surface would be rotated and miss its implicit equation by millimetres.
    D = _direction(1)
    X, c = _grid(D)
    Q = Rotation.from_euler("z", 35, degrees=True).as_matrix()
    axes = np.array([16.0, 12.0, 9.0])
    lab = (np.linalg.norm(((X - c) @ Q) / axes, axis=1) < 1).reshape(SHAPE).astype(np.uint8) * 36
    m = surface_from_labels(LabelVolume(lab, SPACING, ORIGIN, D), edge_mm=1.0)
    Y = (m.V - c) @ Q
    k0 = np.linalg.norm(Y / axes, axis=1)
    dist = k0 * (k0 - 1) / np.linalg.norm(Y / axes**2, axis=1)  # ≈ signed distance, mm
    # Voxel centres decide the label, so the true boundary is known to ±half a voxel diagonal
    # (≤ 0.5 · 1.4 mm); measured max 0.44 mm, mean −0.05 mm.
    assert np.abs(dist).max() < 0.7
    assert abs(dist.mean()) < 0.15


def test_labels_are_carried_to_the_vertices():
    D = _direction(1)
    X, c = _grid(D)
    inside = np.linalg.norm(X - c, axis=1) < 13.0
    side = (X - c) @ D[:, 0] > 0
    lab = np.where(inside, np.where(side, 79, 36), 0).reshape(SHAPE).astype(np.uint8)
    m = surface_from_labels(LabelVolume(lab, SPACING, ORIGIN, D), edge_mm=1.0)
    expect = np.where((m.V - c) @ D[:, 0] > 0, 79, 36)
    near_cut = np.abs((m.V - c) @ D[:, 0]) < 1.5  # within a voxel of the label border
    assert m.point_data["autolabels"].dtype == np.int64
    assert (m.point_data["autolabels"][~near_cut] == expect[~near_cut]).all()


def test_keeps_the_largest_component_and_drops_islands():
    D = np.eye(3)
    X, c = _grid(D)
    lab = (np.linalg.norm(X - c, axis=1) < 12).astype(np.uint8) * 36
    lab[np.linalg.norm(X - (c + [20.0, 0, 0]), axis=1) < 3] = 36  # a separate island
    m = surface_from_labels(LabelVolume(lab.reshape(SHAPE), SPACING, ORIGIN, D), edge_mm=1.5)
    assert inspect_mesh(m).n_components == 1
    assert np.linalg.norm(m.V - c, axis=1).max() < 13.0


def test_threshold_foreground():
    D = np.eye(3)
    X, c = _grid(D)
    prob = np.clip(1.0 - np.linalg.norm(X - c, axis=1) / 20.0, 0, 1).reshape(SHAPE)
    m = surface_from_labels(LabelVolume(prob, SPACING, ORIGIN, D), threshold=0.5, edge_mm=1.5)
    assert abs(np.linalg.norm(m.V - c, axis=1).mean() - 10.0) < 0.3


@pytest.mark.parametrize("suffix", [".nii.gz", ".mha", ".nrrd"])
def test_read_label_volume_keeps_spacing_origin_direction(tmp_path, suffix):
    sitk = pytest.importorskip("SimpleITK")
    D = _direction(1)
    lab = np.zeros(SHAPE, np.uint8)
    lab[10:20, 5:30, 7:9] = 76
    img = sitk.GetImageFromArray(lab.transpose(2, 1, 0))
    img.SetSpacing(tuple(SPACING))
    img.SetOrigin(tuple(ORIGIN))
    img.SetDirection(tuple(D.ravel()))
    path = tmp_path / f"lab{suffix}"
    sitk.WriteImage(img, str(path))
    assert is_volume_path(path)
    vol = read_label_volume(path)
    assert vol.labels.shape == SHAPE and (vol.labels == lab).all()
    np.testing.assert_allclose(vol.spacing, SPACING, atol=1e-6)
    ijk = np.array([[0, 0, 0], [3, 7, 11], [59, 49, 43]])
    ref = np.array([img.TransformContinuousIndexToPhysicalPoint(tuple(map(float, p))) for p in ijk])
    np.testing.assert_allclose(vol.index_to_physical(ijk), ref, atol=1e-5)
    np.testing.assert_allclose(vol.physical_to_index(ref), ijk, atol=1e-5)
    np.testing.assert_allclose(vol.affine[:3, 3], ORIGIN, atol=1e-6)
    assert vol.present_labels() == (76,)


def test_smooth_taubin_removes_noise_without_shrinking():
    from cardiac_unfold import phantoms

    m = phantoms.la(closed=True, edge_mm=2.0).mesh
    rng = np.random.default_rng(3)
    n = m.V.shape[0]
    noisy = m.V + rng.normal(scale=0.3, size=(n, 3))
    before = noisy.copy()
    out = smooth_taubin(noisy, m.F, n_iter=10)
    # Noise goes down and the surface area stays (a Laplacian would shrink it by several %).
    assert np.linalg.norm(out - m.V, axis=1).mean() < 0.6 * np.linalg.norm(noisy - m.V, axis=1).mean()
    a0 = surface_area(m.V, m.F)
    assert abs(surface_area(out, m.F) / a0 - 1) < 0.02
    assert (noisy == before).all()  # the input is not modified
    with pytest.raises(OptionError, match="0 < lam < -mu"):
        smooth_taubin(m.V, m.F, lam=0.6, mu=-0.5)
    with pytest.raises(OptionError, match="n_iter"):
        smooth_taubin(m.V, m.F, n_iter=-1)


def test_volume_errors(tmp_path):
    D = np.eye(3)
    empty = LabelVolume(np.zeros((8, 8, 8), np.uint8), (1, 1, 1), (0, 0, 0), D)
    with pytest.raises(LandmarkError, match="no foreground"):
        surface_from_labels(empty)
    lab = np.zeros((12, 12, 12), np.uint8)
    lab[3:9, 3:9, 3:9] = 1
    vol = LabelVolume(lab, (1, 1, 1), (0, 0, 0), D)
    with pytest.raises(LandmarkError, match=r"holds labels \[1\] but none of the requested"):
        surface_from_labels(vol, labels=[36, 37])
    with pytest.raises(OptionError, match="either labels or threshold"):
        surface_from_labels(vol, labels=[1], threshold=0.5)
    with pytest.raises(OptionError, match="edge_mm"):
        surface_from_labels(vol, edge_mm=0.01)
    with pytest.raises(InputFileError, match="3D"):
        LabelVolume(np.zeros((4, 4)), (1, 1, 1), (0, 0, 0), D)
    with pytest.raises(InputFileError, match="spacing"):
        LabelVolume(lab, (1, 0, 1), (0, 0, 0), D)
    with pytest.raises(InputFileError, match="determinant"):
        LabelVolume(lab, (1, 1, 1), (0, 0, 0), 2 * D)
    with pytest.raises(InputFileError, match="no such file"):
        read_label_volume(tmp_path / "missing.nii.gz")
    bad = tmp_path / "bad.mha"
    bad.write_text("not an image")
    with pytest.raises(InputFileError, match="SimpleITK could not read"):
        read_label_volume(bad)
    with pytest.raises(InputFileError, match="not a label volume suffix"):
        read_label_volume(__file__)


def test_2d_image_is_rejected(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "slice.mha"
    sitk.WriteImage(sitk.GetImageFromArray(np.zeros((5, 6), np.uint8)), str(p))
    with pytest.raises(InputFileError, match="2D image"):
        read_label_volume(p)


def test_missing_simpleitk_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "SimpleITK", None)
    p = tmp_path / "x.nii.gz"
    p.write_bytes(b"\0")
    with pytest.raises(MissingDependencyError, match=r"cardiac-unfold\[volume\]"):
        read_label_volume(p)


def test_lasc_b002_surface_matches_the_challenge_mesh(shared_data):
    """The b002 label volume contoured here lies within a voxel of LASC's own gt_noclip_mesh."""
    vol = read_label_volume(shared_data(B002 + "gt_noclip.mhd"))
    assert vol.labels.shape == (320, 320, 140)
    np.testing.assert_allclose(vol.spacing, [1.25, 1.25, 1.37])
    assert vol.present_labels() == (36, 37, 76, 77, 78, 79)
    m = surface_from_labels(vol, edge_mm=1.0)
    r = inspect_mesh(m)
    assert (r.n_components, len(r.loops), r.euler_characteristic) == (1, 0, 2)
    gt = read_mesh(shared_data(B002 + "gt_noclip_mesh.vtp"))
    ours, ref = to_pyvista(m), to_pyvista(gt)
    d1 = np.abs(ours.compute_implicit_distance(ref)["implicit_distance"])
    d2 = np.abs(ref.compute_implicit_distance(ours)["implicit_distance"])
    # Measured: ours→gt mean 0.10 mm, p95 0.24 mm; gt→ours mean 0.10 mm, p95 0.26 mm.
    # Required: within one voxel (1.25 mm) at the 95th percentile, mean below a quarter voxel.
    for d in (d1, d2):
        assert d.mean() < 0.3
        assert np.percentile(d, 95) < 1.25
    assert abs(r.area_mm2 / inspect_mesh(gt).area_mm2 - 1) < 0.02
    from scipy.spatial import cKDTree

    _, nn = cKDTree(gt.V).query(m.V)
    agree = np.mean(np.rint(gt.point_data["autolabels"][nn]) == m.point_data["autolabels"])
    assert agree > 0.95  # measured 0.983; disagreement only along the label borders
