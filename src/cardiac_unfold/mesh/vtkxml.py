"""VTK XML surfaces (``.vtp`` PolyData, ``.vtu`` UnstructuredGrid) read and written with NumPy.

Why not VTK itself: importing pyvista costs ~0.5 s and VTK's XML module ~0.1–0.3 s before a single
byte is read, more than the whole of ``cardiac-unfold info`` on a 10k-vertex atrium should take,
and VTK's writer spent 0.6 s per 10 MB of output. The file layout is simple and public
(https://docs.vtk.org/en/latest/design_documents/VTKFileFormats.html, "XML File Formats"):

* **Writing**: one ``<AppendedData encoding="raw">`` section; every array is a block of
  ``header_type="UInt64"`` sizes followed by its bytes, little-endian. With ``compress`` each array
  is cut into 32 KiB blocks, each compressed by zlib (``compressor="vtkZLibDataCompressor"``, the
  layout VTK writes); the blocks are compressed on a small thread pool (zlib releases the GIL),
  and an array zlib cannot shrink by 10 % (:data:`STORE_ABOVE`) is stored at zlib level 0.
  VTK, ParaView, pyvista and meshio read these files (the tests read them back with VTK).
* **Reading**: the layouts VTK writes for surfaces: ``format`` ``appended`` (raw or base64),
  ``binary`` (inline base64) or ``ascii``; header ``UInt32``/``UInt64``; either byte order;
  no compression, zlib or lzma. Anything else (LZ4, polygons other than triangles, strips, lines
  or vertex cells mixed in, non-triangle VTU cells) raises :class:`Unsupported`, and the caller
  hands the file to VTK's own reader, so every file VTK reads is still read.

String arrays and field data have no place in :class:`~cardiac_unfold.mesh.core.Mesh` (numeric
per-vertex / per-triangle arrays); they are returned by name in ``skipped`` so that the caller can
say which were left out.
"""

from __future__ import annotations

import base64
import re
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.sax.saxutils import escape as xml_escape
from xml.sax.saxutils import unescape as xml_unescape

import numpy as np

#: VTK XML type name ↔ NumPy dtype (little-endian; byte order is applied on reading)
VTK_TYPES = {
    "Int8": "i1",
    "UInt8": "u1",
    "Int16": "i2",
    "UInt16": "u2",
    "Int32": "i4",
    "UInt32": "u4",
    "Int64": "i8",
    "UInt64": "u8",
    "Float32": "f4",
    "Float64": "f8",
}
_NP_TO_VTK = {np.dtype(v).str[1:]: k for k, v in VTK_TYPES.items()}
VTK_TRIANGLE = 5
BLOCK_BYTES = 1 << 15  # VTK's default compression block size (32 KiB)
#: an array whose first block zlib leaves above this fraction of its size is stored (zlib level 0,
#: still a valid zlib stream): measured on a 200k-vertex unfold, level 1 spends 0.12 s of CPU to
#: shrink ``uv`` by 7 %, while connectivity, ids and coordinates shrink 2-5× for 0.2 s in all
STORE_ABOVE = 0.9


class Unsupported(Exception):
    """A valid VTK XML layout this reader does not decode; read the file with VTK instead."""


# ---------------------------------------------------------------------------------------------
# writing
def _vtk_array(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if a.dtype.kind not in "iuf":
        raise TypeError(f"array of dtype {a.dtype} cannot be written to VTK XML")
    a = a.reshape(a.shape[0], -1) if a.ndim > 1 else a
    return np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))


def _blocks(raw: bytes, level: int | None, pool) -> tuple[bytes, list[bytes]]:
    """The header and payload of one appended array (UInt64 header)."""
    if level is None:
        return np.array([len(raw)], "<u8").tobytes(), [raw]
    n = len(raw)
    starts = range(0, n, BLOCK_BYTES) if n else []
    chunks = [raw[s : s + BLOCK_BYTES] for s in starts]
    comp = [zlib.compress(chunks[0], level)] if chunks else []
    if comp and len(comp[0]) > STORE_ABOVE * len(chunks[0]):
        level = 0  # zlib cannot shrink this array (e.g. uv, random mantissas): store its blocks
    comp += list(pool.map(lambda c: zlib.compress(c, level), chunks[1:]))
    last = n - (len(chunks) - 1) * BLOCK_BYTES if chunks else 0
    head = np.array(
        [len(chunks), BLOCK_BYTES, 0 if last == BLOCK_BYTES else last, *map(len, comp)], "<u8"
    )
    return head.tobytes(), comp


def write_vtk_xml(
    path, V, F, point_data, cell_data, *, kind: str = "PolyData", compress: int | None = 1
):
    """Write a triangle surface as VTK XML ``PolyData`` (.vtp) or ``UnstructuredGrid`` (.vtu).

    Parameters
    ----------
    path : str or Path
        Output file (written as given; atomic renaming is the caller's job).
    V : (n, 3) float, mm
    F : (m, 3) int
    point_data, cell_data : mapping of str to (n, ...) / (m, ...) numeric arrays
        Multi-component arrays are written with ``NumberOfComponents``; bool as UInt8.
    kind : {"PolyData", "UnstructuredGrid"}
    compress : int or None
        zlib level (1 = fastest), or None for uncompressed blocks.
    """
    V = np.asarray(V, dtype="<f8")
    F = np.asarray(F)
    m = F.shape[0]
    conn = np.ascontiguousarray(F, dtype="<i8").ravel()
    offs = np.arange(3, 3 * m + 1, 3, dtype="<i8")
    sections: list[tuple[str, list[tuple[str, np.ndarray]]]] = [
        ("PointData", [(k, _vtk_array(v)) for k, v in point_data.items()]),
        ("CellData", [(k, _vtk_array(v)) for k, v in cell_data.items()]),
        ("Points", [("Points", np.ascontiguousarray(V))]),
    ]
    if kind == "PolyData":
        sections.append(("Polys", [("connectivity", conn), ("offsets", offs)]))
        piece = f'NumberOfPoints="{V.shape[0]}" NumberOfPolys="{m}"'
    elif kind == "UnstructuredGrid":
        types = np.full(m, VTK_TRIANGLE, dtype="u1")
        sections.append(("Cells", [("connectivity", conn), ("offsets", offs), ("types", types)]))
        piece = f'NumberOfPoints="{V.shape[0]}" NumberOfCells="{m}"'
    else:
        raise ValueError(f"kind must be PolyData or UnstructuredGrid, not {kind!r}")
    xml = [
        '<?xml version="1.0"?>',
        f'<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian" header_type="UInt64"'
        + (' compressor="vtkZLibDataCompressor"' if compress is not None else "")
        + ">",
        f"  <{kind}>",
        f"    <Piece {piece}>",
    ]
    payload: list[bytes] = []
    offset = 0
    with ThreadPoolExecutor(max_workers=2) as pool:
        for tag, arrays in sections:
            xml.append(f"      <{tag}>")
            for name, a in arrays:
                ncomp = a.shape[1] if a.ndim == 2 else 1
                head, body = _blocks(a.tobytes(), compress, pool)
                esc = xml_escape(name, {'"': "&quot;"})
                xml.append(
                    f'        <DataArray type="{_NP_TO_VTK[a.dtype.str[1:]]}" Name="{esc}"'
                    f' NumberOfComponents="{ncomp}" format="appended" offset="{offset}"/>'
                )
                payload.append(head)
                payload.extend(body)
                offset += len(head) + sum(map(len, body))
            xml.append(f"      </{tag}>")
    xml += ["    </Piece>", f"  </{kind}>", '  <AppendedData encoding="raw">', "   _"]
    with open(path, "wb") as fh:
        fh.write("\n".join(xml).encode("utf-8"))
        fh.writelines(payload)
        fh.write(b"\n  </AppendedData>\n</VTKFile>\n")


# ---------------------------------------------------------------------------------------------
# reading
_ATTR = re.compile(r'([A-Za-z_]+)="([^"]*)"')
_TAG = re.compile(r"<(/?)([A-Za-z]+)([^>]*?)(/?)>")


def _b64len(nbytes: int) -> int:
    return -(-nbytes // 3) * 4


class _Decoder:
    def __init__(self, attrs: dict, appended: bytes | None, encoding: str):
        order = attrs.get("byte_order", "LittleEndian")
        self.endian = "<" if order == "LittleEndian" else ">"
        self.head = np.dtype(self.endian + ("u8" if attrs.get("header_type") == "UInt64" else "u4"))
        comp = attrs.get("compressor", "")
        self.compressed = bool(comp)
        if comp in ("", "vtkZLibDataCompressor"):
            self.decompress = zlib.decompress
        elif comp == "vtkLZMADataCompressor":
            import lzma

            self.decompress = lzma.decompress
        else:

            def unsupported(_data):  # only binary data is compressed; ASCII files still read
                raise Unsupported(f"compressor {comp}")

            self.decompress = unsupported
        self.appended = appended
        self.encoding = encoding

    def _raw(self, buf: bytes, pos: int) -> bytes:
        """Decode one raw (not base64) array starting at ``pos`` of ``buf``."""
        h = self.head.itemsize
        if not self.compressed:
            n = int(np.frombuffer(buf, self.head, 1, pos)[0])
            out = buf[pos + h : pos + h + n]
            if len(out) != n:
                raise ValueError("appended data is truncated")
            return out
        nb = int(np.frombuffer(buf, self.head, 1, pos)[0])
        head = np.frombuffer(buf, self.head, 3 + nb, pos).astype(np.int64)
        sizes = head[3:]
        start = pos + h * (3 + nb)
        ends = start + np.cumsum(sizes)
        if nb and ends[-1] > len(buf):
            raise ValueError("appended data is truncated")
        return self._inflate([buf[s:e] for s, e in zip(np.r_[start, ends[:-1]], ends)])

    def _inflate(self, blocks: list) -> bytes:
        """Decompress blocks, on two threads when there are many (zlib releases the GIL)."""
        if len(blocks) < 8:
            return b"".join(map(self.decompress, blocks))
        with ThreadPoolExecutor(max_workers=2) as pool:
            return b"".join(pool.map(self.decompress, blocks))

    def _b64(self, text: bytes) -> bytes:
        """Decode one base64 array (inline ``binary``, or appended base64 from its offset)."""
        h = self.head.itemsize
        if not self.compressed:
            first = base64.b64decode(text[: _b64len(h)])
            n = int(np.frombuffer(first[:h], self.head)[0])
            raw = base64.b64decode(text[: _b64len(h + n)])
            return raw[h : h + n]
        first = base64.b64decode(text[: _b64len(h)])
        nb = int(np.frombuffer(first[:h], self.head)[0])
        hchars = _b64len(h * (3 + nb))
        head = np.frombuffer(base64.b64decode(text[:hchars]), self.head, 3 + nb).astype(np.int64)
        total = int(head[3:].sum())
        data = base64.b64decode(text[hchars : hchars + _b64len(total)])
        ends = np.cumsum(head[3:])
        return self._inflate([data[s:e] for s, e in zip(np.r_[0, ends[:-1]], ends)])

    def array(self, attrs: dict, text: bytes) -> np.ndarray:
        t = attrs.get("type")
        if t not in VTK_TYPES:
            raise Unsupported(f"type {t}")
        dtype = np.dtype(self.endian + VTK_TYPES[t])
        fmt = attrs.get("format", "ascii")
        if fmt == "ascii":
            a = np.array(text.split(), dtype=np.float64 if dtype.kind == "f" else np.int64)
            a = a.astype(dtype.newbyteorder("="))
        else:
            if fmt == "appended":
                if self.appended is None:
                    raise ValueError("array refers to appended data, but the file has none")
                off = int(attrs.get("offset", 0))
                raw = (
                    self._raw(self.appended, off)
                    if self.encoding == "raw"
                    else self._b64(self.appended[off:].lstrip())
                )
            elif fmt == "binary":
                raw = self._b64(b"".join(text.split()))
            else:
                raise Unsupported(f"format {fmt}")
            if len(raw) % dtype.itemsize:
                raise ValueError(f"array '{attrs.get('Name')}' has a partial value")
            a = np.frombuffer(raw, dtype).astype(dtype.newbyteorder("="))
        k = int(attrs.get("NumberOfComponents", 1))
        if k > 1:
            if a.size % k:
                raise ValueError(f"array '{attrs.get('Name')}' is not a whole number of tuples")
            a = a.reshape(-1, k)
        return a


def read_vtk_xml(path) -> tuple[np.ndarray, np.ndarray, dict, dict, list[str]]:
    """Read a triangle surface from VTK XML (.vtp / .vtu) without VTK.

    Returns
    -------
    V : (n, 3) float64, F : (m, 3) int64, point_data, cell_data : dict, skipped : list of str
        ``skipped`` names the arrays that were not read (string arrays, field data), each as
        ``"point array 'name' (String)"`` etc.

    Raises
    ------
    Unsupported
        A layout this reader leaves to VTK (see the module docstring).
    ValueError
        A malformed or truncated file.
    """
    raw = Path(path).read_bytes()
    cut = raw.find(b"<AppendedData")
    appended = encoding = None
    if cut >= 0:
        tag_end = raw.index(b">", cut)
        m = re.search(rb'encoding="(\w+)"', raw[cut:tag_end])
        encoding = (m.group(1).decode() if m else "raw").lower()
        us = raw.index(b"_", tag_end)
        appended = raw[us + 1 :]
        head_text = raw[:cut].decode("utf-8", "replace")
    else:
        head_text = raw.decode("utf-8", "replace")
    m = re.search(r"<VTKFile([^>]*)>", head_text)
    if not m:
        raise ValueError("no <VTKFile> element")
    attrs = dict(_ATTR.findall(m.group(1)))
    kind = attrs.get("type")
    if kind not in ("PolyData", "UnstructuredGrid"):
        raise Unsupported(f"dataset type {kind}")
    dec = _Decoder(attrs, appended, encoding or "raw")
    pieces = head_text.count("<Piece")
    if pieces != 1:
        raise Unsupported(f"{pieces} pieces")
    stack: list[str] = []
    arrays: dict[str, list] = {}
    skipped: list[str] = []
    piece: dict = {}
    for tm in _TAG.finditer(head_text):
        close, tag, rest, selfclose = tm.groups()
        if close:
            if stack and stack[-1] == tag:
                stack.pop()
            continue
        a = {k: xml_unescape(v, {"&quot;": '"', "&apos;": "'"}) for k, v in _ATTR.findall(rest)}
        if tag == "Piece":
            piece = a
        where = stack[-1] if stack else ""
        if tag == "Array":  # vtkStringArray and other non-numeric abstract arrays
            label = {"PointData": "point", "CellData": "cell", "FieldData": "field"}.get(where)
            if label is None:
                raise Unsupported(f"<Array> in {where}")
            skipped.append(f"{label} array '{a.get('Name', '?')}' ({a.get('type')})")
        if tag != "DataArray":
            if not selfclose:
                stack.append(tag)
            continue
        body = b""
        if not selfclose:
            end = head_text.find("</DataArray>", tm.end())
            body = head_text[tm.end() : end]
            if "<" in body:  # VTK 9 puts <InformationKey> elements (ranges, units) inside
                body = re.sub(r"<(\w+)[^>]*/>|<(\w+)[^>]*>.*?</\2>", "", body, flags=re.S)
                if "<" in body:
                    raise Unsupported("elements inside a DataArray")
            body = body.encode("ascii", "replace")
        if a.get("type") not in VTK_TYPES:
            label = {"PointData": "point", "CellData": "cell", "FieldData": "field"}.get(where)
            if label is None:
                raise Unsupported(f"{where} of type {a.get('type')}")
            skipped.append(f"{label} array '{a.get('Name', '?')}' ({a.get('type')})")
            continue
        if where == "FieldData":
            skipped.append(f"field array '{a.get('Name', '?')}' (field data)")
            continue
        arrays.setdefault(where, []).append((a.get("Name", ""), dec.array(a, body)))
    n = int(piece.get("NumberOfPoints", 0))
    pts = arrays.get("Points")
    if not pts:
        raise ValueError("the file has no points")
    V = np.asarray(pts[0][1], dtype=np.float64).reshape(-1, 3)
    if V.shape[0] != n:
        raise ValueError(f"{V.shape[0]} points read, the file says {n}")
    if kind == "PolyData":
        for other in ("NumberOfVerts", "NumberOfLines", "NumberOfStrips"):
            if int(piece.get(other, 0)):
                raise Unsupported(other)
        cells = dict(arrays.get("Polys", []))
        m = int(piece.get("NumberOfPolys", 0))
    else:
        cells = dict(arrays.get("Cells", []))
        m = int(piece.get("NumberOfCells", 0))
        if m and not (np.asarray(cells.get("types")) == VTK_TRIANGLE).all():
            raise Unsupported("non-triangle cells")
    if m == 0:
        raise Unsupported("no polygons")  # VTK's path says what the file holds instead
    conn, offs = cells.get("connectivity"), cells.get("offsets")
    if conn is None or offs is None:
        raise Unsupported("cells without connectivity/offsets (VTK < 9 layout?)")
    if offs.shape[0] != m or conn.shape[0] != 3 * m or (np.diff(offs, prepend=0) != 3).any():
        raise Unsupported("polygons other than triangles")
    F = conn.astype(np.int64).reshape(m, 3)
    pdata, cdata = {}, {}
    for where, out, count, label in (
        ("PointData", pdata, n, "point"),
        ("CellData", cdata, m, "cell"),
    ):
        for name, a in arrays.get(where, []):
            if a.shape[0] != count:
                skipped.append(f"{label} array '{name}' ({a.shape[0]} values for {count} {label}s)")
                continue
            out[name] = a
    return V, F, pdata, cdata, skipped
