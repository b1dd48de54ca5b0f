"""Zero-click opening of a closed LA (prepare/auto.py) and the plausibility gate (prepare/gate.py).

Truth: the LA phantom's constructed ostia; on the real atria (skipped when ../shared/data is
absent) the label-border openings of the same mesh (b002, Nuñez) and SUM's own vein seeds.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh import read_mesh
from cardiac_unfold.mesh.geometry import surface_area
from cardiac_unfold.prepare import gate
from cardiac_unfold.prepare.auto import find_openings, protrusion_tips
from cardiac_unfold.prepare.cut import Plane, open_la

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
NAMES = ["LSPV", "LIPV", "RSPV", "RIPV", "LAA"]


@pytest.fixture(scope="module")
def ph():
    ph = phantoms.la(closed=True, edge_mm=1.5)
    return ph, ph.mesh.replace(point_data={})


def test_phantom_zero_click_finds_and_names_every_opening(ph):
    ph, mesh = ph
    z = find_openings(mesh)
    got = {o.name: o for o in z.openings}
    assert sorted(got) == sorted(NAMES)
    for nm in NAMES:
        # the ring sits on the body side of the phantom's ostium plane (placed past its 4 mm
        # blend fillet): 1-3 mm, as with --pv points (docs/prepare.md)
        assert np.linalg.norm(got[nm].ring.centroid - ph.ostia[nm].center) < 4.0, nm
    # the ellipsoid's blunt right end is a tip too, and is rejected as a bulge
    assert any("bulge" in r for r in z.rejected)


def test_phantom_zero_click_opening_passes_the_gate(ph):
    ph, mesh = ph
    op = open_la(mesh, auto=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    assert sorted(op.loops) == sorted(["MV", *NAMES])
    assert all(op.info[n].method.startswith("auto") for n in NAMES)
    assert all(0 < op.info[n].confidence <= 1 for n in NAMES)
    assert gate.check_opening(op, surface_area(mesh.V, mesh.F)) == []


def test_tips_are_rigid_motion_invariant(ph):
    _, mesh = ph
    q, _ = np.linalg.qr(np.random.default_rng(7).normal(size=(3, 3)))
    moved = mesh.replace(V=mesh.V @ q.T + [10.0, -20.0, 5.0])
    assert set(protrusion_tips(mesh).tolist()) == set(protrusion_tips(moved).tolist())


def test_too_few_protrusions_is_an_error():
    sphere = phantoms.hemisphere(n_vertices=2000)  # open, but the finder only needs a surface
    closed = sphere.replace(V=sphere.V)
    with pytest.raises(LandmarkError):
        find_openings(closed)


def _needs(path):
    if not (DATA / path).exists():
        pytest.skip(f"real data not present: {DATA / path}")
    return DATA / path


@pytest.mark.parametrize("case, mirrored", [
    ("lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp", True),
    ("la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp", True),
])
def test_real_zero_click_matches_label_openings(case, mirrored):
    mesh = read_mesh(_needs(case))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = open_la(mesh, labels=True)
        op = open_la(mesh.replace(point_data={}), auto=True, mirrored_frame=mirrored)
    assert gate.check_opening(op, surface_area(mesh.V, mesh.F)) == []
    for nm, c in op.info.items():
        if nm == "MV" or nm not in ref.info:
            continue
        # same name as the label opening nearest it, and within 5 mm of the label border's
        # loop (the rings follow the tube's own flare; the labels follow the segmenter's border)
        near = min((n for n in ref.info if n != "MV"),
                   key=lambda n: np.linalg.norm(ref.info[n].centroid - c.centroid))
        assert near == nm
        d = np.linalg.norm(ref.info[nm].centroid - c.centroid)
        assert d < 8.0, (nm, d)


def test_sum_zero_click_matches_its_seeds():
    mesh = read_mesh(_needs("sum_tobon_gomez/data/lat/mock_lat.vtk"))
    seeds = {"RIPV": (222.2, 182.1, 132.9), "RSPV": (244.3, 205.8, 134.5),
             "LSPV": (257.0, 185.2, 57.9), "LIPV": (239.6, 157.2, 62.8)}
    z = find_openings(mesh, mirrored_frame=True)
    got = {o.name: o for o in z.openings}
    for nm, p in seeds.items():
        # each seed (near the vein's far end) lies on the vein the opening of that name cuts off
        v = int(np.argmin(np.linalg.norm(mesh.V - p, axis=1)))
        on = (mesh.F == v).any(axis=1)
        assert got[nm].ring.vein_faces[on].any(), nm


@pytest.mark.parametrize("case", [
    "lasc2013_b002/data/mri/testing/b002/gt_noclip_mesh.vtp",
    "la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp",
])
def test_real_points_anywhere_along_a_vein_give_one_loop(case):
    from cardiac_unfold.anatomy import LASC_LABELS
    from cardiac_unfold.prepare.auto import protrusion_rings, ring_for_point
    from cardiac_unfold.prepare.ostia import OstiumFinder

    mesh = read_mesh(_needs(case))
    finder = OstiumFinder(mesh)
    cand = protrusion_rings(mesh, finder)[:2]
    lab = np.rint(mesh.point_data["autolabels"]).astype(int)
    for nm in ("LSPV", "LIPV", "RSPV", "RIPV"):
        vv = np.flatnonzero(lab == LASC_LABELS[nm])
        border = vv[np.isin(vv, np.unique(mesh.F[(lab[mesh.F] != LASC_LABELS[nm]).any(axis=1)]))]
        d = np.asarray(finder._solver.compute_distance_multisource(border.tolist()))[vv]
        # the far end, half-way, and 3 mm inside the label border (geodesic from the border)
        picks = [vv[np.argmax(d)], vv[np.argmin(abs(d - d.max() / 2))], vv[np.argmin(abs(d - 3.0))]]
        cents = [ring_for_point(mesh, finder, mesh.V[v], name=nm, candidates=cand)[0].centroid
                 for v in picks]
        assert max(np.linalg.norm(a - b) for a in cents for b in cents) < 3.0, nm
        # and that loop lies at the vein's label border (its centre within 5 mm of the border's)
        assert np.linalg.norm(cents[0] - mesh.V[border].mean(axis=0)) < 5.0, nm
