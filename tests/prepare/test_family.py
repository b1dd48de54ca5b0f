"""The LA phantom family (phantoms.LA_VARIANTS): zero-click and points on anatomies it was not
built around — stub, short and long veins, small and big appendages, a common left trunk, a right
middle vein, tilted valves, rigid motions and mirror images, finer meshes.

Truth: each variant's constructed ostia. Tolerances: the Done-when of the LA-preparation issue
(5 mm from the ostium; 3 mm between points along one vein). The rings sit 1–3 mm on the body side
of the constructed ostium plane (it is placed just past the 4 mm blend fillet), see
docs/prepare.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.mesh.geometry import surface_area
from cardiac_unfold.prepare import gate
from cardiac_unfold.prepare.auto import find_openings
from cardiac_unfold.prepare.cut import Plane, open_la
from cardiac_unfold.prepare.ostia import OstiumFinder
from cardiac_unfold.unfold.layout import unfold_la_standard

PV = ("LSPV", "LIPV", "RSPV", "RIPV")
VARIANTS = {v.name: v for v in phantoms.LA_VARIANTS}
NAMED = [n for n, v in VARIANTS.items() if not v.common_left_trunk]


def _build(v, **kw):
    ph = phantoms.la(closed=True, edge_mm=kw.pop("edge_mm", 1.5), variant=v, **kw)
    return ph, ph.mesh.replace(point_data={})


@pytest.mark.parametrize("name", NAMED)
def test_zero_click_names_and_places_every_opening(name):
    ph, mesh = _build(VARIANTS[name])
    mv = Plane(ph.mv.center, ph.mv.normal)
    z = find_openings(mesh, mv_plane=mv)
    got = {o.name: o for o in z.openings}
    assert set(ph.ostia) <= set(got), (sorted(got), z.rejected)
    for nm, o in ph.ostia.items():
        assert np.linalg.norm(got[nm].ring.centroid - o.center) < 5.0, nm


@pytest.mark.parametrize("name", ["standard", "stub veins (2 mm)", "long veins (25 mm)",
                                  "big LAA", "right middle vein", "MV tilted 35 deg left"])
def test_zero_click_opening_passes_the_gate_and_unfolds(name):
    ph, mesh = _build(VARIANTS[name])
    op = open_la(mesh, auto=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    assert {"MV", *PV, "LAA"} <= set(op.loops)
    assert gate.check_opening(op, surface_area(mesh.V, mesh.F)) == []
    res, lay = unfold_la_standard(op.mesh)
    assert lay.quadrants_ok
    # the outer boundary is the MV rim (the loop named MV), whatever the loops' lengths
    assert set(op.mesh.point_data["ostium"][res.rim].tolist()) == {1}


def _trunk_truth(ph, M=None, t=None):
    """Name → true ostium centre of the common-trunk variant (LSPV and LIPV leave through the
    trunk's one ostium, named LCPV), moved by x → M x + t."""
    M = np.eye(3) if M is None else M
    t = np.zeros(3) if t is None else t
    C = {n: o.center @ M.T + t for n, o in ph.ostia.items() if n not in ("LSPV", "LIPV")}
    C["LCPV"] = ph.ostia["LSPV"].center @ M.T + t
    return C


def test_common_left_trunk_is_one_opening_and_every_name_is_right():
    ph, mesh = _build(VARIANTS["common left trunk"])
    z = find_openings(mesh, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    truth = _trunk_truth(ph)
    near = [o for o in z.openings if np.linalg.norm(o.ring.centroid - truth["LCPV"]) < 5.0]
    assert len(near) == 1  # one ring at the trunk, not one per branch
    got = {o.name: o.ring.centroid for o in z.openings}
    assert sorted(got) == sorted(truth), (sorted(got), z.rejected)
    for nm, c in truth.items():  # the appendage too (found since the flare rule was re-chosen)
        assert np.linalg.norm(got[nm] - c) < 5.0, nm
    # and it opens, passes the gate and unfolds with the trunk standing for both left veins
    op = open_la(mesh, auto=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    assert set(op.loops) == {"MV", "LCPV", "RSPV", "RIPV", "LAA"}
    assert gate.check_opening(op, surface_area(mesh.V, mesh.F)) == []
    res, lay = unfold_la_standard(op.mesh)
    assert lay.quadrants_ok and res.n_flipped == 0
    assert set(op.mesh.point_data["ostium"][res.rim].tolist()) == {1}


@pytest.mark.parametrize("variant", ["standard", "common left trunk"])
@pytest.mark.parametrize("seed", [3, 11])
def test_rigid_motion_and_mirror_image(variant, seed):
    ph, mesh = _build(VARIANTS[variant])
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = rng.normal(scale=40.0, size=3)
    for mirror in (False, True):
        M = q @ np.diag([-1.0, 1.0, 1.0]) if mirror else q
        F = mesh.F[:, ::-1] if mirror else mesh.F  # keep the normals outward
        moved = mesh.replace(V=mesh.V @ M.T + t, F=F)
        mv = Plane(ph.mv.center @ M.T + t, ph.mv.normal @ M.T)
        z = find_openings(moved, mv_plane=mv, mirrored_frame=mirror)
        got = {o.name: o.ring.centroid for o in z.openings}
        if VARIANTS[variant].common_left_trunk:
            truth = _trunk_truth(ph, M, t)
        else:
            truth = {n: o.center @ M.T + t for n, o in ph.ostia.items()}
        assert sorted(got) == sorted(truth), (mirror, sorted(got))  # same names, same places
        for nm, c in truth.items():
            assert np.linalg.norm(got[nm] - c) < 5.0, (mirror, nm)


@pytest.mark.parametrize("name", ["standard", "stub veins (2 mm)", "long veins (25 mm)"])
def test_points_anywhere_along_a_vein_give_the_same_ostium(name):
    from cardiac_unfold.prepare.auto import protrusion_rings, ring_for_point

    v = VARIANTS[name]
    ph, mesh = _build(v)
    finder = OstiumFinder(mesh)
    cand = protrusion_rings(mesh, finder)[:2]
    length = v.vein_length_mm or 14.0
    for nm in PV:
        o = ph.ostia[nm]
        # in the lumen 3 mm past the ostium, half-way, and on the far end's cap (a 2 mm stub's
        # "3 mm past" is already on its cap)
        pts = [o.center + 3.0 * o.normal, o.center + 0.5 * length * o.normal,
               o.center + (length + o.radius_mm) * o.normal]
        rings = [ring_for_point(mesh, finder, p, name=nm, candidates=cand)[0] for p in pts]
        assert all(np.linalg.norm(r.centroid - o.center) < 5.0 for r in rings), nm
        cents = [r.centroid for r in rings]
        spread = max(np.linalg.norm(a - b) for a in cents for b in cents)
        assert spread < 3.0, (nm, spread)


def test_finer_mesh_same_answer():
    ph, mesh = _build(VARIANTS["standard"], edge_mm=0.7)
    assert mesh.n_vertices > 15_000
    z = find_openings(mesh, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    got = {o.name: o.ring.centroid for o in z.openings}
    for nm, o in ph.ostia.items():
        assert np.linalg.norm(got[nm] - o.center) < 5.0, nm


def test_middle_vein_is_cut_and_named():
    ph, mesh = _build(VARIANTS["right middle vein"])
    op = open_la(mesh, auto=True, mv_plane=Plane(ph.mv.center, ph.mv.normal))
    assert {"MV", *PV, "LAA", "RMPV"} == set(op.loops)
    rm = op.info["RMPV"]
    assert rm.code == 7 and rm.method.startswith("auto")  # 'ostium' 7: another hole, named
    assert np.linalg.norm(rm.centroid - ph.ostia["RMPV"].center) < 5.0
    assert set(op.mesh.point_data["ostium"][op.loops["RMPV"]].tolist()) == {7}
    res, lay = unfold_la_standard(op.mesh)
    assert lay.quadrants_ok and res.n_flipped == 0


@pytest.mark.parametrize("name", [n for n in NAMED if n != "right middle vein"])
def test_labels_and_far_end_points_unfold_without_folds(name):
    v = VARIANTS[name]
    ph, _ = _build(v)
    mv = Plane(ph.mv.center, ph.mv.normal)
    length = v.vein_length_mm or 14.0
    far = {n: o.center + (length + o.radius_mm) * o.normal for n, o in ph.ostia.items() if n in PV}
    far["LAA"] = ph.ostia["LAA"].center + 6.0 * ph.ostia["LAA"].normal  # inside the lobe
    for kw in (dict(labels=True), dict(points=far)):
        op = open_la(ph.mesh, mv_plane=mv, **kw)
        for nm, o in ph.ostia.items():
            assert np.linalg.norm(op.info[nm].centroid - o.center) < 5.0, (kw.keys(), nm)
        res, lay = unfold_la_standard(op.mesh)
        assert res.n_flipped == 0 and lay.quadrants_ok
