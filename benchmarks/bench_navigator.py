"""Latency of one LV lead position through the Navigator (one transform, one locator kept ready).

    .venv/bin/python benchmarks/bench_navigator.py [--vertices 6000] [--repeat 5]

Prints the best and median time per position (ms) over batches of single-position calls on the
LV+RV phantom's bull's-eye, with the locator back end that was used.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cardiac_unfold import phantoms
from cardiac_unfold.mapping.locate import bvh_available
from cardiac_unfold.mapping.lv_overlays import Navigator
from cardiac_unfold.unfold.lv import bullseye


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--vertices", type=int, default=6000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    ph = phantoms.lv_rv(n_vertices=a.vertices, seed=1)
    res = bullseye(ph.lv, ph.rv, segments=17, apex_cap=ph.apex_cap_fraction)
    nav = Navigator(res)
    P = ph.lv.V[::20] + 3.0
    for p in P[:20]:
        nav.position(*p)  # warm-up (numba compile)
    per = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        for p in P:
            nav.position(*p)
        per.append((time.perf_counter() - t0) / len(P))
    per = np.asarray(per) * 1e3
    print(f"navigator, {ph.lv.n_vertices} LV vertices, {len(P)} positions x {a.repeat},"
          f" BVH {'yes' if bvh_available() else 'no (KD-tree)'}: best {per.min():.3f} ms,"
          f" median {np.median(per):.3f} ms per position")


if __name__ == "__main__":
    main()
