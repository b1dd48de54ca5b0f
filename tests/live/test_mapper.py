"""Positions → map through the unfold's one UnfoldMap: exact answers and the ≤ 1 ms budget."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.live.mapper import LiveMapper
from cardiac_unfold.mesh import read_mesh


def _face_normals(V, F):
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_centroid_plus_normal_offset_maps_to_the_centroid(la_unfold):
    mesh = read_mesh(la_unfold)
    lm = LiveMapper(mesh)
    # c + d·n projects onto its own triangle's plane at the centroid c; with d = 0.3 mm, far
    # below the wall's curvature radius (≳ 10 mm), no other triangle is closer, so the answer is
    # exact: the map is linear on the triangle, uv is the mean of its corners' uv
    f = np.random.default_rng(18).choice(mesh.F.shape[0], 300, replace=False)
    c = mesh.V[mesh.F[f]].mean(axis=1)
    P = c + 0.3 * _face_normals(mesh.V, mesh.F)[f]
    r = lm.map(P)
    uv = np.asarray(mesh.point_data["uv"])[mesh.F[f]].mean(axis=1)
    np.testing.assert_allclose(np.c_[r["u"], r["v"]], uv, atol=1e-9)
    np.testing.assert_allclose(r["distance_mm"], 0.3, atol=1e-9)
    np.testing.assert_array_equal(r["face"], f)
    assert r["in_contact"].all()
    far = lm.map(c + 50.0 * _face_normals(mesh.V, mesh.F)[f])
    assert not far["in_contact"].all()


def test_pick_round_trip(la_unfold):
    mesh = read_mesh(la_unfold)
    lm = LiveMapper(mesh)
    F = mesh.F[123]
    uv = np.asarray(mesh.point_data["uv"])[F].mean(axis=0)
    p = lm.pick(*uv)
    assert p["face"] == 123
    np.testing.assert_allclose([p["x"], p["y"], p["z"]], mesh.V[F].mean(axis=0), atol=1e-9)
    r = lm.map([[p["x"], p["y"], p["z"]]])
    np.testing.assert_allclose([r["u"][0], r["v"][0]], uv, atol=1e-9)
    assert lm.pick(-1000.0, -1000.0)["x"] is None


def test_view_names_the_holes(la_unfold):
    v = LiveMapper(read_mesh(la_unfold)).view
    assert v.kind == "la"
    assert {lab["text"] for lab in v.labels} == {"LSPV", "LIPV", "RSPV", "RIPV", "LAA"}
    assert v.face_rgb.shape == (v.faces.shape[0], 3)


def test_bullseye_segments(lv_unfold):
    mesh = read_mesh(lv_unfold)
    lm = LiveMapper(mesh)
    assert lm.kind == "lv"
    seg = np.asarray(mesh.point_data["aha_segment"])
    be = np.asarray(mesh.point_data["bullseye"])
    # vertices inside a segment (all neighbours share it): the position there gets that segment
    i = np.random.default_rng(5).choice(mesh.n_vertices, 100, replace=False)
    same = (seg[mesh.F] == seg[mesh.F][:, :1]).all(axis=1)
    inner = np.setdiff1d(np.arange(mesh.n_vertices), np.unique(mesh.F[~same]))
    i = np.intersect1d(i, inner)
    r = lm.map(mesh.V[i])
    np.testing.assert_array_equal(r["segment"], seg[i])
    np.testing.assert_allclose(np.c_[r["u"], r["v"]], be[i], atol=1e-9)
    assert {lab["text"] for lab in lm.view.labels} == {str(k) for k in range(1, 18)}


def test_one_position_maps_as_the_batch(la_unfold):
    # the per-position latency (<= 1 ms p99) is a benchmark: benchmarks/bench_live.py
    mesh = read_mesh(la_unfold)
    lm = LiveMapper(mesh)
    rng = np.random.default_rng(1)
    P = mesh.V[rng.integers(0, mesh.n_vertices, 200)] + rng.normal(0, 3.0, (200, 3))
    uv, face, dist = lm.umap.to_uv(P)
    for k in range(0, len(P), 20):
        r = lm.map(P[k])
        np.testing.assert_allclose(np.c_[r["u"], r["v"]][0], uv[k], atol=1e-9)
        assert int(np.ravel(r["face"])[0]) == face[k]
        assert float(np.ravel(r["distance_mm"])[0]) == pytest.approx(dist[k], abs=1e-9)


def test_errors(la_unfold):
    mesh = read_mesh(la_unfold)
    with pytest.raises(MeshError, match="no such point array"):
        LiveMapper(mesh, scalar="nope")
    with pytest.raises(OptionError, match="contact-mm"):
        LiveMapper(mesh, contact_mm=-1)
    with pytest.raises(MeshError, match="no point array"):
        LiveMapper(mesh, map_array="nothing")
