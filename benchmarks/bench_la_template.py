"""Benchmark of ``--layout template`` (``unfold_la_template``) on real atria refined to ~100k vertices.

Not a test: run by hand and record the table in ``benchmarks/README.md``. The named real atria
(LASC b002 opened from its labels, Nuñez opened from its labels) are refined by midpoint
subdivision (every triangle into four; the ``ostium`` codes of the loops carried to the new loop
vertices) until they have at least ``--vertices`` vertices, then unfolded onto the template. Times
are wall clock of the whole call (standard layout, area-faithful map, hole flow, circles), best of
``--repeat``, with the flips and the template report.

Usage::

    python benchmarks/bench_la_template.py --vertices 60000 --repeat 2
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from cardiac_unfold.mesh import CardiacUnfoldWarning, Mesh, read_mesh

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def subdivide(m: Mesh) -> Mesh:
    """Midpoint subdivision; point array ``ostium`` carried where both ends of an edge share it."""
    F = m.F
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(E, axis=0, return_inverse=True)
    n, mf = m.n_vertices, F.shape[0]
    V = np.concatenate([m.V, 0.5 * (m.V[uniq[:, 0]] + m.V[uniq[:, 1]])])
    a, b, c = n + inv[:mf], n + inv[mf : 2 * mf], n + inv[2 * mf :]
    F2 = np.concatenate(
        [np.c_[F[:, 0], a, c], np.c_[a, F[:, 1], b], np.c_[c, b, F[:, 2]], np.c_[a, b, c]]
    )
    pd = {}
    if "ostium" in m.point_data:
        o = np.asarray(m.point_data["ostium"])
        pd["ostium"] = np.concatenate([o, np.where(o[uniq[:, 0]] == o[uniq[:, 1]], o[uniq[:, 0]], 0)])
    return Mesh(V, F2, point_data=pd)


def cases():
    from cardiac_unfold.prepare.cut import open_la
    from cardiac_unfold.prepare.mitral import read_mitral_plane

    b = DATA / "lasc2013_b002/data/mri/testing/b002"
    yield "b002", open_la(read_mesh(b / "gt_noclip_mesh.vtp"), labels=True,
                          mv_plane=read_mitral_plane(b / "mitralplane.csv")).mesh
    rel = DATA / "la_pvi_gap_nunez/data/output_example/mesh_autolabels.vtp"
    yield "nunez", open_la(read_mesh(rel), labels=True).mesh


def main() -> None:
    from cardiac_unfold.unfold.template import unfold_la_template

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=60_000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    warnings.simplefilter("ignore", CardiacUnfoldWarning)
    for name, m in cases():
        while m.n_vertices < args.vertices:
            m = subdivide(m)
        best = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res, lay = unfold_la_template(m)
            wall = time.perf_counter() - t0
            best = wall if best is None else min(best, wall)
        err = max(h.centre_error_mm for h in lay.holes)
        print(f"{name}: {m.n_vertices} vertices, best {best:.2f} s, flips {res.n_flipped},"
              f" max centre error {err:.2f} mm, circular "
              f"{sum(h.circular for h in lay.holes)}/{len(lay.holes)}")


if __name__ == "__main__":
    main()
