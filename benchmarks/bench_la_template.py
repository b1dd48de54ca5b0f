"""Benchmark of ``--layout template`` (``unfold_la_template``) on real atria refined to ~100k vertices.

Not a test: run by hand and record the table in ``benchmarks/README.md``. The named real atria
(LASC b002 opened from its labels, Nuñez opened from its labels) are refined by midpoint
subdivision (every triangle into four; the ``ostium`` codes of the loops carried to the new loop
vertices) until they have at least ``--vertices`` vertices, then unfolded onto the template. Times
are wall clock of the whole call (standard layout, area-faithful map, hole flow, circles), best of
``--repeat``, with the flips and the template report, then the stages of the best call (wall
seconds inside each: the standard layout's unfolds, the area-faithful unfold, the grid hole flow,
the round holes, the hole carry) and the line of the target (issue 11: the
template at 100k vertices ≤ 1.5 s), the time at 100k interpolated linearly in the vertex count
between the two cases (or scaled from the one case nearest).

Usage::

    python benchmarks/bench_la_template.py --vertices 60000 --repeat 2
"""

from __future__ import annotations

import argparse
import contextlib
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


#: (module, function) timed as a stage; the module's own name is patched for the call
STAGES = (
    ("cardiac_unfold.unfold.layout", "unfold_la_standard"),
    ("cardiac_unfold.unfold.la", "unfold_la"),
    ("cardiac_unfold.unfold.template", "hole_flow"),
    ("cardiac_unfold.unfold.template", "_round_holes"),
    ("cardiac_unfold.unfold.template", "carry_holes"),
)
TARGET_VERTICES, TARGET_S = 100_000, 1.5


@contextlib.contextmanager
def stage_timers(acc: dict):
    """Time the STAGES (seconds summed per stage into ``acc``) while inside."""
    import importlib

    saved = []
    for mod_name, fn in STAGES:
        mod = importlib.import_module(mod_name)
        orig = getattr(mod, fn)

        def timed(*a, _orig=orig, _key=fn, **k):
            t0 = time.perf_counter()
            try:
                return _orig(*a, **k)
            finally:
                acc[_key] = acc.get(_key, 0.0) + time.perf_counter() - t0

        saved.append((mod, fn, orig))
        setattr(mod, fn, timed)
    try:
        yield acc
    finally:
        for mod, fn, orig in saved:
            setattr(mod, fn, orig)


def at_target(points) -> float:
    """Time at TARGET_VERTICES from (vertices, seconds): linear between the cases around it,
    else scaled in proportion from the nearest."""
    pts = sorted(points)
    for (n0, t0), (n1, t1) in zip(pts, pts[1:]):
        if n0 <= TARGET_VERTICES <= n1:
            return t0 + (t1 - t0) * (TARGET_VERTICES - n0) / max(n1 - n0, 1)
    n, t = min(pts, key=lambda p: abs(p[0] - TARGET_VERTICES))
    return t * TARGET_VERTICES / n


def main() -> None:
    from cardiac_unfold.unfold.template import unfold_la_template

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=60_000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    warnings.simplefilter("ignore", CardiacUnfoldWarning)
    points = []
    for name, m in cases():
        while m.n_vertices < args.vertices:
            m = subdivide(m)
        best = None
        for _ in range(args.repeat):
            with stage_timers({}) as stages:
                t0 = time.perf_counter()
                res, lay = unfold_la_template(m)
                wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, stages)
        err = max(h.centre_error_mm for h in lay.holes)
        print(f"{name}: {m.n_vertices} vertices, best {best[0]:.2f} s, flips {res.n_flipped},"
              f" max centre error {err:.2f} mm, circular "
              f"{sum(h.circular for h in lay.holes)}/{len(lay.holes)}, {lay.construction}")
        # unfold_la's time includes the standard layout's own unfolds: shown as the rest
        st = dict(best[1])
        st["unfold_la (area-faithful)"] = st.pop("unfold_la", 0.0) - st.get("unfold_la_standard", 0.0)
        print("  stages: " + ", ".join(f"{k} {v:.2f} s" for k, v in st.items()))
        points.append((m.n_vertices, best[0]))
    t = at_target(points)
    print(f"target (issue 11): template at {TARGET_VERTICES} vertices <= {TARGET_S} s:"
          f" {t:.2f} s (interpolated) -> {'met' if t <= TARGET_S else 'NOT met'}")


if __name__ == "__main__":
    main()
