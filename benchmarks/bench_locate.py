"""Throughput of the 3D↔2D locators on a ~100k-vertex hemisphere map (uv = its (x, y)).

    .venv/bin/python benchmarks/bench_locate.py [--vertices 100000] [--n3d 1000000] [--n2d 2000000]

Prints build and query times and points per second for
* 3D → 2D: ``UnfoldMap.to_uv`` (exact closest point + barycentric uv), on points near the surface
  (surface point + a normal offset uniform in ±``--offset-mm``), and
* 2D → 3D: ``UnfoldMap.to_xyz`` (point location in the map + barycentric xyz), on uniform random
  points in the uv bounding box (about 21 % of them fall outside the disc and get face −1).
Results go in benchmarks/README.md ("Locator").
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.spatial import Delaunay

from cardiac_unfold.mapping.locate import SurfaceLocator, UnfoldMap


def hemisphere(n_vertices: int, radius_mm: float = 50.0, seed: int = 0):
    """A hemisphere of ``radius_mm`` with about ``n_vertices`` vertices and near-equilateral
    triangles: a Fibonacci point set on the upper half sphere plus the rim, triangulated by Delaunay
    in the stereographic plane (conformal, so the triangles keep their shape in 3D). The map is
    uv = (x, y), which is bijective on the hemisphere."""
    n_rim = max(16, int(np.sqrt(np.pi * n_vertices)))
    n_in = n_vertices - n_rim
    i = np.arange(n_in) + 0.5
    z = 1.0 - i / n_in  # uniform in z on (0, 1] = uniform area on the half sphere
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    rho = np.sqrt(1.0 - z * z)
    inner = np.c_[rho * np.cos(phi), rho * np.sin(phi), z]
    inner = inner[z > 1.0 / np.sqrt(n_vertices)]  # keep clear of the rim ring
    t = np.linspace(0, 2 * np.pi, n_rim, endpoint=False) + np.random.default_rng(seed).uniform(
        0, 1e-3
    )
    rim = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    S = np.r_[inner, rim]
    F = Delaunay(S[:, :2] / (1.0 + S[:, 2:3])).simplices.astype(np.int64)  # stereographic plane
    V = S * radius_mm
    return V, F, V[:, :2].copy()


def timed(fn, *args, repeat: int = 1, **kw):
    """Best wall time of ``repeat`` runs and the CPU time (all threads) of that run, in s."""
    best = (np.inf, np.inf)
    out = None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn(*args, **kw)
        best = min(best, (time.perf_counter() - t, time.process_time() - c))
    return out, best


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--vertices", type=int, default=100_000)
    p.add_argument("--n3d", type=int, default=1_000_000)
    p.add_argument("--n2d", type=int, default=2_000_000)
    p.add_argument("--offset-mm", type=float, nargs="+", default=[0.1, 1.0])
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument(
        "--backend",
        default="auto",
        choices=("auto", "bvh", "kdtree"),
        help="3D search (SurfaceLocator backend); auto = bvh when numba is installed",
    )
    args = p.parse_args(argv)

    rng = np.random.default_rng(12345)
    V, F, uv = hemisphere(args.vertices)
    print(
        f"machine: {platform.node()} {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, numpy {np.__version__}"
    )
    print(f"mesh: {V.shape[0]} vertices, {F.shape[0]} triangles (hemisphere r=50 mm)")
    um = UnfoldMap(V, F, uv)

    SurfaceLocator(V[:3], [[0, 1, 2]], backend=args.backend).nearest(V[:2])  # imports, JIT cache
    loc, (t, c) = timed(lambda: SurfaceLocator(V, F, backend=args.backend))
    um.__dict__["surface"] = loc  # the cached property of UnfoldMap, with the chosen back end
    print(
        f"build 3D locator ({loc.backend}): {t:.3f} s wall, {c:.3f} s CPU"
        f" ({F.shape[0] / t / 1e6:.2f} M triangles/s)"
    )
    _, (t, c) = timed(lambda: um.planar)
    print(
        f"build 2D locator: {t:.3f} s wall, {c:.3f} s CPU"
        f" ({F.shape[0] / t / 1e6:.2f} M triangles/s)"
    )

    # surface samples: random barycentrics in random triangles, offset along the sphere normal
    f = rng.integers(0, F.shape[0], args.n3d)
    b = rng.dirichlet([1, 1, 1], args.n3d)
    S = np.einsum("kj,kjd->kd", b, V[F[f]])
    nrm = S / np.linalg.norm(S, axis=1, keepdims=True)
    for off in args.offset_mm:
        Q = S + rng.uniform(-off, off, (args.n3d, 1)) * nrm
        res, (t, c) = timed(um.to_uv, Q, repeat=args.repeat)
        assert (res.face >= 0).all()
        print(
            f"3D→2D to_uv, offset ±{off:g} mm: {args.n3d} points in {t:.3f} s wall,"
            f" {c:.3f} s CPU = {args.n3d / t / 1e6:.2f} M points/s"
        )

    lo, hi = uv.min(0), uv.max(0)
    U = rng.uniform(lo, hi, (args.n2d, 2))
    res, (t, c) = timed(um.to_xyz, U, repeat=args.repeat)
    print(
        f"2D→3D to_xyz: {args.n2d} points in {t:.3f} s wall, {c:.3f} s CPU"
        f" = {args.n2d / t / 1e6:.2f} M points/s ({(res.face < 0).mean() * 100:.1f} % outside)"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f} (other users share the CPUs)")


if __name__ == "__main__":
    main()
