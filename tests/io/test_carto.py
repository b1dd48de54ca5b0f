"""CARTO 3 reader: the real v7.1 export checked against its raw text (counts and values parsed here
independently with plain string operations), small files written by hand, and a fuzz test."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.io.carto import (
    read_car,
    read_carto_export,
    read_carto_mesh,
    read_positions,
    read_study_xml,
    signal_array_name,
    write_carto_mesh,
)
from cardiac_unfold.mesh import Mesh

EXPORT = (
    Path(__file__).resolve().parents[2].parent
    / "shared/data/openep_testingdata_carto/Carto/Export_Study-1-11_25_2021-15-01-32"
)
needs_export = pytest.mark.skipif(
    not EXPORT.is_dir(), reason=f"real CARTO export not found at {EXPORT} (../shared/data)"
)


# ------------------------------------------------------------------ independent raw-text parsing
def raw_section(path: Path, name: str) -> list[list[str]]:
    """Rows 'i = a b c' of one section, split by whitespace, from the raw bytes (Latin-1)."""
    text = path.read_bytes().decode("latin-1")
    lines = text.splitlines()  # CRLF, with some LF-only lines in 2-Map.mesh
    out, inside = [], False
    for s in lines:
        t = s.strip()
        if t.startswith("[") and t.endswith("]"):
            inside = t == f"[{name}]"
            continue
        if inside and t and not t.startswith(";"):
            idx, rest = t.split("=")
            out.append([idx.strip(), *rest.split()])
    return out


def raw_attr(path: Path, key: str) -> str:
    m = re.search(rf"^{key}\s*=(.*)$", path.read_bytes().decode("latin-1"), re.M)
    return m.group(1).strip()


@pytest.fixture(scope="module")
def export():
    return read_carto_export(EXPORT)


@needs_export
@pytest.mark.parametrize("stem", ["1-Map", "1-1-ReMap", "2-Map", "3-Map"])
def test_real_mesh_counts_and_values_match_raw_text(export, stem):
    path = EXPORT / f"{stem}.mesh"
    cm = export.maps[stem]
    verts = raw_section(path, "VerticesSection")
    tris = raw_section(path, "TrianglesSection")
    assert cm.mesh.n_vertices == len(verts) == int(raw_attr(path, "NumVertex"))
    deleted = sum(r[7] == "-1000000" for r in tris)
    assert cm.mesh.n_faces == len(tris) - deleted == int(raw_attr(path, "NumTriangle")) - deleted
    assert cm.n_deleted == deleted
    V = np.array([[float(x) for x in r[1:4]] for r in verts])
    np.testing.assert_array_equal(cm.mesh.V, V)  # same decimal text → the same float64, exactly
    F = np.array([[int(x) for x in r[1:4]] for r in tris if r[7] != "-1000000"])
    np.testing.assert_array_equal(cm.mesh.F, F)
    attrs = raw_section(path, "VerticesAttributesSection")
    if not attrs:  # 1-Map, 1-1-ReMap, 3-Map: the section header and comments, no rows
        assert "scar_tag" not in cm.mesh.point_data
        return
    assert len(attrs) == len(verts)
    np.testing.assert_array_equal(cm.mesh.point_data["scar_tag"], [int(r[1]) for r in attrs])
    np.testing.assert_array_equal(cm.mesh.point_data["eml_tag"], [int(r[2]) for r in attrs])


@needs_export
def test_real_colours_latin1_extra_column_and_no_value(export):
    path = EXPORT / "2-Map.mesh"
    cm = export.maps["2-Map"]
    names = raw_attr(path, "ColorsNames").split()
    assert len(names) == int(raw_attr(path, "NumVertexColors")) == 13
    assert cm.colour_names[-1] == "µBi"  # the byte 0xB5 decoded as Latin-1
    rows = raw_section(path, "VerticesColorsSection")
    assert len(rows) == cm.mesh.n_vertices
    assert {len(r) - 1 for r in rows} == {14}  # one value more than ColorsNames, as documented
    C = np.array([[float(x) for x in r[1:]] for r in rows])
    for j, nm in enumerate(names):
        a = cm.mesh.point_data[signal_array_name(nm)]
        raw = C[:, j]
        np.testing.assert_array_equal(np.isnan(a), raw == -10000)
        np.testing.assert_array_equal(a[~np.isnan(a)], raw[raw != -10000])
    pd = cm.mesh.point_data
    # the raw text holds Bipolar 0.027 mV, Unipolar 1.884 mV, Impedance 100.5, Force 6 everywhere
    assert np.all(pd["bipolar_mV"] == 0.027) and np.all(pd["unipolar_mV"] == 1.884)
    assert np.all(pd["impedance"] == 100.5) and np.all(pd["force"] == 6.0)
    assert np.isnan(pd["lat_ms"]).all() and np.isnan(pd["extra_13"]).all()


@needs_export
def test_real_car_tables_versions_and_xml_agree(export):
    study = read_study_xml(next(EXPORT.glob("Study*.xml")))
    assert study.distance_unit == "mm"
    assert set(study.maps) == {"1-Map", "1-1-ReMap", "2-Map", "3-Map"} == set(export.maps)
    assert study.colourings[12] == ("µBi", "mV") and study.colourings[2] == ("LAT", "ms")
    assert len(study.tags) == 26
    for stem, cp in export.points.items():
        lines = (EXPORT / f"{stem}_car.txt").read_text(encoding="latin-1").splitlines()
        assert lines[0].startswith("VERSION_5_0") and cp.version == 5
        rows = [ln.split("\t") for ln in lines[1:] if ln.strip()]
        assert cp.table.n_rows == len(rows) == study.maps[stem]["n_points"]
    t = export.points["2-Map"].table
    xml_pts = study.maps["2-Map"]["points"]
    np.testing.assert_array_equal(t["point_id"], xml_pts["point_id"])
    for k in ("x", "y", "z", "orientation_x", "orientation_y", "orientation_z"):
        np.testing.assert_array_equal(t[k], xml_pts[k])
    px = export.point_xml["2-Map"]
    np.testing.assert_array_equal(px["unipolar_mV"], t["unipolar_mV"])  # 1.902, 1.866
    np.testing.assert_array_equal(px["bipolar_mV"], t["bipolar_mV"])  # 0.024, 0.03
    assert t["unipolar_mV"].tolist() == [1.902, 1.866]
    assert np.isnan(t["lat_ms"]).all()  # -10000 in the raw text


@needs_export
def test_real_traces_forces_visitag_counts(export):
    n = 0
    for p in EXPORT.glob("*_Positions*.txt"):
        lines = [ln for ln in p.read_text(encoding="latin-1").splitlines() if ln.strip()]
        t = read_positions(p)
        assert t.n_rows == len(lines) - 2
        last = [float(x) for x in lines[-1].split("\t") if x.strip()]
        assert [t["electrode"][-1], t["time_ms"][-1], t["x"][-1], t["y"][-1], t["z"][-1]] == last
        n += t.n_rows
    assert export.traces.n_rows == n == 1515
    assert set(export.traces["kind"]) == {"electrode", "sensor"}
    assert export.contact_force.n_rows == 400  # 'Number =200' in each of the two files
    for stem in ("Sites", "AblationSites"):
        lines = [
            ln
            for ln in (EXPORT / "VisiTagExport" / f"{stem}.txt").read_text().splitlines()
            if ln.strip()
        ]
        assert export.visitag[stem].n_rows == len(lines) - 1 == 22
    assert export.visitag["Sites"]["x"][0] == 22.961
    assert export.visitag_settings["PresetName"] == "ANT"


@needs_export
def test_real_export_every_file_read(export):
    """Every file is read by something, except the ECG signal exports (documented)."""
    every = {p.relative_to(EXPORT).as_posix() for p in EXPORT.rglob("*") if p.is_file()}
    assert set(export.files) == every
    unread = {k for k, v in export.files.items() if v.startswith("not read")}
    assert unread == {"2-Map_P1_ECG_Export.txt", "2-Map_P2_ECG_Export.txt"}


# ------------------------------------------------------------------ small files written by hand
HAND = (
    "#TriangulatedMeshVersion2.0\r\n"
    "[GeneralAttributes]\r\n"
    "NumVertex              = 4\r\n"
    "NumTriangle            = 4\r\n"
    "NumVertexColors        = 2\r\n"
    "ColorsNames            = Bipolar  \xb5Bi  \r\n"
    "\r\n[VerticesSection]\r\n; X Y Z\r\n"
    "0 = 0 0 0  0 0 1  0\r\n1 = 10 0 0  0 0 1  0\r\n2 = 0 10 0  0 0 1  0\r\n3 = 0 0 10  0 0 1  0\r\n"
    "\r\n[TrianglesSection]\r\n"
    "0 = 0 2 1  0 0 -1  0\r\n1 = 0 1 3  0 -1 0  -1000000\r\n2 = 1 2 3  1 1 1  -5\r\n"
    "3 = 0 3 2  -1 0 0  0\r\n"
    "\r\n[VerticesColorsSection]\r\n; Bipolar \xb5Bi\r\n"
    "0 = 0.1 -10000 7\r\n1 = 0.5 2 7\r\n2 = 1.5 -10000 7\r\n3 = -10000 3 7\r\n"
    "\r\n[VerticesAttributesSection]\r\n;  Scar EML\r\n"
    "0 = 1 0\r\n1 = 0 0\r\n2 = 0 1\r\n3 = 1 0\r\n"
)


def test_hand_written_mesh(tmp_path):
    p = tmp_path / "hand.mesh"
    p.write_bytes(HAND.encode("latin-1"))
    cm = read_carto_mesh(p)
    assert cm.mesh.n_vertices == 4 and cm.mesh.n_faces == 3 and cm.n_deleted == 1
    np.testing.assert_array_equal(cm.mesh.F, [[0, 2, 1], [1, 2, 3], [0, 3, 2]])
    np.testing.assert_array_equal(cm.mesh.cell_data["hidden"], [0, 1, 0])
    np.testing.assert_array_equal(cm.mesh.cell_data["group_id"], [0, -5, 0])
    pd = cm.mesh.point_data
    np.testing.assert_array_equal(pd["bipolar_mV"], [0.1, 0.5, 1.5, np.nan])
    np.testing.assert_array_equal(pd["micro_bipolar_mV"], [np.nan, 2, np.nan, 3])
    np.testing.assert_array_equal(pd["extra_2"], [7, 7, 7, 7])
    np.testing.assert_array_equal(pd["scar_tag"], [1, 0, 0, 1])
    np.testing.assert_array_equal(pd["eml_tag"], [0, 0, 1, 0])
    assert cm.colour_names == ("Bipolar", "µBi")


def test_writer_round_trip(tmp_path):
    from cardiac_unfold import phantoms

    la = phantoms.la(closed=True, edge_mm=3.0).mesh
    rng = np.random.default_rng(14)
    bip = np.round(rng.uniform(0.05, 5, la.n_vertices), 5)
    bip[::7] = np.nan
    groups = np.zeros(la.n_faces, int)
    groups[:3] = -1000000
    p = write_carto_mesh(
        la,
        tmp_path / "la.mesh",
        colours={"Bipolar": bip, "LAT": -bip},
        scar=bip < 0.5,
        triangle_groups=groups,
    )
    cm = read_carto_mesh(p)
    np.testing.assert_allclose(cm.mesh.V, la.V, atol=5e-4)  # written with 3 decimals (mm)
    np.testing.assert_array_equal(cm.mesh.F, la.F[3:])
    np.testing.assert_array_equal(cm.mesh.point_data["bipolar_mV"], bip)
    np.testing.assert_array_equal(cm.mesh.point_data["lat_ms"], -bip)
    np.testing.assert_array_equal(cm.mesh.point_data["scar_tag"], (bip < 0.5).astype(np.uint8))


CAR = "VERSION_{v}_0 M\r\nP\t0\t7\t0\t1.5\t2\t3\t0\t0\t1\t1.9\t0.02\t-10000\t100\t0\r\nP\t0\t8\t0\t4\t5\t6\t0\t1\t0\t2.0\t0.4\t12\t99\t1\r\n"


@pytest.mark.parametrize("v", [4, 5, 6])
def test_car_versions(tmp_path, v):
    p = tmp_path / "M_car.txt"
    p.write_text(CAR.format(v=v))
    cp = read_car(p)
    assert cp.version == v and cp.map_name == "M" and cp.table.n_rows == 2
    assert cp.table["point_id"].tolist() == [7, 8]
    np.testing.assert_array_equal(cp.table["lat_ms"], [np.nan, 12])
    assert cp.table["x"].tolist() == [1.5, 4] and cp.table["bipolar_mV"].tolist() == [0.02, 0.4]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (CAR.format(v=3), r"M_car.txt:1: unknown _car.txt version 3"),
        (
            "VERSION_5_0 M\nP\t0\t7\t0\t1.5\n",
            r"M_car.txt:2: point row has 5 fields; expected at least 14",
        ),
        (CAR.format(v=5).replace("\t4\t5\t6", "\tx\t5\t6"), r"M_car.txt:3: x 'x' is not a number"),
        ("hello\n", r"M_car.txt:1: first line 'hello'"),
    ],
)
def test_car_errors(tmp_path, text, match):
    p = tmp_path / "M_car.txt"
    p.write_text(text)
    with pytest.raises(InputFileError, match=match):
        read_car(p)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: s.replace("Version2.0", "Version3.0"), r"hand.mesh:1: unknown mesh version"),
        (
            lambda s: s.replace("NumVertex              = 4", "NumVertex              = 5"),
            r"hand.mesh:\d+: \[VerticesSection\] has 4 rows but NumVertex = 5",
        ),
        (
            lambda s: s.replace("2 = 1 2 3  1 1 1  -5", "2 = 1 2 9  1 1 1  -5"),
            r"hand.mesh:18: triangle 2 has vertex indices \[1.0, 2.0, 9.0\] outside 0..3",
        ),
        (
            lambda s: s.replace("1 = 10 0 0  0 0 1  0", "1 = 10 0  0 0 1  0"),
            r"hand.mesh:11: \[VerticesSection\] row 1 has 6 values; expected 7",
        ),
        (
            lambda s: s.replace("1 = 0.5 2 7", "1 = 0.5 abc 7"),
            r"hand.mesh:24: 'abc' is not a number",
        ),
        (lambda s: s.split("[TrianglesSection]")[0], r"no \[TrianglesSection\] section"),
        (
            lambda s: s.replace("2 = 0 10 0", "5 = 0 10 0"),
            r"hand.mesh:12: \[VerticesSection\] row index 5; expected 2",
        ),
    ],
)
def test_mesh_errors_name_file_and_line(tmp_path, edit, match):
    p = tmp_path / "hand.mesh"
    p.write_bytes(edit(HAND).encode("latin-1"))
    with pytest.raises(InputFileError, match=match):
        read_carto_mesh(p)


def test_utf16_refused(tmp_path):
    p = tmp_path / "hand.mesh"
    p.write_bytes(HAND.encode("utf-16"))
    with pytest.raises(InputFileError, match=r"hand.mesh:1: NUL bytes"):
        read_carto_mesh(p)


# ------------------------------------------------------------------ fuzz
def _mutations(data: bytes, rng: np.random.Generator, k: int):
    lines = data.split(b"\r\n")
    for _ in range(k):
        kind = rng.integers(6)
        if kind == 0:  # truncate anywhere
            yield data[: int(rng.integers(0, len(data)))]
        elif kind == 1:  # drop a random line
            i = int(rng.integers(len(lines)))
            yield b"\r\n".join(lines[:i] + lines[i + 1 :])
        elif kind == 2:  # cut a line short
            i = int(rng.integers(len(lines)))
            cut = lines[i][: int(rng.integers(0, max(1, len(lines[i]))))]
            yield b"\r\n".join(lines[:i] + [cut] + lines[i + 1 :])
        elif kind == 3:  # garbage bytes (not UTF-8, maybe NUL)
            i = int(rng.integers(0, len(data)))
            yield data[:i] + bytes(rng.integers(0, 256, 8).tolist()) + data[i:]
        elif kind == 4:  # change a number (counts, indices)
            i = int(rng.integers(len(lines)))
            yield b"\r\n".join(
                lines[:i] + [re.sub(rb"\d+", b"99999", lines[i], count=1)] + lines[i + 1 :]
            )
        else:  # remove a whole section header
            yield re.sub(rb"\[[A-Za-z]+\]", b"", data, count=int(rng.integers(1, 3)))


@pytest.mark.parametrize("which", ["mesh", "car", "positions"])
def test_fuzz_never_crashes(tmp_path, which):
    """300 mutations per file kind (seed 14): each either reads or raises InputFileError with
    'file:line:' — never another exception."""
    if which == "mesh":
        data, reader, name = HAND.encode("latin-1"), read_carto_mesh, "f.mesh"
    elif which == "car":
        data, reader, name = CAR.format(v=5).encode(), read_car, "f_car.txt"
    else:
        data = b"Sensor_Positions_2.0\r\nSensor#\tTime\tX\tY\tZ\r\n1\t4\t1.5\t2\t3\t\r\n1\t21\t1.6\t2\t3\t\r\n"
        reader, name = read_positions, "f.txt"
    rng = np.random.default_rng(14)
    n_err = 0
    for i, mutated in enumerate(_mutations(data, rng, 300)):
        p = tmp_path / f"{i}_{name}"
        p.write_bytes(mutated)
        try:
            reader(p)
        except InputFileError as exc:
            assert str(exc).startswith(p.name) or str(exc).startswith(str(p)), str(exc)
            n_err += 1
    assert n_err > 100  # most mutations break the file: the errors are exercised, not skipped


@needs_export
def test_fuzz_real_mesh_truncated(tmp_path):
    """The real 2-Map.mesh truncated at 20 places (seed 3): always an error naming the file."""
    data = (EXPORT / "2-Map.mesh").read_bytes()
    rng = np.random.default_rng(3)
    for i, cut in enumerate(np.sort(rng.integers(100, len(data) - 10, 20))):
        p = tmp_path / f"cut{i}.mesh"
        p.write_bytes(data[:cut])
        with pytest.raises(InputFileError, match=rf"^cut{i}.mesh:\d+: "):
            read_carto_mesh(p)


def test_export_folder_errors(tmp_path):
    with pytest.raises(InputFileError, match="not a folder"):
        read_carto_export(tmp_path / "nope")
    with pytest.raises(InputFileError, match="no .mesh files"):
        read_carto_export(tmp_path)
    (tmp_path / "A.mesh").write_bytes(HAND.encode("latin-1"))
    (tmp_path / "Study.xml").write_text(
        '<Study name="s"><Units Distance="mm"/><Maps>'
        '<Map Name="B" FileNames="B.mesh"/></Maps></Study>'
    )
    with pytest.raises(
        InputFileError, match="Study.xml: map B names B.mesh, which is not in the folder"
    ):
        read_carto_export(tmp_path)
    (tmp_path / "Study.xml").write_text('<Study name="s"><Maps><Map Name="A"')
    with pytest.raises(InputFileError, match=r"Study.xml:1: not well-formed XML"):
        read_carto_export(tmp_path)


def test_export_units_cm(tmp_path):
    (tmp_path / "A.mesh").write_bytes(HAND.encode("latin-1"))
    (tmp_path / "Study.xml").write_text(
        '<Study name="s"><Units Distance="cm"/><Maps>'
        '<Map Name="A" FileNames="A.mesh"/></Maps></Study>'
    )
    ex = read_carto_export(tmp_path)
    assert ex.maps["A"].mesh.V[1].tolist() == [100.0, 0.0, 0.0]  # 10 cm → 100 mm


def test_mesh_is_frozen_input_untouched(tmp_path):
    p = tmp_path / "hand.mesh"
    p.write_bytes(HAND.encode("latin-1"))
    before = p.read_bytes()
    m = read_carto_mesh(p).mesh
    assert isinstance(m, Mesh) and p.read_bytes() == before
