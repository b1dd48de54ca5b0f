"""AHA 16/17-segment model on the bull's-eye disc (Cerqueira et al. 2002)."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mesh.geometry import surface_area
from cardiac_unfold.unfold import aha
from helpers import AHA_CAP as CAP
from helpers import aha_paper as _paper


@pytest.mark.parametrize("segments", [16, 17])
def test_points_inside_each_paper_segment_get_its_number(segments):
    # 200 points per segment drawn inside its polar box (seed 5), clear of the borders by 1e-9
    rng = np.random.default_rng(5)
    for k, (r0, r1, p0, p1) in _paper(segments).items():
        r = rng.uniform(r0 + 1e-9, r1 - 1e-9, 200)
        phi = rng.uniform(p0 + 1e-7, p1 - 1e-7, 200)
        xy = np.c_[r * np.cos(np.radians(phi)), r * np.sin(np.radians(phi))]
        assert (aha.segments_from_bullseye(xy, segments=segments, apex_cap=CAP) == k).all(), k
        assert (aha.segments_from_polar(r, phi % 360 - 360 * (phi % 360 > 180),
                                        segments=segments, apex_cap=CAP) == k).all(), k


@pytest.mark.parametrize("segments", [16, 17])
def test_segment_areas_are_the_papers(segments):
    # Uniform points on the unit disc (seed 11, 400 000): the share labelled k estimates the
    # segment's area over π, (r_max² − r_min²)(φ_end − φ_start)/360 by hand (basal 5/54, mid
    # 1/18, apical 1/36 or (1/9 − 1/256)/4, apex 1/256). Binomial sd ≤ √(0.1·0.9/4e5) = 4.7e-4:
    # asserted within 5 sd of each share.
    rng = np.random.default_rng(11)
    n = 400_000
    r = np.sqrt(rng.uniform(0, 1, n))
    t = rng.uniform(0, 2 * np.pi, n)
    lab = aha.segments_from_bullseye(np.c_[r * np.cos(t), r * np.sin(t)], segments=segments,
                                     apex_cap=CAP)
    share = np.bincount(lab, minlength=segments + 1)[1:] / n
    for k, (r0, r1, p0, p1) in _paper(segments).items():
        p = (r1**2 - r0**2) * (p1 - p0) / 360.0
        assert abs(share[k - 1] - p) < 5 * np.sqrt(p * (1 - p) / n), k
    assert share.sum() == 1.0


@pytest.mark.parametrize("segments", [16, 17])
def test_segment_centres_lie_inside_the_papers_segments(segments):
    centres = aha.segment_centres(segments=segments, apex_cap=CAP)
    assert sorted(centres) == list(range(1, segments + 1))
    for k, (r0, r1, p0, p1) in _paper(segments).items():
        x, y = centres[k]
        r, phi = np.hypot(x, y), np.degrees(np.arctan2(y, x)) % 360
        if k == 17:
            assert r == 0.0
            continue
        phi = phi + 360 if phi < p0 else phi  # segment 16 runs through 0°
        assert r0 < r < r1 and p0 < phi < p1, k
        # centred in its sector: at the middle angle
        assert phi == pytest.approx(0.5 * (p0 + p1), abs=1e-9), k


def test_display_orientation_of_named_walls():
    # anterior at 12 o'clock, septum at 9, inferior at 6, lateral at 3 (AHA display)
    r, phi = np.array([0.9, 0.9, 0.9, 0.9]), np.array([90.0, 180.0 - 30.0, 270.0, 330.0])
    seg = aha.segments_from_polar(r, phi)
    assert [aha.SEGMENT_NAMES[int(k)] for k in seg] == [
        "basal anterior",
        "basal anteroseptal",
        "basal inferior",
        "basal inferolateral",
    ]
    assert aha.segments_from_polar([0.2] * 4, [90.0, 180.0, 270.0, 0.0]).tolist() == [
        13,
        14,
        15,
        16,
    ]


def test_ring_and_sector_borders_are_half_open():
    # a border belongs to the sector that starts there (counter-clockwise), and r = 1/3, 2/3 to
    # the outer ring; the insertions (120°, 240°) are the borders 1|2 and 3|4
    assert aha.segments_from_polar([0.9, 0.9, 0.9], [60.0, 120.0, 240.0]).tolist() == [1, 2, 4]
    assert aha.segments_from_polar([1 / 3, 2 / 3, 1.0, 1.5], [90.0] * 4).tolist() == [7, 1, 1, 1]
    assert aha.segments_from_polar([0.2, 0.2], [45.0, 315.0]).tolist() == [13, 16]


def test_apex_cap_only_in_17_segment_model():
    r = np.array([0.0, 0.05, 0.07])
    assert aha.segments_from_polar(r, [90.0] * 3, segments=16).tolist() == [13, 13, 13]
    assert aha.segments_from_polar(r, [90.0] * 3, segments=17).tolist() == [17, 17, 13]
    assert aha.segments_from_polar(r, [90.0] * 3, segments=17, apex_cap=0.01).tolist() == [
        17,
        13,
        13,
    ]


@pytest.mark.parametrize("bad", [15, 18, True, "16"])
def test_bad_segment_count(bad):
    with pytest.raises(OptionError, match="16 or 17"):
        aha.segments_from_polar([0.5], [0.0], segments=bad)


@pytest.mark.parametrize("cap", [0.0, -0.1, 1 / 3, 0.5])
def test_bad_apex_cap(cap):
    with pytest.raises(OptionError, match="apex_cap"):
        aha.segments_from_polar([0.5], [0.0], segments=17, apex_cap=cap)


def test_shape_errors():
    with pytest.raises(MeshError, match="radius has shape"):
        aha.segments_from_polar([0.5, 0.2], [0.0])
    with pytest.raises(MeshError, match=r"expected \(n, 2\)"):
        aha.segments_from_bullseye(np.zeros((4, 3)))


def _disc_mesh(n=40):
    """The unit disc triangulated on a polar grid (planar, in the z = 0 plane, mm)."""
    r = np.linspace(0, 1, n)[1:]
    t = np.linspace(0, 2 * np.pi, 4 * n, endpoint=False)
    R, T = np.meshgrid(r, t, indexing="ij")
    V = np.vstack(
        [
            [0, 0, 0],
            np.stack(
                [R.ravel() * np.cos(T.ravel()), R.ravel() * np.sin(T.ravel()), 0 * R.ravel()],
                axis=1,
            ),
        ]
    )
    m = t.size
    F = [np.stack([np.zeros(m, int), 1 + np.arange(m), 1 + (np.arange(m) + 1) % m], axis=1)]
    for i in range(r.size - 1):
        a = 1 + i * m + np.arange(m)
        b = 1 + i * m + (np.arange(m) + 1) % m
        F += [np.stack([a, a + m, b], axis=1), np.stack([b, a + m, b + m], axis=1)]
    return V, np.vstack(F)


def test_vertex_areas_sum_to_surface_area():
    from cardiac_unfold.mesh.geometry import vertex_areas

    V, F = _disc_mesh()
    assert vertex_areas(V, F).sum() == pytest.approx(surface_area(V, F), rel=1e-12)


def test_segment_statistics_are_exact_on_a_grid():
    # A 2 × 2 mm square of four 1 mm cells, each cut along the same diagonal; labels by column
    # (x = 0: segment 1, x = 1: 2, x = 2: 3). Every cell gives half its 1 mm² to each of its two
    # columns (barycentric corner thirds: 2/3·1/2 + 1/3·1/2), so by hand the column areas are 1,
    # 2 and 1 mm² (shares 1/4, 1/2, 1/4). Along x = 0 the vertex areas are 1/3, 1/2, 1/6 mm² at
    # y = 0, 1, 2 (two, three and one triangle corners of 1/6 mm²), so the area-weighted mean of
    # y there is (1/2 + 2/6) / 1 = 5/6; by the point symmetry of the grid it is 7/6 along x = 2;
    # along x = 1 the areas are 1/2, 1, 1/2 (symmetric about y = 1), so the mean is 1.
    x, y = np.meshgrid(np.arange(3.0), np.arange(3.0), indexing="ij")
    V = np.c_[x.ravel(), y.ravel(), np.zeros(9)]
    idx = np.arange(9).reshape(3, 3)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    lab = 1 + V[:, 0].astype(int)
    st = aha.segment_statistics(V, F, lab, values=V[:, 1])
    np.testing.assert_allclose(st["area_mm2"][:3], [1.0, 2.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(st["area_share"][:4], [0.25, 0.5, 0.25, 0.0], rtol=1e-12)
    assert st["n_vertices"][:4] == [3, 3, 3, 0]
    np.testing.assert_allclose(st["mean"][:3], [5 / 6, 1.0, 7 / 6], rtol=1e-12)
    assert st["min"][:3] == [0.0, 0.0, 0.0] and st["max"][:3] == [2.0, 2.0, 2.0]


def test_segment_statistics_on_the_disc_itself():
    # label the unit disc by its own coordinates: area shares follow the sector geometry (basal
    # 5/54 each, mid 1/18, apical 1/36), up to the vertex areas that straddle a border and count
    # whole on one side — about half a cell along each border: measured ≤ 8.4 % on 40 rings
    V, F = _disc_mesh()
    lab = aha.segments_from_bullseye(V[:, :2])
    st = aha.segment_statistics(V, F, lab, values=V[:, 0])
    share = np.array(st["area_share"])
    assert share.sum() == pytest.approx(1.0)
    expect = np.r_[[5 / 54] * 6, [1 / 18] * 6, [1 / 36] * 4]
    np.testing.assert_allclose(share, expect, rtol=0.1)
    # x (lateral +) is positive on the lateral segments, negative on the septal ones
    mean = np.array(st["mean"], dtype=float)
    assert mean[5] > 0 and mean[4] > 0 and mean[1] < 0 and mean[2] < 0
    assert st["name"][0] == "basal anterior" and sum(st["n_vertices"]) == V.shape[0]


def test_segment_statistics_nan_and_empty_segments():
    V, F = _disc_mesh(12)
    lab = np.full(V.shape[0], 7)
    vals = np.full(V.shape[0], np.nan)
    vals[:5] = 2.0
    st = aha.segment_statistics(V, F, lab, values=vals)
    assert st["mean"][6] == pytest.approx(2.0)  # NaN ignored
    assert st["mean"][0] is None  # a segment without vertices has no mean
    assert st["n_vertices"][0] == 0 and st["area_share"][6] == pytest.approx(1.0)


def test_segment_statistics_shape_errors():
    V, F = _disc_mesh(6)
    with pytest.raises(MeshError, match="labels have shape"):
        aha.segment_statistics(V, F, np.ones(3))
    with pytest.raises(MeshError, match="values have shape"):
        aha.segment_statistics(V, F, np.ones(V.shape[0]), values=np.ones(2))
