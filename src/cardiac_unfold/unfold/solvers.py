"""Sparse direct solves ``A X = B`` with one factorization for all right-hand sides.

Two back ends, chosen by measurement (``benchmarks/bench_la_unfold.py``, numbers in
``benchmarks/README.md``):

* ``"pardiso"``: Intel MKL PARDISO through the optional package ``pypardiso`` (extra ``fast``),
  multithreaded, with its parallel METIS nested-dissection ordering. Symmetric positive definite
  systems (the conformal λ = 1 system, Tutte) are factorized by Cholesky from the upper triangle
  (``mtype=2``), others by LU (``mtype=11``). Every call creates a fresh solver, factorizes once,
  solves for both columns and frees the factor (pypardiso would otherwise keep it cached);
  inside :func:`reuse_factorizations` the factor of a matrix is kept and reused for the same
  matrix (same pattern and values, e.g. one Laplacian with other boundary values).
* ``"superlu"``: SciPy's SuperLU, always available, with the ``MMD_AT_PLUS_A`` ordering (several
  times faster than COLAMD on these structurally symmetric matrices) and, for symmetric or
  diagonally dominant systems, diagonal pivoting first (falls back to partial pivoting when the
  residual says so).

``"auto"`` picks PARDISO when it is installed and the system has at least
:data:`PARDISO_MIN_UNKNOWNS` unknowns (below that SuperLU is faster because it has no threading
and library set-up cost), SuperLU otherwise.
"""

from __future__ import annotations

import contextlib
import functools
import glob
import hashlib
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.errors import CardiacUnfoldError, OptionError, TopologyError, require

SOLVERS = ("auto", "pardiso", "superlu")
#: below this many unknowns SuperLU beats PARDISO on this project's systems (measured)
PARDISO_MIN_UNKNOWNS = 30_000
#: relative residual above which a solve is redone with a safer setting (and finally rejected)
RESIDUAL_TOL = 1e-8


@dataclass(frozen=True)
class SparseSolve:
    """Solution of ``A X = B``.

    Attributes
    ----------
    X : (n, k) float64
    solver : str
        ``"pardiso-cholesky"``, ``"pardiso-lu"``, ``"pardiso-lu-matching"``, ``"superlu-mmd-diag"``
        or ``"superlu-mmd-pivot"``.
    factorization_s, solve_s : float, seconds
        Wall time of the factorization (ordering, symbolic and numeric) and of the solves.
    residual : float
        ``‖A X − B‖_F / ‖B‖_F``.
    """

    X: np.ndarray
    solver: str
    factorization_s: float
    solve_s: float
    residual: float


def _pypardiso():
    """Import pypardiso, telling it where ``libmkl_rt`` is when it sits in this environment.

    Without ``PYPARDISO_MKL_RT`` pypardiso looks for the library with a recursive glob over
    ``sys.prefix`` on every ``PyPardisoSolver()`` (0.5-0.7 s each, on import too); a direct look
    in ``<prefix>/lib`` finds the pip-installed MKL in microseconds.
    """
    if "PYPARDISO_MKL_RT" not in os.environ:
        found = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
        if found:
            os.environ["PYPARDISO_MKL_RT"] = found[0]
    return require("pypardiso", "fast", "the PARDISO solver")


@functools.lru_cache(maxsize=1)
def pardiso_available() -> bool:
    """Whether pypardiso and its MKL library can be loaded (checked once per process)."""
    try:
        _pypardiso().PyPardisoSolver()
    except (ImportError, OSError, CardiacUnfoldError):
        return False
    return True


def _fro(M: np.ndarray) -> float:
    """Frobenius norm by an element-wise sum: no BLAS call (``np.linalg.norm`` of an (n, 2) array
    is a BLAS dot, whose threads spin for milliseconds on a busy machine: 7 ms at 100k rows)."""
    return float(np.sqrt(np.einsum("ij,ij->", M, M)))


def _residual(A: sp.csr_matrix, X: np.ndarray, B: np.ndarray, upper: bool) -> float:
    nb = _fro(B)
    AX = A @ X
    if upper:  # A holds the upper triangle of a symmetric matrix
        AX += A.T @ X - A.diagonal()[:, None] * X
    r = _fro(AX - B)
    return r / nb if nb > 0 else r


#: factors kept inside reuse_factorizations(): key -> PyPardisoSolver (None outside)
_KEPT: dict | None = None
#: at most this many factors kept at once (the oldest freed first)
MAX_KEPT = 2


@contextlib.contextmanager
def reuse_factorizations():
    """Inside this block a PARDISO factorization is kept and reused by every :func:`solve` of the
    same matrix (same shape, pattern and values, compared by digest; the last
    :data:`MAX_KEPT` matrices): one factorization for several solves of one Laplacian with
    other boundary values. The factors are freed on leaving the outermost block."""
    global _KEPT
    outer = _KEPT is not None
    if not outer:
        _KEPT = {}
    try:
        yield
    finally:
        if not outer:
            kept, _KEPT = _KEPT, None
            for s in kept.values():
                s.free_memory(everything=False)


def _digest(M: sp.csr_matrix, *extra) -> str:
    h = hashlib.blake2b(repr((M.shape, *extra)).encode(), digest_size=16)
    for a in (M.indptr, M.indices, M.data):
        h.update(np.ascontiguousarray(a).view(np.uint8))
    return h.hexdigest()


def _full_from_upper(U: sp.csr_matrix) -> sp.csr_matrix:
    return (U + sp.triu(U, k=1, format="csr").T).tocsr()


def _pardiso(A: sp.csr_matrix, B: np.ndarray, symmetric: bool, matching: bool = False, upper=False):
    M = A if (upper or not symmetric) else sp.triu(A, format="csr")
    M.sort_indices()
    key = None if _KEPT is None else _digest(M, symmetric, matching)
    name = (
        "pardiso-cholesky" if symmetric else ("pardiso-lu-matching" if matching else "pardiso-lu")
    )
    if key is not None and key in _KEPT:
        t0 = time.perf_counter()
        X = _KEPT[key].solve(M, np.asfortranarray(B))
        return X, name, 0.0, time.perf_counter() - t0
    s = _pypardiso().PyPardisoSolver(mtype=2 if symmetric else 11)
    # iparm(1)=1: our settings; (2)=3: parallel nested dissection (METIS); (24)=1: two-level
    # parallel factorization; pivot perturbation 1e-13 (LU) / 1e-8. Scaling and weighted matching
    # (11, 13) only on the retry: our LU systems are close to diagonally dominant and do not need
    # them (measured: 10-20 % faster factorization, 2x faster solve at 400k).
    s.set_iparm(1, 1)
    s.set_iparm(2, 3)
    s.set_iparm(10, 8 if symmetric else 13)
    s.set_iparm(11, int(matching))
    s.set_iparm(13, int(matching))
    s.set_iparm(24, 1)
    t0 = time.perf_counter()
    kept = False
    try:
        s.factorize(M)
        t1 = time.perf_counter()
        X = s.solve(M, np.asfortranarray(B))
        t2 = time.perf_counter()
        if key is not None and np.isfinite(X).all():
            while len(_KEPT) >= MAX_KEPT:
                _KEPT.pop(next(iter(_KEPT))).free_memory(everything=False)
            _KEPT[key] = s
            kept = True
    finally:
        if not kept:
            s.free_memory(everything=False)
    return X, name, t1 - t0, t2 - t1


def _superlu(A: sp.csr_matrix, B: np.ndarray, diag_pivot: bool):
    from scipy.sparse.linalg import splu

    Ac = A.tocsc()
    opts = {"SymmetricMode": True} if diag_pivot else {}
    t0 = time.perf_counter()
    lu = splu(
        Ac, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0 if diag_pivot else 1.0, options=opts
    )
    t1 = time.perf_counter()
    X = lu.solve(np.ascontiguousarray(B))
    t2 = time.perf_counter()
    return X, ("superlu-mmd-diag" if diag_pivot else "superlu-mmd-pivot"), t1 - t0, t2 - t1


def solve(
    A: sp.csr_matrix,
    B: np.ndarray,
    *,
    symmetric: bool = False,
    solver: str = "auto",
    storage: str = "full",
) -> SparseSolve:
    """Solve ``A X = B`` with one factorization of ``A``.

    Parameters
    ----------
    A : (n, n) sparse matrix, float64
        Both triangles (``storage="full"``) or, for a symmetric ``A``, only the upper triangle
        with the diagonal (``storage="upper"``: what Cholesky reads; half the assembly).
    B : (n,) or (n, k) float64
    symmetric : bool
        ``A`` is symmetric positive definite: Cholesky (PARDISO) or symmetric-mode SuperLU.
    solver : {"auto", "pardiso", "superlu"}
    storage : {"full", "upper"}

    Returns
    -------
    SparseSolve

    Raises
    ------
    OptionError
        Unknown ``solver``.
    MissingDependencyError
        ``solver="pardiso"`` without pypardiso installed (extra ``fast``).
    TopologyError
        No setting solved the system: a factorization found it exactly singular (e.g. a part of
        the mesh not connected to any fixed vertex), or every solution left a relative residual
        above :data:`RESIDUAL_TOL` (numerically singular or too ill-conditioned, e.g. slivers
        whose cotangent weights are 1e8); the message says which, with the residual reached.
    """
    if solver not in SOLVERS:
        raise OptionError(f"unknown solver {solver!r}; use one of {', '.join(SOLVERS)}")
    if storage not in ("full", "upper") or (storage == "upper" and not symmetric):
        raise OptionError(f"storage {storage!r}: use 'full', or 'upper' for a symmetric matrix")
    upper = storage == "upper"
    A = sp.csr_matrix(A, dtype=np.float64)
    full = None if upper else A
    B = np.asarray(B, dtype=np.float64)
    one = B.ndim == 1
    B2 = B[:, None] if one else B
    n = A.shape[0]
    if solver == "auto":
        solver = "pardiso" if n >= PARDISO_MIN_UNKNOWNS and pardiso_available() else "superlu"
    attempts = []
    if solver == "pardiso":
        if symmetric:
            attempts.append(("pardiso", "cholesky"))
        attempts += [("pardiso", "lu"), ("pardiso", "lu-matching")]  # LU: not SPD after all
    attempts += [("superlu", True), ("superlu", False)]
    fact = slv = 0.0
    last_exc = None
    best = np.inf  # smallest residual any attempt reached
    for kind, flag in attempts:
        if full is None and not (kind == "pardiso" and flag == "cholesky"):
            full = _full_from_upper(A)
        try:
            if kind == "pardiso" and flag == "cholesky":
                X, name, tf, ts = _pardiso(A, B2, True, upper=upper)
            elif kind == "pardiso":
                X, name, tf, ts = _pardiso(full, B2, False, flag == "lu-matching")
            else:
                X, name, tf, ts = _superlu(full, B2, flag)
        except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
            last_exc = exc
            continue
        except Exception as exc:  # PyPardisoError and friends
            if type(exc).__name__ != "PyPardisoError":
                raise
            last_exc = exc
            continue
        fact += tf
        slv += ts
        res = _residual(A, X, B2, upper) if np.isfinite(X).all() else np.inf
        if res <= RESIDUAL_TOL:
            return SparseSolve(X[:, 0] if one else X, name, fact, slv, res)
        best = min(best, res)
        last_exc = None
    if np.isfinite(best):  # solutions were found, none accurate: ill-conditioned, not singular
        raise TopologyError(
            "the linear system of the parameterization is too ill-conditioned to solve"
            f" accurately: the best relative residual reached is {best:.1e} (> {RESIDUAL_TOL:g});"
            " the mesh probably has near-degenerate (sliver) triangles or a part barely attached"
            " to the rest; run cardiac-unfold info on the mesh and repair it"
        )
    detail = f" ({last_exc})" if last_exc is not None else ""
    raise TopologyError(
        f"the linear system of the parameterization is singular{detail}: some part of the mesh is"
        " not connected to the fixed boundary, or it has degenerate triangles; run"
        " cardiac-unfold info on the mesh and repair it"
    )


__all__ = ["SOLVERS", "SparseSolve", "solve", "pardiso_available", "PARDISO_MIN_UNKNOWNS",
           "reuse_factorizations"]
