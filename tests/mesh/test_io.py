"""Round trips for every format, arrays kept, vertex order kept, errors for broken files."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pytest

from cardiac_unfold.errors import InputFileError, MeshError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, read_mesh, write_mesh


def _mesh(seed=0):
    """A small irregular surface (a perturbed grid, shuffled vertex order) with arrays."""
    rng = np.random.default_rng(seed)
    n = 6
    x, y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)] * 3.0 + rng.normal(0, 0.3, (n * n, 3))
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            F += [(a, b, c), (a, c, d)]
    F = np.asarray(F)
    perm = rng.permutation(n * n)  # vertex order must survive: make it non-trivial
    inv = np.argsort(perm)
    V = V[perm]
    F = inv[F]
    pd = {
        "scalar": rng.normal(size=n * n),
        "labels": rng.integers(30, 80, n * n).astype(np.int64),
        "uv": rng.normal(size=(n * n, 2)),
    }
    cd = {"face_val": rng.normal(size=F.shape[0]).astype(np.float32)}
    return Mesh(V, F, point_data=pd, cell_data=cd)


@pytest.mark.parametrize("suffix", [".vtp", ".vtk", ".vtu", ".ply"])
def test_round_trip_keeps_vertices_faces_and_arrays(tmp_path, suffix):
    m = _mesh()
    path = write_mesh(m, tmp_path / f"m{suffix}")
    r = read_mesh(path)
    np.testing.assert_array_equal(r.F, m.F)
    # PLY stores float64 coordinates as double: exact. VTK formats too.
    np.testing.assert_array_equal(r.V, m.V)
    for k, v in m.point_data.items():
        np.testing.assert_allclose(r.point_data[k], v, rtol=0, atol=0)
    np.testing.assert_allclose(r.cell_data["face_val"], m.cell_data["face_val"], rtol=0, atol=0)


@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_geometry_only_formats_keep_geometry_and_warn(tmp_path, suffix):
    m = _mesh()
    with pytest.warns(CardiacUnfoldWarning, match="cannot hold arrays"):
        path = write_mesh(m, tmp_path / f"m{suffix}")
    r = read_mesh(path)
    if suffix == ".obj":  # our own OBJ writer/reader: exact and same order
        np.testing.assert_array_equal(r.F, m.F)
        np.testing.assert_array_equal(r.V, m.V)
    else:  # STL stores float32 triangle soups; VTK merges coincident points
        assert r.n_faces == m.n_faces
        assert r.n_vertices == m.n_vertices
        np.testing.assert_allclose(np.sort(r.V, axis=0), np.sort(m.V, axis=0), atol=1e-5)


def test_ascii_ply_and_quads_are_read(tmp_path):
    p = tmp_path / "q.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "property float temp\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n"
    )
    with pytest.warns(CardiacUnfoldWarning, match="triangulated"):
        m = read_mesh(p)
    assert m.n_faces == 2 and m.n_vertices == 4
    np.testing.assert_allclose(m.point_data["temp"], [1, 2, 3, 4])


def test_vtk_polygons_are_triangulated_with_warning(tmp_path):
    import pyvista as pv

    quad = pv.Plane(i_resolution=3, j_resolution=2)  # quads
    quad.save(tmp_path / "quad.vtp")
    with pytest.warns(CardiacUnfoldWarning, match="triangulated"):
        m = read_mesh(tmp_path / "quad.vtp")
    assert m.n_faces == 12 and m.n_vertices == quad.n_points


def test_units_conversion_and_metre_warning(tmp_path):
    m = _mesh()
    small = m.replace(V=m.V / 1000.0)
    path = write_mesh(small, tmp_path / "metres.vtp")
    with pytest.warns(CardiacUnfoldWarning, match="--units m"):
        read_mesh(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = read_mesh(path, units="m")
    np.testing.assert_allclose(r.V, m.V, rtol=1e-12)


def test_write_is_atomic_and_leaves_no_temporary(tmp_path):
    m = _mesh()
    write_mesh(m, tmp_path / "a.vtp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.vtp"]
    with pytest.raises(InputFileError, match="does not exist"):
        write_mesh(m, tmp_path / "missing" / "a.vtp")
    with pytest.raises(InputFileError, match="unsupported output format"):
        write_mesh(m, tmp_path / "a.xyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.vtp"]


def test_reading_does_not_modify_the_input(tmp_path):
    path = write_mesh(_mesh(), tmp_path / "a.vtp")
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    m = read_mesh(path)
    with pytest.raises(ValueError):
        m.V[0, 0] = 1.0  # arrays are read-only
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


@pytest.mark.parametrize(
    ("content", "suffix", "match"),
    [
        (b"this is not a mesh", ".vtp", "VTK could not read"),
        (b"this is not a mesh", ".ply", "not a PLY file"),
        (b"", ".vtk", "is empty"),
        (
            b"# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n",
            ".vtk",
            "no polygons",
        ),
        (b"v 0 0 0\nv 1 0 0\n", ".obj", "no faces"),
    ],
)
def test_broken_files_raise_input_file_error(tmp_path, content, suffix, match):
    p = tmp_path / f"bad{suffix}"
    p.write_bytes(content)
    with pytest.raises(InputFileError, match=match):
        read_mesh(p)


def test_truncated_files_raise(tmp_path):
    m = _mesh()
    for suffix in (".vtp", ".ply"):
        good = write_mesh(m, tmp_path / f"good{suffix}").read_bytes()
        bad = tmp_path / f"trunc{suffix}"
        bad.write_bytes(good[: len(good) // 2])
        with pytest.raises(InputFileError):
            read_mesh(bad)


def test_nan_and_out_of_range_indices_in_files(tmp_path):
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshError, match="NaN"):
        read_mesh(nan)
    oor = tmp_path / "oor.obj"
    oor.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(MeshError, match="refers to vertex 8"):
        read_mesh(oor)


def test_missing_file_folder_and_suffix(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        read_mesh(tmp_path / "nope.vtp")
    with pytest.raises(InputFileError, match="is a folder"):
        read_mesh(tmp_path)
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(InputFileError, match="unsupported mesh format"):
        read_mesh(tmp_path / "a.txt")
    with pytest.raises(InputFileError, match="unknown unit"):
        read_mesh(tmp_path / "a.txt", units="inch")


def test_point_set_is_not_a_mesh(shared_data):
    p = shared_data("sum_tobon_gomez/data/lat/mock_latseeds.vtp")
    with pytest.raises(InputFileError, match="no polygons"):
        read_mesh(p)


@pytest.mark.parametrize("suffix", [".VTP", ".Vtu"])
def test_upper_case_suffixes_write_the_right_format(tmp_path, suffix):
    m = _mesh()
    back = read_mesh(write_mesh(m, tmp_path / f"m{suffix}"))
    np.testing.assert_array_equal(back.V, m.V)
    np.testing.assert_array_equal(back.point_data["uv"], m.point_data["uv"])


def test_vtp_write_failure_is_one_clear_error_and_no_file(tmp_path, monkeypatch, capfd):
    import errno

    from cardiac_unfold.mesh import vtkxml

    class FullDisk:  # every write fails as on a full disk (errno 28)
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        writelines = write

    monkeypatch.setattr(vtkxml, "open", FullDisk, raising=False)
    with pytest.raises(InputFileError, match=r"cannot write .*out\.vtp: No space left on device"):
        write_mesh(_mesh(), tmp_path / "out.vtp")
    assert list(tmp_path.iterdir()) == []  # no output, no temporary left behind
    assert capfd.readouterr().err == ""
