"""Survey of linear solvers on the LA-unfold system (where the time of a large unfold goes).

Not a test: run by hand and record the table in ``benchmarks/README.md`` ("Solver survey").

Builds the interior system of ``unfold_la`` (``cardiac_unfold.unfold.la._directed_weights`` and
``_assemble``, the rim on the unit circle) on the hemisphere of ``bench_la_unfold.py`` and solves
it for both columns (u, v) with

* PARDISO (pypardiso/MKL), phase by phase: analysis (METIS ordering + symbolic factorization),
  numeric factorization, solve; and the analysis again with METIS's own permutation handed back
  as a user ordering (``iparm(5) = 1``), which measures the symbolic part alone, i.e. the floor of
  any faster ordering;
* SuperLU (SciPy, ``MMD_AT_PLUS_A``);
* CHOLMOD (scikit-sparse, supernodal Cholesky, AMD and METIS-free default ordering), for the
  symmetric (λ = 1) system, if installed (``apt-get install libsuitesparse-dev``, ``pip install
  scikit-sparse``);
* pyamg (ruge_stuben and smoothed aggregation, CG for λ = 1, BiCGStab otherwise), if installed;
* AMGCL (``pyamgcl``, OpenMP), if installed (it builds from source and needs Boost headers:
  ``apt-get install libboost-dev``, ``pip install pybind11 wheel``, ``pip install
  --no-build-isolation pyamgcl``).

Every iterative solve runs to a relative residual of 1e-10 (then checked); each row prints the
residual it reached ``‖A X − B‖ / ‖B‖``.

Usage::

    python benchmarks/bench_solvers.py --vertices 100000 1000000 --lam 1
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_la_unfold import hemisphere  # noqa: E402

TOL = 1e-10


def system(n_vertices: int, lam: float):
    from cardiac_unfold.mesh import topology
    from cardiac_unfold.unfold import la

    V, F = hemisphere(int(round(1.14 * n_vertices)))  # as bench_la_unfold: the rings give ~12 % fewer
    rim = topology.boundary_loops(F, V.shape[0])[0]
    t = np.linspace(0.0, 2.0 * np.pi, rim.size, endpoint=False)
    w, spd = la._directed_weights(V, F, lam, "desbrun")
    A, b, _ = la._assemble(V.shape[0], F, w, rim, np.c_[np.cos(t), np.sin(t)], upper=False)
    return V.shape[0], A.tocsr(), b, spd


def _res(A, X, b) -> float:
    return float(np.linalg.norm(A @ X - b) / np.linalg.norm(b))


def pardiso(A, b, spd):
    import scipy.sparse as sp

    from cardiac_unfold.unfold.solvers import _pypardiso

    pyp = _pypardiso()
    M = sp.triu(A, format="csr") if spd else A.copy()
    M.sort_indices()
    n = M.shape[0]
    out = {}

    def phases(perm=None):
        s = pyp.PyPardisoSolver(mtype=2 if spd else 11)
        for k, v in {1: 1, 2: 3, 10: 8 if spd else 13, 11: 0, 13: 0, 24: 1}.items():
            s.set_iparm(k, v)
        s.set_iparm(5, 2 if perm is None else 1)  # 2: return the permutation; 1: use ours
        s.perm = np.zeros(n, np.int32) if perm is None else perm
        t = {}
        for phase, name, rhs in ((11, "analysis", None), (22, "numeric", None), (33, "solve", b)):
            s.set_phase(phase)
            t0 = time.perf_counter()
            X = s._call_pardiso(M, np.asfortranarray(rhs if rhs is not None else np.zeros((n, 1))))
            t[name] = time.perf_counter() - t0
        p = s.perm.copy()
        s.free_memory(everything=True)
        return t, X, p

    t, X, perm = phases()
    out["pardiso (METIS)"] = (t, _res(A, X, b))
    t2, X2, _ = phases(perm.astype(np.int32))
    out["pardiso (given ordering)"] = (t2, _res(A, X2, b))
    return out


def superlu(A, b):
    from scipy.sparse.linalg import splu

    t0 = time.perf_counter()
    lu = splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A")
    t1 = time.perf_counter()
    X = lu.solve(np.ascontiguousarray(b))
    t2 = time.perf_counter()
    return {"superlu (MMD_AT_PLUS_A)": ({"factorization": t1 - t0, "solve": t2 - t1}, _res(A, X, b))}


def cholmod_rows(A, b, spd):
    if not spd:
        return {}
    try:
        from sksparse.cholmod import cholesky
    except ImportError:
        return {}
    Ac = A.tocsc()
    t0 = time.perf_counter()
    f = cholesky(Ac)
    t1 = time.perf_counter()
    X = f(b)
    t2 = time.perf_counter()
    return {"cholmod (default ordering)": ({"factorization": t1 - t0, "solve": t2 - t1}, _res(A, X, b))}


def pyamg_rows(A, b, spd):
    try:
        import pyamg
    except ImportError:
        return {}
    out = {}
    for name, make in (
        ("pyamg ruge_stuben", lambda: pyamg.ruge_stuben_solver(A, max_coarse=500)),
        ("pyamg smoothed_aggregation", lambda: pyamg.smoothed_aggregation_solver(A, max_coarse=500)),
    ):
        t0 = time.perf_counter()
        ml = make()
        t1 = time.perf_counter()
        X = np.column_stack(
            [ml.solve(b[:, k], tol=TOL, accel="cg" if spd else "bicgstab", maxiter=300) for k in (0, 1)]
        )
        t2 = time.perf_counter()
        out[name] = ({"setup": t1 - t0, "solve": t2 - t1}, _res(A, X, b))
    return out


def amgcl_rows(A, b, spd):
    try:
        import pyamgcl
    except ImportError:
        return {}
    out = {}
    for coarsening, relax in (("smoothed_aggregation", "spai0"), ("ruge_stuben", "spai0")):
        t0 = time.perf_counter()
        P = pyamgcl.amg(A, {"coarsening.type": coarsening, "relax.type": relax})
        S = pyamgcl.solver(P, {"type": "cg" if spd else "bicgstab", "tol": TOL, "maxiter": 300})
        t1 = time.perf_counter()
        X = np.column_stack([S(np.ascontiguousarray(b[:, k])) for k in (0, 1)])
        t2 = time.perf_counter()
        out[f"amgcl {coarsening}/{relax}"] = ({"setup": t1 - t0, "solve": t2 - t1}, _res(A, X, b))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--vertices", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--lam", type=float, default=1.0)
    ap.add_argument("--skip", nargs="*", default=[], help="superlu, cholmod, pyamg, amgcl")
    args = ap.parse_args(argv)
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} {os.cpu_count()} cores, λ = {args.lam:g}")
    for nv in args.vertices:
        n, A, b, spd = system(nv, args.lam)
        print(f"\n{n} vertices, {A.shape[0]} unknowns, {A.nnz} non-zeros, SPD: {spd}")
        rows = pardiso(A, b, spd)
        if "superlu" not in args.skip:
            rows |= superlu(A, b)
        if "cholmod" not in args.skip:
            rows |= cholmod_rows(A, b, spd)
        if "pyamg" not in args.skip:
            rows |= pyamg_rows(A, b, spd)
        if "amgcl" not in args.skip:
            rows |= amgcl_rows(A, b, spd)
        for name, (t, res) in rows.items():
            parts = ", ".join(f"{k} {v:.3f}" for k, v in t.items())
            print(f"  {name:32s} total {sum(t.values()):7.3f} s  ({parts})  residual {res:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
