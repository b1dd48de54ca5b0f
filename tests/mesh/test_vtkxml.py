"""VTK XML without VTK (``mesh.vtkxml``): what we write VTK reads, what VTK writes we read, every
array kind in every format, nothing dropped without a warning naming it, and no heavy imports."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, read_mesh, vtkxml, write_mesh

ROOT_SRC = str(Path(__file__).resolve().parents[2] / "src")


def _mesh(seed=7):
    """A perturbed, shuffled grid carrying one array of each kind a mesh may hold."""
    rng = np.random.default_rng(seed)
    n = 7
    x, y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)] * 2.0 + rng.normal(0, 0.2, (n * n, 3))
    q = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    F = np.concatenate([np.c_[q, q + n, q + n + 1], np.c_[q, q + n + 1, q + 1]])
    perm = rng.permutation(n * n)
    V, F = V[perm], np.argsort(perm)[F]
    k, m = n * n, F.shape[0]
    pd = {
        "f64": rng.normal(size=k),
        "f32": rng.normal(size=k).astype(np.float32),
        "i64": rng.integers(-(2**40), 2**40, k),
        "i32": rng.integers(-1000, 1000, k).astype(np.int32),
        "u8": rng.integers(0, 255, k).astype(np.uint8),
        "i16": rng.integers(-300, 300, k).astype(np.int16),
        "uv": rng.normal(size=(k, 2)),
        "normal": rng.normal(size=(k, 3)).astype(np.float32),
        "nan": np.where(rng.random(k) < 0.3, np.nan, 1.0),
    }
    cd = {
        "c_f64": rng.normal(size=m),
        "c_i32": np.arange(m, dtype=np.int32),
        "c_v2": rng.random((m, 2)),
    }
    return Mesh(V, F, point_data=pd, cell_data=cd)


def _same(a, b):
    np.testing.assert_array_equal(
        np.asarray(a).reshape(len(a), -1), np.asarray(b).reshape(len(b), -1)
    )


# which dtypes each format stores exactly (PLY has no 64-bit integers: int64 within ±2³¹ is
# written as int, beyond it as double, which holds integers up to 2⁵³ exactly)
@pytest.mark.parametrize("suffix", [".vtp", ".vtu", ".vtk", ".ply"])
def test_every_array_kind_round_trips_exactly(tmp_path, suffix):
    m = _mesh()
    r = read_mesh(write_mesh(m, tmp_path / f"m{suffix}"))
    np.testing.assert_array_equal(r.V, m.V)
    np.testing.assert_array_equal(r.F, m.F)
    assert set(r.point_data) == set(m.point_data) and set(r.cell_data) == set(m.cell_data)
    for src, back in ((m.point_data, r.point_data), (m.cell_data, r.cell_data)):
        for k, v in src.items():
            assert back[k].shape == v.shape, k
            _same(back[k], v)
            if suffix != ".ply":
                assert back[k].dtype == v.dtype, k


def test_array_names_with_xml_characters_round_trip_and_vtk_reads_them(tmp_path):
    m = _mesh()
    name = 'a<b>&"c" d\'e'
    path = write_mesh(m.with_point_data(**{name: np.arange(m.n_vertices)}), tmp_path / "n.vtp")
    np.testing.assert_array_equal(read_mesh(path).point_data[name], np.arange(m.n_vertices))
    assert name in _vtk_read(path)[2]


def test_bool_arrays_come_back_as_uint8(tmp_path):
    m = _mesh()
    flag = np.arange(m.n_vertices) % 3 == 0
    r = read_mesh(write_mesh(m.with_point_data(flag=flag), tmp_path / "b.vtp"))
    assert r.point_data["flag"].dtype == np.uint8
    np.testing.assert_array_equal(r.point_data["flag"], flag)


def _vtk_read(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLUnstructuredGridReader

    rd = vtkXMLPolyDataReader() if str(path).endswith(".vtp") else vtkXMLUnstructuredGridReader()
    rd.SetFileName(str(path))
    rd.Update()
    assert rd.GetErrorCode() == 0
    d = rd.GetOutput()
    cells = d.GetPolys() if str(path).endswith(".vtp") else d.GetCells()
    conn = vtk_to_numpy(cells.GetConnectivityArray()).reshape(-1, 3)
    pd = {
        d.GetPointData().GetArrayName(i): vtk_to_numpy(d.GetPointData().GetArray(i))
        for i in range(d.GetPointData().GetNumberOfArrays())
    }
    cd = {
        d.GetCellData().GetArrayName(i): vtk_to_numpy(d.GetCellData().GetArray(i))
        for i in range(d.GetCellData().GetNumberOfArrays())
    }
    return vtk_to_numpy(d.GetPoints().GetData()), conn, pd, cd


@pytest.mark.parametrize("suffix", [".vtp", ".vtu"])
@pytest.mark.parametrize("compress", [1, None])
def test_vtk_reads_what_we_write(tmp_path, suffix, compress):
    m = _mesh()
    path = tmp_path / f"m{suffix}"
    vtkxml.write_vtk_xml(
        path,
        m.V,
        m.F,
        m.point_data,
        m.cell_data,
        kind="PolyData" if suffix == ".vtp" else "UnstructuredGrid",
        compress=compress,
    )
    V, F, pd, cd = _vtk_read(path)
    np.testing.assert_array_equal(V, m.V)
    np.testing.assert_array_equal(F, m.F)
    for src, back in ((m.point_data, pd), (m.cell_data, cd)):
        assert set(back) == set(src)
        for k, v in src.items():
            _same(back[k], v)
            assert back[k].dtype == v.dtype, k


def test_vtk_reads_a_large_compressed_file_of_many_blocks(tmp_path):
    # > 32 KiB per array: several zlib blocks and a partial last block
    rng = np.random.default_rng(3)
    V = rng.normal(size=(20_000, 3))
    F = rng.integers(0, 20_000, (30_001, 3))
    path = tmp_path / "big.vtp"
    vtkxml.write_vtk_xml(path, V, F, {"s": rng.normal(size=20_000)}, {})
    Vb, Fb, pd, _ = _vtk_read(path)
    np.testing.assert_array_equal(Vb, V)
    np.testing.assert_array_equal(Fb, F)
    np.testing.assert_array_equal(pd["s"], read_mesh(path).point_data["s"])


def _vtk_write(m, path, *, mode, compressor, header64):
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    d = vtkPolyData()
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(m.V, deep=True))
    d.SetPoints(pts)
    ca = vtkCellArray()
    ca.SetData(
        numpy_to_vtkIdTypeArray(np.arange(0, 3 * m.n_faces + 1, 3), deep=True),
        numpy_to_vtkIdTypeArray(m.F.ravel().astype(np.int64), deep=True),
    )
    d.SetPolys(ca)
    for src, attr in ((m.point_data, d.GetPointData()), (m.cell_data, d.GetCellData())):
        for k, v in src.items():
            a = numpy_to_vtk(np.ascontiguousarray(v), deep=True)
            a.SetName(k)
            attr.AddArray(a)
    w = vtkXMLPolyDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(d)
    getattr(
        w,
        {"ascii": "SetDataModeToAscii", "binary": "SetDataModeToBinary"}.get(
            mode, "SetDataModeToAppended"
        ),
    )()
    if mode == "appended-base64":
        w.EncodeAppendedDataOn()
    elif mode == "appended-raw":
        w.EncodeAppendedDataOff()
    {
        "none": w.SetCompressorTypeToNone,
        "zlib": w.SetCompressorTypeToZLib,
        "lzma": w.SetCompressorTypeToLZMA,
        "lz4": w.SetCompressorTypeToLZ4,
    }[compressor]()
    w.SetHeaderTypeToUInt64() if header64 else w.SetHeaderTypeToUInt32()
    assert w.Write() == 1


@pytest.mark.parametrize("mode", ["ascii", "binary", "appended-raw", "appended-base64"])
@pytest.mark.parametrize("compressor", ["none", "zlib", "lzma", "lz4"])
@pytest.mark.parametrize("header64", [False, True])
def test_we_read_every_layout_vtk_writes(tmp_path, mode, compressor, header64):
    m = _mesh()
    path = tmp_path / "vtk.vtp"
    _vtk_write(m, path, mode=mode, compressor=compressor, header64=header64)
    if compressor == "lz4" and mode != "ascii":  # ASCII is never compressed
        with pytest.raises(vtkxml.Unsupported):  # left to VTK's reader by read_mesh
            vtkxml.read_vtk_xml(path)
    else:
        V, F, pd, cd, skipped = vtkxml.read_vtk_xml(path)  # our reader itself, no fallback
        assert skipped == []
        # ASCII holds the values VTK printed: float64 to 17 significant digits is exact
        np.testing.assert_array_equal(V, m.V)
        np.testing.assert_array_equal(F, m.F)
        for k, v in m.point_data.items():
            _same(pd[k], v)
    r = read_mesh(path)  # and the public reader, whichever path it takes
    np.testing.assert_array_equal(r.V, m.V)
    for k, v in {**m.point_data}.items():
        _same(r.point_data[k], v)
    for k, v in m.cell_data.items():
        _same(r.cell_data[k], v)


def _with_strings_and_field_data(m, path):
    import pyvista as pv

    from cardiac_unfold.mesh.io import to_pyvista

    p = to_pyvista(m)
    p.point_data["label_text"] = np.array([f"v{i}" for i in range(m.n_vertices)])
    p.field_data["patient"] = np.array([1.0, 2.0])
    assert isinstance(p, pv.PolyData)
    p.save(str(path))


@pytest.mark.parametrize("suffix", [".vtp", ".vtk"])
def test_string_arrays_and_field_data_are_named_when_left_out(tmp_path, suffix):
    m = _mesh()
    path = tmp_path / f"s{suffix}"
    _with_strings_and_field_data(m, path)
    with pytest.warns(CardiacUnfoldWarning, match=r"not kept.*'label_text'.*") as rec:
        r = read_mesh(path)
    assert any(
        "field data not carried" in str(w.message) and "'patient'" in str(w.message) for w in rec
    )
    assert set(r.point_data) == set(m.point_data)  # every numeric array is kept
    for k, v in m.point_data.items():
        _same(r.point_data[k], v)


def test_writing_a_string_array_names_it(tmp_path):
    m = _mesh()
    m = m.with_point_data(text=np.array([f"v{i}" for i in range(m.n_vertices)]))
    for suffix in (".vtp", ".ply", ".vtk"):
        with pytest.warns(CardiacUnfoldWarning, match=r"not written.*'text'"):
            r = read_mesh(write_mesh(m, tmp_path / f"t{suffix}"))
        assert "text" not in r.point_data and "f64" in r.point_data


def test_polygons_in_vtp_go_to_vtk_and_are_triangulated(tmp_path):
    import pyvista as pv

    quad = pv.PolyData(
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), faces=[4, 0, 1, 2, 3]
    )
    quad.point_data["t"] = np.arange(4.0)
    quad.save(str(tmp_path / "q.vtp"))
    with pytest.raises(vtkxml.Unsupported, match="triangles"):
        vtkxml.read_vtk_xml(tmp_path / "q.vtp")
    with pytest.warns(CardiacUnfoldWarning, match="triangulated"):
        r = read_mesh(tmp_path / "q.vtp")
    assert r.n_faces == 2
    np.testing.assert_array_equal(r.point_data["t"], np.arange(4.0))


def test_truncated_vtp_of_ours_is_an_input_error(tmp_path):
    good = write_mesh(_mesh(), tmp_path / "g.vtp").read_bytes()
    for cut in (len(good) // 3, len(good) - 40):
        (tmp_path / "t.vtp").write_bytes(good[:cut])
        with pytest.raises(InputFileError, match="t.vtp"):
            read_mesh(tmp_path / "t.vtp")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": ROOT_SRC, "PATH": ""},
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


HEAVY = (
    "pyvista",
    "vtkmodules",
    "matplotlib",
    "numba",
    "cardiac_unfold.phantoms",
    "scipy.integrate",
    "cardiac_unfold.render.maps",
)


def test_vtp_io_imports_no_vtk(tmp_path):
    p = tmp_path / "m.vtp"
    code = (
        "import numpy as np\nfrom cardiac_unfold.mesh import Mesh, read_mesh, write_mesh\n"
        "m = Mesh(np.eye(3), [[0, 1, 2]], point_data={'a': np.arange(3.0)})\n"
        f"write_mesh(m, {str(p)!r})\nread_mesh({str(p)!r})\n"
    )
    loaded = _modules_after(code)
    assert [h for h in HEAVY if h in loaded] == []
    assert "cardiac_unfold.mesh.vtkxml" in loaded  # the reader/writer that ran


@pytest.mark.parametrize("command", ["info", "la"])
def test_commands_import_only_what_they_use(tmp_path, command):
    """``info`` and ``la`` on a .vtp load no VTK, figures, JIT compiler or phantoms."""
    from cardiac_unfold import phantoms

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = write_mesh(phantoms.la().mesh, tmp_path / "la.vtp")
    args = [command, str(path)] + (["-o", str(tmp_path / "out.vtp")] if command == "la" else [])
    loaded = _modules_after(f"from cardiac_unfold.cli import main\nassert main({args!r}) == 0")
    assert [h for h in HEAVY if h in loaded] == []
    assert (command != "la") or (tmp_path / "out.vtp").exists()
