"""Benchmark of the default LA map at both ends of λ on a 100k-vertex LA-like surface.

Not a test: run by hand and record the table in ``benchmarks/README.md``. The surface is the LA
phantom (``phantoms.la(closed=False)``: MV rim, four vein holes, appendage) meshed at about
``--vertices`` vertices; timings are the library's ``LAUnfold.timings`` (``total`` = everything
after the mesh is in memory; ``area_flow`` = the density-equalizing flow of λ < 1), best of
``--repeat`` runs, with the fraction of the wall whose area ratio is in [0.8, 1.25] and the flips.

Usage::

    python benchmarks/bench_la_area.py --vertices 100000 --repeat 3
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.mesh import CardiacUnfoldWarning, geometry
from cardiac_unfold.unfold.la import unfold_la


def _subdivide(m):
    """Midpoint subdivision: every edge gets its midpoint, every triangle becomes four."""
    from cardiac_unfold.mesh import Mesh

    F = m.F
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(E, axis=0, return_inverse=True)
    n = m.n_vertices
    V = np.concatenate([m.V, 0.5 * (m.V[uniq[:, 0]] + m.V[uniq[:, 1]])])
    mf = F.shape[0]
    a, b, c = n + inv[:mf], n + inv[mf : 2 * mf], n + inv[2 * mf :]  # midpoints of 01, 12, 20
    F2 = np.concatenate(
        [np.c_[F[:, 0], a, c], np.c_[a, F[:, 1], b], np.c_[c, b, F[:, 2]], np.c_[a, b, c]]
    )
    return Mesh(V, F2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lams", type=float, nargs="+", default=[1.0, 0.0])
    args = ap.parse_args()
    # the phantom is meshed at ≥ 0.5 mm; reach the size by midpoint subdivision (1 → 4 triangles)
    m = phantoms.la(closed=False, edge_mm=1.7).mesh
    while m.n_vertices < 0.9 * args.vertices:
        m = _subdivide(m)
    print(f"LA phantom: {m.n_vertices} vertices, {m.n_faces} triangles")
    A3 = geometry.face_areas(m.V, m.F)
    for lam in args.lams:
        best = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CardiacUnfoldWarning)
                res = unfold_la(m, lam=lam)
            wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, res)
        wall, res = best
        r = np.abs(geometry.face_areas(res.uv, res.F)) / A3
        within = float(A3[(r >= 0.8) & (r <= 1.25)].sum() / A3.sum())
        t = res.timings
        print(
            f"lambda {lam:g}: best wall {wall:.2f} s (total {t['total']:.2f} s, solve+factor"
            f" {t['factorization'] + t['solve']:.2f} s, assembly {t['assembly']:.2f} s, prepare {t['prepare']:.2f} s, area flow {t['area_flow']:.2f} s),"
            f" within [0.8, 1.25]: {within:.3f}, flips {res.n_flipped}, {res.area_flow}"
        )


if __name__ == "__main__":
    main()
