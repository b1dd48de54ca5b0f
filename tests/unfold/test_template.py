"""Template layout: holes on their fixed circles, no folds, antra keep their area share."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError, OptionError
from cardiac_unfold.mesh import CardiacUnfoldWarning
from cardiac_unfold.metrics.antrum import antrum_shares
from cardiac_unfold.prepare.cut import Plane, open_la
from cardiac_unfold.unfold import template as tpl
from cardiac_unfold.unfold.layout import hole_names
from cardiac_unfold.unfold.template import TEMPLATE, unfold_la_template

PVS = ("LSPV", "LIPV", "RSPV", "RIPV")


@pytest.fixture(scope="module")
def opened():
    ph = phantoms.la(closed=True, edge_mm=2.0)
    return open_la(ph.mesh, labels=True, mv_plane=Plane(ph.mv.center, ph.mv.normal)).mesh


def _check(res, lay, view="epi"):
    """The done-when of issue 11 on one map; returns the 10-mm antrum share ratios."""
    assert res.n_flipped == 0
    names = hole_names(res)
    loops = {n: h.vertices for h, n in zip(res.holes, names) if n in TEMPLATE}
    for h in lay.holes:
        (cu, cv), r = lay.template[h.name]
        c = np.array([1 - cu if view == "endo" else cu, cv]) * res.scale
        # the template centre, in mm of the final map (scale: its side), within 1 mm
        np.testing.assert_allclose(h.centre_uv_mm, c, atol=1e-9)
        assert h.centre_error_mm < 1.0
        d = np.linalg.norm(res.uv[loops[h.name]] - c, axis=1)
        if h.circular:  # on the circle, to rounding
            np.testing.assert_allclose(d, r * res.scale, rtol=1e-9)
        else:  # its own shape, scaled to the template's area: around the centre
            assert d.max() < 4 * r * res.scale
    veins = [(loops[n], n) for n in PVS]
    shares = antrum_shares(res.V, res.F, res.uv, *zip(*veins), radii_mm=[10.0])
    return {s.name: float(s.ratio[0]) for s in shares}


#: the phantom's appendage is superior (above the left veins), the real atria's is below them
#: (where TEMPLATE has it): the phantom is checked on the veins only, its LAA moving with the wall
PHANTOM_TEMPLATE = {k: v for k, v in TEMPLATE.items() if k != "LAA"}


@pytest.mark.parametrize("view", ["epi", "endo"])
def test_phantom_on_the_template(opened, view):
    res, lay = unfold_la_template(opened, view=view, template=PHANTOM_TEMPLATE)
    shares = _check(res, lay, view)
    assert min(shares.values()) >= 0.5, shares
    assert {h.name for h in lay.holes} == set(PVS)
    # the wall keeps its total area in mm² (uv scaled to the 3D area)
    from cardiac_unfold.mesh import geometry

    assert np.abs(geometry.face_areas(res.uv, res.F)).sum() == pytest.approx(
        geometry.surface_area(res.V, res.F), rel=1e-9
    )
    d = lay.to_dict()
    assert len(d["template"]["holes"]) == 4 and d["quadrants_ok"]


@pytest.mark.parametrize(("c1", "s"), [((0.36, 0.34), 0.6), ((0.4, 0.3), 0.5), ((0.35, 0.35), 0.7)])
def test_hole_flow_moves_a_disc_exactly_and_keeps_the_border(c1, s):
    # one hole (a 24-gon of radius 0.1 at (0.3, 0.3)) carried by moves like the real atria's (up
    # to 1 radius, shrunk to 0.5-0.7): nodes inside the hole take the similarity exactly, the
    # border does not move, and no grid cell inverts. (Moves of several radii can invert a cell
    # at the hole's trailing edge: the unfold repairs such folds, and reports any left.)
    t = 2 * np.pi * np.arange(24) / 24
    poly = np.c_[0.3 + 0.1 * np.cos(t), 0.3 + 0.1 * np.sin(t)]
    disp = tpl.hole_flow([poly], [(np.array([0.3, 0.3]), np.array(c1), s)])
    n = tpl.FLOW_GRID
    x = np.linspace(0, 1, n + 1)
    G = np.stack(np.meshgrid(x, x, indexing="ij"), -1)
    X = G + disp
    inner = np.linalg.norm(G - 0.3, axis=-1) < 0.09
    # composed similarities of the steps: exact to rounding
    np.testing.assert_allclose(X[inner], np.array(c1) + s * (G[inner] - 0.3), atol=1e-9)
    border = np.zeros(G.shape[:2], bool)
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    np.testing.assert_array_equal(disp[border], 0.0)
    e1, e2 = X[1:, :-1] - X[:-1, :-1], X[:-1, 1:] - X[:-1, :-1]
    assert (e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]).min() > 0


def _square_with_holes(holes, h=0.02):
    """A Delaunay triangulation of the unit square (grid of spacing h) with round holes (centre,
    radius): vertices, positively oriented faces, and each hole's loop (its circle's points)."""
    from scipy.spatial import Delaunay

    x = np.linspace(0, 1, int(round(1 / h)) + 1)
    G = np.stack(np.meshgrid(x, x, indexing="ij"), -1).reshape(-1, 2)
    keep = np.ones(len(G), bool)
    rings = []
    for c, r in holes:
        keep &= np.linalg.norm(G - c, axis=1) > r + 0.6 * h
        k = max(12, int(2 * np.pi * r / h))
        t = 2 * np.pi * np.arange(k) / k
        rings.append(np.asarray(c) + r * np.c_[np.cos(t), np.sin(t)])
    P = np.vstack([G[keep], *rings])
    F = Delaunay(P).simplices
    cen = P[F].mean(axis=1)
    inside = np.zeros(len(F), bool)
    for c, r in holes:
        inside |= np.linalg.norm(cen - c, axis=1) < r
    F = F[~inside]
    e1, e2 = P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]
    a = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    F = np.where((a > 0)[:, None], F, F[:, ::-1])
    start = int(keep.sum())
    loops = []
    for ring in rings:
        loops.append(np.arange(start, start + len(ring)))
        start += len(ring)
    return P, F, loops


def test_carry_holes_reaches_the_template_without_a_fold():
    # hole A (r 0.08 at (0.3, 0.3)) to (0.6, 0.6), shrunk to r 0.05 (a move of 0.42 of the side,
    # twice the real atria's PV moves). Truth: the target similarity (centre, equivalent radius of
    # the 2D loop), every triangle positive, the square's rim on its sides, the corners fixed.
    X, F, loops = _square_with_holes([((0.3, 0.3), 0.08)])
    hole = tpl._Hole(loops[0], np.array([0.6, 0.6]), 0.05)
    Y, _ = tpl.carry_holes(X, F, [hole])
    from cardiac_unfold.mesh import geometry

    assert geometry.face_areas(Y, F).min() > 0  # no triangle turned over or collapsed
    c, _, r = tpl._state(Y, hole)
    np.testing.assert_allclose(c, [0.6, 0.6], atol=tpl.TOL_CENTRE)
    assert r == pytest.approx(0.05, rel=2 * tpl.TOL_SCALE)
    # the loop moved by a similarity: still its circle, scaled (the 24-gon's own ripple ≤ 2 %)
    P = Y[loops[0]]
    np.testing.assert_allclose(np.linalg.norm(P - P.mean(axis=0), axis=1), 0.05, rtol=0.02)
    on_side = (X == 0) | (X == 1)  # each rim vertex stays on its side; corners stay
    np.testing.assert_array_equal(Y[on_side], X[on_side])
    corners = np.isin(X, [0.0, 1.0]).all(axis=1)
    np.testing.assert_array_equal(Y[corners], X[corners])


def test_carry_holes_goes_round_another_hole():
    # A (r 0.07 at (0.3, 0.5)) to (0.7, 0.52) with an unnamed hole (r 0.05) at (0.5, 0.5) on the
    # way: no triangle turns over, A gets round it to within 1 % of the side (the other hole's
    # wake slows the last steps, measured 0.5 %) and the other hole is not run over.
    X, F, loops = _square_with_holes([((0.3, 0.5), 0.07), ((0.5, 0.5), 0.05)])
    holes = [tpl._Hole(loops[0], np.array([0.7, 0.52]), 0.05), tpl._Hole(loops[1], None, None)]
    Y, _ = tpl.carry_holes(X, F, holes)
    from cardiac_unfold.mesh import geometry

    assert geometry.face_areas(Y, F).min() > 0
    assert np.linalg.norm(tpl._state(Y, holes[0])[0] - [0.7, 0.52]) < 0.01
    cb, _, rb = tpl._state(Y, holes[1])
    assert np.linalg.norm(cb - tpl._state(Y, holes[0])[0]) > rb + 0.05


def test_path_goes_around_an_obstacle():
    p = tpl._path([0.2, 0.2], [0.8, 0.8], [((0.5, 0.5), 0.15)], 0.05)
    seg = np.diff(p, axis=0)
    t = np.clip(((0.5 - p[:-1]) * seg).sum(1) / (seg * seg).sum(1), 0, 1)
    d = np.linalg.norm(p[:-1] + t[:, None] * seg - 0.5, axis=1)
    assert d.min() > 0.15 and len(p) > 2
    np.testing.assert_array_equal(p[[0, -1]], [[0.2, 0.2], [0.8, 0.8]])


def test_errors(opened):
    with pytest.raises(OptionError, match="square only"):
        unfold_la_template(opened, boundary="disc")
    with pytest.raises(OptionError, match="chooses --start itself"):
        unfold_la_template(opened, start_xyz=opened.V[0])
    with pytest.raises(OptionError, match="chooses --lambda itself"):
        unfold_la_template(opened, lam=0.5)
    # holes that cannot be named at all (a disc: none; unnamed holes are named from their
    # geometry, prepare/naming.py)
    disc = phantoms.hemisphere(n_vertices=500)
    with pytest.raises(LandmarkError, match="needs the four pulmonary veins"):
        unfold_la_template(disc)


NAMED_REAL = ["b002", "nunez", "sum"]


@pytest.mark.parametrize("case", NAMED_REAL)
def test_named_real_atria_on_the_template(shared_data, case):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "test_area_helpers", Path(__file__).with_name("test_area.py")
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    m = mod._real_atrium(shared_data, case)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)  # mirrored frames
        res, lay = unfold_la_template(m)
    shares = _check(res, lay)
    # issue 11: every PV's 10-mm antrum keeps ≥ 50 % of its area share
    assert min(shares.values()) >= 0.5, shares


@pytest.mark.parametrize("kind", ["harmonic", "area", "template"])
def test_locate_round_trips_on_all_three_maps(opened, kind):
    # surface point → map → surface returns the point on each map (the maps are fold-free and
    # linear per triangle, so only rounding remains: < 1e-6 mm on a ~70 mm atrium)
    from cardiac_unfold.mapping.locate import UnfoldMap
    from cardiac_unfold.unfold.la import unfold_la

    if kind == "template":
        res, _ = unfold_la_template(opened, template=PHANTOM_TEMPLATE)
    else:
        res = unfold_la(opened, lam=1.0 if kind == "harmonic" else 0.0)
    assert res.n_flipped == 0
    rng = np.random.default_rng(11)
    f = rng.integers(0, res.F.shape[0], 2000)
    S = np.einsum("kj,kjd->kd", rng.dirichlet([1, 1, 1], 2000), res.V[res.F[f]])
    um = UnfoldMap(res.V, res.F, res.uv)
    back = um.to_xyz(um.to_uv(S).uv)
    assert np.linalg.norm(back.xyz - S, axis=1).max() < 1e-6


#: the open atria whose holes are named from their geometry (prepare/naming.py), as in
#: benchmarks/prepare_verify.py: (path under ../shared/data, mirrored frame)
GEOMETRY_NAMED = {
    "b003": ("vampy_lasc_b003/models/atrium/atrium.vtp", True),
    **{f"shape {i}": (f"lsprior_la_shapes/LA_with_fibers_{i}.vtk", False) for i in range(1, 6)},
    "four-chamber LA": ("pyansys_heart_la/la_endo.vtk", False),
    "b002 gt_std": ("lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp", True),
    "SUM atlas": ("sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk", True),
}
#: where the template is not reached (measured, docs/la_unfold.md): b003's LSPV is a small hole
#: in the area map that must grow ×6 (its centre is reached, 0.7 mm, but its 10-mm antrum keeps
#: 0.24 of its share); the four-chamber LA's appendage is above the left veins and must travel
#: 62 mm round them (42 mm short). Both maps are fold-free.
NOT_REACHED = {"b003", "four-chamber LA"}


@pytest.mark.parametrize("case", list(GEOMETRY_NAMED))
def test_geometry_named_atria_on_the_template(shared_data, case):
    from cardiac_unfold.mesh import read_mesh

    path, mirrored = GEOMETRY_NAMED[case]
    m = read_mesh(shared_data(path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CardiacUnfoldWarning)
        res, lay = unfold_la_template(m, mirrored_frame=mirrored, keep_largest=True)
    # the carry never folds (every step checked): 0 flips on every atrium
    assert res.n_flipped == 0
    # a hole left ≥ 1 mm from its template centre is warned about, by name
    missed = [h.name for h in lay.holes if h.centre_error_mm >= 1.0]
    said = [str(w.message) for w in caught if "not at their template centres" in str(w.message)]
    assert bool(missed) == bool(said) and all(n in said[0] for n in missed)
    met = max(h.centre_error_mm for h in lay.holes) < 1.0
    names = hole_names(res, mirrored_frame=mirrored)
    loops = {}
    for h, n in zip(res.holes, names):
        loops.setdefault(n, h.vertices)
    shares = antrum_shares(res.V, res.F, res.uv, [loops[n] for n in PVS], PVS, radii_mm=[10.0])
    met &= min(float(s.ratio[0]) for s in shares) >= 0.5
    if case in NOT_REACHED:  # a known miss, strictly: reaching it fails here until listed
        assert not met, f"{case} now reaches the template: drop it from NOT_REACHED"
        pytest.xfail(f"{case}: template not reached (fold-free; docs/la_unfold.md)")
    assert met, [(h.name, h.centre_error_mm) for h in lay.holes]
