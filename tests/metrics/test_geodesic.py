"""Geodesic distances against closed forms; 3D-vs-2D comparisons; landmarks."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import (
    InputFileError,
    LandmarkError,
    MissingDependencyError,
    OptionError,
)
from cardiac_unfold.metrics.geodesic import (
    ExactGeodesics,
    HeatGeodesics,
    compare_distances,
    exact_pairwise,
    farthest_point_sampling,
    fit_line,
    have_exact,
    read_landmarks_csv,
)

R = 20.0


@pytest.fixture(scope="module")
def hemi():
    return phantoms.hemisphere(radius_mm=R, n_vertices=10_000, seed=0)


def _great_circle(V, a, b):
    return R * np.arccos(np.clip(V[a] @ V[b].T / R**2, -1.0, 1.0))


def test_heat_method_matches_great_circles(hemi):
    V, F = hemi.V, hemi.F
    src = np.random.default_rng(1).choice(V.shape[0], 12, replace=False)  # seed 1
    D = HeatGeodesics(V, F).distances(list(src))
    T = _great_circle(V, np.arange(V.shape[0]), src)
    far = T > 5.0  # within a few edges of the source the heat method is known to be rough
    e = (D - T)[far] / T[far]
    # measured at 10k vertices: mean −0.5 %, median |e| 0.36 %, 95 % within 1.7 %. The heat
    # method smooths (t = h²) and slightly underestimates; it is not exact
    assert abs(e.mean()) < 0.01
    assert np.median(np.abs(e)) < 0.01
    assert np.percentile(np.abs(e), 95) < 0.025
    assert np.all(D[src, np.arange(src.size)] == 0.0)


def test_exact_geodesics_match_great_circles(hemi):
    V, F = hemi.V, hemi.F
    v = np.random.default_rng(2).choice(V.shape[0], 8, replace=False)  # seed 2
    D = exact_pairwise(V, F, v)
    T = _great_circle(V, v, v)
    off = ~np.eye(v.size, dtype=bool)
    # edge-flip geodesics are exact on the polyhedron; the polyhedron's chords make them at most
    # ~0.1 % shorter than the sphere's great circles at this resolution (measured 0.01 %)
    np.testing.assert_allclose(D[off], T[off], rtol=0.01)
    assert np.max(np.abs(D[off] - T[off]) / T[off]) < 0.002


def test_heat_distance_from_a_boundary_loop(hemi):
    V, F = hemi.V, hemi.F
    rim = np.flatnonzero(np.abs(V[:, 2]) < 1e-12)
    d = HeatGeodesics(V, F).distances([rim])[:, 0]
    truth = R * np.arcsin(np.clip(V[:, 2] / R, -1.0, 1.0))  # distance to the equator
    band = (truth > 3.0) & (truth < 8.0)  # where lesion rings live
    e = (d - truth)[band] / truth[band]
    assert abs(e.mean()) < 0.01  # measured −0.6 %


def test_planar_map_compares_exactly():
    m = phantoms.square(side_mm=30.0, n_vertices=500, seed=1)
    v = farthest_point_sampling(m.V, 7)
    c = compare_distances(m.V, m.F, m.V[:, :2], v, method="exact")
    # on a flat convex mesh the geodesic is the straight line: 2D = 3D
    np.testing.assert_allclose(c.d2_mm, c.d3_mm, rtol=1e-9)
    assert c.fit.r == pytest.approx(1.0, abs=1e-9)
    assert c.fit.slope == pytest.approx(1.0, abs=1e-9)
    assert c.ratio["mean"] == pytest.approx(1.0, abs=1e-9)
    h = compare_distances(m.V, m.F, 2.0 * m.V[:, :2], v)
    assert h.ratio["mean"] == pytest.approx(2.0, rel=0.05)  # heat method on 500 vertices
    assert h.fit.r > 0.99


def test_fit_line_and_fps():
    x = np.arange(10.0)
    f = fit_line(x, 2 * x + 1)
    assert (f.slope, f.intercept, f.r, f.n) == pytest.approx((2.0, 1.0, 1.0, 10))
    assert np.isnan(fit_line([1, 2], [3, 4]).r)
    P = np.random.default_rng(3).normal(size=(200, 3))  # seed 3
    idx = farthest_point_sampling(P, 10)
    assert idx.size == 10 and np.unique(idx).size == 10
    np.testing.assert_array_equal(idx, farthest_point_sampling(P, 10))  # deterministic


def test_landmark_files(tmp_path, hemi):
    p = tmp_path / "lm.csv"
    p.write_text("x,y,z,group\n0,0,20,a\n20,0,0,a\n0,20,0,b\n0,-20,0.1,b\n")
    lm = read_landmarks_csv(p)
    v, d = lm.resolve(hemi.V)
    assert v.size == 4 and d.max() < 1.0
    assert lm.groups.tolist() == ["a", "a", "b", "b"]
    q = tmp_path / "ids.csv"
    q.write_text("vertex\n0\n5\n")
    assert read_landmarks_csv(q).resolve(hemi.V)[0].tolist() == [0, 5]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("a,b\n1,2\n", "neither x,y,z nor vertex"),
        ("x,y,z\n1,2,zz\n", "line 2"),
        ("x,y,z\n", "no landmark rows"),
        ("vertex\n1.5\n", "integers"),
    ],
)
def test_bad_landmark_files(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputFileError, match=match):
        read_landmarks_csv(p)


def test_landmark_errors(tmp_path, hemi):
    with pytest.raises(InputFileError, match="does not exist"):
        read_landmarks_csv(tmp_path / "missing.csv")
    p = tmp_path / "far.csv"
    p.write_text("x,y,z\n0,0,100\n")
    with pytest.raises(LandmarkError, match="not on this surface"):
        read_landmarks_csv(p).resolve(hemi.V)
    q = tmp_path / "oor.csv"
    q.write_text("vertex\n999999\n")
    with pytest.raises(LandmarkError, match="out of range"):
        read_landmarks_csv(q).resolve(hemi.V)
    with pytest.raises(LandmarkError, match="at least 2"):
        compare_distances(hemi.V, hemi.F, hemi.V[:, :2], [3, 3])
    with pytest.raises(OptionError, match="unknown geodesic method"):
        compare_distances(hemi.V, hemi.F, hemi.V[:, :2], [1, 2], method="dijkstra")
    with pytest.raises(LandmarkError, match="out of range"):
        HeatGeodesics(hemi.V, hemi.F).distances([10**7])


def test_self_check_resolves_columns_shorter_than_the_straight_line(hemi, monkeypatch):
    # a heat field gone wrong (e.g. sign oscillations from non-Delaunay edges far from a boundary
    # source) gives distances shorter than the straight line: those columns are solved again
    hg = HeatGeodesics(hemi.V, hemi.F)
    real = HeatGeodesics._solve
    calls = []

    def first_call_broken(self, src, t, chunk):
        calls.append(t)
        out = real(self, src, t, chunk)
        return out * 0.3 if len(calls) == 1 else out

    monkeypatch.setattr(HeatGeodesics, "_solve", first_call_broken)
    D = hg.distances([0, 1])
    assert hg.retried == [(4.0, 2)]
    assert calls[1] == pytest.approx(4.0 * hg.t)
    straight = np.linalg.norm(hemi.V - hemi.V[0], axis=1)
    assert np.all(D[:, 0] >= 0.95 * straight - hg.h)


def test_exact_geodesics_need_the_geodesic_extra(hemi, monkeypatch):
    monkeypatch.setitem(sys.modules, "potpourri3d", None)  # as if not installed
    assert not have_exact()
    with pytest.raises(MissingDependencyError, match=r"cardiac-unfold\[geodesic\]"):
        ExactGeodesics(hemi.V, hemi.F)
