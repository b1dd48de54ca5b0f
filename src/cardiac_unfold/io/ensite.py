"""EnSite NavX / Precision (Abbott, formerly St. Jude Medical) DIF geometry exports:
``DxLandmarkGeo.xml`` and the ``ModelGroups.xml`` volumes, "DIF 5.0" XML.

Written from the format's published description (the structure public readers document: openep's
``loadprecision_modelgroups``, pyCEPS' Precision reader, the EAMapReader notes); no code was taken.

Structure::

    <DIF>
      <DIFHeader> <Version>SJM_DIF_5.0</Version> ... </DIFHeader>
      <DIFBody>
        <Volumes number="1">
          <Volume name="...">
            <Vertices number="n">  x y z rows (mm)                 </Vertices>
            <Polygons number="m">  i j k rows, 1-based              </Polygons>
            <Normals number="n">   nx ny nz rows (per vertex)       </Normals>
            <!-- Data values at each vertex of DxL map <name> -->
            <Map_data number="n">  one value per vertex             </Map_data>
            <!-- Map_status for each vertex: 0=..., 1=... -->
            <Map_status number="n"> one integer per vertex          </Map_status>
            <Surface_of_origin number="m"> one value per polygon    </Surface_of_origin>
          </Volume>
        </Volumes>
        <Labels> <Label Name="...">x y z</Label> ... </Labels>
      </DIFBody>
    </DIF>

The kind of ``Map_data`` is only named by the XML comment before it: ``... LAT ...`` →
``lat_ms``, ``... Unipolar ...`` → ``unipolar_mV``, ``... P-P Voltage`` / ``Bipolar ...`` →
``bipolar_mV``; anything else (or no comment) → ``map_data``. The raw name is kept.
Every ``number`` must match the rows; indices must lie in 1..n. Errors name the file and the line of
the element (:class:`~cardiac_unfold.errors.InputFileError`).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.io import read_input_bytes
from cardiac_unfold.mesh import Mesh

__all__ = ["EnsiteVolume", "read_ensite_dif", "DIF_VERSIONS", "map_data_array_name"]

DIF_VERSIONS = ("SJM_DIF_5.0",)
_DATA_COMMENT = "Data values at each vertex of DxL map"


@dataclass(frozen=True)
class EnsiteVolume:
    """One DIF volume.

    Attributes
    ----------
    name : str
    mesh : Mesh
        Vertices in file order (mm), triangles 0-based. Point arrays ``normal`` (n, 3) when given,
        the map data under :func:`map_data_array_name`, ``map_status`` (int64); cell array
        ``surface_of_origin`` when given.
    map_names : tuple of str
        The raw names of the map data, in file order.
    status_codes : mapping of int to str
        ``Map_status`` meanings from its comment.
    labels : mapping of str to (3,) float64, mm
        ``<Labels>``: named landmark positions.
    version : str
    """

    name: str
    mesh: Mesh
    map_names: tuple[str, ...]
    status_codes: Mapping[int, str]
    labels: Mapping[str, np.ndarray]
    version: str


def map_data_array_name(raw: str) -> str:
    """Point-array name of a DxL map's data from the name in its comment."""
    s = raw.lower()
    if "lat" in re.findall(r"[a-z]+", s):
        return "lat_ms"
    if "unipolar" in s:
        return "unipolar_mV"
    if "bipolar" in s or "p-p" in s or "voltage" in s:
        return "bipolar_mV"
    return "map_data"


def _err(path: Path, line, msg: str) -> InputFileError:
    return InputFileError(f"{path.name}:{line}: {msg}" if line else f"{path.name}: {msg}")


def read_ensite_dif(path) -> list[EnsiteVolume]:
    """Read an EnSite DIF 5.0 XML (``DxLandmarkGeo.xml``, ``ModelGroups.xml``): every volume.

    Returns
    -------
    list of EnsiteVolume

    Raises
    ------
    InputFileError
        Not XML, not DIF, an unknown version, counts that do not match, indices outside 1..n.

    Examples
    --------
    >>> vols = read_ensite_dif("DxLandmarkGeo.xml")                # doctest: +SKIP
    >>> vols[0].mesh.point_data["bipolar_mV"]                       # doctest: +SKIP
    """
    path = Path(path)
    raw = read_input_bytes(path, "a DIF .xml file")
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    try:
        parser.feed(raw)
        root = parser.close()
    except ET.ParseError as exc:
        raise _err(path, exc.position[0], f"not well-formed XML ({exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if root.tag != "DIF":
        raise _err(path, 1, f"root element <{root.tag}>; expected <DIF> (an EnSite DIF export)")
    ver = (root.findtext("DIFHeader/Version") or "").strip()
    if ver not in DIF_VERSIONS:
        raise _err(
            path,
            _line(text, "Version"),
            f"unknown DIF version '{ver}'; this reader knows {', '.join(DIF_VERSIONS)}",
        )
    vols_el = root.find("DIFBody/Volumes")
    if vols_el is None:
        raise _err(path, None, "no <DIFBody>/<Volumes>: no geometry in this file")
    labels = {}
    for lab in root.iterfind("DIFBody/Labels/Label"):
        xyz = _numbers(path, text, lab, "Label", float, width=3)
        labels[lab.get("Name", f"label{len(labels)}")] = xyz.reshape(3)
    volumes = []
    vol_list = list(vols_el.iterfind("Volume"))
    if vols_el.get("number") is not None and int(vols_el.get("number")) != len(vol_list):
        raise _err(
            path,
            _line(text, "Volumes"),
            f'<Volumes number="{vols_el.get("number")}"> but {len(vol_list)} <Volume>',
        )
    for vi, vol in enumerate(vol_list):
        volumes.append(_volume(path, text, vol, vi, ver, MappingProxyType(labels)))
    if not volumes:
        raise _err(path, _line(text, "Volumes"), "no <Volume> in <Volumes>")
    return volumes


def _line(text: str, tag: str, nth: int = 0) -> int | None:
    ms = [m.start() for m in re.finditer(rf"<{tag}[\s>/]", text)]
    return text.count("\n", 0, ms[nth]) + 1 if len(ms) > nth else None


def _numbers(
    path: Path, text: str, el: ET.Element, tag: str, kind, *, width: int | None, nth: int = 0
):
    body = (el.text or "").split()
    try:
        a = np.array([kind(x) for x in body]) if kind is int else np.array(body, dtype=np.float64)
    except ValueError:
        bad = next(x for x in body if not _ok(x, kind))
        raise _err(path, _line(text, tag, nth), f"<{tag}> holds '{bad}', not a number") from None
    if width and a.size % width:
        raise _err(
            path, _line(text, tag, nth), f"<{tag}> holds {a.size} numbers, not rows of {width}"
        )
    return a.reshape(-1, width) if width else a


def _ok(x, kind) -> bool:
    try:
        kind(x)
        return True
    except ValueError:
        return False


def _volume(path, text, vol, vi, ver, labels) -> EnsiteVolume:
    counts: dict[str, int] = {}
    seen: dict[str, int] = {}
    items = []
    prev_comment = ""
    for el in vol:
        if el.tag is ET.Comment:
            prev_comment = (el.text or "").strip()
            continue
        nth = _before(text, el.tag, vi) + seen.get(el.tag, 0)  # which <tag> of the file this is
        items.append((el, prev_comment, nth))
        seen[el.tag] = seen.get(el.tag, 0) + 1
        prev_comment = ""
    V = F = N = None
    maps, names, status, origin, codes = {}, [], None, None, {}
    for el, comment, nth in items:
        num = el.get("number")
        want = None
        if num is not None:
            try:
                want = int(num)
            except ValueError:
                raise _err(
                    path, _line(text, el.tag, nth), f'<{el.tag} number="{num}"> is not an integer'
                ) from None
        if el.tag == "Vertices":
            V = _numbers(path, text, el, el.tag, float, width=3, nth=nth)
            a = V
        elif el.tag == "Polygons":
            F = _numbers(path, text, el, el.tag, int, width=3, nth=nth)
            a = F
        elif el.tag == "Normals":
            N = _numbers(path, text, el, el.tag, float, width=3, nth=nth)
            a = N
        elif el.tag == "Map_data":
            a = _numbers(path, text, el, el.tag, float, width=None, nth=nth)
            rawname = comment.split(_DATA_COMMENT, 1)[1].strip() if _DATA_COMMENT in comment else ""
            key = map_data_array_name(rawname)
            while key in maps:
                key += "_"
            maps[key] = a
            names.append(rawname)
        elif el.tag == "Map_status":
            a = status = _numbers(path, text, el, el.tag, int, width=None, nth=nth)
            if "Map_status for each vertex:" in comment:
                for part in comment.split("Map_status for each vertex:", 1)[1].split(","):
                    k, sep, v = part.partition("=")
                    if sep and k.strip().lstrip("-").isdigit():
                        codes[int(k)] = v.strip()
        elif el.tag == "Surface_of_origin":
            a = origin = _numbers(path, text, el, el.tag, float, width=None, nth=nth)
        else:
            continue
        if want is not None and len(a) != want:
            raise _err(
                path,
                _line(text, el.tag, nth),
                f'<{el.tag} number="{want}"> holds {len(a)} rows (truncated?)',
            )
        counts[el.tag] = len(a)
    name = vol.get("name", f"volume{vi}")
    if V is None or F is None:
        raise _err(
            path,
            _line(text, "Volume", vi),
            f"volume '{name}' has no <{'Vertices' if V is None else 'Polygons'}>",
        )
    n = len(V)
    if len(F) == 0 or len(V) == 0:
        raise _err(path, _line(text, "Volume", vi), f"volume '{name}' is empty")
    if not np.isfinite(V).all():
        raise _err(path, _line(text, "Vertices", vi), "<Vertices> has NaN or inf coordinates")
    if F.min() < 1 or F.max() > n:
        raise _err(
            path,
            _line(text, "Polygons", vi),
            f"<Polygons> index {int(F.max() if F.max() > n else F.min())} outside 1..{n} (indices are 1-based)",
        )
    pd: dict[str, np.ndarray] = {}
    for tag, arr, key in (("Normals", N, "normal"), ("Map_status", status, "map_status")):
        if arr is not None:
            if len(arr) != n:
                raise _err(
                    path,
                    _line(text, tag, vi),
                    f"<{tag}> has {len(arr)} rows; expected one per vertex ({n})",
                )
            pd[key] = arr
    for key, arr in maps.items():
        if len(arr) != n:
            raise _err(
                path,
                _line(text, "Map_data", vi),
                f"<Map_data> has {len(arr)} values; expected one per vertex ({n})",
            )
        pd[key] = arr
    cd = {}
    if origin is not None:
        if len(origin) != len(F):
            raise _err(
                path,
                _line(text, "Surface_of_origin", vi),
                f"<Surface_of_origin> has {len(origin)} values; expected one per polygon ({len(F)})",
            )
        cd["surface_of_origin"] = origin
    mesh = Mesh(V, F - 1, point_data=pd, cell_data=cd)
    return EnsiteVolume(name, mesh, tuple(names), MappingProxyType(codes), labels, ver)


def _before(text: str, tag: str, vi: int) -> int:
    """How many <tag> elements come before volume ``vi``."""
    starts = [m.start() for m in re.finditer(r"<Volume[\s>]", text)]
    if vi >= len(starts):
        return 0
    return len(re.findall(rf"<{tag}[\s>/]", text[: starts[vi]]))
