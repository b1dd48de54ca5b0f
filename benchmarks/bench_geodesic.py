"""Benchmark the geodesic analysis: 50 landmarks on a ~100k-vertex LA, geodesic (3D) against map
(2D) distance for all 1225 pairs, with the best-fit line and Pearson's R.

Target (issue 6): ≤ 5 s, the unfold already in memory.

Run from the repository root::

    .venv/bin/python benchmarks/bench_geodesic.py                 # phantom LA, ~100k vertices
    .venv/bin/python benchmarks/bench_geodesic.py --repeat 5 --exact-pairs 50

The ~100k-vertex LA is the LA phantom (``phantoms.la``, open at the MV, veins and appendage) at
0.86 mm edges, unfolded by ``unfold_la``, then midpoint-subdivided twice together with its map
(the map is affine per triangle, so the subdivided map is exact). When ``../shared/data`` is
present, LASC'13 b002 (``gt_std_mesh.vtp``, 11k vertices) subdivided twice (181k vertices) is
timed too.

What is timed (``analysis``): choosing 50 landmarks by farthest-point sampling, building
:class:`cardiac_unfold.metrics.geodesic.HeatGeodesics` (Laplacian, mass, gradient and divergence
operators), the heat method from all 50 sources (one factorization of each of its two systems,
50 right-hand sides) and :func:`compare_distances` (2D distances, fit). Best and median wall
clock of ``--repeat`` runs and the best CPU time of the process (all threads). ``--exact-pairs``
times that many exact edge-flip geodesics (potpourri3d) for comparison.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np


def _time(fn, repeat: int):
    fn()  # warm-up (imports, MKL start-up)
    ts, cpu = [], []
    out = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(ts), statistics.median(ts), min(cpu), out


def _subdivided_unfold(mesh, levels: int):
    from cardiac_unfold.metrics.textures import subdivide
    from cardiac_unfold.unfold.la import unfold_la

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = unfold_la(mesh)
    return subdivide(res.V, res.F, res.uv, levels=levels)


def analysis(V, F, uv, k: int):
    from cardiac_unfold.metrics.geodesic import (
        HeatGeodesics,
        compare_distances,
        farthest_point_sampling,
    )

    lm = farthest_point_sampling(V, k)
    hg = HeatGeodesics(V, F)
    D = hg.pairwise(lm)
    return compare_distances(V, F, uv, lm, D3=D), hg.timings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--landmarks", type=int, default=50)
    ap.add_argument(
        "--edge-mm",
        type=float,
        default=0.86,
        help="phantom edge before the two subdivisions (0.86 mm → ~100k vertices)",
    )
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--exact-pairs", type=int, default=0, help="also time this many exact (edge-flip) geodesics"
    )
    args = ap.parse_args(argv)

    from cardiac_unfold import phantoms
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.unfold import solvers

    print(f"# bench_geodesic  {datetime.date.today().isoformat()}  {platform.node()}")
    print(
        f"# {platform.platform()}; {platform.processor() or platform.machine()};"
        f" {os.cpu_count()} logical CPUs; load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"# python {sys.version.split()[0]}, numpy {np.__version__};"
        f" PARDISO {'yes' if solvers.pardiso_available() else 'no'}"
    )
    cases = [("phantom LA", phantoms.la(edge_mm=args.edge_mm).mesh)]
    data = Path(
        os.environ.get(
            "CARDIAC_UNFOLD_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"
        )
    )
    b002 = data / "lasc2013_b002/data/mri/testing/b002/gt_std_mesh.vtp"
    if b002.exists():
        cases.append(("LASC'13 b002", read_mesh(b002)))
    for name, mesh in cases:
        V, F, uv = _subdivided_unfold(mesh, 2)
        best, med, cpu, (cmp, tim) = _time(
            lambda V=V, F=F, uv=uv: analysis(V, F, uv, args.landmarks), args.repeat
        )
        parts = ", ".join(f"{k} {v:.2f}" for k, v in tim.items() if k != "distances_total")
        print(
            f"{name}: {V.shape[0]} vertices, {F.shape[0]} triangles, {args.landmarks} landmarks"
            f" ({cmp.pairs.shape[0]} pairs, R = {cmp.fit.r:.3f}): best {best:.2f} s, median"
            f" {med:.2f} s, CPU {cpu:.2f} s  (target <= 5 s)\n    last run [s]: {parts}"
        )
        if args.exact_pairs:
            from cardiac_unfold.metrics.geodesic import ExactGeodesics

            t0 = time.perf_counter()
            eg = ExactGeodesics(V, F)
            t1 = time.perf_counter()
            a, b = cmp.pairs[: args.exact_pairs].T
            ex = np.array([eg.path_length(cmp.vertices[i], cmp.vertices[j]) for i, j in zip(a, b)])
            t2 = time.perf_counter()
            err = (cmp.d3_mm[: args.exact_pairs] - ex) / ex
            print(
                f"    exact: setup {t1 - t0:.2f} s, {args.exact_pairs} pairs {t2 - t1:.2f} s"
                f" ({(t2 - t1) / args.exact_pairs * 1e3:.0f} ms/pair); heat vs exact: mean"
                f" {err.mean() * 100:+.2f} %, max |.| {np.abs(err).max() * 100:.2f} %"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
