"""Benchmark of the LA unfold (``cardiac_unfold.unfold.la.unfold_la``) on hemispheres.

Not a test: run by hand (``make bench``) and record the table in ``benchmarks/README.md``.

For each size the hemisphere is generated once (regular rings in the Lambert equal-area disc,
Delaunay-triangulated and lifted onto the sphere: near-uniform triangles, fast to build at 1M),
saved to a temporary ``.npz``, and every case runs in a fresh Python process, so that each
factorization is fresh (no solver caching) and the peak memory (``ru_maxrss``) is the case's own.
Timings are the ``LAUnfold.timings`` of the library: ``prepare`` (checks, repairs, boundary
loops), ``assembly`` (weights and the sparse system), ``factorization``, ``solve``, ``total``
(everything after the mesh is in memory: the unfold "after loading"), and beside them the CPU
seconds of the unfold (``time.process_time``, all threads: PARDISO's are included). The last
lines print the size targets of issue 16 (100k vertices ≤ 0.4 s, 1M ≤ 6 s after loading) against
the measured totals and their stage split. ``igl.harmonic`` (libigl, optional ``bench`` extra)
solves the same fixed-boundary harmonic problem when importable, here or in ``--igl-python``.

Usage::

    python benchmarks/bench_la_unfold.py                       # 10k, 100k, 400k, 1M; λ = 1, 0.5
    python benchmarks/bench_la_unfold.py --sizes 10000 100000 --lams 1
    python benchmarks/bench_la_unfold.py --igl-python /tmp/igl-venv/bin/python --json out.json
    python benchmarks/bench_la_unfold.py --repeat 3        # best of 3 on a busy machine
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RADIUS_MM = 20.0


def hemisphere(n_vertices: int, radius_mm: float = RADIUS_MM) -> tuple[np.ndarray, np.ndarray]:
    """About ``n_vertices`` on the upper unit hemisphere × radius, outward faces, rim at z = 0."""
    from scipy.spatial import Delaunay

    # Lambert azimuthal equal-area disc of the hemisphere: radius √2, area 2π. Rings of spacing
    # h with ~2πr/h points each give ≈ 2π / (h² √3/2) vertices.
    h = np.sqrt(2.0 * np.pi / n_vertices * 2.0 / np.sqrt(3.0))
    nr = max(2, int(np.ceil(np.sqrt(2.0) / h)))
    pts = [np.zeros((1, 2))]
    for k in range(1, nr + 1):
        r = np.sqrt(2.0) * k / nr
        m = max(6, int(round(2.0 * np.pi * r / h)))
        t = 2.0 * np.pi * (np.arange(m) + (0.5 if k % 2 else 0.0)) / m
        pts.append(np.c_[r * np.cos(t), r * np.sin(t)])
    P = np.concatenate(pts)
    F = Delaunay(P).simplices.astype(np.int64)
    rho = np.linalg.norm(P, axis=1)
    phi = 2.0 * np.arcsin(np.clip(rho / 2.0, 0.0, 1.0))  # polar angle
    th = np.arctan2(P[:, 1], P[:, 0])
    V = radius_mm * np.c_[np.sin(phi) * np.cos(th), np.sin(phi) * np.sin(th), np.cos(phi)]
    V[-m:, 2] = 0.0  # the outer ring is the equator exactly
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    F[inward] = F[inward][:, ::-1]
    return V, F


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def run_case(path: str, lam: float, solver: str) -> dict:
    """One unfold in this process (called in a child); returns its numbers."""
    import warnings

    from cardiac_unfold.mesh import Mesh
    from cardiac_unfold.unfold.la import unfold_la

    d = np.load(path)
    mesh = Mesh(d["V"], d["F"])
    base = _peak_rss_mb()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        c0 = time.process_time()
        res = unfold_la(mesh, boundary="disc", lam=lam, solver=solver, start_xyz=(RADIUS_MM, 0, 0))
        cpu = time.process_time() - c0
        wall = time.perf_counter() - t0
    V = mesh.V
    ref = V[:, :2] / (RADIUS_MM + V[:, 2:3])  # stereographic projection (λ = 1 limit)
    a = np.arctan2(V[res.start_vertex, 1], V[res.start_vertex, 0])
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    err = float(np.abs(res.uv / res.scale - ref @ rot.T).max())
    return {
        "n_vertices": mesh.n_vertices,
        "n_faces": mesh.n_faces,
        "lam": lam,
        "solver": res.solver,
        "timings_s": dict(res.timings),
        "wall_s": wall,
        "cpu_s": cpu,
        "n_flipped": res.n_flipped,
        "stereo_err": err,
        "rss_before_mb": base,
        "peak_rss_mb": _peak_rss_mb(),
    }


def run_igl(path: str) -> dict:
    """igl.harmonic on the same mesh with the rim on the unit circle by angle (child process)."""
    import igl

    d = np.load(path)
    V, F = d["V"], d["F"]
    b = np.flatnonzero(V[:, 2] == 0.0)
    bc = V[b, :2] / RADIUS_MM
    base = _peak_rss_mb()
    t0 = time.perf_counter()
    igl.harmonic(V, F, b, bc, 1)
    t = time.perf_counter() - t0
    return {"igl_harmonic_s": t, "rss_before_mb": base, "peak_rss_mb": _peak_rss_mb()}


def _child(python: str, args: list[str]) -> dict | None:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run([python, __file__, *args], capture_output=True, text=True, env=env)
    if p.returncode != 0:
        print(
            p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "child failed",
            file=sys.stderr,
        )
        return None
    return json.loads(p.stdout.strip().splitlines()[-1])


def _has_igl(python: str) -> bool:
    return subprocess.run([python, "-c", "import igl"], capture_output=True).returncode == 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 400_000, 1_000_000])
    ap.add_argument("--lams", type=float, nargs="+", default=[1.0, 0.5])
    ap.add_argument("--solver", default="auto", choices=("auto", "pardiso", "superlu"))
    ap.add_argument(
        "--igl-python",
        default=sys.executable,
        help="interpreter with libigl for the igl.harmonic column (default: this one)",
    )
    ap.add_argument("--no-igl", action="store_true")
    ap.add_argument("--json", default=None, help="write all numbers to this file")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="fresh-process runs per case; the fastest (by total) is kept (shared machine)",
    )
    ap.add_argument("--_case", nargs=3, help=argparse.SUPPRESS)
    ap.add_argument("--_igl", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._case:
        print(json.dumps(run_case(args._case[0], float(args._case[1]), args._case[2])))
        return 0
    if args._igl:
        print(json.dumps(run_igl(args._igl)))
        return 0

    use_igl = not args.no_igl and _has_igl(args.igl_python)
    print(
        f"# {time.strftime('%Y-%m-%d')} {platform.node()} {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}; igl: {use_igl}"
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            t0 = time.perf_counter()
            V, F = hemisphere(int(round(1.14 * n)))  # the rings give ~12 % fewer
            path = os.path.join(tmp, f"hemi_{n}.npz")
            np.savez(path, V=V, F=F)
            print(
                f"hemisphere {n}: {len(V)} vertices, {len(F)} triangles (built in "
                f"{time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
            )
            igl_runs = (
                [_child(args.igl_python, ["--_igl", path]) for _ in range(args.repeat)]
                if use_igl
                else []
            )
            igl_runs = [r for r in igl_runs if r is not None]
            igl_row = min(igl_runs, key=lambda x: x["igl_harmonic_s"]) if igl_runs else None
            for lam in args.lams:
                runs = [
                    _child(sys.executable, ["--_case", path, str(lam), args.solver])
                    for _ in range(max(1, args.repeat))
                ]
                runs = [r for r in runs if r is not None]
                if not runs:
                    continue
                r = min(runs, key=lambda x: x["timings_s"]["total"])
                r["repeats"] = len(runs)
                r["igl"] = igl_row
                rows.append(r)
                t = r["timings_s"]
                print(
                    f"  λ={lam:g}: total {t['total']:.2f} s (prepare {t['prepare']:.2f}, assembly "
                    f"{t['assembly']:.2f}, factorization {t['factorization']:.2f}, solve "
                    f"{t['solve']:.2f}; CPU {r['cpu_s']:.2f} s) {r['solver']}, peak {r['peak_rss_mb']:.0f} MB, "
                    f"flips {r['n_flipped']}, stereo err {r['stereo_err']:.1e}"
                    + (f"; igl.harmonic {igl_row['igl_harmonic_s']:.2f} s" if igl_row else ""),
                    file=sys.stderr,
                )
    cols = [
        "vertices",
        "λ",
        "solver",
        "prepare s",
        "assembly s",
        "factorization s",
        "solve s",
        "total s",
        "CPU s",
        "peak RSS MB",
        "igl.harmonic s",
        "flips",
        "max err vs stereographic",
    ]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        t = r["timings_s"]
        conformal = r["lam"] == 1.0
        cells = [
            f"{r['n_vertices']:,}",
            f"{r['lam']:g}",
            r["solver"],
            *(f"{t[k]:.3f}" for k in ("prepare", "assembly", "factorization", "solve", "total")),
            f"{r['cpu_s']:.3f}",
            f"{r['peak_rss_mb']:.0f}",
            f"{r['igl']['igl_harmonic_s']:.2f}" if r.get("igl") and conformal else "–",
            str(r["n_flipped"]),
            f"{r['stereo_err']:.1e}" if conformal else "–",
        ]
        print("| " + " | ".join(cells) + " |")
    for line in target_lines(rows):
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


#: issue 16's size targets for the default unfold (λ = 1), seconds after loading, by size
TARGETS_S = {100_000: 0.4, 1_000_000: 6.0}


def target_lines(rows: list[dict]) -> list[str]:
    """The issue-16 targets against the λ = 1 rows measured at (about) their sizes (±15 %)."""
    out = []
    for size, limit in TARGETS_S.items():
        near = [r for r in rows if r["lam"] == 1.0 and abs(r["n_vertices"] / size - 1) < 0.15]
        if not near:
            out.append(f"target {size:,} vertices <= {limit:g} s: not measured in this run")
            continue
        r = near[0]
        t = r["timings_s"]
        solver = t["factorization"] + t["solve"]
        out.append(
            f"target {size:,} vertices <= {limit:g} s after loading: {t['total']:.3f} s"
            f" ({'met' if t['total'] <= limit else 'NOT met'}; CPU {r['cpu_s']:.3f} s) ="
            f" prepare {t['prepare']:.3f} + assembly {t['assembly']:.3f} + solver"
            f" {solver:.3f} (factorization {t['factorization']:.3f}, solve {t['solve']:.3f})"
            f" + rest {t['total'] - t['prepare'] - t['assembly'] - solver:.3f}"
        )
    return out


if __name__ == "__main__":
    raise SystemExit(main())
