"""The MV plane: LASC's mitralplane.csv, text, and the automatic plane."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError
from cardiac_unfold.prepare.cut import LASC_LABELS, label_region
from cardiac_unfold.prepare.mitral import auto_mitral_plane, parse_mv_plane, read_mitral_plane

B002 = "lasc2013_b002/data/mri/testing/b002/"


def test_lasc_mitralplane_csv_is_normal_then_point_then_insideout(shared_data):
    pl = read_mitral_plane(shared_data(B002 + "mitralplane.csv"))
    # the file: -0.6107..,0.4699..,-0.6372.. / 184.12..,195.57..,98.22.. / 1,,
    np.testing.assert_allclose(pl.normal, [-0.610775284738, 0.469927427221, -0.637276835213],
                               atol=1e-9)
    np.testing.assert_allclose(pl.point, [184.121985667, 195.577805344, 98.2205198359])
    assert parse_mv_plane(str(shared_data(B002 + "mitralplane.csv"))).point[0] == pl.point[0]


def test_insideout_flag_and_two_line_files(tmp_path):
    p = tmp_path / "mv.csv"
    p.write_text("0,0,2\n1,2,3\n0,,\n")
    pl = read_mitral_plane(p)  # insideout 0: VTK keeps the normal's side, so it is flipped
    np.testing.assert_allclose(pl.normal, [0, 0, -1])
    p.write_text("0,0,2\n1,2,3\n")
    np.testing.assert_allclose(read_mitral_plane(p).normal, [0, 0, 1])
    p.write_text("0,0,1\n")
    with pytest.raises(InputFileError, match="line 1 the normal"):
        read_mitral_plane(p)
    p.write_text("0,0,1\n1,2,3\nyes\n")
    with pytest.raises(InputFileError, match="insideout flag"):
        read_mitral_plane(p)
    p.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(InputFileError, match="not a MV plane file"):
        read_mitral_plane(p)
    with pytest.raises(InputFileError, match="no such file"):
        read_mitral_plane(tmp_path / "none.csv")


def test_parse_mv_plane_text():
    pl = parse_mv_plane("1,2,3:0,3,4")
    np.testing.assert_allclose(pl.point, [1, 2, 3])
    np.testing.assert_allclose(pl.normal, [0, 0.6, 0.8])
    with pytest.raises(OptionError, match="PX,PY,PZ:NX,NY,NZ"):
        parse_mv_plane("1,2,3:0,3,4:5")
    with pytest.raises(OptionError, match="neither"):
        parse_mv_plane("nofile.csv")
    with pytest.raises(OptionError, match="zero length"):
        parse_mv_plane("1,2,3:0,0,0")


def test_auto_mv_plane_on_the_phantom_with_a_point_near_the_valve():
    ph = phantoms.la(closed=True, edge_mm=2.5)
    removed = np.zeros(ph.mesh.n_faces, dtype=bool)
    for nm in ("LSPV", "LIPV", "RSPV", "RIPV", "LAA"):
        removed |= label_region(ph.mesh, LASC_LABELS[nm])
    pl = auto_mitral_plane(ph.mesh, removed, np.zeros((0, 3)), mv_near=ph.mv.center)
    assert pl.normal @ ph.mv.normal > np.cos(np.radians(8))
    # the phantom valve sits at 0.71 of the body extent along its normal; the default is 0.70
    assert abs(ph.mv.normal @ (pl.point - ph.mv.center)) < 1.5
    # without a hint the axis is opposite the veins (mean of their ostia through the body centre)
    cents = np.asarray([ph.ostia[n].center for n in ("LSPV", "LIPV", "RSPV", "RIPV")])
    pl2 = auto_mitral_plane(ph.mesh, removed, cents)
    assert pl2.normal @ (cents.mean(axis=0) - pl2.point) < 0  # the veins are behind the plane


def test_auto_mv_errors():
    ph = phantoms.la(closed=True, edge_mm=3.0)
    none = np.zeros(ph.mesh.n_faces, dtype=bool)
    with pytest.raises(LandmarkError, match="no mitral valve found: the automatic MV needs"):
        auto_mitral_plane(ph.mesh, none, np.zeros((0, 3)))
    with pytest.raises(OptionError, match="fraction"):
        auto_mitral_plane(ph.mesh, none, np.zeros((1, 3)), fraction=1.5)
    with pytest.raises(OptionError, match="mv_near"):
        auto_mitral_plane(ph.mesh, none, None, mv_near=[1, 2])
