"""`cardiac-unfold lv` on a label volume: LV and RV blood pools contoured, then the bull's-eye."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold.cli import main
from cardiac_unfold.mesh import read_mesh


def _write_volume(path):
    """LPS frame, 1 mm voxels: LV cavity = prolate half-spheroid, apex at z = 0, base plane
    z = 70 mm (label 1); RV = a crescent on the −x (septal) side, outside an 8 mm LV wall,
    from z = 20 to the base (label 3). Truth: septum = −x, apex → base = +z, anterior = a × s = −y."""
    sitk = pytest.importorskip("SimpleITK")
    x, y, z = np.meshgrid(np.arange(-45, 46), np.arange(-45, 46), np.arange(-5, 80), indexing="ij")
    x, y, z = (a.astype(float) for a in (x, y, z))
    a, c = 22.0, 75.0
    lv = (x**2 + y**2) / a**2 + (z - c) ** 2 / c**2 <= 1.0
    lv &= z <= 70.0
    wall = (x**2 + y**2) / (a + 8) ** 2 + (z - c) ** 2 / (c + 8) ** 2 <= 1.0
    rv = (x + 22.0) ** 2 / 26.0**2 + y**2 / 30.0**2 + (z - 75.0) ** 2 / 58.0**2 <= 1.0
    rv &= ~wall & (x < -5.0) & (z <= 70.0) & (z >= 20.0)
    lab = np.zeros(x.shape, dtype=np.uint8)
    lab[lv] = 1
    lab[rv] = 3
    img = sitk.GetImageFromArray(np.transpose(lab, (2, 1, 0)))  # sitk wants (z, y, x)
    img.SetSpacing((1.0, 1.0, 1.0))
    img.SetOrigin((-45.0, -45.0, -5.0))
    sitk.WriteImage(img, str(path))
    return path


def test_label_volume_to_bullseye(tmp_path, capsys):
    vol = _write_volume(tmp_path / "heart.nii.gz")
    out, js = tmp_path / "lv.vtp", tmp_path / "lv.json"
    rc = main(
        [
            "lv",
            str(vol),
            "--lv-label",
            "1",
            "--rv-label",
            "3",
            "-o",
            str(out),
            "--json",
            str(js),
            "--segments",
            "17",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    m = read_mesh(out)
    seg = m.point_data["aha_segment"]
    assert set(np.unique(seg).tolist()) == set(range(1, 18))
    V = m.V
    # anatomy from the construction: septal segments (2, 3, 8, 9, 14) on the RV side (−x), the
    # lateral ones (5, 6, 11, 12, 16) opposite; anterior (1, 7, 13) at −y, inferior (4, 10, 15) at +y
    sept = np.isin(seg, [2, 3, 8, 9, 14])
    lat = np.isin(seg, [5, 6, 11, 12, 16])
    ant = np.isin(seg, [1, 7, 13])
    inf = np.isin(seg, [4, 10, 15])
    assert V[sept, 0].mean() < -8 and V[lat, 0].mean() > 8
    assert V[ant, 1].mean() < -8 and V[inf, 1].mean() > 8
    d = json.loads(js.read_text())
    assert d["mm_per_unit"] == pytest.approx(70.0, abs=4.0)  # apex → base plane, ± a voxel or so


def test_label_volume_errors(tmp_path, capsys):
    vol = _write_volume(tmp_path / "heart.nii.gz")
    assert (
        main(["lv", str(vol), "--lv-label", "1", "--rv-label", "1", "-o", str(tmp_path / "a.vtp")])
        == 2
    )
    assert "must differ" in capsys.readouterr().err
    assert (
        main(["lv", str(vol), "--lv-label", "1", "--rv-label", "9", "-o", str(tmp_path / "a.vtp")])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")
