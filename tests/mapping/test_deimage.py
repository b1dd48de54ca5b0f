"""DE-MRI projection: exact sampling of known images, the synthetic LGE phantom, error paths."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mapping.deimage import (
    blood_pool,
    project_image,
    read_image,
    sample_along_normals,
    sample_image,
    write_image,
)
from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.prepare.volume import LabelVolume

ROT = phantoms._rotation((1.0, -2.0, 0.5), 33.0)


def _grid_image(
    fn, *, lo=(-45.0, -45.0, -45.0), hi=(45.0, 45.0, 45.0), spacing=(0.7, 0.9, 2.0), direction=ROT
):
    """An image whose voxel centres carry fn(x) (x in patient mm), covering the box lo..hi."""
    sp = np.asarray(spacing)
    box = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
    local = box @ direction
    l0 = local.min(axis=0)
    dims = np.ceil((local.max(axis=0) - l0) / sp).astype(int) + 1
    origin = direction @ l0
    ijk = np.stack(np.meshgrid(*(np.arange(n) for n in dims), indexing="ij"), -1).reshape(-1, 3)
    X = origin + (ijk * sp) @ direction.T
    return LabelVolume(fn(X).reshape(dims), sp, origin, direction)


@pytest.fixture(scope="module")
def la_phantom():
    return phantoms.la(edge_mm=1.5)


@pytest.fixture(scope="module")
def de(la_phantom):
    return phantoms.de_mri_la(la_phantom)


def _dice(a, b) -> float:
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    return 2.0 * (a & b).sum() / (a.sum() + b.sum())


def test_linear_image_sampled_exactly_and_mip_at_the_window_end(la_phantom):
    # trilinear interpolation reproduces a function linear in the index, and the index is affine
    # in the position whatever the direction matrix: exact to round-off (1e-9 of the values)
    a = np.array([0.7, -1.3, 2.1])

    def f(X):
        return X @ a + 5.0

    img = _grid_image(f)
    m = la_phantom.mesh
    P = m.V + np.random.default_rng(3).normal(0, 1.0, m.V.shape)
    assert np.allclose(sample_image(img, P), f(P), atol=1e-9)
    N = geometry.vertex_normals(m.V, m.F)
    mip, t = sample_along_normals(img, m.V, N, window_mm=(-1.0, 3.0))
    # the maximum of a linear function over the window is at one of its ends
    expect = f(m.V) + np.maximum(-1.0 * (N @ a), 3.0 * (N @ a))
    assert np.allclose(mip, expect, atol=1e-9)
    mean, _ = sample_along_normals(img, m.V, N, window_mm=(-1.0, 3.0), projection="mean")
    assert np.allclose(mean, f(m.V) + t.mean() * (N @ a), atol=1e-9)


def test_mip_of_a_known_profile_on_a_plane():
    # points of the plane z = 0 with normals +z, an image varying along z only: a peak of 7 at z = 2 on a 0.5 mm
    # grid (the peak is a voxel centre and a sample of the window), piecewise linear between
    xs = np.linspace(-5, 5, 11)
    V = np.array([(x, y, 0.0) for y in xs for x in xs])
    prof = lambda z: np.maximum(0.0, 7.0 - 2.0 * np.abs(z - 2.0))  # noqa: E731
    img = _grid_image(
        lambda X: prof(X[:, 2]),
        lo=(-8, -8, -4),
        hi=(8, 8, 6),
        spacing=(1.0, 1.0, 0.5),
        direction=np.eye(3),
    )
    N = np.tile([0.0, 0.0, 1.0], (V.shape[0], 1))
    mip, t = sample_along_normals(img, V, N, window_mm=(-1.0, 3.0), step_mm=0.25)
    assert np.allclose(mip, 7.0, atol=1e-12)
    mean, t = sample_along_normals(
        img, V, N, window_mm=(-1.0, 3.0), step_mm=0.25, projection="mean"
    )
    assert np.allclose(mean, prof(t).mean(), atol=1e-12)
    # a window that stops short of the peak sees the ramp: max at its far end, z = 1
    mip1, _ = sample_along_normals(img, V, N, window_mm=(-1.0, 1.0), step_mm=0.25)
    assert np.allclose(mip1, prof(1.0), atol=1e-12)


@pytest.mark.parametrize("use_mask", [True, False])
def test_synthetic_lge_patches_recovered(la_phantom, de, use_mask):
    res = project_image(la_phantom.mesh, de.image, mask=de.mask if use_mask else None)
    truth = de.enhanced_at(la_phantom.mesh.V)
    # Dice >= 0.9 on vertices (the criterion); measured 0.94: the MIP window and the
    # 2 mm slices spread a patch by about a voxel at its border
    assert _dice(res.scar, truth) >= 0.9
    # the pool is the blood only: Rician mean sqrt(B^2 + s^2) ~ B + s^2/2B = 100.5, SD ~ 10;
    # 1 % and 5 % tolerances cover the sampling error of > 20 000 noisy voxels and the few
    # partial-volume voxels the 3 mm margin still lets in
    assert res.pool.mean == pytest.approx(100.5, rel=0.01)
    assert res.pool.sd == pytest.approx(10.0, rel=0.05)
    assert res.pool.source == ("mask" if use_mask else "surface")
    assert res.covered_fraction == 1.0
    assert res.intensity.dtype == np.float32 and res.scar.dtype == np.uint8
    # scar area = barycentric vertex areas of scar vertices; percent of the sampled wall
    va = geometry.vertex_areas(la_phantom.mesh.V, la_phantom.mesh.F)
    assert res.scar_area_mm2 == pytest.approx(va[res.scar == 1].sum(), rel=1e-12)
    assert res.scar_percent == pytest.approx(100 * res.scar_area_mm2 / va.sum(), rel=1e-12)


def test_other_field_of_view_and_direction(la_phantom):
    # another direction matrix, voxel size and a field of view that misses the right veins
    # (x < -12 mm; the rotation is about x so the crop stays a crop): covered vertices are as
    # good, the others are NaN and never scar
    m = la_phantom.mesh
    lo = m.V.min(axis=0) - 5.0
    lo[0] = -12.0
    de2 = phantoms.de_mri_la(
        la_phantom,
        spacing_mm=(0.8, 2.2, 0.7),
        direction=phantoms._rotation((1.0, 0.0, 0.0), -40.0),
        fov_mm=(lo, m.V.max(axis=0) + 5.0),
        seed=7,
    )
    res = project_image(m, de2.image, mask=de2.mask)
    ok = np.isfinite(res.intensity)
    assert 0.5 < res.covered_fraction < 0.95
    assert not res.scar[~ok].any()
    assert _dice(res.scar[ok], de2.enhanced_at(m.V[ok])) >= 0.9
    with pytest.raises(InputFileError, match="covers only"):
        project_image(m, de2.image, mask=de2.mask, min_covered=0.95)


def test_rigid_motion_of_mesh_and_image_changes_nothing(la_phantom, de):
    R = phantoms._rotation((2.0, 1.0, 0.0), 70.0)
    t = np.array([30.0, -12.0, 100.0])
    img = de.image
    moved = LabelVolume(img.labels, img.spacing, R @ img.origin + t, R @ img.direction)
    m2 = la_phantom.mesh.replace(V=la_phantom.mesh.V @ R.T + t)
    a = project_image(la_phantom.mesh, img)
    b = project_image(m2, moved)
    # the mask-less pool samples a different voxel subset after the motion (its bounding box
    # changes): the mean moves by < 0.5 %, so de_sd by < 0.05 SD; the MIP itself is identical
    assert np.allclose(a.intensity, b.intensity, atol=1e-3)
    assert b.pool.mean == pytest.approx(a.pool.mean, rel=5e-3)


def test_iir_rule_and_threshold(la_phantom, de):
    res = project_image(la_phantom.mesh, de.image, mask=de.mask, threshold_iir=1.5)
    assert res.rule == "iir"
    expect = np.nan_to_num(res.intensity / res.pool.mean, nan=0) >= 1.5
    assert np.array_equal(res.scar.astype(bool), expect)
    assert np.allclose(
        res.iir, res.intensity / np.float32(res.pool.mean), rtol=1e-6, equal_nan=True
    )
    lo = project_image(la_phantom.mesh, de.image, mask=de.mask, threshold_sd=1.0)
    assert lo.scar.sum() >= project_image(la_phantom.mesh, de.image, mask=de.mask).scar.sum()


def test_to_mesh_never_overwrites(la_phantom, de):
    res = project_image(la_phantom.mesh, de.image, mask=de.mask)
    m = res.to_mesh(la_phantom.mesh)
    assert {"de_intensity", "de_sd", "de_iir", "de_scar"} <= set(m.point_data)
    with pytest.raises(OptionError, match="never overwritten"):
        res.to_mesh(m)
    assert "x_sd" in res.to_mesh(m, prefix="x").point_data


def test_integer_voxels_and_chunks_give_the_same_values(la_phantom, de, monkeypatch):
    # an int16 image is interpolated in float exactly as its float copy; chunking the vertices
    # (here 100 samples, 5 vertices, per chunk) changes nothing
    from cardiac_unfold.mapping import deimage

    img = de.image
    q = LabelVolume(np.round(img.labels).astype(np.int16), img.spacing, img.origin, img.direction)
    f = LabelVolume(np.round(img.labels).astype(np.float64), img.spacing, img.origin,
                    img.direction)
    N = geometry.vertex_normals(la_phantom.mesh.V, la_phantom.mesh.F)
    a, _ = sample_along_normals(q, la_phantom.mesh.V, N)
    b, _ = sample_along_normals(f, la_phantom.mesh.V, N)
    assert np.allclose(a, b, rtol=0, atol=1e-9)
    monkeypatch.setattr(deimage, "_CHUNK", 100)
    c, _ = sample_along_normals(f, la_phantom.mesh.V, N)
    assert np.array_equal(b, c, equal_nan=True)


def test_write_read_roundtrip(tmp_path, de):
    p = write_image(de.image, tmp_path / "de.nii.gz")
    back = read_image(p)
    assert np.allclose(back.spacing, de.image.spacing)
    assert np.allclose(back.origin, de.image.origin, atol=1e-4)
    assert np.allclose(back.direction, de.image.direction, atol=1e-6)
    assert np.array_equal(back.labels, de.image.labels)
    assert [q.name for q in tmp_path.iterdir()] == ["de.nii.gz"]


# ------------------------------------------------------------------------------ errors
def test_no_overlap_errors_name_the_cause(la_phantom, de):
    m = la_phantom.mesh
    far = m.replace(V=m.V + 500.0)
    with pytest.raises(InputFileError, match="does not overlap the mesh"):
        project_image(far, de.image)
    # scanner coordinates rarely contain the origin: move the scan 100 mm away, then a mesh in
    # metres (0.1 m away) misses it, and so does one with x and y negated (RAS)
    img = de.image
    shifted = LabelVolume(img.labels, img.spacing, img.origin + [40.0, 40.0, 100.0], img.direction)
    with pytest.raises(InputFileError, match="--units m"):
        project_image(m.replace(V=(m.V + [40.0, 40.0, 100.0]) / 1000.0), shifted)
    ras = m.replace(V=(m.V + [40.0, 40.0, 100.0]) * np.array([-1.0, -1.0, 1.0]))
    with pytest.raises(InputFileError, match="RAS"):
        project_image(ras, shifted)


def test_pool_errors(la_phantom, de):
    m = la_phantom.mesh
    empty = LabelVolume(
        np.zeros_like(de.mask.labels), de.mask.spacing, de.mask.origin, de.mask.direction
    )
    with pytest.raises(InputFileError, match="no non-zero voxels"):
        project_image(m, de.image, mask=empty)
    with pytest.raises(InputFileError, match="no labels 36 voxels"):
        project_image(m, de.image, mask=de.mask, mask_labels=[36])
    with pytest.raises(OptionError, match="smaller --margin-mm"):
        project_image(m, de.image, mask=de.mask, margin_mm=40.0)
    # a flat patch encloses no blood: without a mask that is an error that asks for one
    patch = phantoms.disc(radius_mm=15.0, n_vertices=400)
    with pytest.raises(InputFileError, match="pass the LA segmentation as --mask"):
        project_image(patch, de.image)
    far = LabelVolume(de.mask.labels, de.mask.spacing, de.mask.origin + 400.0, de.mask.direction)
    with pytest.raises(InputFileError, match="does not overlap the DE image"):
        project_image(m, de.image, mask=far)
    const = LabelVolume(
        np.full(de.image.labels.shape, 5.0, np.float32),
        de.image.spacing,
        de.image.origin,
        de.image.direction,
    )
    with pytest.raises(InputFileError, match="constant"):
        blood_pool(const, mask=de.mask)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"window_mm": (3.0, -1.0)}, "expected A < B"),
        ({"window_mm": (1.0,)}, "two numbers"),
        ({"projection": "median"}, "use max"),
        ({"margin_mm": -1.0}, ">= 0"),
        ({"threshold_sd": 3.0, "threshold_iir": 1.3}, "one scar rule"),
        ({"threshold_iir": 0.0}, "IIR > 0"),
        ({"step_mm": 0.0}, "positive"),
    ],
)
def test_option_errors(la_phantom, de, kw, match):
    with pytest.raises(OptionError, match=match):
        project_image(la_phantom.mesh, de.image, mask=de.mask, **kw)


def test_read_image_errors(tmp_path):
    with pytest.raises(InputFileError, match="not an image suffix"):
        read_image(tmp_path / "x.vtp")
    with pytest.raises(InputFileError, match="no such file"):
        read_image(tmp_path / "x.nii.gz")
    with pytest.raises(InputFileError, match="write .nii"):
        write_image(
            LabelVolume(np.zeros((2, 2, 2)), (1, 1, 1), (0, 0, 0), np.eye(3)), tmp_path / "x.mhd"
        )


def test_mesh_facing_inward_is_sampled_outward(la_phantom, de):
    m = la_phantom.mesh
    inv = Mesh(m.V, m.F[:, ::-1])
    a = project_image(m, de.image, mask=de.mask)
    b = project_image(inv, de.image, mask=de.mask)
    assert b.normals_flipped and not a.normals_flipped
    assert np.allclose(a.intensity, b.intensity, atol=1e-4)


def test_docstring_examples_run():
    import doctest

    from cardiac_unfold.mapping import deimage

    assert doctest.testmod(deimage, optionflags=doctest.ELLIPSIS).failed == 0


def test_mask_on_another_grid(la_phantom, de):
    # a blood-pool mask on its own grid (1.5 mm, other axes): the pool is the DE voxels inside it,
    # with the statistics of the image's own mask (Rician mean ~100.5, sigma 10) within 1 %/5 %;
    # trilinear values at the mask's voxel centres would give sigma ~5.5 (the noise averaged)
    R = phantoms._rotation((0.0, 0.0, 1.0), 50.0)
    sp = np.array([1.5, 1.5, 1.5])
    lo = la_phantom.mesh.V.min(axis=0) - 5.0
    hi = la_phantom.mesh.V.max(axis=0) + 5.0
    box = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T @ R
    l0 = box.min(axis=0)
    dims = np.ceil((box.max(axis=0) - l0) / sp).astype(int) + 1
    ijk = np.stack(np.meshgrid(*(np.arange(n) for n in dims), indexing="ij"), -1).reshape(-1, 3)
    X = R @ l0 + (ijk * sp) @ R.T
    inside = phantoms._la_field(X, phantoms._la_tubes()) < 0
    mask = LabelVolume(inside.reshape(dims).astype(np.uint8), sp, R @ l0, R)
    pool = blood_pool(de.image, mask=mask)
    assert pool.mean == pytest.approx(100.5, rel=0.01)
    assert pool.sd == pytest.approx(10.0, rel=0.05)
