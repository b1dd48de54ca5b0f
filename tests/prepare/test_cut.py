"""Opening the LA: each cut mode on the phantom (ostia known exactly), invariants, errors."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError, MeshError, OptionError, TopologyError
from cardiac_unfold.mesh import Mesh
from cardiac_unfold.mesh.checks import inspect_mesh
from cardiac_unfold.mesh.io import CardiacUnfoldWarning
from cardiac_unfold.mesh.topology import boundary_loops, edge_topology, face_adjacency
from cardiac_unfold.prepare.cut import (
    LASC_LABELS,
    OPENING_NAMES,
    OSTIUM_CODES,
    OpenedLA,
    Plane,
    fill_hole,
    open_la,
    parse_named_plane,
    parse_named_point,
    plane_region,
    prune_cut,
)

ALL = ["MV", *OPENING_NAMES]


@pytest.fixture(scope="module")
def ph():
    return phantoms.la(closed=True, edge_mm=2.0)


@pytest.fixture(scope="module")
def mv(ph):
    return Plane(ph.mv.center, ph.mv.normal)


@pytest.fixture(scope="module")
def by_labels(ph, mv):
    return open_la(ph.mesh, labels=True, mv_plane=mv)


def _truth(ph, name):
    return ph.mv if name == "MV" else ph.ostia[name]


def _check_opened(op: OpenedLA, closed: Mesh, names=ALL):
    m = op.mesh
    r = inspect_mesh(m)
    assert sorted(op.loops) == sorted(names) == sorted(op.info)
    assert list(op.info)[0] == "MV"
    assert len(r.loops) == len(names)
    assert r.n_components == 1 and r.n_nonmanifold_edges == 0 and r.n_nonmanifold_vertices == 0
    assert r.euler_characteristic == 2 - len(names)  # a sphere with one hole per loop
    assert r.n_inconsistent_edges == 0
    # the MV rim is the outer (longest) loop, as 'cardiac-unfold la' expects by default
    assert max(op.info.values(), key=lambda c: c.perimeter_mm).name == "MV"
    # vertices are the input's, in input order; arrays carried; ostium codes on the loops
    sid = m.point_data["source_id"]
    assert sid.dtype == np.int64 and (np.diff(sid) > 0).all()
    on_loop = m.point_data["ostium"] > 0
    np.testing.assert_array_equal(m.V[~on_loop], closed.V[sid[~on_loop]])
    mean_edge = np.mean(np.linalg.norm(closed.V[closed.F[:, 0]] - closed.V[closed.F[:, 1]], axis=1))
    assert np.linalg.norm(m.V[on_loop] - closed.V[sid[on_loop]], axis=1).max() <= 0.76 * mean_edge
    np.testing.assert_array_equal(m.point_data["autolabels"], closed.point_data["autolabels"][sid])
    for nm, c in op.info.items():
        assert (m.point_data["ostium"][op.loops[nm]] == OSTIUM_CODES[nm]).all()
        assert c.code == OSTIUM_CODES[nm] and c.vertices is op.loops[nm]
        assert abs(np.linalg.norm(c.normal) - 1) < 1e-12
    assert int(on_loop.sum()) == sum(lp.size for lp in op.loops.values())


def test_label_cut_of_the_phantom(ph, by_labels):
    _check_opened(by_labels, ph.mesh)
    for nm, c in by_labels.info.items():
        t = _truth(ph, nm)
        # Label mode removes every triangle with a vein vertex, so the rim runs one ring of
        # triangles (≤ 1 edge, 2 mm) outside the phantom's ostium plane: measured 0.9–1.3 mm.
        assert np.linalg.norm(c.centroid - t.center) < 2.0, nm
        assert c.normal @ t.normal > np.cos(np.radians(10)), nm
        assert c.method == ("mv-plane" if nm == "MV" else "labels")
    d = by_labels.to_dict()
    assert set(d["loops"]) == set(ALL) and d["mv_is_longest"]
    assert d["loops"]["LSPV"]["vertices"] == by_labels.loops["LSPV"].tolist()


def test_plane_cut_of_the_phantom_is_exact(ph, mv):
    planes = {n: Plane(o.center, o.normal) for n, o in ph.ostia.items()}
    op = open_la(ph.mesh, planes=planes, mv_plane=mv)
    _check_opened(op, ph.mesh)
    for nm, c in op.info.items():
        t = _truth(ph, nm)
        # Cut at the true plane and the rim snapped onto it: centroid within 0.2 mm (measured
        # ≤ 0.13 mm; polygon vs circle), exactly planar, vein radius within 2 % of the tube's.
        assert np.linalg.norm(c.centroid - t.center) < 0.35, nm
        s = np.abs((op.mesh.V[c.vertices] - t.center) @ t.normal)
        assert s.max() < 1e-9, nm
        assert c.normal @ t.normal > 0.9999
        if nm in ("LSPV", "LIPV", "RSPV", "RIPV"):
            assert abs(c.radius_mm / t.radius_mm - 1) < 0.02, nm


def test_point_cut_of_the_phantom(ph, mv):
    points = {n: o.center + (8.0 if n != "LAA" else 10.0) * o.normal for n, o in ph.ostia.items()}
    op = open_la(ph.mesh, points=points, mv_plane=mv)
    _check_opened(op, ph.mesh)
    for nm in OPENING_NAMES:
        c, t = op.info[nm], ph.ostia[nm]
        # Found by geodesic rings (see test_ostia): measured 1.5–1.9 mm (LAA normal 18° off).
        assert np.linalg.norm(c.centroid - t.center) < 3.0, nm
        assert c.normal @ t.normal > np.cos(np.radians(25)), nm
        assert c.method in ("point", "ring")


def test_mixed_plane_and_point_cuts(ph, mv):
    o = ph.ostia
    op = open_la(ph.mesh, planes={"LAA": Plane(o["LAA"].center, o["LAA"].normal)},
                 points={n: o[n].center + 8 * o[n].normal for n in ("LSPV", "LIPV", "RSPV", "RIPV")},
                 mv_plane=mv)
    assert op.info["LAA"].method == "plane" and op.info["LSPV"].method == "point"
    _check_opened(op, ph.mesh)


def test_automatic_mv_with_a_point_near_the_valve(ph):
    op = open_la(ph.mesh, labels=True, mv_near=ph.mv.center)
    _check_opened(op, ph.mesh)
    c = op.info["MV"]
    # direction from the body centroid to the valve centre, plane at 0.7 of the extent: measured
    # 0.8 mm from the true centre, normal 3.4° off.
    assert np.linalg.norm(c.centroid - ph.mv.center) < 2.5
    assert c.normal @ ph.mv.normal > np.cos(np.radians(8))
    assert c.method == "mv-auto" and op.mv_plane is not None


def test_rigid_motion_moves_the_result_rigidly(ph, mv, by_labels):
    rng = np.random.default_rng(5)  # seeded random rigid transform
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = rng.normal(scale=40.0, size=3)
    moved = ph.mesh.replace(V=ph.mesh.V @ q.T + t)
    op = open_la(moved, labels=True, mv_plane=Plane(mv.point @ q.T + t, mv.normal @ q.T))
    np.testing.assert_array_equal(op.mesh.point_data["source_id"],
                                  by_labels.mesh.point_data["source_id"])
    for nm in ALL:
        np.testing.assert_allclose(op.info[nm].centroid, by_labels.info[nm].centroid @ q.T + t,
                                   atol=1e-6)


def test_plane_region_takes_only_the_part_connected_to_the_cut(ph):
    # The LSPV ostium plane, pushed 2 mm into the vein, also has the far right side of the body
    # beyond it? No: beyond it lie the LSPV and (by its tilt) other bits of the body; only the
    # part whose cut ring is nearest the plane point (the vein) is taken.
    o = ph.ostia["LSPV"]
    reg = plane_region(ph.mesh, Plane(o.center + 2 * o.normal, o.normal))
    lab = ph.mesh.point_data["autolabels"][ph.mesh.F[reg]]
    assert (lab == LASC_LABELS["LSPV"]).mean() > 0.95
    far_plane = Plane(o.center + 2 * o.normal, -o.normal)  # everything else beyond: the body
    assert plane_region(ph.mesh, far_plane).mean() > 0.8


def test_prune_cut_leaves_simple_loops_on_one_piece(ph):
    rng = np.random.default_rng(2)
    keep = rng.random(ph.mesh.n_faces) > 0.03  # scattered single-triangle holes, many touching
    out = prune_cut(ph.mesh.F, keep, ph.mesh.n_vertices)
    assert not (out & ~keep).any()
    kept = ph.mesh.F[out]
    boundary_loops(kept, ph.mesh.n_vertices)  # raises on bowtie vertices
    topo = edge_topology(kept)
    on_b = (topo.face_count[topo.half_to_edge] == 1).reshape(-1, 3)
    assert (on_b.sum(axis=1) <= 1).all()  # no ears left
    assert inspect_mesh(Mesh(ph.mesh.V, kept)).n_components == 1


def test_fill_hole_closes_a_hole_consistently(ph):
    F = ph.mesh.F
    v = 100
    hole = np.any(F == v, axis=1)  # the one-ring of a vertex
    Fk = F[~hole]
    (loop,) = boundary_loops(Fk, ph.mesh.n_vertices)
    T = fill_hole(ph.mesh.V, loop)
    assert T.shape == (loop.size - 2, 3)
    F2 = np.vstack([Fk, T])
    topo = edge_topology(F2)
    assert (topo.face_count == 2).all()
    _, consistent = face_adjacency(F2)
    assert consistent.all()


def test_repairs_are_reported(ph, mv):
    # a stray tetrahedron far away: removed, and the action says so
    tet_V = np.array([[200.0, 0, 0], [201, 0, 0], [200, 1, 0], [200, 0, 1]])
    tet_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]) + ph.mesh.n_vertices
    lab = np.r_[ph.mesh.point_data["autolabels"], np.full(4, 36)]
    m = Mesh(np.vstack([ph.mesh.V, tet_V]), np.vstack([ph.mesh.F, tet_F]),
             point_data={"autolabels": lab})
    op = open_la(m, labels=True, mv_plane=mv)
    # 4 tiny triangles (0.1 % of the area) are a speck: dropped without --keep-largest
    assert any("stray speck" in a for a in op.actions)
    assert op.mesh.point_data["source_id"].max() < ph.mesh.n_vertices


def _with_degenerate_triangle(ph):
    """The closed phantom with one triangle flattened to zero area (a vertex moved onto the
    midpoint of the opposite edge): repair drops it, leaving a 3-vertex hole."""
    V = np.array(ph.mesh.V)
    roof = np.argmin(np.linalg.norm(V[ph.mesh.F].mean(axis=1) - [-5.0, 0.0, 17.5], axis=1))
    a, b, c = ph.mesh.F[roof]  # on the roof, away from every cut
    V[c] = 0.5 * (V[a] + V[b])
    return ph.mesh.replace(V=V)


def test_small_leftover_holes_are_filled(ph, mv):
    op = open_la(_with_degenerate_triangle(ph), labels=True, mv_plane=mv)
    assert sorted(op.loops) == sorted(ALL)
    assert any("zero-area" in a for a in op.actions)
    assert any(a.startswith("filled a 3-vertex hole") for a in op.actions)
    r = inspect_mesh(op.mesh)
    assert len(r.loops) == 6 and r.n_inconsistent_edges == 0


def test_large_unexplained_hole_is_kept_and_warned(ph, mv):
    with pytest.warns(CardiacUnfoldWarning, match="unexplained .* hole"):
        op = open_la(_with_degenerate_triangle(ph), labels=True, mv_plane=mv,
                     fill_holes_below_mm=0.1)
    assert "DEFECT1" in op.loops and op.info["DEFECT1"].code == OSTIUM_CODES["DEFECT"]
    assert list(op.info)[-1] == "DEFECT1"


def test_parsers():
    assert parse_named_point("lspv: 1, 2.5,-3e1")[0] == "LSPV"
    np.testing.assert_allclose(parse_named_point("RIPV:1,2.5,-3e1")[1], [1, 2.5, -30])
    name, pl = parse_named_plane("LAA:0,0,0:0,0,2")
    assert name == "LAA" and np.allclose(pl.normal, [0, 0, 1])
    with pytest.raises(OptionError, match="unknown vein name 'XPV'"):
        parse_named_point("XPV:1,2,3")
    with pytest.raises(OptionError, match="NAME:X,Y,Z"):
        parse_named_point("1,2,3")
    with pytest.raises(OptionError, match="X,Y,Z"):
        parse_named_point("LSPV:1,2")
    with pytest.raises(OptionError, match="NAME:PX,PY,PZ:NX,NY,NZ"):
        parse_named_plane("LSPV:1,2,3")
    with pytest.raises(OptionError, match="zero length"):
        parse_named_plane("LSPV:1,2,3:0,0,0")


def test_errors(ph, mv):
    with pytest.raises(MeshError, match="expected a Mesh"):
        open_la(ph.mesh.V, labels=True)
    with pytest.raises(OptionError, match="say where the veins are"):
        open_la(ph.mesh)
    with pytest.raises(OptionError, match="do not combine"):
        open_la(ph.mesh, labels=True, points={"LSPV": ph.ostia["LSPV"].center})
    with pytest.raises(OptionError, match="unknown vein name"):
        open_la(ph.mesh, points={"PV5": [0, 0, 0]})
    o = ph.ostia["LSPV"]
    with pytest.raises(OptionError, match="both as a plane"):
        open_la(ph.mesh, points={"LSPV": o.center}, planes={"LSPV": Plane(o.center, o.normal)})
    with pytest.raises(LandmarkError, match="no point array 'autolabels'"):
        open_la(ph.mesh.replace(point_data={}), labels=True, mv_plane=mv)
    only_body = ph.mesh.with_point_data(autolabels=np.full(ph.mesh.n_vertices, 36))
    with pytest.raises(LandmarkError, match="none of the vein/appendage labels"):
        open_la(only_body, labels=True, mv_plane=mv)
    with pytest.raises(LandmarkError, match="normal must point from the body into the vein"):
        open_la(ph.mesh, planes={"LSPV": Plane(o.center, -o.normal)}, mv_plane=mv)
    with pytest.raises(LandmarkError, match="no surface on its normal's side"):
        open_la(ph.mesh, planes={"LSPV": Plane(o.center + 200 * o.normal, o.normal)}, mv_plane=mv)
    with pytest.raises(LandmarkError, match="no surface lies beyond the MV plane"):
        open_la(ph.mesh, labels=True, mv_plane=Plane(mv.point + 100 * mv.normal, mv.normal))
    with pytest.raises(LandmarkError, match="MV plane normal must point"):
        open_la(ph.mesh, labels=True, mv_plane=Plane(mv.point, -mv.normal))
    with pytest.raises(LandmarkError, match="mm from the surface"):
        open_la(ph.mesh, points={"LSPV": [300.0, 0, 0]}, mv_plane=mv)
    # The phantom's valve is antero-inferior, 43° from the axis opposite its veins: the automatic
    # plane there runs into the appendage, and says what to do.
    with pytest.raises(LandmarkError, match="no mitral valve found automatically.*--mv-plane"):
        open_la(ph.mesh, labels=True)
    with pytest.raises(OptionError, match="fill_holes_below_mm"):
        open_la(ph.mesh, labels=True, mv_plane=mv, fill_holes_below_mm=-1)


def test_open_or_handled_surfaces_are_refused(ph, mv):
    with pytest.raises(TopologyError, match="already open.*cardiac-unfold la"):
        open_la(phantoms.la(closed=False, edge_mm=3.0).mesh, labels=True)
    import pyvista as pv

    torus = pv.ParametricTorus(ringradius=20, crosssectionradius=8).clean().triangulate()
    F = np.asarray(torus.regular_faces)
    m = Mesh(np.asarray(torus.points), F, point_data={"autolabels": np.full(torus.n_points, 79)})
    with pytest.raises(TopologyError, match="handle"):
        open_la(m, labels=True, mv_plane=mv)

