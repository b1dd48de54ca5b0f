"""CARTO 3 export folders (Biosense Webster): maps (``.mesh``), point tables (``*_car.txt``), the
study XML, point XMLs, catheter position traces, contact force and VisiTag sites.

Written from the format as published by public readers (openep-core ``read_meshfile.m``, pyCEPS
``cartoio.py``; summarised in ``../shared/data/README.md``) and checked line by line against a real
CARTO 3 v7.1 export (openep-testingdata). No code was taken from those readers.

Conventions
-----------
* Text is CRLF, Latin-1 (``µ`` in ``ColorsNames`` is the single byte 0xB5). A file is decoded as
  UTF-8 when it is valid UTF-8 (the study XML is), else as Latin-1; a file with NUL bytes
  (UTF-16, binary) is refused.
* ``.mesh`` (``#TriangulatedMeshVersion2.0``, the only version known): sections
  ``[GeneralAttributes]`` (``key = value``), ``[VerticesSection]`` (``i = x y z nx ny nz groupId``),
  ``[TrianglesSection]`` (``i = v0 v1 v2 nx ny nz groupId``, 0-based), optional
  ``[VerticesColorsSection]`` (one row per vertex, columns named by ``ColorsNames``; rows may carry
  one value more than there are names: kept as ``extra_<k>``) and ``[VerticesAttributesSection]``
  (columns named by its first comment line, ``Scar EML``). Every row index must run 0, 1, 2, ...
  and the counts must match ``NumVertex`` / ``NumTriangle``.
* Triangles with groupId −1000000 are deleted triangles: dropped. Other negative groupIds are
  hidden triangles: kept, flagged by cell array ``hidden`` (uint8 1). Vertices are never dropped or
  reordered (a vertex used only by deleted triangles stays, unreferenced), so row ``i`` of every
  section is vertex ``i`` of the mesh.
* −10000 means "no value" in colours and point tables: NaN.
* ``*_car.txt``: line 1 ``VERSION_<v>_0 <map name>``, versions 4, 5 and 6; then one tab-separated
  row per point starting with ``P``. Columns, counted from 0 (the README's "col 2 … 13"): 2 point
  id, 4–6 position (mm), 7–9 catheter orientation, 10 unipolar (mV), 11 bipolar (mV), 12 LAT (ms),
  13 impedance (Ω); the others are kept as ``col_<k>``. Checked on the real export: ids, positions
  and voltages agree with the study XML's ``CartoPoints`` and each point XML's ``Voltages``.
* Position traces (``*_Eleclectrode_Positions[_OnAnnotation].txt`` — CARTO's spelling —,
  ``*_Sensor_Positions[_OnAnnotation].txt``): line 1 ``<kind>_Positions_2.0``, line 2 the header
  ``Electrode#|Sensor#  Time  X  Y  Z``, then tab-separated rows (time in ms, position in mm).
* Contact force (``*_ContactForce.txt``, version 2.0): a ``Rate= Number =`` line, then rows after the
  ``Index Time Timestamp ForceValue ...`` header; ``Number`` rows are required. Force in grams.
* VisiTag (``VisiTagExport/*.txt``): whitespace tables with a header row (``Sites.txt`` holds
  X Y Z in mm); ``VisiTagSettings.txt`` is ``key= value`` lines.
* ECG exports (``*_ECG_Export.txt``) are signals, not geometry: listed, not read.

Errors: anything that does not follow this raises :class:`~cardiac_unfold.errors.InputFileError`
whose message starts ``<file>:<line>:`` (line 1-based).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.io import read_input_bytes
from cardiac_unfold.mesh import Mesh, write_atomic

__all__ = [
    "NO_VALUE",
    "Table",
    "CartoMap",
    "CartoPoints",
    "CartoStudy",
    "CartoExport",
    "read_carto_mesh",
    "read_car",
    "read_positions",
    "read_contact_force",
    "read_visitag",
    "read_study_xml",
    "read_carto_export",
    "signal_array_name",
    "write_carto_mesh",
]

#: CARTO's "no value"
NO_VALUE = -10000.0
#: groupId of deleted triangles
DELETED_GROUP = -1000000
MESH_VERSION = "#TriangulatedMeshVersion2.0"
CAR_VERSIONS = (4, 5, 6)
TRACE_VERSION = "2.0"

#: ColorsNames → point array name (unit in the name where it has one)
_SIGNALS = {
    "unipolar": "unipolar_mV",
    "bipolar": "bipolar_mV",
    "lat": "lat_ms",
    "impedance": "impedance",
    "force": "force",
    "a1": "a1_ms",
    "a2": "a2_ms",
    "a2-a1": "a2_a1_ms",
    "sci": "sci_ms",
    "icl": "icl",
    "acl": "acl_ms",
    "aci": "acl_ms",
    "paso": "paso",
    "µbi": "micro_bipolar_mV",
}

_CAR_COLUMNS = {
    2: "point_id",
    4: "x",
    5: "y",
    6: "z",
    7: "orientation_x",
    8: "orientation_y",
    9: "orientation_z",
    10: "unipolar_mV",
    11: "bipolar_mV",
    12: "lat_ms",
    13: "impedance",
}
_CAR_MIN_COLUMNS = 14


def signal_array_name(name: str) -> str:
    """Point-array name of a CARTO colour channel: ``Bipolar`` → ``bipolar_mV``, ``LAT`` →
    ``lat_ms``, ``µBi`` → ``micro_bipolar_mV``; unknown names lower-cased, non-alphanumerics → ``_``.
    """
    key = name.strip().lower()
    if key in _SIGNALS:
        return _SIGNALS[key]
    return re.sub(r"[^0-9a-z]+", "_", key).strip("_") or "unnamed"


# --------------------------------------------------------------------------------------- text
def _error(path, line: int | None, msg: str) -> InputFileError:
    where = f"{Path(path).name}:{line}" if line else f"{Path(path).name}"
    return InputFileError(f"{where}: {msg}")


def _read_text(path) -> list[str]:
    """Lines of a CARTO text file without their CR/LF (UTF-8 if valid, else Latin-1)."""
    path = Path(path)
    raw = read_input_bytes(path, "a CARTO text file")
    if b"\x00" in raw:
        line = raw[: raw.index(b"\x00")].count(b"\n") + 1
        raise _error(path, line, "NUL bytes: not a CARTO text file (UTF-16 or binary?)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _first_line(path, lines: list[str], what: str) -> int:
    """Index of the first non-empty line, or an 'empty file' error."""
    first = next((i for i, s in enumerate(lines) if s.strip()), None)
    if first is None:
        raise _error(path, 1, f"empty file; expected {what}")
    return first


def _floats(path, tokens: list[list[str]], lines: list[int]) -> np.ndarray:
    """(rows, k) float64 of equal-length token rows; an unparsable token names its line."""
    k = len(tokens[0]) if tokens else 0
    try:
        a = np.array([t for row in tokens for t in row], dtype=np.float64)
    except ValueError:
        for row, ln in zip(tokens, lines, strict=True):
            for t in row:
                try:
                    float(t)
                except ValueError:
                    raise _error(path, ln, f"'{t}' is not a number") from None
        raise  # pragma: no cover - every row parsed, so the joined parse cannot fail
    return a.reshape(len(tokens), k)


# --------------------------------------------------------------------------------------- .mesh
@dataclass(frozen=True)
class _Section:
    name: str
    line: int  # header line (1-based)
    rows: list[tuple[int, str]] = field(default_factory=list)  # (line, text) of data rows
    comments: list[str] = field(default_factory=list)


def _sections(path, lines: list[str]) -> dict[str, _Section]:
    secs: dict[str, _Section] = {}
    cur = None
    for i, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("[") and s.endswith("]"):
            name = s[1:-1].strip()
            if name in secs:
                raise _error(path, i, f"section [{name}] appears twice")
            cur = secs[name] = _Section(name, i)
        elif s.startswith(";") or s.startswith("#"):
            if cur is not None:
                cur.comments.append(s[1:])
        elif cur is None:
            raise _error(path, i, f"'{s[:40]}' before the first [section]")
        else:
            cur.rows.append((i, s))
    return secs


def _indexed_rows(path, sec: _Section, widths: tuple[int, ...]) -> tuple[np.ndarray, list[int]]:
    """Parse ``i = v1 v2 ...`` rows: indices must run 0..k-1, every row one of ``widths`` values
    (and all rows the same width). Returns (k, w) float64 and the line numbers."""
    lines = [ln for ln, _ in sec.rows]
    toks = []
    for ln, text in sec.rows:
        left, sep, right = text.partition("=")
        if not sep:
            raise _error(path, ln, f"[{sec.name}] row without '=': '{text[:40]}'")
        try:
            idx = int(left)
        except ValueError:
            raise _error(
                path, ln, f"[{sec.name}] row index '{left.strip()}' is not an integer"
            ) from None
        if idx != len(toks):
            raise _error(
                path,
                ln,
                f"[{sec.name}] row index {idx}; expected {len(toks)} (rows must run 0, 1, 2, ...)",
            )
        t = right.split()
        if len(t) not in widths or (toks and len(t) != len(toks[0])):
            want = len(toks[0]) if toks else " or ".join(map(str, widths))
            raise _error(path, ln, f"[{sec.name}] row {idx} has {len(t)} values; expected {want}")
        toks.append(t)
    w = len(toks[0]) if toks else widths[0]
    if not toks:
        return np.empty((0, w)), lines
    return _floats(path, toks, lines), lines


def _int_attr(path, attrs: dict, key: str, line: int) -> int:
    if key not in attrs:
        raise _error(path, line, f"[GeneralAttributes] has no {key}")
    try:
        v = int(attrs[key][0])
    except ValueError:
        raise _error(path, attrs[key][1], f"{key} = '{attrs[key][0]}' is not an integer") from None
    if v < 0:
        raise _error(path, attrs[key][1], f"{key} = {v} is negative")
    return v


@dataclass(frozen=True)
class CartoMap:
    """One CARTO map surface.

    Attributes
    ----------
    name : str
        Map name (the file stem, or the study XML's name).
    mesh : Mesh
        All vertices in file order (mm); triangles except deleted ones. Point arrays: ``normal``
        (n, 3), ``group_id`` (int64), one per colour channel (float64, NaN = no value; e.g.
        ``unipolar_mV``, ``bipolar_mV``, ``lat_ms``, ``impedance`` Ω, ``force`` g), ``scar_tag`` and
        ``eml_tag`` (uint8) from the attributes. Cell arrays: ``normal``, ``group_id`` (int64),
        ``hidden`` (uint8: negative groupId other than −1000000).
    attributes : mapping of str to str
        ``[GeneralAttributes]``.
    colour_names : tuple of str
        ``ColorsNames`` as written (Latin-1 decoded).
    n_deleted : int
        Triangles dropped (groupId −1000000).
    n_hidden : int
        Triangles kept but flagged hidden.
    path : Path
    """

    name: str
    mesh: Mesh
    attributes: Mapping[str, str]
    colour_names: tuple[str, ...]
    n_deleted: int
    n_hidden: int
    path: Path


def read_carto_mesh(
    path, *, name: str | None = None, units: Mapping[str, str] | None = None
) -> CartoMap:
    """Read a CARTO 3 ``.mesh`` file (see the module docstring for the format).

    Parameters
    ----------
    path : path-like
    name : str, optional
        Map name (default: the file stem).
    units : mapping, optional
        Unused names → unit (from the study XML's ``ColoringTable``) for colour channels this
        module does not know; appended to their array name (``"ms"`` → ``foo_ms``).

    Returns
    -------
    CartoMap

    Raises
    ------
    InputFileError
        Unknown version, missing section, wrong counts, bad rows: ``<file>:<line>: ...``.
    """
    path = Path(path)
    lines = _read_text(path)
    first = _first_line(path, lines, "a CARTO .mesh")
    head = lines[first].strip()
    if head != MESH_VERSION:
        raise _error(
            path, first + 1, f"unknown mesh version '{head[:40]}'; this reader knows {MESH_VERSION}"
        )
    secs = _sections(path, lines)
    for req in ("GeneralAttributes", "VerticesSection", "TrianglesSection"):
        if req not in secs:
            raise _error(path, len(lines), f"no [{req}] section (truncated file?)")
    ga = secs["GeneralAttributes"]
    attrs: dict[str, tuple[str, int]] = {}
    for ln, text in ga.rows:
        k, sep, v = text.partition("=")
        if not sep:
            raise _error(path, ln, f"[GeneralAttributes] line without '=': '{text[:40]}'")
        attrs[k.strip()] = (v.strip(), ln)
    nv = _int_attr(path, attrs, "NumVertex", ga.line)
    nt = _int_attr(path, attrs, "NumTriangle", ga.line)
    nc = _int_attr(path, attrs, "NumVertexColors", ga.line) if "NumVertexColors" in attrs else 0

    def count(sec: _Section, got: int, want: int, key: str):
        if got != want:
            end = sec.rows[-1][0] if sec.rows else sec.line
            raise _error(
                path, end, f"[{sec.name}] has {got} rows but {key} = {want} (truncated file?)"
            )

    vs = secs["VerticesSection"]
    vrows, _ = _indexed_rows(path, vs, (7,))
    count(vs, len(vrows), nv, "NumVertex")
    if nv == 0:
        raise _error(path, vs.line, "NumVertex = 0: the map has no surface")
    V = vrows[:, :3]
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        raise _error(
            path, vs.rows[int(np.flatnonzero(bad)[0])][0], "vertex coordinate is NaN or inf"
        )
    ts = secs["TrianglesSection"]
    trows, tlines = _indexed_rows(path, ts, (7,))
    count(ts, len(trows), nt, "NumTriangle")
    tri = trows[:, :3]
    bad = (tri != np.round(tri)) | (tri < 0) | (tri >= nv)
    if bad.any():
        r = int(np.flatnonzero(bad.any(axis=1))[0])
        raise _error(
            path,
            tlines[r],
            f"triangle {r} has vertex indices {tri[r].tolist()} outside 0..{nv - 1}",
        )
    tgroup = trows[:, 6].astype(np.int64)
    keep = tgroup != DELETED_GROUP
    if not keep.any():
        raise _error(path, ts.line, f"all {nt} triangles are deleted (groupId {DELETED_GROUP})")
    point_data: dict[str, np.ndarray] = {
        "normal": vrows[:, 3:6],
        "group_id": vrows[:, 6].astype(np.int64),
    }
    names: tuple[str, ...] = ()
    if nc:
        if "ColorsNames" not in attrs:
            raise _error(path, ga.line, f"NumVertexColors = {nc} but no ColorsNames")
        names = tuple(attrs["ColorsNames"][0].split())
        if len(names) != nc:
            raise _error(
                path,
                attrs["ColorsNames"][1],
                f"ColorsNames has {len(names)} names but NumVertexColors = {nc}",
            )
        cs = secs.get("VerticesColorsSection")
        if cs is None:
            raise _error(
                path,
                len(lines),
                f"NumVertexColors = {nc} but no [VerticesColorsSection] (truncated file?)",
            )
        crows, _ = _indexed_rows(path, cs, (nc, nc + 1))
        count(cs, len(crows), nv, "NumVertex")
        crows = np.where(crows == NO_VALUE, np.nan, crows)
        units = dict(units or {})
        for j in range(crows.shape[1]):
            if j < nc:
                key = signal_array_name(names[j])
                if names[j].strip().lower() not in _SIGNALS and units.get(names[j], "").strip():
                    key = f"{key}_{signal_array_name(units[names[j]])}"
            else:
                key = f"extra_{j}"
            while key in point_data:
                key += "_"
            point_data[key] = crows[:, j]
    ats = secs.get("VerticesAttributesSection")
    if ats is not None and ats.rows:
        width = len(ats.rows[0][1].partition("=")[2].split())
        arows, alines = _indexed_rows(path, ats, (width,))
        count(ats, len(arows), nv, "NumVertex")
        header = ats.comments[0].split() if ats.comments else []
        if len(header) != width:
            header = ["Scar", "EML"][:width] + [f"attr_{j}" for j in range(2, width)]
        if (arows != np.round(arows)).any() or (arows < 0).any() or (arows > 255).any():
            r = int(
                np.flatnonzero(
                    ((arows != np.round(arows)) | (arows < 0) | (arows > 255)).any(axis=1)
                )[0]
            )
            raise _error(
                path,
                alines[r],
                f"vertex attribute row {r} is not a 0-255 flag: {arows[r].tolist()}",
            )
        for j, h in enumerate(header):
            key = {"scar": "scar_tag", "eml": "eml_tag"}.get(
                h.lower(), f"attr_{signal_array_name(h)}"
            )
            point_data[key] = arows[:, j].astype(np.uint8)
    cell_data = {
        "normal": trows[keep, 3:6],
        "group_id": tgroup[keep],
        "hidden": (tgroup[keep] < 0).astype(np.uint8),
    }
    mesh = Mesh(V, tri[keep].astype(np.int64), point_data=point_data, cell_data=cell_data)
    return CartoMap(
        name=name or path.stem,
        mesh=mesh,
        attributes=MappingProxyType({k: v for k, (v, _) in attrs.items()}),
        colour_names=names,
        n_deleted=int((~keep).sum()),
        n_hidden=int(cell_data["hidden"].sum()),
        path=path,
    )


# --------------------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class Table:
    """Named columns of equal length: float64 (NaN = no value) or str (object) arrays."""

    columns: Mapping[str, np.ndarray]

    @property
    def n_rows(self) -> int:
        return int(next(iter(self.columns.values())).shape[0]) if self.columns else 0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def to_csv_text(self, *, extra: Mapping[str, object] | None = None) -> str:
        """CSV text (header + rows; ``extra`` constant columns first); NaN written empty, numbers
        with full precision (``repr``)."""
        extra = dict(extra or {})
        names = [*extra, *self.columns]
        out = [",".join(names)]
        cols = [self.columns[k] for k in self.columns]
        const = [str(v) for v in extra.values()]
        for i in range(self.n_rows):
            row = list(const)
            for c in cols:
                v = c[i]
                if isinstance(v, str):
                    row.append(v)
                elif np.isnan(v):
                    row.append("")
                elif float(v).is_integer() and abs(v) < 2**53:
                    row.append(str(int(v)))
                else:
                    row.append(repr(float(v)))
            out.append(",".join(row))
        return "\n".join(out) + "\n"


def _table(cols: dict) -> Table:
    return Table(MappingProxyType({k: np.asarray(v) for k, v in cols.items()}))


def _split_rows(
    path, lines: list[str], start: int, *, sep: str | None, width: int | None, what: str
):
    """Non-empty lines from index ``start`` split by ``sep`` (None: whitespace), trailing empty
    fields dropped; all rows ``width`` fields (or the first row's). Returns tokens and line numbers."""
    toks, lns = [], []
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if not s:
            continue
        t = [x.strip() for x in s.split(sep)] if sep else s.split()
        while t and t[-1] == "":
            t.pop()
        if width is None:
            width = len(t)
        if len(t) != width:
            raise _error(path, i + 1, f"{what} row has {len(t)} fields; expected {width}")
        toks.append(t)
        lns.append(i + 1)
    return toks, lns


@dataclass(frozen=True)
class CartoPoints:
    """A ``*_car.txt`` point table: ``version`` (4, 5 or 6), ``map_name``, ``table`` with columns
    ``point_id``, ``x, y, z`` (mm), ``orientation_x..z``, ``unipolar_mV``, ``bipolar_mV``,
    ``lat_ms``, ``impedance`` (Ω) and ``col_<k>`` for the others (float64, NaN = −10000; str
    where a column is not numeric)."""

    version: int
    map_name: str
    table: Table
    path: Path


def read_car(path) -> CartoPoints:
    """Read a CARTO ``*_car.txt`` point table (versions 4, 5, 6; see the module docstring).

    Raises
    ------
    InputFileError
        Unknown version, short rows, rows not starting with ``P``, non-numeric coordinates.
    """
    path = Path(path)
    lines = _read_text(path)
    head = lines[0].strip() if lines else ""
    m = re.fullmatch(r"VERSION_(\d+)_(\d+)\s*(.*)", head)
    if not m:
        raise _error(path, 1, f"first line '{head[:40]}' is not 'VERSION_<v>_0 <map>'")
    version = int(m.group(1))
    if version not in CAR_VERSIONS:
        raise _error(
            path,
            1,
            f"unknown _car.txt version {version}; this reader knows {', '.join(map(str, CAR_VERSIONS))}",
        )
    toks, lns = _split_rows(path, lines, 1, sep="\t", width=None, what="point")
    if toks and len(toks[0]) < _CAR_MIN_COLUMNS:
        raise _error(
            path,
            lns[0],
            f"point row has {len(toks[0])} fields; expected at least {_CAR_MIN_COLUMNS}",
        )
    for t, ln in zip(toks, lns, strict=True):
        if t[0] != "P":
            raise _error(path, ln, f"point row starts with '{t[0][:10]}'; expected 'P'")
    width = len(toks[0]) if toks else _CAR_MIN_COLUMNS
    cols: dict[str, np.ndarray] = {}
    for j in range(1, width):
        name = _CAR_COLUMNS.get(j, f"col_{j}")
        col = [t[j] for t in toks]
        try:
            a = np.array(col, dtype=np.float64)
        except ValueError:
            if j in _CAR_COLUMNS:  # a named column must be numeric
                for v, ln in zip(col, lns, strict=True):
                    try:
                        float(v)
                    except ValueError:
                        raise _error(path, ln, f"{name} '{v}' is not a number") from None
            a = np.array(col, dtype=object)
        else:
            a = np.where(a == NO_VALUE, np.nan, a)
            if j in (4, 5, 6) and not np.isfinite(a).all():
                r = int(np.flatnonzero(~np.isfinite(a))[0])
                raise _error(path, lns[r], f"point position {name} is missing or not finite")
        cols[name] = a
    return CartoPoints(version=version, map_name=m.group(3).strip(), table=_table(cols), path=path)


def read_positions(path) -> Table:
    """Read an electrode or sensor position trace (``*_Positions*.txt``, version 2.0).

    Returns
    -------
    Table
        ``electrode`` (the electrode or sensor number), ``time_ms``, ``x, y, z`` (mm).
    """
    path = Path(path)
    lines = _read_text(path)
    head = lines[0].strip() if lines else ""
    m = re.fullmatch(r"(\w+?)_Positions_(\S+)", head)
    if not m:
        raise _error(path, 1, f"first line '{head[:40]}' is not '<kind>_Positions_<version>'")
    if m.group(2) != TRACE_VERSION:
        raise _error(
            path,
            1,
            f"unknown position-file version {m.group(2)}; this reader knows {TRACE_VERSION}",
        )
    hdr = lines[1].split() if len(lines) > 1 else []
    if len(hdr) != 5 or [h.lower() for h in hdr[1:]] != ["time", "x", "y", "z"]:
        raise _error(
            path, 2, f"header '{' '.join(hdr)[:50]}'; expected '<Electrode#|Sensor#> Time X Y Z'"
        )
    toks, lns = _split_rows(path, lines, 2, sep="\t", width=5, what="position")
    a = _floats(path, toks, lns) if toks else np.empty((0, 5))
    if not np.isfinite(a).all():
        raise _error(
            path, lns[int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])], "position is not finite"
        )
    return _table(
        {"electrode": a[:, 0], "time_ms": a[:, 1], "x": a[:, 2], "y": a[:, 3], "z": a[:, 4]}
    )


def read_contact_force(path) -> Table:
    """Read a ``*_ContactForce.txt`` (version 2.0): the rows after the ``Index Time ...`` header,
    exactly ``Number`` of them. Columns as in the header (``ForceValue`` in grams, times in ms)."""
    path = Path(path)
    lines = _read_text(path)
    head = lines[0].strip() if lines else ""
    if not head.endswith("_" + TRACE_VERSION):
        raise _error(
            path, 1, f"first line '{head[:40]}' does not end in _{TRACE_VERSION} (unknown version)"
        )
    mnum = re.search(r"Number\s*=\s*(\d+)", lines[1] if len(lines) > 1 else "")
    if not mnum:
        raise _error(path, 2, "no 'Number =' on line 2")
    hi = next((i for i, s in enumerate(lines) if s.strip().startswith("Index")), None)
    if hi is None:
        raise _error(path, len(lines), "no 'Index Time Timestamp ...' header (truncated file?)")
    hdr = lines[hi].split()
    toks, lns = _split_rows(path, lines, hi + 1, sep=None, width=len(hdr), what="contact-force")
    if len(toks) != int(mnum.group(1)):
        raise _error(
            path,
            lns[-1] if lns else hi + 1,
            f"{len(toks)} rows but Number = {mnum.group(1)} (truncated file?)",
        )
    a = _floats(path, toks, lns) if toks else np.empty((0, len(hdr)))
    return _table(
        {signal_array_name(h) if h != "ForceValue" else "force": a[:, j] for j, h in enumerate(hdr)}
    )


def read_visitag(path) -> Table:
    """Read a VisiTag table (``Sites.txt``, ``AblationSites.txt``, ...): a header row, then rows of
    numbers (whitespace separated). Column names lower-cased (``x, y, z`` in mm)."""
    path = Path(path)
    lines = _read_text(path)
    hi = _first_line(path, lines, "a VisiTag table")
    hdr = lines[hi].split()
    toks, lns = _split_rows(path, lines, hi + 1, sep=None, width=len(hdr), what="VisiTag")
    a = _floats(path, toks, lns) if toks else np.empty((0, len(hdr)))
    return _table({signal_array_name(h): a[:, j] for j, h in enumerate(hdr)})


def read_visitag_settings(path) -> dict[str, str]:
    """``key= value`` lines of ``VisiTagSettings.txt``."""
    path = Path(path)
    out = {}
    for i, s in enumerate(_read_text(path), start=1):
        if not s.strip():
            continue
        k, sep, v = s.partition("=")
        if not sep:
            raise _error(path, i, f"line without '=': '{s.strip()[:40]}'")
        out[k.strip()] = v.strip()
    return out


# --------------------------------------------------------------------------------------- XML
def _parse_xml(path) -> ET.Element:
    path = Path(path)
    raw = read_input_bytes(path, "a CARTO XML file")
    try:
        return ET.fromstring(raw)
    except ET.ParseError as exc:
        try:  # CARTO may write Latin-1 without declaring it
            return ET.fromstring(raw.decode("latin-1"))
        except ET.ParseError:
            pass
        line = exc.position[0] if exc.position else None
        raise _error(
            path, line, f"not well-formed XML ({exc.msg if hasattr(exc, 'msg') else exc})"
        ) from None


def _floats_attr(path, el: ET.Element, key: str, n: int) -> np.ndarray:
    try:
        a = np.array(el.get(key, "").split(), dtype=np.float64)
    except ValueError:
        a = np.empty(0)
    if a.shape != (n,):
        raise _error(path, None, f"<{el.tag}> {key}='{el.get(key)}' is not {n} numbers")
    return a


@dataclass(frozen=True)
class CartoStudy:
    """The study XML: ``name``, ``distance_unit`` (``mm``), ``colourings`` (id → (name, unit)),
    ``maps`` (name → dict with ``index``, ``files``, ``n_points`` and ``points``: a Table with
    ``point_id``, ``x, y, z`` mm, ``orientation_x..z``), ``tags`` (id → (short, full name))."""

    name: str
    distance_unit: str
    colourings: Mapping[int, tuple[str, str]]
    maps: Mapping[str, dict]
    tags: Mapping[int, tuple[str, str]]
    path: Path


def read_study_xml(path) -> CartoStudy:
    """Read the CARTO study XML (root ``<Study>``)."""
    path = Path(path)
    root = _parse_xml(path)
    if root.tag != "Study":
        raise _error(path, 1, f"root element <{root.tag}>; expected <Study>")
    units = root.find("Units")
    unit = units.get("Distance", "mm") if units is not None else "mm"
    maps_el = root.find("Maps")
    if maps_el is None:
        raise _error(path, None, "no <Maps> element")
    colourings = {}
    for c in maps_el.iterfind("ColoringTable/Coloring"):
        colourings[int(c.get("Id", len(colourings)))] = (
            c.get("Name", ""),
            c.get("Units", "").strip(),
        )
    tags = {}
    for t in maps_el.iterfind("TagsTable/Tag"):
        tags[int(t.get("ID", -1))] = (t.get("Short_Name", ""), t.get("Full_Name", ""))
    maps = {}
    for m in maps_el.iterfind("Map"):
        name = m.get("Name")
        if not name:
            raise _error(path, None, "<Map> without a Name")
        pts = m.find("CartoPoints")
        rows = []
        for p in pts.iterfind("Point") if pts is not None else ():
            pos = _floats_attr(path, p, "Position3D", 3)
            ori = _floats_attr(path, p, "CathOrientation", 3)
            rows.append([float(p.get("Id", "nan")), *pos, *ori])
        a = np.asarray(rows, dtype=np.float64).reshape(-1, 7)
        n_declared = int(pts.get("Count", len(rows))) if pts is not None else 0
        if n_declared != len(rows):
            raise _error(
                path, None, f"map {name}: CartoPoints Count={n_declared} but {len(rows)} <Point>s"
            )
        maps[name] = {
            "index": m.get("Index"),
            "files": m.get("FileNames", "").split(),
            "n_points": n_declared,
            "points": _table(
                {
                    k: a[:, j]
                    for j, k in enumerate(
                        [
                            "point_id",
                            "x",
                            "y",
                            "z",
                            "orientation_x",
                            "orientation_y",
                            "orientation_z",
                        ]
                    )
                }
            ),
        }
    return CartoStudy(
        name=root.get("name", path.stem),
        distance_unit=unit,
        colourings=MappingProxyType(colourings),
        maps=MappingProxyType(maps),
        tags=MappingProxyType(tags),
        path=path,
    )


def _read_point_xml(path) -> dict:
    """One ``<map>_P<k>_Point_Export.xml``: id, voltages, annotations, WOI and the files it names."""
    path = Path(path)
    root = _parse_xml(path)
    if root.tag != "Point":
        raise _error(path, 1, f"root element <{root.tag}>; expected <Point>")

    def num(el, key):
        if el is None or el.get(key) is None:
            return np.nan
        try:
            v = float(el.get(key))
        except ValueError:
            raise _error(path, None, f"<{el.tag}> {key}='{el.get(key)}' is not a number") from None
        return np.nan if v == NO_VALUE else v

    ann, woi, volt = root.find("Annotations"), root.find("WOI"), root.find("Voltages")
    files = [v for c in root.iterfind("Positions/Connector") for v in c.attrib.values()]
    for tag in ("ECG", "ContactForce"):
        el = root.find(tag)
        if el is not None and el.get("FileName"):
            files.append(el.get("FileName"))
    return {
        "point_id": num(root, "ID"),
        "unipolar_mV": num(volt, "Unipolar"),
        "bipolar_mV": num(volt, "Bipolar"),
        "reference_annotation": num(ann, "Reference_Annotation"),
        "map_annotation": num(ann, "Map_Annotation"),
        "woi_from_ms": num(woi, "From"),
        "woi_to_ms": num(woi, "To"),
        "files": files,
    }


# --------------------------------------------------------------------------------------- export
@dataclass(frozen=True)
class CartoExport:
    """A whole CARTO export folder.

    Attributes
    ----------
    folder : Path
    study : CartoStudy or None
        None when the folder has no study XML.
    maps : mapping of str to CartoMap
    points : mapping of str to CartoPoints
        The ``_car.txt`` of each map that has one.
    point_xml : mapping of str to Table
        Per map, one row per point XML (``point_id``, ``unipolar_mV``, ``bipolar_mV``, annotations,
        WOI in ms).
    traces : Table
        Every position trace, stacked: ``map``, ``point_id``, ``kind`` (``electrode``/``sensor``),
        ``on_annotation`` (0/1), ``electrode``, ``time_ms``, ``x, y, z`` (mm), ``file``.
    contact_force : Table
        Every contact-force file stacked, with ``map``, ``point_id``, ``file`` first.
    visitag : mapping of str to Table
        VisiTag tables by file stem (``Sites``, ``AblationSites``).
    visitag_settings : mapping of str to str
    files : mapping of str to str
        Every file of the folder (relative path) → what read it (``mesh``, ``car``, ``study``,
        ``points-xml``, ``point-xml``, ``positions``, ``contact-force``, ``visitag``,
        ``visitag-settings``) or ``not read: ...``.
    """

    folder: Path
    study: CartoStudy | None
    maps: Mapping[str, CartoMap]
    points: Mapping[str, CartoPoints]
    point_xml: Mapping[str, Table]
    traces: Table
    contact_force: Table
    visitag: Mapping[str, Table]
    visitag_settings: Mapping[str, str]
    files: Mapping[str, str]


_TRACE_RE = re.compile(
    r"^(?P<map>.+)_P(?P<pid>\d+)_(?P<conn>.+)_(?P<kind>Eleclectrode|Electrode|Sensor)_Positions(?P<ann>_OnAnnotation)?\.txt$"
)
_FORCE_RE = re.compile(r"^(?P<map>.+)_P(?P<pid>\d+)_ContactForce\.txt$")
_POINTXML_RE = re.compile(r"^(?P<map>.+)_P(?P<pid>\d+)_Point_Export\.xml$")


def _stack(tables: list[tuple[dict, Table]], empty: list[str]) -> Table:
    if not tables:
        return _table({k: np.empty(0) for k in empty})
    keys = list(tables[0][0]) + [k for k in tables[0][1].columns]
    cols = {}
    for k in keys:
        parts = []
        for const, t in tables:
            if k in const:
                parts.append(
                    np.full(
                        t.n_rows,
                        const[k],
                        dtype=object if isinstance(const[k], str) else np.float64,
                    )
                )
            else:
                parts.append(np.asarray(t.columns[k]))
        cols[k] = np.concatenate(parts) if parts else np.empty(0)
    return _table(cols)


def read_carto_export(folder) -> CartoExport:
    """Read every map, point table and trace of a CARTO 3 export folder.

    Parameters
    ----------
    folder : path-like
        The export folder (holding the ``.mesh`` files and the study XML).

    Returns
    -------
    CartoExport

    Raises
    ------
    InputFileError
        Not a folder, no ``.mesh``, a map of the study XML without its file, an unknown distance
        unit, or any broken file (``<file>:<line>: ...``).

    Examples
    --------
    >>> ex = read_carto_export("Export_Study-1")                            # doctest: +SKIP
    >>> ex.maps["2-Map"].mesh.point_data["bipolar_mV"][:3]                   # doctest: +SKIP
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputFileError(f"{folder}: not a folder; expected a CARTO export folder")
    all_files = sorted(p for p in folder.rglob("*") if p.is_file())
    files: dict[str, str] = {}
    rel = {p: p.relative_to(folder).as_posix() for p in all_files}
    study = None
    for p in all_files:
        if p.suffix.lower() == ".xml" and p.parent == folder:
            head = p.read_bytes()[:200].lstrip()
            if head.startswith(b"<Study"):
                if study is not None:
                    raise InputFileError(
                        f"{folder}: two study XMLs ({study.path.name}, {p.name}); keep one"
                    )
                study = read_study_xml(p)
                files[rel[p]] = "study"
    scale = 1.0
    if study is not None:
        factors = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
        if study.distance_unit.lower() not in factors:
            raise _error(
                study.path,
                None,
                f"unknown distance unit '{study.distance_unit}'; expected mm, cm or m",
            )
        scale = factors[study.distance_unit.lower()]
    units = {n: u for n, u in study.colourings.values()} if study else {}
    mesh_files = [p for p in all_files if p.suffix.lower() == ".mesh"]
    if not mesh_files:
        raise InputFileError(f"{folder}: no .mesh files; is this a CARTO 3 export folder?")
    maps: dict[str, CartoMap] = {}
    if study is not None:
        for name, info in study.maps.items():
            for fn in info["files"]:
                if not (folder / fn).is_file():
                    raise _error(
                        study.path, None, f"map {name} names {fn}, which is not in the folder"
                    )
    for p in mesh_files:
        cm = read_carto_mesh(p, units=units)
        if scale != 1.0:
            cm = CartoMap(
                cm.name,
                cm.mesh.replace(V=cm.mesh.V * scale),
                cm.attributes,
                cm.colour_names,
                cm.n_deleted,
                cm.n_hidden,
                cm.path,
            )
        maps[cm.name] = cm
        files[rel[p]] = "mesh"
    points = {}
    point_xml_rows: dict[str, list[dict]] = {}
    traces, forces = [], []
    visitag, settings = {}, {}
    for p in all_files:
        r, n = rel[p], p.name
        if r in files:
            continue
        if n.endswith("_car.txt"):
            cp = read_car(p)
            if scale != 1.0:
                cols = dict(cp.table.columns)
                for k in ("x", "y", "z"):
                    cols[k] = cols[k] * scale
                cp = CartoPoints(cp.version, cp.map_name, _table(cols), p)
            points[n[: -len("_car.txt")]] = cp
            files[r] = "car"
        elif (m := _TRACE_RE.match(n)) is not None:
            t = read_positions(p)
            if scale != 1.0:
                t = _table({k: (v * scale if k in "xyz" else v) for k, v in t.columns.items()})
            const = {
                "map": m["map"],
                "point_id": float(m["pid"]),
                "kind": "sensor" if m["kind"] == "Sensor" else "electrode",
                "on_annotation": float(bool(m["ann"])),
                "file": n,
            }
            traces.append((const, t))
            files[r] = "positions"
        elif (m := _FORCE_RE.match(n)) is not None:
            forces.append(
                ({"map": m["map"], "point_id": float(m["pid"]), "file": n}, read_contact_force(p))
            )
            files[r] = "contact-force"
        elif (m := _POINTXML_RE.match(n)) is not None:
            point_xml_rows.setdefault(m["map"], []).append(_read_point_xml(p))
            files[r] = "point-xml"
        elif n.endswith("_Points_Export.xml"):
            root = _parse_xml(p)
            if root.tag != "Points":
                raise _error(p, 1, f"root element <{root.tag}>; expected <Points>")
            for el in root.iterfind("Point"):
                fn = el.get("File_Name", "")
                if fn and not (p.parent / fn).is_file():
                    raise _error(
                        p, None, f"point {el.get('ID')} names {fn}, which is not in the folder"
                    )
            files[r] = "points-xml"
        elif p.parent.name == "VisiTagExport" and n == "VisiTagSettings.txt":
            settings = read_visitag_settings(p)
            files[r] = "visitag-settings"
        elif p.parent.name == "VisiTagExport" and p.suffix.lower() == ".txt":
            visitag[p.stem] = read_visitag(p)
            files[r] = "visitag"
        elif n.endswith("_ECG_Export.txt"):
            files[r] = "not read: ECG signals"
        else:
            files[r] = "not read: unknown file"
    pxml = {}
    for mname, rows in point_xml_rows.items():
        rows.sort(key=lambda d: d["point_id"])
        pxml[mname] = _table(
            {k: np.array([d[k] for d in rows], dtype=np.float64) for k in rows[0] if k != "files"}
        )
    return CartoExport(
        folder=folder,
        study=study,
        maps=MappingProxyType(maps),
        points=MappingProxyType(points),
        point_xml=MappingProxyType(pxml),
        traces=_stack(
            traces,
            [
                "map",
                "point_id",
                "kind",
                "on_annotation",
                "file",
                "electrode",
                "time_ms",
                "x",
                "y",
                "z",
            ],
        ),
        contact_force=_stack(forces, ["map", "point_id", "file"]),
        visitag=MappingProxyType(visitag),
        visitag_settings=MappingProxyType(settings),
        files=MappingProxyType(files),
    )


def write_carto_mesh(
    mesh: Mesh,
    path,
    *,
    colours: Mapping[str, np.ndarray] | None = None,
    scar=None,
    triangle_groups=None,
    extra_column: bool = True,
) -> Path:
    """Write ``mesh`` as a CARTO 3 ``.mesh`` (``#TriangulatedMeshVersion2.0``, CRLF, Latin-1), for
    synthetic exports (tests, the demo): the layout of the real v7.1 files this module reads.

    Parameters
    ----------
    mesh : Mesh
        Vertices in mm.
    colours : mapping of str to (n,) float, optional
        CARTO channel name (``"Bipolar"``, ``"LAT"``, ``"µBi"``) → values; NaN is written −10000.
        With ``extra_column`` every colour row carries one value more than there are names, as
        CARTO writes.
    scar : (n,) bool, optional
        ``Scar`` attribute flag per vertex (``EML`` written 0).
    triangle_groups : (m,) int, optional
        groupId per triangle (default 0; −1000000 marks deleted triangles).
    """
    from cardiac_unfold.mesh.geometry import face_normals, vertex_normals

    path = Path(path)
    V, F = mesh.V, mesh.F
    colours = dict(colours or {})
    groups = (
        np.zeros(len(F), np.int64)
        if triangle_groups is None
        else np.asarray(triangle_groups, np.int64)
    )
    fn, vn = face_normals(V, F), vertex_normals(V, F)
    names = list(colours)
    L = [
        MESH_VERSION,
        "; Biosense Webster Triangulated Mesh file format, 2008",
        "",
        "[GeneralAttributes]",
        "MeshID                 = -1",
        "MeshName               = ",
        f"NumVertex              = {len(V)}",
        f"NumTriangle            = {len(F)}",
        "TopologyStatus         = 0",
        "MeshColor              = 0.00000   1.00000   0.00000   1.00000   ",
        "Matrix                 = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1",
        f"NumVertexColors        = {len(names)}",
    ]
    if names:
        L += [
            "ColorsIDs              = " + "  ".join(map(str, range(len(names)))) + "  ",
            "ColorsNames            = " + "  ".join(names) + "  ",
        ]
    L += [
        "",
        "[VerticesSection]",
        ";                   X             Y             Z        NormalX   NormalY   NormalZ  GroupID",
        "",
    ]
    L += [
        f"{i:8d} = {v[0]:13.3f} {v[1]:13.3f} {v[2]:13.3f} {n[0]:11.5f} {n[1]:9.5f} {n[2]:9.5f} {0:8d}"
        for i, (v, n) in enumerate(zip(V, vn, strict=True))
    ]
    L += [
        "",
        "[TrianglesSection]",
        ";           Vertex0  Vertex1  Vertex2     NormalX   NormalY   NormalZ  GroupID",
        "",
    ]
    L += [
        f"{i:8d} = {f[0]:8d} {f[1]:8d} {f[2]:8d} {n[0]:11.5f} {n[1]:9.5f} {n[2]:9.5f} {g:8d}"
        for i, (f, n, g) in enumerate(zip(F, fn, groups, strict=True))
    ]
    if names:
        C = np.column_stack([np.asarray(colours[k], np.float64) for k in names])
        if extra_column:
            C = np.column_stack([C, np.full(len(V), np.nan)])
        C = np.where(np.isfinite(C), C, NO_VALUE)
        L += [
            "",
            "[VerticesColorsSection]",
            "; Color Value= -10000 indicates invalid data for this coloring for this point",
            ";" + "".join(f"{k:>14s}" for k in names),
            "",
        ]
        L += [f"{i:8d} = " + " ".join(f"{c:13.5f}" for c in row) for i, row in enumerate(C)]
    S = np.zeros(len(V), np.int64) if scar is None else np.asarray(scar).astype(np.int64)
    L += [
        "",
        "[VerticesAttributesSection]",
        ";            Scar   EML",
        "; Scar=0: Vertex is regular vertex (not scar)",
        "; EML =0: Vertex is regular vertex (not EML)",
    ]
    L += [f"{i:8d} = {s:6d} {0:5d}" for i, s in enumerate(S)]
    data = ("\r\n".join(L) + "\r\n").encode("latin-1")
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))
