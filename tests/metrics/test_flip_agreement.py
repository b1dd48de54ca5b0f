"""One definition of a fold: ``la``'s sidecar ``n_flipped`` and ``metrics`` count the same triangles.

Before, ``la`` counted triangles against the rim's orientation with a degenerate threshold of
1e-12 and ``metrics`` against the majority with 1e-14, so the two could disagree on one map. Both
now call :func:`cardiac_unfold.mesh.geometry.flipped_faces`. The maps here are folded on purpose
(interior vertices pushed across a neighbour after the solve), so the counts are not all zero.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.cli import main
from cardiac_unfold.mesh import read_mesh, topology, write_mesh
from cardiac_unfold.mesh.geometry import degenerate_faces_2d, flipped_faces
from cardiac_unfold.metrics.distortion import distortion
from cardiac_unfold.unfold import la as la_mod


def _independent_count(uv: np.ndarray, F: np.ndarray, rim: np.ndarray) -> int:
    """Folds counted against the orientation of the drawn rim (shoelace of the outer loop),
    written out without the library's kernels: the truth the one definition must agree with."""
    P = uv[rim]
    rim_area = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    a, b, c = uv[F[:, 0]], uv[F[:, 1]], uv[F[:, 2]]
    s = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    zero = np.abs(s) <= 1e-12 * np.abs(s).mean()
    return int(((s * np.sign(rim_area) < 0) & ~zero).sum())


def _fold_after_solve(monkeypatch, n_push: int):
    """Wrap la's solve: after it, push ``n_push`` interior vertices (spread over the mesh, seeded)
    through their first neighbour, which folds part of their fans."""
    real = la_mod._solve_uv

    def folded(V, F, fixed, fixed_uv, **kw):
        uv, res, t, rep, _ = real(V, F, fixed, fixed_uv, **kw)  # _: the 2D areas before the push
        uv = uv.copy()
        bnd = np.zeros(V.shape[0], dtype=bool)
        bnd[topology.boundary_edges(F).ravel()] = True
        bnd[fixed] = True
        rng = np.random.default_rng(16)  # seed: issue 16
        cand = rng.permutation(np.flatnonzero(~bnd))
        used = np.zeros(V.shape[0], dtype=bool)
        k = 0
        for v in cand:
            if k == n_push:
                break
            ring = np.unique(F[(F == v).any(axis=1)])
            if used[ring].any() or bnd[ring].any():
                continue  # keep the pushes apart, away from the rim and the holes
            w = ring[ring != v][0]
            uv[v] = uv[w] + 0.6 * (uv[w] - uv[v])  # across w: its fan turns over there
            used[ring] = True
            k += 1
        return uv, res, t, rep, None  # None: areas unknown, la computes them from the pushed uv

    monkeypatch.setattr(la_mod, "_solve_uv", folded)


@pytest.fixture(scope="module")
def la_mesh(tmp_path_factory):
    ph = phantoms.la(edge_mm=2.5)
    return write_mesh(ph.mesh, tmp_path_factory.mktemp("flips") / "la.vtp")


# the folded maps warn that they are folded (that is the point here)
@pytest.mark.filterwarnings("ignore:.*flipped:cardiac_unfold.mesh.CardiacUnfoldWarning")
@pytest.mark.parametrize("n_push", [0, 6])
@pytest.mark.parametrize("view", ["epi", "endo"])
def test_la_sidecar_and_metrics_count_the_same_folds(la_mesh, tmp_path, monkeypatch, n_push, view):
    _fold_after_solve(monkeypatch, n_push)
    out, js = tmp_path / "u.vtp", tmp_path / "u.json"
    rc = main(["la", str(la_mesh), "-o", str(out), "--json", str(js), "--view", view, "--force"])
    assert rc == 0
    side = json.loads(js.read_text())
    m = read_mesh(out)
    uv = np.asarray(m.point_data["uv"])[:, :2]
    loops = topology.boundary_loops(m.F, m.n_vertices)
    rim = max(loops, key=lambda lp: topology.loop_length(m.V, lp))
    truth = _independent_count(uv, m.F, rim)
    if n_push:
        assert truth >= n_push  # every push folds at least one triangle of its fan
    else:
        assert truth == 0
    assert side["n_flipped"] == truth
    assert distortion(m.V, m.F, uv).n_flipped == truth
    # and the metrics command reads the same number from the same file
    rc = main(["metrics", str(out), "-o", str(tmp_path / "rep")])
    assert rc == 0
    rep = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert rep["distortion"]["n_flipped"] == truth


def test_flipped_faces_default_is_the_boundary_orientation_and_skips_zero_area():
    # a unit square of two triangles, one of them turned over by moving a corner across the
    # diagonal: the total signed area stays that of the rim (Green), so the majority is the rim's
    uv = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]])
    F = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    assert not flipped_faces(uv, F).any()
    moved = uv.copy()
    moved[4] = [0.5, -0.2]  # below the bottom edge: triangle 0 turns over, the others stay
    assert flipped_faces(moved, F).tolist() == [True, False, False, False]
    assert flipped_faces(moved[:, ::-1], F).tolist() == [True, False, False, False]  # mirrored
    on_edge = uv.copy()
    on_edge[4] = [0.5, 0.0]  # on the bottom edge: triangle 0 has zero area, no orientation
    assert degenerate_faces_2d(on_edge, F).tolist() == [True, False, False, False]
    assert not flipped_faces(on_edge, F).any()


def test_a_nearly_degenerate_inverted_triangle_is_no_fold_for_la_nor_metrics():
    # vertex 4 just below the bottom edge: triangle 0 is inverted with |area| 1e-13 of the mean,
    # below the one threshold (1e-12; rounding is ~eps·sqrt(m) of the mean), so it has no
    # orientation. Before, la (1e-12) called it degenerate while metrics (1e-14) counted a fold.
    uv = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1], [0.5, -5e-14]])
    F = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    V = np.c_[uv, np.zeros(5)]
    V[4] = [0.5, 0.3, 0.0]  # a proper triangle in 3D
    assert degenerate_faces_2d(uv, F).tolist() == [True, False, False, False]
    assert not flipped_faces(uv, F).any()
    assert distortion(V, F, uv).n_flipped == 0
    uv[4, 1] = -5e-11  # 1e-10 of the mean: a real (tiny) fold, counted by both
    assert flipped_faces(uv, F).tolist() == [True, False, False, False]
    assert distortion(V, F, uv).n_flipped == 1
