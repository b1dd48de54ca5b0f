"""AHA 16/17-segment model on the bull's-eye disc (Cerqueira et al. 2002)."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mesh.geometry import surface_area
from cardiac_unfold.unfold import aha


@pytest.mark.parametrize("segments", [16, 17])
def test_every_segment_centre_maps_to_its_own_number(segments):
    centres = aha.segment_centres(segments=segments)
    assert sorted(centres) == list(range(1, segments + 1))
    xy = np.array([centres[k] for k in sorted(centres)])
    assert aha.segments_from_bullseye(xy, segments=segments).tolist() == sorted(centres)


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


def test_segment_statistics_on_the_disc_itself():
    # label the unit disc by its own coordinates: area shares must follow the sector geometry:
    # basal ring 5/9 of the disc area in 6 sectors (5/54 each), mid 3/9 (1/18 each), apical 1/9
    # (1/36 each); a polygonal disc of 40 rings is within 2 % of that
    V, F = _disc_mesh()
    lab = aha.segments_from_bullseye(V[:, :2])
    st = aha.segment_statistics(V, F, lab, values=V[:, 0])
    share = np.array(st["area_share"])
    assert share.sum() == pytest.approx(1.0)
    expect = np.r_[[5 / 54] * 6, [1 / 18] * 6, [1 / 36] * 4]
    np.testing.assert_allclose(share, expect, rtol=0.12)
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
