"""The default angle-faithful map: intrinsic Delaunay weights and the local fold repair."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import Delaunay

from cardiac_unfold.errors import MissingDependencyError
from cardiac_unfold.mesh import CardiacUnfoldWarning, geometry, read_mesh, topology
from cardiac_unfold.mesh.checks import repair
from cardiac_unfold.unfold import harmonic
from cardiac_unfold.unfold.la import unfold_la


def _flat_disc(seed: int, n: int = 300):
    """Flat irregular disc (radius 10 mm): 40-gon rim and jittered interior, Delaunay, CCW."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(40) / 40
    pts = rng.uniform(-9, 9, (3 * n, 2))
    pts = pts[np.linalg.norm(pts, axis=1) < 9.0][:n]
    P = np.r_[np.c_[np.cos(t), np.sin(t)] * 10, pts]
    F = Delaunay(P).simplices.astype(np.int64)
    a = geometry.face_areas(P, F)
    F[a < 0] = F[a < 0][:, ::-1]
    return P, F, np.arange(40)


@pytest.mark.parametrize("intrinsic", [False, True])
def test_laplacians_have_linear_precision(intrinsic):
    if intrinsic:
        pytest.importorskip("robust_laplacian")
    P, F, rim = _flat_disc(3)
    V = np.c_[P, np.zeros(len(P))]
    L, kind = harmonic.intrinsic_laplacian(V, F, intrinsic=intrinsic)
    assert kind == ("intrinsic-delaunay" if intrinsic else "cotangent")
    if intrinsic:  # every off-diagonal entry is −w_ij with w_ij ≥ 0 (Delaunay), up to rounding
        off = L - sp.diags(L.diagonal())
        assert off.data.max() <= 1e-12 * np.abs(L.diagonal()).max()
    # L x = 0 on interior vertices for the flat coordinates (linear precision of any triangulation
    # of the flat metric): residual at rounding level for 10 mm coordinates
    interior = np.setdiff1d(np.arange(len(P)), rim)
    assert np.abs((L @ P)[interior]).max() < 1e-9


def test_intrinsic_weights_without_the_package(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake(name, *a, **k):
        if name == "robust_laplacian":
            raise ImportError("no")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    P, F, _ = _flat_disc(3)
    with pytest.raises(MissingDependencyError, match="pip install robust-laplacian"):
        harmonic.intrinsic_laplacian(np.c_[P, np.zeros(len(P))], F, intrinsic=True)


def test_repair_puts_a_displaced_vertex_back_exactly():
    # The flat mesh mapped onto itself, then one interior vertex thrown outside its star: its
    # triangles fold. The repair re-solves with the mean-value weights of the flat mesh, which
    # reproduce it (linear precision), so the vertex returns to where it was (rounding only).
    P, F, rim = _flat_disc(5)
    V = np.c_[P, np.zeros(len(P))]
    uv = P.copy()
    i = int(np.argmin(np.linalg.norm(P - [1.0, 1.0], axis=1)))
    uv[i] = [8.5, -3.0]
    assert harmonic.folded(uv, F).sum() > 0
    rep = harmonic.repair_folds(V, F, uv, rim)
    assert rep.n_folded_before > 0 and rep.n_folded_after == 0 and rep.rounds >= 1
    np.testing.assert_allclose(rep.uv, P, atol=1e-9)


def test_repair_does_nothing_without_folds_and_never_moves_held_vertices():
    P, F, rim = _flat_disc(6)
    V = np.c_[P, np.zeros(len(P))]
    rep = harmonic.repair_folds(V, F, P, rim)
    assert (rep.n_folded_before, rep.rounds, rep.n_vertices) == (0, 0, 0)
    uv = P.copy()
    uv[rim[:3]] += 0.0  # held
    uv[50] = [30.0, 30.0]
    rep = harmonic.repair_folds(V, F, uv, rim)
    np.testing.assert_array_equal(rep.uv[rim], P[rim])


# ---------------------------------------------------------------------------------------------
# real data: the shape-cohort LAs fold with the mesh's cotangent weights (6-10 triangles each)
LSPRIOR = [f"lsprior_la_shapes/LA_with_fibers_{i}.vtk" for i in range(1, 6)]
OPEN_REAL = [
    *LSPRIOR,
    "pyansys_heart_la/la_endo.vtk",
    "vampy_lasc_b003/models/atrium/atrium.vtp",
    "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp",
    "sum_tobon_gomez/atlas/affine_average_clipped_shortpvs.vtk",
]


def _open_real(shared_data, rel):
    m = read_mesh(shared_data(rel))
    if len(np.unique(topology.connected_face_components(m.F, m.n_vertices))) > 1:
        m = repair(m, keep_largest=True).mesh  # LA_with_fibers_3: a stray one-triangle piece
    return m


@pytest.mark.parametrize("rel", OPEN_REAL)
@pytest.mark.parametrize("boundary", ["square", "disc"])
def test_default_map_of_every_open_real_atrium_is_fold_free(shared_data, rel, boundary):
    m = _open_real(shared_data, rel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CardiacUnfoldWarning)  # zero-area rim ears on the square
        res = unfold_la(m, boundary=boundary)
    assert res.method == "harmonic" and res.n_flipped == 0


def test_cotangent_weights_do_fold_the_cohort_shapes(shared_data):
    # the measurement the default answers: the paper's method folds these meshes
    m = _open_real(shared_data, LSPRIOR[0])
    with pytest.warns(CardiacUnfoldWarning, match="flipped"):
        res = unfold_la(m, method="desbrun", boundary="disc")
    assert res.n_flipped > 0
