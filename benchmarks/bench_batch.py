"""Cohort throughput: a synthetic LA cohort through ``cardiac-unfold batch``, locally and on Dask.

Writes a cohort of ``--cases`` phantoms (``cardiac_unfold.cohort.synthetic``: random anatomy,
resolution, scaling and scar patches; one broken case in the middle), then runs it

* locally with each ``--workers`` count (1 = in this process, N = N worker processes);
* again without ``--force``: every finished case must be skipped;
* on a Dask ``LocalCluster`` of each ``--workers`` count (one thread per worker process),

checks that every run gives the same summary (all columns but ``seconds`` and ``status``), that
the broken case failed and the rest finished, and compares the group scar-frequency map at the
patch centres with the frequencies put in (binomial SD). Prints a Markdown table.

    .venv/bin/python benchmarks/bench_batch.py --cases 40 --workers 1 2
"""

from __future__ import annotations

import argparse
import platform
import shutil
import time
from pathlib import Path

import numpy as np


def comparable(path):
    from cardiac_unfold.cohort.batch import read_summary

    skip = ("seconds", "cpu_seconds", "status")
    return [{k: v for k, v in r.items() if k not in skip} for r in read_summary(path)]


def busy(res) -> tuple[float, float]:
    """Sums of the cases' own wall and CPU times (s): the work, without start-up and idle time."""
    return (float(sum(r.seconds or 0.0 for r in res.results)),
            float(sum(r.cpu_seconds or 0.0 for r in res.results)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default="out/bench_batch")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--edge-mm", type=float, nargs=2, default=[1.8, 3.0],
                    help="range of the phantoms' mean edge length (mm)")
    ap.add_argument("--options", default=None,
                    help="la options of every case (default: synthetic.OPTIONS, --layout standard)")
    a = ap.parse_args()

    from cardiac_unfold.cohort import read_manifest, run_batch
    from cardiac_unfold.cohort.group import group_maps
    from cardiac_unfold.cohort.synthetic import synthetic_cohort
    from cardiac_unfold.render.cohort import plot_group_maps

    root = Path(a.out)
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    t = time.perf_counter()
    from cardiac_unfold.cohort.synthetic import OPTIONS

    sc = synthetic_cohort(root / "cohort", a.cases, seed=a.seed, broken=(a.cases // 2,),
                          edge_range_mm=tuple(a.edge_mm), options=a.options or OPTIONS)
    t_gen = time.perf_counter() - t
    cases = read_manifest(sc.manifest)
    n_run = len(cases)
    print(f"cohort: {a.cases} cases (seed {a.seed}, edge {a.edge_mm} mm, options"
          f" {a.options or OPTIONS!r}) written in {t_gen:.1f} s; broken: {sc.broken}")
    rows = []
    ref = None
    for w in a.workers:
        out = root / "local"
        res = run_batch(cases, out, jobs=w, force=True)
        summ = comparable(out / "summary.csv")
        ref = ref or summ
        assert summ == ref, "local runs differ"
        assert res.count("failed") == len(sc.broken) and res.count("ok") == n_run - len(sc.broken)
        rows.append(("local", w, res.seconds, 60 * n_run / res.seconds, busy(res)))
        print(f"local, {w} worker(s): {res.seconds:.1f} s, {60 * n_run / res.seconds:.1f} cases/min")
    again = run_batch(cases, root / "local", jobs=max(a.workers))
    assert again.count("skipped") == n_run - len(sc.broken), [r.status for r in again.results]
    print(f"second run: {again.count('skipped')} skipped, {again.count('failed')} failed (the broken"
          f" one, retried) in {again.seconds:.1f} s")
    if not a.no_dask:
        import dask
        from distributed import LocalCluster

        # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which makes these cases
        # cost 2.5x the CPU (docs/cohorts.md); unset it, and give numba one thread like the
        # local workers
        env = "distributed.nanny.pre-spawn-environ"
        for w in a.workers:
            out = root / f"dask{w}"
            with dask.config.set({f"{env}.MALLOC_TRIM_THRESHOLD_": None,
                                  f"{env}.NUMBA_NUM_THREADS": 1}), LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                              dashboard_address=":0") as cl:
                res = run_batch(cases, out, scheduler=cl.scheduler_address, force=True)
            assert comparable(out / "summary.csv") == ref, "Dask summary differs from the local one"
            rows.append(("dask LocalCluster", w, res.seconds, 60 * n_run / res.seconds, busy(res)))
            print(f"dask, {w} worker(s): {res.seconds:.1f} s, {60 * n_run / res.seconds:.1f} cases/min;"
                  " summary identical to the local one")
    gm = group_maps(root / "local", "scar")
    plot_group_maps(gm, root / "scar_group.png")
    centre, spread = sc.patch_positions(root / "local")
    got = gm.sample("frequency", centre)
    realised = sc.frequency()
    n = gm.n_cases
    print("\n| patch | p put in | realised (k/n) | group map at the centre | binomial SD sqrt(p(1-p)/n) |"
          " |realised - p| / SD | centre spread (side) |")
    print("|---|---|---|---|---|---|---|")
    for p, f, g, s in zip(sc.patches, realised, got, spread.max(axis=1)):
        sd = np.sqrt(p.probability * (1 - p.probability) / n)
        print(f"| {p.name} | {p.probability:.2f} | {f:.3f} ({round(f * n)}/{n}) | {g:.3f} | {sd:.3f} |"
              f" {abs(f - p.probability) / sd:.2f} | {s:.3f} |")
    print(f"\n{platform.platform()}, Python {platform.python_version()}")
    print("\n| runner | workers | wall (s) | cases/min | speed-up vs 1 worker | sum of case wall"
          " times (s) | cases at once (sum / wall) | CPU s per case |")
    print("|---|---|---|---|---|---|---|---|")
    for kind in dict.fromkeys(r[0] for r in rows):
        base = next((r[2] for r in rows if r[0] == kind and r[1] == 1), None)
        for _, w, s, cpm, (b, cpu) in (r for r in rows if r[0] == kind):
            up = f"{base / s:.2f}" if base else ""
            print(f"| {kind} | {w} | {s:.1f} | {cpm:.1f} | {up} | {b:.1f} | {b / s:.2f} |"
                  f" {cpu / max(1, n_run - len(sc.broken)):.2f} |")


if __name__ == "__main__":
    main()
