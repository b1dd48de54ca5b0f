"""EnSite DIF 5.0 reader, on small files written here to the published structure."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import InputFileError
from cardiac_unfold.io.ensite import map_data_array_name, read_ensite_dif

# a tetrahedron: 4 vertices, 4 triangles (1-based), normals, bipolar data, status, origin
DIF = """<?xml version="1.0" encoding="UTF-8"?>
<DIF>
  <DIFHeader>
    <Version>SJM_DIF_5.0</Version>
  </DIFHeader>
  <DIFBody>
    <Volumes number="1">
      <Volume name="LA">
        <Vertices number="4">
          0.0 0.0 0.0
          10.0 0.0 0.0
          0.0 10.0 0.0
          0.0 0.0 10.0
        </Vertices>
        <Polygons number="4">
          1 3 2
          1 2 4
          1 4 3
          2 3 4
        </Polygons>
        <Normals number="4">
          -0.577 -0.577 -0.577
          1 0 0
          0 1 0
          0 0 1
        </Normals>
        <!-- Data values at each vertex of DxL map P-P Voltage -->
        <Map_data number="4">
          0.1 0.7 1.6 4.2
        </Map_data>
        <!-- Map_status for each vertex: 0=good, 1=scar, 2=no data -->
        <Map_status number="4">
          0 1 0 2
        </Map_status>
        <Surface_of_origin number="4">
          1 1 1 2
        </Surface_of_origin>
      </Volume>
    </Volumes>
    <Labels>
      <Label Name="LSPV">1.5 2.5 3.5</Label>
    </Labels>
  </DIFBody>
</DIF>
"""


def write(tmp_path, text, name="DxLandmarkGeo.xml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_every_section(tmp_path):
    (vol,) = read_ensite_dif(write(tmp_path, DIF))
    m = vol.mesh
    assert vol.name == "LA" and vol.version == "SJM_DIF_5.0"
    np.testing.assert_array_equal(m.V, [[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]])
    np.testing.assert_array_equal(m.F, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # 1-based → 0
    np.testing.assert_array_equal(m.point_data["bipolar_mV"], [0.1, 0.7, 1.6, 4.2])
    np.testing.assert_array_equal(m.point_data["map_status"], [0, 1, 0, 2])
    np.testing.assert_array_equal(m.point_data["normal"][1], [1, 0, 0])
    np.testing.assert_array_equal(m.cell_data["surface_of_origin"], [1, 1, 1, 2])
    assert vol.map_names == ("P-P Voltage",)
    assert dict(vol.status_codes) == {0: "good", 1: "scar", 2: "no data"}
    np.testing.assert_array_equal(vol.labels["LSPV"], [1.5, 2.5, 3.5])
    # the tetrahedron's outward orientation survives the index shift: volume = 1000/6 mm³
    V, F = m.V, m.F
    vol6 = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum()
    assert vol6 == pytest.approx(1000.0)


@pytest.mark.parametrize(
    ("raw", "name"),
    [
        ("P-P Voltage", "bipolar_mV"),
        ("Bipolar Voltage", "bipolar_mV"),
        ("LAT Isochronal", "lat_ms"),
        ("Unipolar Voltage", "unipolar_mV"),
        ("CFE Mean", "map_data"),
        ("", "map_data"),
    ],
)
def test_map_names(raw, name):
    assert map_data_array_name(raw) == name


def test_two_volumes_lat(tmp_path):
    vol = DIF[DIF.index("      <Volume name") : DIF.index("    </Volumes>")]
    two = DIF.replace(
        vol, vol + vol.replace('name="LA"', 'name="RA"').replace("P-P Voltage", "LAT Isochronal")
    )
    two = two.replace('<Volumes number="1">', '<Volumes number="2">')
    a, b = read_ensite_dif(write(tmp_path, two))
    assert (a.name, b.name) == ("LA", "RA") and "lat_ms" in b.mesh.point_data


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda s: s.replace("SJM_DIF_5.0", "SJM_DIF_4.0"),
            r"DxLandmarkGeo.xml:4: unknown DIF version 'SJM_DIF_4.0'",
        ),
        (
            lambda s: s.replace('<Vertices number="4">', '<Vertices number="5">'),
            r"DxLandmarkGeo.xml:9: <Vertices number=\"5\"> holds 4 rows",
        ),
        (
            lambda s: s.replace("2 3 4\n", "2 3 9\n"),
            r":15: <Polygons> index 9 outside 1..4 \(indices are 1-based\)",
        ),
        (lambda s: s.replace("1 3 2\n", "0 3 2\n"), r"<Polygons> index 0 outside 1..4"),
        (
            lambda s: s.replace("0.1 0.7 1.6 4.2", "0.1 0.7 x 4.2"),
            r":28: <Map_data> holds 'x', not a number",
        ),
        (
            lambda s: s.replace("10.0 0.0 0.0\n", "10.0 0.0\n"),
            r"<Vertices> holds 11 numbers, not rows of 3",
        ),
        (lambda s: s.replace("0 1 0 2", "0 1 0"), r"<Map_status number=\"4\"> holds 3 rows"),
        (lambda s: s[: len(s) // 2], r"DxLandmarkGeo.xml:\d+: not well-formed XML"),
        (
            lambda s: s.replace("<DIF>", "<Foo>").replace("</DIF>", "</Foo>"),
            r"root element <Foo>; expected <DIF>",
        ),
    ],
)
def test_errors_name_file_and_line(tmp_path, edit, match):
    with pytest.raises(InputFileError, match=match):
        read_ensite_dif(write(tmp_path, edit(DIF)))


def test_fuzz_never_crashes(tmp_path):
    """200 truncations / byte flips (seed 5): each reads or raises InputFileError."""
    data = DIF.encode()
    rng = np.random.default_rng(5)
    n_err = 0
    for i in range(200):
        if i % 2:
            b = data[: int(rng.integers(0, len(data)))]
        else:
            k = int(rng.integers(0, len(data)))
            b = data[:k] + bytes(rng.integers(0, 256, 3).tolist()) + data[k + 3 :]
        p = tmp_path / f"f{i}.xml"
        p.write_bytes(b)
        try:
            read_ensite_dif(p)
        except InputFileError:
            n_err += 1
    assert n_err > 100


def test_cli(tmp_path, capsys, monkeypatch):
    import json

    import cardiac_unfold.cli as cli
    from cardiac_unfold.mesh import read_mesh

    monkeypatch.setattr(cli, "COMMANDS", ("import_ensite",))
    p = write(tmp_path, DIF)
    assert (
        cli.main(
            [
                "import-ensite",
                str(p),
                "-o",
                str(tmp_path / "la.vtp"),
                "--json",
                str(tmp_path / "la.json"),
            ]
        )
        == 0
    )
    m = read_mesh(tmp_path / "la.vtp")
    assert m.n_vertices == 4 and m.point_data["bipolar_mV"].tolist() == [0.1, 0.7, 1.6, 4.2]
    assert json.loads((tmp_path / "la.json").read_text())["labels_mm"]["LSPV"] == [1.5, 2.5, 3.5]
    capsys.readouterr()
    bad = write(tmp_path, DIF.replace("SJM_DIF_5.0", "SJM_DIF_9"), "bad.xml")
    assert cli.main(["import-ensite", str(bad), "-o", str(tmp_path / "b.vtp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: bad.xml:4: unknown DIF version")
    assert not (tmp_path / "b.vtp").exists()
