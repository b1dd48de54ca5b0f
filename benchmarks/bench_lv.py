"""Benchmark the LV bull's-eye: ``bullseye(lv, rv)`` on a ~100k-vertex LV, after loading.

Target (issue 5): ≤ 0.3 s for a 100k-vertex LV once the meshes are in memory.

Run from the repository root::

    .venv/bin/python benchmarks/bench_lv.py     # 100k-vertex phantom (+ real data if present)
    .venv/bin/python benchmarks/bench_lv.py --n 200000 --repeat 7

The LV+RV phantom (``cardiac_unfold.phantoms.lv_rv``) gives the 100k-vertex case; its RV gets the
same sampling density (~47k vertices). Times are wall-clock, best and median of ``--repeat`` runs
(the best is the least disturbed by other processes on a shared machine). The Cobiveco patient
surfaces (6k vertices) are timed too when ``../shared/data`` is present.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def _time(fn, repeat: int) -> tuple[float, float, float]:
    """Best and median wall-clock time and best CPU time of this process (s)."""
    fn()  # warm-up (imports, caches)
    ts, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(ts), statistics.median(ts), min(cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=100_000, help="LV vertex count of the phantom")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    from cardiac_unfold import phantoms
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.unfold.lv import bullseye

    print(f"# bench_lv  {datetime.date.today().isoformat()}  {platform.node()}")
    print(
        f"# {platform.platform()}; {platform.processor() or platform.machine()};"
        f" {os.cpu_count()} logical CPUs; load {os.getloadavg()[0]:.2f}"
    )
    print(f"# python {sys.version.split()[0]}, numpy {np.__version__}")
    ph = phantoms.lv_rv(n_vertices=args.n, seed=0)
    for segments in (16, 17):
        best, med, cpu = _time(lambda s=segments: bullseye(ph.lv, ph.rv, segments=s), args.repeat)
        print(
            f"phantom LV {ph.lv.n_vertices} vertices, RV {ph.rv.n_vertices}, {segments} segments:"
            f" best {best:.3f} s, median {med:.3f} s, CPU {cpu:.3f} s  (target <= 0.3 s)"
        )
    data = Path(
        os.environ.get(
            "CARDIAC_UNFOLD_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"
        )
    )
    geo2 = data / "cobiveco_biv/examples/geo2"
    if geo2.exists():
        lv, rv = read_mesh(geo2 / "heart_endo_lv.ply"), read_mesh(geo2 / "heart_endo_rv.ply")
        best, med, cpu = _time(lambda: bullseye(lv, rv, segments=17), args.repeat)
        print(
            f"cobiveco geo2 LV {lv.n_vertices} vertices, RV {rv.n_vertices}: best {best:.3f} s,"
            f" median {med:.3f} s, CPU {cpu:.3f} s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
