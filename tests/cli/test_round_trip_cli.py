"""3D → 2D → 3D through what `la` and `lv` really write: the VTP and its sidecar, read back.

The files are the interface (INTERFACE.md): a consumer reads ``uv`` / ``bullseye`` from OUT and
locates points with :class:`~cardiac_unfold.mapping.locate.UnfoldMap`. These tests run the
command, read what it wrote, and check that the map in the file is the library's map and that a
point on the surface survives the trip to the map and back.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import cardiac_unfold.cli as cli
from cardiac_unfold import phantoms
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import read_mesh, write_mesh
from cardiac_unfold.unfold.la import unfold_la
from cardiac_unfold.unfold.lv import bullseye


@pytest.fixture(autouse=True)
def _only_la_and_lv(monkeypatch):
    # the real main(), without importing the other command modules being edited in parallel
    monkeypatch.setattr(cli, "COMMANDS", ("la", "lv"))


def _surface_points(V, F, n, seed):
    """n points strictly inside random triangles (seeded): barycentric weights ≥ 0.05 each, so
    none sits on an edge where two triangles (and, on the map, two images) meet."""
    rng = np.random.default_rng(seed)
    f = rng.integers(0, F.shape[0], n)
    b = rng.dirichlet(np.ones(3), n) * 0.85 + 0.05
    return f, np.einsum("kj,kjd->kd", b, V[F[f]]), b


def _round_trip(out_mesh, uv_array, n=500, seed=3):
    m = UnfoldMap.from_mesh(out_mesh, uv_array)
    f, xyz, b = _surface_points(out_mesh.V, out_mesh.F, n, seed)
    there = m.to_uv(xyz)
    # each point lands in its own triangle, at its own barycentric position on the map
    expect_uv = np.einsum("kj,kjd->kd", b, out_mesh.point_data[uv_array][out_mesh.F[f]])
    back = m.to_xyz(there.uv)
    return xyz, there, back, expect_uv, f


@pytest.mark.parametrize("boundary", ["square", "disc"])
def test_la_output_round_trips_and_holds_the_librarys_map(tmp_path, boundary):
    m = phantoms.la(closed=False, edge_mm=2.0, seed=0).mesh
    src = write_mesh(m, tmp_path / "la.vtp")
    out, js = tmp_path / "u.vtp", tmp_path / "u.json"
    assert cli.main(["la", str(src), "-o", str(out), "--json", str(js),
                     "--boundary", boundary]) == 0
    u = read_mesh(out)
    side = json.loads(js.read_text())
    lib = unfold_la(m, boundary=boundary)  # the library with the command's defaults
    # the file holds exactly the library's map (float64 written as is), on the same vertices
    np.testing.assert_array_equal(u.point_data["uv"], lib.uv)
    np.testing.assert_array_equal(u.V, m.V[u.point_data["source_id"]])
    np.testing.assert_array_equal(u.F, lib.F)
    assert side["n_flipped"] == lib.n_flipped == 0
    assert side["scale_mm"] == pytest.approx(lib.scale, rel=1e-12)
    xyz, there, back, expect_uv, f = _round_trip(u, "uv")
    # The points lie on the surface: distance 0 up to round-off of coordinates of ~50 mm
    # (1e-16 · 50 · a few operations ≪ 1e-9 mm), in their own triangle, at the barycentric
    # image (a linear map per triangle: exact up to the same round-off, here in map mm).
    assert there.distance_mm.max() < 1e-9
    np.testing.assert_array_equal(there.face, f)
    np.testing.assert_allclose(there.uv, expect_uv, atol=1e-9)
    # back in 3D: the published round-trip accuracy, < 1e-6 mm (measured 1.6e-14 mm)
    assert np.isfinite(back.xyz).all()
    assert np.linalg.norm(back.xyz - xyz, axis=1).max() < 1e-6


def test_lv_output_round_trips_and_holds_the_librarys_map(tmp_path):
    ph = phantoms.lv_rv(n_vertices=2000, seed=5)
    write_mesh(ph.lv, tmp_path / "lv.vtp")
    write_mesh(ph.rv, tmp_path / "rv.vtp")
    out, js = tmp_path / "be.vtp", tmp_path / "be.json"
    assert cli.main(["lv", str(tmp_path / "lv.vtp"), "--rv", str(tmp_path / "rv.vtp"), "-o",
                     str(out), "--json", str(js), "--segments", "17"]) == 0
    u = read_mesh(out)
    side = json.loads(js.read_text())
    lib = bullseye(ph.lv, ph.rv, segments=17)
    np.testing.assert_array_equal(u.point_data["bullseye"], lib.uv)
    np.testing.assert_array_equal(u.point_data["aha_segment"], lib.aha_segment)
    np.testing.assert_array_equal(u.V, ph.lv.V[u.point_data["source_id"]])
    assert side["n_flipped"] == lib.n_flipped == 0
    assert side["mm_per_unit"] == pytest.approx(lib.mm_per_unit, rel=1e-12)
    xyz, there, back, expect_uv, f = _round_trip(u, "bullseye")
    assert there.distance_mm.max() < 1e-9
    np.testing.assert_array_equal(there.face, f)
    np.testing.assert_allclose(there.uv, expect_uv, atol=1e-12)  # unit-disc units
    assert np.isfinite(back.xyz).all()
    assert np.linalg.norm(back.xyz - xyz, axis=1).max() < 1e-6
