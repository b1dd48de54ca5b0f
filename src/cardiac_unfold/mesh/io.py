"""Reading and writing surface meshes without merging or reordering vertices.

``.vtp`` and ``.vtu`` (VTK XML) are read and written with NumPy (:mod:`cardiac_unfold.mesh.vtkxml`:
no VTK import, the fastest measured, see ``benchmarks/README.md``); a VTK XML layout that module
does not decode (LZ4, polygons, strips, mixed cells) is read by VTK. ``.vtk`` (legacy) and ``.stl``
go through VTK (via pyvista), the field's reference implementation. ``.ply`` and ``.obj`` are read
and written by hand because VTK's readers drop custom per-vertex properties (PLY) or may split
vertices at texture seams (OBJ). Every numeric point and cell array is kept; multi-component
arrays are written to PLY as ``name_0, name_1, ...`` and regrouped on reading. What a Mesh cannot
hold (string arrays, field data, arrays whose length is neither the vertex nor the triangle count)
and what a format cannot hold (arrays in ``.stl``/``.obj``, strings anywhere) is left out with a
:class:`CardiacUnfoldWarning` naming each array.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
import warnings
import zlib
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import CardiacUnfoldError, InputFileError, MeshError
from cardiac_unfold.mesh.core import Mesh

MESH_SUFFIXES = (".vtk", ".vtp", ".vtu", ".ply", ".stl", ".obj")
UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


class CardiacUnfoldWarning(UserWarning):
    """Something was repaired or looks suspicious; the result is still produced."""


def _suffix(path: Path) -> str:
    return path.suffix.lower()


def read_mesh(path, *, units: str = "mm") -> Mesh:
    """Read a triangle surface, keeping vertex order and every point/cell array.

    Parameters
    ----------
    path : str or Path
        ``.vtk``, ``.vtp``, ``.vtu``, ``.ply``, ``.stl`` or ``.obj``.
    units : {"mm", "cm", "m"}
        Unit of the file's coordinates; converted to mm.

    Returns
    -------
    Mesh
        ``V`` in mm. Polygons are triangulated (with a warning); lines and vertex cells are ignored.

    Raises
    ------
    InputFileError
        Missing file, unsupported suffix, unreadable or truncated file, no triangles.
    MeshError
        NaN/inf coordinates or out-of-range indices in the file.
    """
    path = Path(path)
    if units not in UNIT_SCALE:
        raise InputFileError(f"unknown unit '{units}'; use one of mm, cm, m")
    if not path.exists():
        raise InputFileError(f"{path}: no such file")
    if path.is_dir():
        raise InputFileError(
            f"{path} is a folder; expected a mesh file ({', '.join(MESH_SUFFIXES)})"
        )
    suffix = _suffix(path)
    if suffix not in MESH_SUFFIXES:
        raise InputFileError(
            f"{path}: unsupported mesh format '{suffix or '(none)'}'; expected one of {', '.join(MESH_SUFFIXES)}"
        )
    if path.stat().st_size == 0:
        raise InputFileError(f"{path} is empty")
    try:
        if suffix == ".ply":
            mesh = _read_ply(path)
        elif suffix == ".obj":
            mesh = _read_obj(path)
        elif suffix in (".vtp", ".vtu"):
            mesh = _read_vtk_xml(path)
        else:
            mesh = _read_vtk(path)
    except CardiacUnfoldError as exc:
        if isinstance(exc, InputFileError):
            raise
        raise type(exc)(f"{path}: {exc}") from exc
    except (ValueError, IndexError, UnicodeDecodeError, OSError) as exc:
        raise InputFileError(
            f"{path}: cannot read as {suffix} mesh ({exc}); is the file complete?"
        ) from exc
    scale = UNIT_SCALE[units]
    if scale != 1.0:
        mesh = mesh.replace(V=mesh.V * scale)
    else:
        diag = float(np.linalg.norm(np.ptp(mesh.V, axis=0)))
        if 0 < diag < 1.0:
            warnings.warn(
                f"{path}: the mesh is only {diag:.3g} units across; if its coordinates are in metres,"
                " pass --units m (cardiac-unfold works in millimetres)",
                CardiacUnfoldWarning,
                stacklevel=2,
            )
    return mesh


def _warn_skipped(path: Path, skipped: list[str]) -> None:
    """One warning naming the arrays left out, one naming the field data (whole-file values)."""
    field = [s.split("'")[1] for s in skipped if s.endswith("(field data)")]
    arrays = [s for s in skipped if not s.endswith("(field data)")]
    if arrays:
        warnings.warn(
            f"{path}: not kept (a mesh holds numeric per-vertex and per-triangle arrays only):"
            f" {', '.join(arrays)}",
            CardiacUnfoldWarning,
            stacklevel=4,
        )
    if field:
        warnings.warn(
            f"{path}: field data not carried (values of the whole file, not of its vertices or"
            f" triangles): {', '.join(repr(f) for f in field)}",
            CardiacUnfoldWarning,
            stacklevel=4,
        )


def _read_vtk_xml(path: Path) -> Mesh:
    """VTK XML through :mod:`~cardiac_unfold.mesh.vtkxml`; VTK reads what that module does not."""
    from cardiac_unfold.mesh import vtkxml

    try:
        V, F, pdata, cdata, skipped = vtkxml.read_vtk_xml(path)
    except (vtkxml.Unsupported, ValueError, IndexError, KeyError, zlib.error, EOFError):
        # a layout left to VTK, or a broken file: VTK's reader then says what is wrong
        return _read_vtk(path)
    _warn_skipped(path, skipped)
    return Mesh(V, F, point_data=pdata, cell_data=cdata)


def _vtk_arrays(data, count: int, kind: str, skipped: list[str]) -> dict:
    """Numeric arrays of a pyvista attribute set; the others are named in ``skipped``."""
    out = {}
    for name in data.keys():
        try:
            a = np.asarray(data[name])
        except Exception:  # noqa: BLE001 - a VTK array NumPy cannot view (e.g. strings)
            skipped.append(f"{kind} array '{name}' (not numeric)")
            continue
        if a.dtype.kind not in "biuf":
            skipped.append(f"{kind} array '{name}' ({a.dtype.kind} dtype, not numeric)")
        elif a.shape[:1] != (count,):
            skipped.append(f"{kind} array '{name}' ({a.shape[0] if a.ndim else 0} values for {count} {kind}s)")
        else:
            out[str(name)] = a.copy()
    return out


def _vtk_read_quietly(path: Path):
    """Run the VTK reader for ``path`` with VTK's own console output captured, not printed.

    Returns the wrapped dataset and the text VTK reported (errors included)."""
    import pyvista as pv
    from vtkmodules.vtkIOGeometry import vtkSTLReader
    from vtkmodules.vtkIOLegacy import vtkGenericDataObjectReader
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLUnstructuredGridReader

    reader = {
        ".vtp": vtkXMLPolyDataReader,
        ".vtu": vtkXMLUnstructuredGridReader,
        ".vtk": vtkGenericDataObjectReader,
        ".stl": vtkSTLReader,
    }[_suffix(path)]()
    with _vtk_quiet() as sink:
        reader.SetFileName(str(path))
        if hasattr(reader, "ReadAllScalarsOn"):
            reader.ReadAllScalarsOn()
            reader.ReadAllVectorsOn()
            reader.ReadAllFieldsOn()
        reader.Update()
        out = reader.GetOutputDataObject(0)
    text = sink.GetOutput() or ""
    return (pv.wrap(out) if out is not None else None), text


@contextlib.contextmanager
def _vtk_quiet():
    """VTK's console output (errors, warnings, its logger) goes to a string sink, not stderr, so
    that a failure becomes one ``error:`` line of ours. Yields the sink (``GetOutput()``)."""
    from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow

    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    previous = vtkOutputWindow.GetInstance()
    sink = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(sink)
    try:
        yield sink
    finally:
        vtkOutputWindow.SetInstance(previous)


def _read_vtk(path: Path) -> Mesh:
    import pyvista as pv

    data, text = _vtk_read_quietly(path)
    if "ERROR" in text or data is None:
        msgs = [ln.split("): ", 1)[1] for ln in text.splitlines() if "): " in ln]
        first = msgs[0].strip() if msgs else "unknown VTK error"
        raise InputFileError(
            f"{path}: VTK could not read the file (truncated or corrupt?): {first[:160]}"
        )
    if isinstance(data, pv.MultiBlock):
        raise InputFileError(f"{path} holds a multi-block dataset; save a single surface")
    if not isinstance(data, pv.PolyData | pv.UnstructuredGrid):
        raise InputFileError(f"{path} holds a {type(data).__name__}, not a surface mesh")
    n = int(data.n_points)
    if n == 0:
        raise InputFileError(f"{path} has no points: not a mesh, or the file is truncated")
    V = np.asarray(data.points, dtype=np.float64)
    skipped: list[str] = [f"field array '{k}' (field data)" for k in data.field_data.keys()]
    pdata = _vtk_arrays(data.point_data, n, "point", skipped)
    if isinstance(data, pv.UnstructuredGrid):
        ctypes = np.asarray(data.celltypes)
        surface = np.isin(ctypes, [pv.CellType.TRIANGLE, pv.CellType.QUAD, pv.CellType.POLYGON])
        if not surface.all():
            others = sorted({pv.CellType(int(c)).name for c in ctypes[~surface]})
            raise InputFileError(
                f"{path} holds {', '.join(others)} cells; expected a triangle surface"
                " (extract the surface first, e.g. with pyvista's extract_surface)"
            )
        offsets = np.asarray(
            data.offset if not hasattr(data, "cell_offsets") else data.cell_offsets
        )
        conn = np.asarray(data.cell_connectivity)
        sizes = np.diff(offsets)
        faces = np.insert(conn, offsets[:-1], sizes)  # VTK "padded" polygon layout
        poly = pv.PolyData(V, faces=faces)
        for k, v in _vtk_arrays(data.cell_data, data.n_cells, "cell", skipped).items():
            poly.cell_data[k] = v
        data = poly
    F, surf = _polydata_triangles(data, path)
    if surf is not data:
        names = set(surf.cell_data.keys())
        skipped += [
            f"cell array '{k}' (its cells are not the triangles)"
            for k in data.cell_data.keys()
            if k not in names and not k.startswith("vtkOriginal")
        ]
    cdata = {}
    for k, v in _vtk_arrays(surf.cell_data, surf.n_cells, "cell", skipped).items():
        if k.startswith("vtkOriginal"):
            continue  # VTK's own bookkeeping of a filter, not data of the file
        if v.shape[0] != F.shape[0]:
            # lines/vertex cells were dropped or polygons triangulated: one value per cell of the
            # file no longer means one per triangle
            skipped.append(f"cell array '{k}' ({v.shape[0]} cells in the file, {F.shape[0]} triangles)")
            continue
        cdata[k] = v
    _warn_skipped(path, skipped)
    return Mesh(V, F, point_data=pdata, cell_data=cdata)


def _polydata_triangles(data, path: Path):
    """Triangles of a PolyData and the PolyData they come from (its cell arrays one per triangle
    where that can be known); polygons and strips are triangulated with a warning, each triangle
    keeping the cell values of its polygon (VTK's triangle filter copies them)."""
    import pyvista as pv

    if data.n_cells == 0 or data.n_faces == 0:
        raise InputFileError(
            f"{path} has {data.n_points} points but no polygons: the file is truncated, or it is"
            " a point set or line set rather than a surface mesh"
        )
    surf = data
    if data.n_lines or data.n_verts:
        surf = pv.PolyData(data.points, faces=data.faces) if data.n_faces else data
        if data.n_strips:
            surf = surf + pv.PolyData(data.points, strips=data.strips)
        else:  # VTK orders cells verts, lines, polys: the polygons' values are one slice
            first = data.n_verts + data.n_lines
            for k in data.cell_data.keys():
                a = data.cell_data[k]
                if np.asarray(a).dtype.kind in "biuf" and len(a) == data.n_cells:
                    surf.cell_data[k] = np.asarray(a)[first : first + surf.n_cells]
    if not surf.is_all_triangles:
        n_before = surf.n_cells
        with pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False):
            tri = surf.triangulate(pass_lines=False, pass_verts=False)
        warnings.warn(
            f"{path}: {n_before} polygons/strips were triangulated into {tri.n_cells} triangles",
            CardiacUnfoldWarning,
            stacklevel=4,
        )
        if tri.n_points != data.n_points:
            raise InputFileError(
                f"{path}: triangulation changed the vertex count; cannot keep vertex order"
            )
        surf = tri
    return np.asarray(surf.regular_faces, dtype=np.int64), surf


# ---------------------------------------------------------------------------------------------
# PLY (ascii, binary little/big endian)
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


def _read_ply(path: Path) -> Mesh:
    raw = path.read_bytes()
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise InputFileError(f"{path}: not a PLY file (no 'ply' magic or no 'end_header')")
    nl = raw.find(b"\n", end)
    header = raw[:end].decode("latin-1").splitlines()
    body = raw[nl + 1 :]
    fmt = None
    elements = []  # [name, count, [(prop, dtype) | ("list", cnt_t, item_t, name)]]
    for line in header:
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            elements.append([tok[1], int(tok[2]), []])
        elif tok[0] == "property":
            if not elements:
                raise InputFileError(f"{path}: PLY property before any element")
            if tok[1] == "list":
                elements[-1][2].append(("list", _PLY_TYPES[tok[2]], _PLY_TYPES[tok[3]], tok[4]))
            else:
                elements[-1][2].append((tok[2], _PLY_TYPES[tok[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputFileError(f"{path}: unsupported PLY format '{fmt}'")
    endian = "<" if fmt == "binary_little_endian" else ">"
    verts = faces = None
    vprops: dict = {}
    fprops: dict = {}
    if fmt == "ascii":
        tokens = body.split()
        pos = 0
        for name, count, props in elements:
            if all(p[0] != "list" for p in props):
                k = len(props)
                vals = np.asarray(tokens[pos : pos + k * count], dtype=np.float64)
                if vals.size != k * count:
                    raise InputFileError(f"{path}: PLY file is truncated in element '{name}'")
                vals = vals.reshape(count, k)
                pos += k * count
                cols = {p[0]: vals[:, i].astype(p[1]) for i, p in enumerate(props)}
            else:
                cols = {}
                lists = []
                for _ in range(count):  # ascii faces: per-row parse is unavoidable
                    row = {}
                    for p in props:
                        if p[0] == "list":
                            c = int(tokens[pos])
                            pos += 1  # noqa: E702
                            row[p[3]] = [int(t) for t in tokens[pos : pos + c]]
                            pos += c
                        else:
                            row[p[0]] = float(tokens[pos])
                            pos += 1  # noqa: E702
                    lists.append(row)
                for p in props:
                    key = p[3] if p[0] == "list" else p[0]
                    cols[key] = (
                        [r[key] for r in lists]
                        if p[0] == "list"
                        else np.asarray([r[key] for r in lists])
                    )
            if name == "vertex":
                verts = cols
            elif name == "face":
                faces = cols
    else:
        pos = 0
        for name, count, props in elements:
            if all(p[0] != "list" for p in props):
                dt = np.dtype([(p[0], endian + p[1]) for p in props])
                nbytes = dt.itemsize * count
                if pos + nbytes > len(body):
                    raise InputFileError(f"{path}: PLY file is truncated in element '{name}'")
                arr = np.frombuffer(body, dtype=dt, count=count, offset=pos)
                pos += nbytes
                cols = {p[0]: arr[p[0]].copy() for p in props}
            else:
                cols, pos = _read_ply_binary_lists(body, pos, count, props, endian, path)
            if name == "vertex":
                verts = cols
            elif name == "face":
                faces = cols
    if verts is None or not all(k in verts for k in "xyz"):
        raise InputFileError(f"{path}: PLY file has no vertex x, y, z")
    V = np.stack([verts.pop("x"), verts.pop("y"), verts.pop("z")], axis=1).astype(np.float64)
    if faces is None:
        raise InputFileError(f"{path}: PLY file has no faces: not a surface mesh")
    key = (
        "vertex_indices"
        if "vertex_indices" in faces
        else ("vertex_index" if "vertex_index" in faces else None)
    )
    if key is None:
        raise InputFileError(f"{path}: PLY faces have no vertex_indices list")
    F = faces.pop(key)
    F = _triangulate_lists(F, path)
    for k, v in faces.items():
        if not isinstance(v, list):
            fprops[k] = np.asarray(v)
    vprops = _regroup(verts)
    fprops = _regroup(fprops)
    if isinstance(F, tuple):
        F, src = F
        fprops = {k: v[src] for k, v in fprops.items()}
    return Mesh(V, F, point_data=vprops, cell_data=fprops)


def _read_ply_binary_lists(body, pos, count, props, endian, path):
    # Fast path: every face row is one list with constant length (the common triangle case).
    if len(props) == 1 and props[0][0] == "list":
        _, ct, it, name = props[0]
        cdt, idt = np.dtype(endian + ct), np.dtype(endian + it)
        if pos + cdt.itemsize > len(body):
            raise InputFileError(f"{path}: PLY file is truncated in the face list")
        first = int(np.frombuffer(body, dtype=cdt, count=1, offset=pos)[0])
        row = np.dtype([("n", cdt), ("v", idt, (first,))])
        if pos + row.itemsize * count <= len(body):
            arr = np.frombuffer(body, dtype=row, count=count, offset=pos)
            if (arr["n"] == first).all():
                return {name: arr["v"].astype(np.int64)}, pos + row.itemsize * count
    cols = {p[3] if p[0] == "list" else p[0]: [] for p in props}
    for _ in range(count):
        for p in props:
            if p[0] == "list":
                cdt, idt = np.dtype(endian + p[1]), np.dtype(endian + p[2])
                if pos + cdt.itemsize > len(body):
                    raise InputFileError(f"{path}: PLY file is truncated in the face list")
                c = int(np.frombuffer(body, dtype=cdt, count=1, offset=pos)[0])
                pos += cdt.itemsize
                if pos + c * idt.itemsize > len(body):
                    raise InputFileError(f"{path}: PLY file is truncated in the face list")
                cols[p[3]].append(
                    np.frombuffer(body, dtype=idt, count=c, offset=pos).astype(np.int64)
                )
                pos += c * idt.itemsize
            else:
                dt = np.dtype(endian + p[1])
                cols[p[0]].append(np.frombuffer(body, dtype=dt, count=1, offset=pos)[0])
                pos += dt.itemsize
    for p in props:
        if p[0] != "list":
            cols[p[0]] = np.asarray(cols[p[0]])
    return cols, pos


def _triangulate_lists(F, path):
    if isinstance(F, np.ndarray) and F.ndim == 2:
        if F.shape[1] == 3:
            return F.astype(np.int64)
        lists = list(F)
    else:
        lists = F
    lengths = np.asarray([len(f) for f in lists])
    if (lengths == 3).all():
        return np.asarray(lists, dtype=np.int64).reshape(-1, 3)
    if (lengths < 3).any():
        raise InputFileError(f"{path}: a face has fewer than 3 vertices")
    tris, src = [], []
    for i, f in enumerate(lists):  # fan triangulation of polygons (rare input)
        for k in range(1, len(f) - 1):
            tris.append((f[0], f[k], f[k + 1]))
            src.append(i)
    warnings.warn(
        f"{path}: {int((lengths > 3).sum())} polygons were fan-triangulated into triangles",
        CardiacUnfoldWarning,
        stacklevel=4,
    )
    return np.asarray(tris, dtype=np.int64), np.asarray(src)


def _regroup(cols: dict) -> dict:
    """Regroup ``name_0, name_1, ...`` columns into one (n, k) array."""
    out: dict = {}
    groups: dict = {}
    for k, v in cols.items():
        m = re.fullmatch(r"(.+)_(\d+)", k)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2))] = v
        else:
            out[k] = np.asarray(v)
    for base, parts in groups.items():
        idx = sorted(parts)
        if idx == list(range(len(idx))) and len(idx) > 1 and base not in out:
            out[base] = np.stack([parts[i] for i in idx], axis=1)
        else:
            for i in idx:
                out[f"{base}_{i}"] = np.asarray(parts[i])
    return out


def _ply_columns(arrays: dict) -> list[tuple[str, np.ndarray]]:
    cols = []
    for k, v in arrays.items():
        v = np.asarray(v)
        if v.dtype == bool:
            v = v.astype(np.uint8)
        if v.dtype.kind not in "biuf":
            continue
        if v.dtype == np.int64:
            v = v.astype(np.int32) if np.abs(v).max(initial=0) < 2**31 else v.astype(np.float64)
        if v.dtype == np.uint64:
            v = v.astype(np.float64)
        if v.ndim == 1:
            cols.append((k, v))
        else:
            flat = v.reshape(v.shape[0], -1)
            cols.extend((f"{k}_{i}", flat[:, i]) for i in range(flat.shape[1]))
    return cols


_NP_TO_PLY = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}


def _write_ply(mesh: Mesh, path: Path) -> None:
    vcols = [("x", mesh.V[:, 0]), ("y", mesh.V[:, 1]), ("z", mesh.V[:, 2])] + _ply_columns(
        dict(mesh.point_data)
    )
    fcols = _ply_columns(dict(mesh.cell_data))
    head = [
        "ply",
        "format binary_little_endian 1.0",
        "comment cardiac-unfold (coordinates in mm)",
        f"element vertex {mesh.n_vertices}",
    ]
    vdt = np.dtype([(n, "<" + a.dtype.str[1:]) for n, a in vcols])
    head += [f"property {_NP_TO_PLY[vdt[n].str[1:]]} {n}" for n, _ in vcols]
    head += [f"element face {mesh.n_faces}", "property list uchar int vertex_indices"]
    fdt = np.dtype(
        [("n", "u1"), ("v", "<i4", (3,))] + [(n, "<" + a.dtype.str[1:]) for n, a in fcols]
    )
    head += [f"property {_NP_TO_PLY[fdt[n].str[1:]]} {n}" for n, _ in fcols]
    head.append("end_header")
    va = np.empty(mesh.n_vertices, dtype=vdt)
    for n, a in vcols:
        va[n] = a
    fa = np.empty(mesh.n_faces, dtype=fdt)
    fa["n"] = 3
    fa["v"] = mesh.F
    for n, a in fcols:
        fa[n] = a
    with open(path, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode("ascii"))
        fh.write(va.tobytes())
        fh.write(fa.tobytes())


# ---------------------------------------------------------------------------------------------
# OBJ
def _read_obj(path: Path) -> Mesh:
    text = path.read_text(encoding="latin-1")
    vs, fs = [], []
    for line in text.splitlines():  # OBJ is line-oriented text; parsing is per line by nature
        if line.startswith("v "):
            vs.append(line.split()[1:4])
        elif line.startswith("f "):
            fs.append([int(t.split("/")[0]) for t in line.split()[1:]])
    if not vs:
        raise InputFileError(f"{path}: OBJ file has no vertices")
    if not fs:
        raise InputFileError(f"{path}: OBJ file has no faces: not a surface mesh")
    V = np.asarray(vs, dtype=np.float64)
    if V.shape[1] != 3:
        raise InputFileError(f"{path}: OBJ vertex lines need x y z")
    n = V.shape[0]
    fixed = [[i - 1 if i > 0 else n + i for i in f] for f in fs]
    F = _triangulate_lists(fixed, path)
    if isinstance(F, tuple):
        F = F[0]
    return Mesh(V, F)


def _write_obj(mesh: Mesh, path: Path) -> None:
    with open(path, "w", encoding="ascii") as fh:
        fh.write("# cardiac-unfold OBJ (coordinates in mm)\n")
        np.savetxt(fh, mesh.V, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, mesh.F + 1, fmt="f %d %d %d")


# ---------------------------------------------------------------------------------------------
def to_pyvista(mesh: Mesh):
    """Convert to a :class:`pyvista.PolyData` carrying every point and cell array."""
    import pyvista as pv

    faces = np.hstack([np.full((mesh.n_faces, 1), 3, dtype=np.int64), mesh.F]).ravel()
    pd = pv.PolyData(np.asarray(mesh.V), faces=faces)
    for k, v in mesh.point_data.items():
        pd.point_data[k] = np.asarray(v.astype(np.uint8) if v.dtype == bool else v)
    for k, v in mesh.cell_data.items():
        pd.cell_data[k] = np.asarray(v.astype(np.uint8) if v.dtype == bool else v)
    return pd


def write_mesh(mesh: Mesh, path, *, overwrite: bool = True) -> Path:
    """Write a mesh atomically; the format follows the suffix of ``path``.

    The file is written to a temporary name in the same folder and renamed, so a reader never sees
    a half-written file and a failure leaves no partial output. ``.vtk``, ``.vtp``, ``.vtu`` and
    ``.ply`` keep every point/cell array; ``.stl`` and ``.obj`` hold geometry only (a warning says
    which arrays are dropped).
    """
    path = Path(path)
    suffix = _suffix(path)
    if suffix not in MESH_SUFFIXES:
        raise InputFileError(
            f"{path}: unsupported output format '{suffix or '(none)'}'; use one of {', '.join(MESH_SUFFIXES)}"
        )
    if not path.parent.exists():
        raise InputFileError(f"{path}: output folder {path.parent} does not exist")
    if path.exists() and not overwrite:
        raise InputFileError(f"{path} exists; pass overwrite=True")
    if suffix in (".stl", ".obj") and (mesh.point_data or mesh.cell_data):
        warnings.warn(
            f"{path}: {suffix} cannot hold arrays; dropped {', '.join([*mesh.point_data, *mesh.cell_data])}"
            " (use .vtp to keep them)",
            CardiacUnfoldWarning,
            stacklevel=2,
        )
    else:
        mesh = _numeric_only(mesh, path)

    def writer(tmp: Path) -> None:
        if suffix == ".ply":
            _write_ply(mesh, tmp)
        elif suffix == ".obj":
            _write_obj(mesh, tmp)
        elif suffix in (".vtp", ".vtu"):
            from cardiac_unfold.mesh.vtkxml import write_vtk_xml

            kind = "PolyData" if suffix == ".vtp" else "UnstructuredGrid"
            write_vtk_xml(tmp, mesh.V, mesh.F, mesh.point_data, mesh.cell_data, kind=kind)
        else:
            data = to_pyvista(mesh)
            if suffix == ".stl":
                data.clear_data()
            with _vtk_quiet():
                data.save(str(tmp), binary=True)

    return write_atomic(path, writer)


def _numeric_only(mesh: Mesh, path: Path) -> Mesh:
    """``mesh`` without the arrays no mesh format holds (strings, objects), with a warning."""
    bad = [
        f"{kind} array '{k}' ({v.dtype})"
        for kind, arrays in (("point", mesh.point_data), ("cell", mesh.cell_data))
        for k, v in arrays.items()
        if v.dtype.kind not in "biuf"
    ]
    if not bad:
        return mesh
    warnings.warn(
        f"{path}: not written (mesh files hold numeric arrays only): {', '.join(bad)}",
        CardiacUnfoldWarning,
        stacklevel=3,
    )
    keep = {k: v for k, v in mesh.point_data.items() if v.dtype.kind in "biuf"}
    keepc = {k: v for k, v in mesh.cell_data.items() if v.dtype.kind in "biuf"}
    return mesh.replace(point_data=keep, cell_data=keepc)


def write_atomic(path, writer) -> Path:
    """Run ``writer(tmp_path)`` then rename onto ``path``; nothing is left behind on failure."""
    path = Path(path)
    if not path.parent.exists():
        raise InputFileError(f"{path}: output folder {path.parent} does not exist")
    if path.is_dir():
        raise InputFileError(f"output '{path}' is a folder; give a file name")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    except OSError as exc:
        raise InputFileError(f"cannot write to {path.parent}: {exc.strerror}") from exc
    os.close(fd)
    try:
        writer(Path(tmp))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
        os.replace(tmp, path)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise InputFileError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


__all__ = [
    "read_mesh",
    "write_mesh",
    "write_atomic",
    "to_pyvista",
    "MESH_SUFFIXES",
    "CardiacUnfoldWarning",
    "MeshError",
]
