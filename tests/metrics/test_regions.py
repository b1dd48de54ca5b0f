"""Openings, the atrial frame and regions, area preimages and lesion rings."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tests.conftest import data_path

from cardiac_unfold import phantoms
from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError
from cardiac_unfold.mesh import Mesh, read_mesh
from cardiac_unfold.metrics import regions as reg
from cardiac_unfold.unfold.la import unfold_la


@pytest.fixture(scope="module")
def la():
    ph = phantoms.la()
    res = unfold_la(ph.mesh)
    named = {k: o.center for k, o in ph.ostia.items()}
    return ph, res, named


def test_name_veins_by_position_is_rigid_invariant(la):
    ph, _, _ = la
    names = list(reg.PV_NAMES)
    C = np.array([ph.ostia[n].center for n in names])
    assert reg.name_pv_holes_by_position(C, left_dir=(1, 0, 0), superior_dir=(0, 0, 1)) == names
    rng = np.random.default_rng(7)  # seed 7: a random rotation and translation
    Rm = Rotation.random(random_state=rng).as_matrix()
    C2 = C @ Rm.T + rng.normal(size=3) * 30
    got = reg.name_pv_holes_by_position(
        C2[::-1], left_dir=Rm @ [1, 0, 0], superior_dir=Rm @ [0, 0, 1]
    )
    assert got == names[::-1]


def test_openings_from_a_sidecar_and_the_frame(la):
    ph, res, named = la
    op = reg.find_openings(res.mesh, res.uv, named=named)
    assert op.naming == "sidecar"
    assert sorted(op.named()) == sorted(reg.OPENING_NAMES)
    for n, h in op.named().items():  # each hole is the one cut at that ostium
        assert np.linalg.norm(np.asarray(h.centroid_mm) - ph.ostia[n].center) < 6.0
    fr = reg.atrial_frame(res.V, res.F, op)
    # the phantom is built in LPS: left +x, posterior +y, superior +z
    assert fr.handedness == "right"
    assert fr.left @ [1, 0, 0] > np.cos(np.radians(10))
    assert fr.posterior @ [0, 1, 0] > np.cos(np.radians(20))
    assert fr.superior @ [0, 0, 1] > np.cos(np.radians(20))
    lab = reg.region_labels(res.V, fr)
    V = res.V
    assert reg.REGIONS[lab[np.argmax(V[:, 2])]] == "roof"
    assert reg.REGIONS[lab[np.argmax(V[:, 0])]] == "left"
    assert reg.REGIONS[lab[np.argmin(V[:, 0])]] == "right"
    assert reg.REGIONS[lab[np.argmax(V[:, 1])]] == "posterior"
    assert set(np.unique(lab)) == set(range(len(reg.REGIONS)))


def test_sidecar_errors(la, tmp_path):
    _, res, named = la
    bad = dict(named)
    bad["LSPV"] = np.asarray(bad["LSPV"]) + 100.0
    with pytest.raises(LandmarkError, match="LSPV .* from the nearest free hole"):
        reg.find_openings(res.mesh, res.uv, named=bad)
    bare = Mesh(res.V, res.F)  # no sidecar, no 'ostium' or 'autolabels' arrays
    op = reg.find_openings(bare, res.uv)
    # named from the holes' geometry (prepare/naming.py), as the sidecar names them
    assert op.naming == "geometry"
    for h in op.holes:
        if h.name is not None:
            true = min(named, key=lambda k: np.linalg.norm(np.asarray(named[k]) - h.centroid_mm))
            assert h.name == true
    # nothing named at all: the frame and the rings say what is missing
    op = dataclasses.replace(op, naming="none",
                             holes=tuple(dataclasses.replace(h, name=None) for h in op.holes))
    with pytest.raises(LandmarkError, match="LSPV, LIPV, RSPV, RIPV not named"):
        reg.atrial_frame(res.V, res.F, op)
    with pytest.raises(LandmarkError, match="no pulmonary vein is named"):
        reg.lesion_rings(res.V, res.F, res.uv, op)
    p = tmp_path / "o.json"
    for text, match in (
        ("{", "not valid JSON"),
        ('{"LSPV": [1, 2]}', r"expected \[x, y, z\]"),
        ('{"MV": [1, 2, 3]}', "no ostium named"),
    ):
        p.write_text(text)
        with pytest.raises(InputFileError, match=match):
            reg.read_ostia_json(p)
    with pytest.raises(InputFileError, match="does not exist"):
        reg.read_ostia_json(tmp_path / "missing.json")


def test_openings_from_the_ostium_array(la):
    # 'cardiac-unfold prepare' and the open phantom mark loop vertices with 'ostium' codes (the
    # phantom always does: phantoms.la's docstring); the unfold carries the array through
    ph, res, _ = la
    assert "ostium" in res.mesh.point_data
    op = reg.find_openings(res.mesh, res.uv)
    assert op.naming == "ostium"
    assert sorted(op.named()) == sorted(reg.OPENING_NAMES)
    # each named hole is the one cut at that ostium of the construction: its rim's centroid
    # lies within one edge (1.5 mm) of the ostium centre (measured 0.53–0.83 mm)
    for n, h in op.named().items():
        assert np.linalg.norm(np.asarray(h.centroid_mm) - ph.ostia[n].center) < 1.5, n


def test_sidecar_formats(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(json.dumps({"LSPV": [1, 2, 3], "MV": [0, 0, 0]}))
    b = tmp_path / "b.json"
    b.write_text(json.dumps([{"name": "ripv", "centroid": [4, 5, 6]}]))
    c = tmp_path / "c.json"  # the sidecar of 'cardiac-unfold prepare --json'
    c.write_text(json.dumps({"loops": {"LAA": {"centroid_mm": [7, 8, 9]}, "MV": {}}}))
    assert reg.read_ostia_json(a)["LSPV"].tolist() == [1, 2, 3]
    assert reg.read_ostia_json(b)["RIPV"].tolist() == [4, 5, 6]
    assert list(reg.read_ostia_json(c)) == ["LAA"]


def test_preimage_areas_are_exact_on_linear_maps():
    m = phantoms.square(side_mm=40.0, n_vertices=800, seed=2)
    Q = np.array([[[5.0, 5.0], [30.0, 8.0], [12.0, 33.0]]])
    (a, b), (c, d) = Q[0, 1] - Q[0, 0], Q[0, 2] - Q[0, 0]
    area = 0.5 * abs(a * d - b * c)
    a3, a2 = reg.preimage_areas(m.V, m.F, m.V[:, :2], Q)
    assert a3[0] == pytest.approx(area, rel=1e-9) and a2[0] == pytest.approx(area, rel=1e-9)
    uv = np.c_[2.0 * m.V[:, 0], m.V[:, 1]]  # the map doubles every area
    a3, a2 = reg.preimage_areas(m.V, m.F, uv, Q * [2.0, 1.0])
    assert a2[0] == pytest.approx(2 * area, rel=1e-9) and a3[0] == pytest.approx(area, rel=1e-9)
    # half outside the map: only the covered part counts, in 2D and 3D alike
    Qo = np.array([[[20.0, 10.0], [60.0, 10.0], [20.0, 30.0]]])
    a3, a2 = reg.preimage_areas(m.V, m.F, m.V[:, :2], Qo)
    assert a3[0] == pytest.approx(a2[0], rel=1e-9)
    assert a2[0] == pytest.approx(400.0 - 0.5 * 20 * 10, rel=1e-9)  # the part with u <= 40


def test_lesion_ring_on_a_flat_annulus_is_faithful():
    d = phantoms.disc(radius_mm=30.0, n_vertices=4000, seed=1)
    keep = np.linalg.norm((d.V[d.F].mean(axis=1))[:, :2], axis=1) > 6.0
    m = d.submesh(keep)
    op = reg.find_openings(m, m.V[:, :2], named={"LSPV": [0.0, 0.0, 0.0]})
    rings = reg.lesion_rings(m.V, m.F, m.V[:, :2], op, ring_mm=5.0, n_points=24)
    (r,) = rings
    assert r.name == "LSPV" and r.side == "left" and r.ratio.size == 24
    # identity map: the map distance to the hole is the 3D one. The points lie at vertices next
    # to the 5 mm iso-line and their 3D distance is exact (edge flips), so the ratio is 1 up to
    # the difference between the rim's vertices and its polyline (≪ 1 %)
    np.testing.assert_allclose(r.ratio, 1.0, atol=0.01)
    assert np.all(np.abs(r.d3_mm - 5.0) < 1.5)
    np.testing.assert_allclose(r.d3_chord_mm, r.d2_mm, rtol=1e-9)  # flat: chord = map
    assert r.local_scale == pytest.approx(1.0, abs=1e-9)
    # the heat method alone puts its 5 mm iso-line ~6 % too close to this small hole on 4k
    # vertices (it overestimates short distances from a convex source): measured, not hidden
    (h,) = reg.lesion_rings(m.V, m.F, m.V[:, :2], op, ring_mm=5.0, n_points=24, method="heat")
    assert 0.88 < h.ratio.mean() < 0.99
    with pytest.raises(OptionError, match="positive"):
        reg.lesion_rings(m.V, m.F, m.V[:, :2], op, ring_mm=0.0)
    with pytest.raises(OptionError, match="unknown ring method"):
        reg.lesion_rings(m.V, m.F, m.V[:, :2], op, method="dijkstra")


def test_lesion_rings_fall_back_to_heat_without_potpourri3d(monkeypatch):
    import sys

    d = phantoms.disc(radius_mm=20.0, n_vertices=1500, seed=1)
    m = d.submesh(np.linalg.norm((d.V[d.F].mean(axis=1))[:, :2], axis=1) > 5.0)
    op = reg.find_openings(m, m.V[:, :2], named={"LSPV": [0.0, 0.0, 0.0]})
    monkeypatch.setitem(sys.modules, "potpourri3d", None)
    (r,) = reg.lesion_rings(m.V, m.F, m.V[:, :2], op, n_points=8)  # method "auto"
    # Truth on a flat mesh: a point's geodesic distance to the hole is its distance to the rim
    # polyline in the plane (computed here, point to segment). The map is the identity, so the
    # map distance d2 is that truth. The heat method's 5 mm iso-line (its d3) lies closer to
    # this small hole than 5 mm: it overestimates short distances (measured mean 4.73 mm, 5 %).
    rim = m.V[op.named()["LSPV"].vertices, :2]
    a, b = rim, np.roll(rim, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkj,kj->pk", r.xyz[:, None, :2] - a, ab) / (ab**2).sum(axis=1), 0, 1)
    truth = np.linalg.norm(r.xyz[:, None, :2] - (a + t[..., None] * ab), axis=2).min(axis=1)
    np.testing.assert_allclose(r.d2_mm, truth, rtol=1e-9)
    np.testing.assert_allclose(r.ratio, truth / r.d3_mm, rtol=1e-12)
    assert 4.0 < truth.mean() < 5.0 and np.all(truth < 5.5)
    assert np.all(r.d3_mm == r.ring_mm)  # the heat value: no exact geodesics without potpourri3d


def test_regions_and_rings_on_the_phantom(la):
    _, res, named = la
    op = reg.find_openings(res.mesh, res.uv, named=named)
    lab = reg.region_labels(res.V, reg.atrial_frame(res.V, res.F, op))
    st = reg.region_statistics(res.V, res.F, res.uv, lab, per_region=6)
    assert [s.name for s in st] == list(reg.REGIONS)
    for s in st:
        assert s.distances.pairs.shape == (15, 2)
        assert s.areas.triangles.shape[0] > 0
        assert np.isfinite(s.distances.fit.r)
    rings = reg.lesion_rings(res.V, res.F, res.uv, op, ring_mm=5.0, n_points=16)
    assert [r.name for r in rings] == list(reg.PV_NAMES)
    sm = reg.lesion_summary(rings)
    assert sm["left"]["n"] == 32 and sm["right"]["n"] == 32
    # a straight line is never longer than the geodesic; points sit about 5 mm from the ostium
    for r in rings:
        assert np.all(r.d3_chord_mm <= r.d3_mm + 1e-9)
        assert 4.0 < np.median(r.d3_mm) < 6.5


def test_position_naming_reproduces_lasc_labels_on_b002():
    # The documented LASC'13 frame (left = −z, superior = +x+y, docs/validation.md) names the
    # veins of b002 exactly as its autolabels do; it is used to name b003's unlabelled holes.
    m = read_mesh(data_path("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp"))
    loops_mesh = Mesh(m.V, m.F, point_data={"autolabels": m.point_data["autolabels"]})
    by_label = reg.find_openings(loops_mesh)
    by_pos = reg.find_openings(Mesh(m.V, m.F), left_dir=(0, 0, -1), superior_dir=(1, 1, 0))
    assert by_label.naming == "autolabels" and by_pos.naming == "position"
    lab = {n: np.asarray(h.centroid_mm) for n, h in by_label.named().items() if n in reg.PV_NAMES}
    pos = {n: np.asarray(h.centroid_mm) for n, h in by_pos.named().items()}
    assert sorted(lab) == sorted(pos) == sorted(reg.PV_NAMES)
    for n in reg.PV_NAMES:
        np.testing.assert_allclose(lab[n], pos[n])
