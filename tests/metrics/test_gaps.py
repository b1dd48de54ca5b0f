"""Gaps in the PV-encircling scar: placed gaps found where they were put, full and empty rings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError
from cardiac_unfold.mapping.deimage import project_image
from cardiac_unfold.metrics.gaps import _runs, gap_summary, ring_gaps
from cardiac_unfold.metrics.regions import find_openings


@pytest.fixture(scope="module")
def case():
    ph = phantoms.la(edge_mm=1.5)
    de = phantoms.de_mri_la(ph, noise_sd=0.0, spacing_mm=(1.5, 1.5, 1.5))
    return ph, de, find_openings(ph.mesh)


def _check_found_where_placed(rings, de, ph):
    """Every placed gap is found once, centred within 8° of where it was put (the placed gaps
    are 30° wide: 8° is about a quarter of that, i.e. 2-3 mm along a 110 mm ring), with about
    its length; and no gap is found elsewhere."""
    by = {r.name: r for r in rings}
    for pair in ("left", "right"):
        placed = [(g, ang, w) for g, (p, ang, w) in enumerate(de.gaps) if p == pair]
        found = list(by[pair].gaps)
        assert len(found) == len(placed), (pair, [g.to_dict() for g in found])
        r = by[pair]
        for gi, ang, _ in placed:
            th = np.array([de.angle_deg(pair, g.centre_xyz[None])[0] for g in found])
            k = int(np.argmin(np.abs(phantoms._wrap180(th - ang))))
            assert abs(phantoms._wrap180(th[k] - ang)) <= 8.0
            # the placed gap's length along this ring: its ring samples x the sample spacing
            # (5-9 mm here); found within 2.5 mm (the 0.75-edge blocking reach and the 1.5 mm
            # mesh spacing at both ends)
            true_len = de.in_gap(pair, r.xyz, which=gi).sum() * (r.length_mm / r.xyz.shape[0])
            assert found[k].length_mm == pytest.approx(true_len, abs=2.5)
            found.pop(k)


def test_gaps_of_the_true_scar_found_where_placed(case):
    ph, de, op = case
    truth = de.enhanced_at(ph.mesh.V).astype(float)
    rings = ring_gaps(ph.mesh, truth, op)
    assert [r.name for r in rings] == ["left", "right"]
    assert all(r.closed == (True,) for r in rings)
    _check_found_where_placed(rings, de, ph)
    for r in rings:
        gap_len = sum(g.length_mm for g in r.gaps)
        assert r.scar_fraction == pytest.approx(1 - gap_len / r.length_mm, abs=0.02)


@pytest.mark.parametrize("seed", [0, 1])
def test_gaps_of_the_projected_lge_found_where_placed(seed):
    # the end-to-end criterion: noisy anisotropic volume, oblique axes -> MIP -> SD
    # threshold -> gaps (another triangulation with seed 1)
    ph = phantoms.la(edge_mm=1.5, seed=seed)
    de = phantoms.de_mri_la(ph, seed=seed)
    res = project_image(ph.mesh, de.image, mask=de.mask)
    rings = ring_gaps(ph.mesh, res.scar, find_openings(ph.mesh))
    _check_found_where_placed(rings, de, ph)


def test_full_and_empty_rings(case):
    ph, _, op = case
    n = ph.mesh.n_vertices
    full = ring_gaps(ph.mesh, np.ones(n), op)
    assert all(r.scar_fraction == pytest.approx(1.0, abs=1e-12) and not r.gaps for r in full)
    empty = ring_gaps(ph.mesh, np.zeros(n), op)
    for r in empty:
        assert r.scar_fraction == 0.0
        assert len(r.gaps) == 1
        assert r.gaps[0].length_mm == pytest.approx(r.length_mm, rel=1e-9)
    # NaN is not scar
    assert ring_gaps(ph.mesh, np.full(n, np.nan), op)[0].scar_fraction == 0.0


def test_each_vein_and_summary(case):
    ph, de, op = case
    rings = ring_gaps(ph.mesh, de.enhanced_at(ph.mesh.V), op, groups="veins", band_mm=(1, 5))
    assert [r.name for r in rings] == ["LSPV", "LIPV", "RSPV", "RIPV"]
    s = gap_summary(rings)
    assert s["n_gaps"] == sum(len(r.gaps) for r in rings)
    assert {"ring_length_mm", "scar_fraction", "gap_fraction", "gaps"} <= set(s["rings"][0])


def test_runs_wrap():
    m = np.array([1, 1, 0, 0, 1, 0, 1, 1], bool)
    assert _runs(m, closed=False) == [(0, 1), (4, 4), (6, 7)]
    assert _runs(m, closed=True) == [(6, 1), (4, 4)]
    assert _runs(np.ones(4, bool), closed=True) == [(0, 3)]
    assert _runs(np.zeros(4, bool), closed=True) == []


def test_errors(case):
    ph, _, op = case
    n = ph.mesh.n_vertices
    with pytest.raises(OptionError, match="0 <= R0 < R1"):
        ring_gaps(ph.mesh, np.ones(n), op, band_mm=(5, 2))
    with pytest.raises(OptionError, match="min_gap_mm"):
        ring_gaps(ph.mesh, np.ones(n), op, min_gap_mm=0)
    with pytest.raises(OptionError, match="groups"):
        ring_gaps(ph.mesh, np.ones(n), op, groups="all")
    with pytest.raises(InputFileError, match="one per vertex"):
        ring_gaps(ph.mesh, np.ones(n - 1), op)
    bare = ph.mesh.replace(point_data={})
    # holes without names (a bare mesh's holes are named from their geometry: strip them)
    unnamed = find_openings(bare)
    unnamed = dataclasses.replace(unnamed, naming="none", holes=tuple(
        dataclasses.replace(h, name=None) for h in unnamed.holes))
    with pytest.raises(LandmarkError, match="no pulmonary vein group is named"):
        ring_gaps(bare, np.ones(n), unnamed)


def test_small_iso_loops_are_not_ring():
    # a plane with a 5 mm hole (the vein) and a distance field D = (r - 5) + a 6 mm bump of
    # sigma 1 mm at r = 8.5: D has a local maximum (9.5 mm) above the mid distance (7 mm), so the
    # iso-line has a small loop (~6 mm) round the bump besides the ring (a 12 mm circle, 0.01 mm
    # from the bump's tail); only the ring is kept. D is given analytically (the heat method
    # smooths a bump this narrow away), through the ``geodesics`` argument.
    from cardiac_unfold.mesh.core import Mesh
    from cardiac_unfold.mesh.topology import boundary_loops
    from cardiac_unfold.metrics.gaps import _chain
    from cardiac_unfold.metrics.regions import AtrialOpenings, Opening, isoline_segments

    n_r, n_t = 90, 360
    rr = np.linspace(5.0, 35.0, n_r)
    tt = np.linspace(0, 2 * np.pi, n_t, endpoint=False)
    R, T = np.meshgrid(rr, tt, indexing="ij")
    V = np.c_[(R * np.cos(T)).ravel(), (R * np.sin(T)).ravel(), np.zeros(R.size)]
    idx = np.arange(R.size).reshape(n_r, n_t)
    a, b = idx[:-1], np.roll(idx, -1, axis=1)[:-1]
    c, d = idx[1:], np.roll(idx, -1, axis=1)[1:]
    F = np.r_[np.c_[a.ravel(), b.ravel(), d.ravel()], np.c_[a.ravel(), d.ravel(), c.ravel()]]
    D = R.ravel() - 5.0 + 6.0 * np.exp(-((V[:, 0] - 8.5) ** 2 + V[:, 1] ** 2) / 2.0)

    class Analytic:
        def distances(self, sources):
            return D[:, None]

    loops = boundary_loops(F, V.shape[0])
    inner = min(loops, key=lambda lp: np.linalg.norm(V[lp], axis=1).mean())
    outer = max(loops, key=lambda lp: np.linalg.norm(V[lp], axis=1).mean())
    op = AtrialOpenings(
        rim=outer,
        rim_centroid_mm=np.zeros(3),
        holes=(Opening("LSPV", inner, np.zeros(3), 2 * np.pi * 5.0),),
        naming="test",
    )
    seg, _ = isoline_segments(V, F, D, 7.0)
    assert len(_chain(seg, None, 1e-7)) == 2  # the ring and the loop round the bump
    (ring,) = ring_gaps(Mesh(V, F), np.zeros(V.shape[0]), op, groups="veins", band_mm=(2, 12),
                        geodesics=Analytic())
    assert ring.closed == (True,)
    # the polygon through the edge crossings of a 12 mm circle (360 sides): within 0.1 %
    assert ring.length_mm == pytest.approx(2 * np.pi * 12.0, rel=1e-3)
    assert ring.gaps[0].length_mm == pytest.approx(ring.length_mm, rel=1e-9)


def test_outside_the_field_of_view_is_unmeasured_not_gap():
    # the image misses the right veins (x < -12 mm): without `valid` their ring reads as one long
    # false gap (57 mm measured here); with it, that part is unmeasured: the placed right gap is
    # still found, every right gap is flagged at_boundary or is the placed one, the left ring is
    # unchanged
    ph = phantoms.la(edge_mm=1.5)
    m = ph.mesh
    lo = m.V.min(axis=0) - 5.0
    lo[0] = -12.0
    de = phantoms.de_mri_la(ph, spacing_mm=(0.8, 2.2, 0.7),
                            direction=phantoms._rotation((1.0, 0.0, 0.0), -40.0),
                            fov_mm=(lo, m.V.max(axis=0) + 5.0), seed=7)
    res = project_image(m, de.image, mask=de.mask)
    op = find_openings(m)
    naive = {r.name: r for r in ring_gaps(m, res.scar, op)}
    assert max(g.length_mm for g in naive["right"].gaps) > 30.0
    rings = {r.name: r for r in ring_gaps(m, res.scar, op, valid=np.isfinite(res.intensity))}
    assert rings["left"].measured_length_mm == pytest.approx(rings["left"].length_mm)
    assert len(rings["left"].gaps) == 2
    right = rings["right"]
    assert 0.3 < right.measured_length_mm / right.length_mm < 0.8
    th = np.array([de.angle_deg("right", g.centre_xyz[None])[0] for g in right.gaps])
    placed = np.abs(phantoms._wrap180(th - 180.0)) <= 8.0
    assert placed.sum() == 1
    assert all(g.at_boundary for g, p in zip(right.gaps, placed) if not p)
