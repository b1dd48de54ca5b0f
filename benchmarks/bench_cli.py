"""Whole-command benchmark of the CLI (issue 16): start-up, I/O and the ratios of its targets.

Not a test: run by hand and record the printed tables in ``benchmarks/README.md``.

Every command runs as its own process; one *round* runs each command once, in a fixed order, and
a ratio is taken within a round (so a machine that speeds up or slows down between rounds does
not move it); the tables show the median over rounds. Wall clock and CPU (user + sys of the child,
from ``getrusage``) are both printed: on a shared machine the CPU figure is the stable one.

Commands (B is the baseline ``python -c "import numpy, scipy.sparse"``):

* ``info`` and ``la`` on the b003 atrium (``../shared/data/vampy_lasc_b003``); targets ≤ 2 B, ≤ 3 B;
* ``la --boundary disc`` on a 200k-vertex hemisphere (r = 20 mm, built here) against
  ``benchmarks/igl_la.py`` (libigl's harmonic map, same files in and out, VTK's reader/writer;
  and once with cardiac-unfold's I/O); target ≤ 0.5 × libigl;
* in this process, on that ``la`` output: writing it as ``.vtp`` against the unfold's own time
  (``unfold_la(...).timings["total"]``), target ≤ 25 %; and the mesh I/O alternatives (our NumPy
  VTK XML, VTK's XML reader/writer called directly, pyvista, meshio when installed).

Usage::

    python benchmarks/bench_cli.py                 # 5 rounds
    python benchmarks/bench_cli.py --rounds 9 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
B003 = (
    HERE.parent.parent / "shared" / "data" / "vampy_lasc_b003" / "models" / "atrium" / "atrium.vtp"
)


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("cardiac-unfold")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "cardiac_unfold"]


def _run(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one child process; a failing command stops the benchmark."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _best(fn, repeat: int) -> tuple[float, float]:
    """Best wall (and the CPU of that run) of ``repeat`` calls of ``fn``."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        w, c = time.perf_counter() - t0, time.process_time() - c0
        best = min(best, (w, c))
    return best


def io_alternatives(out_vtp: Path, tmp: Path, repeat: int) -> tuple[list, dict]:
    """Read and write the ``la`` output with each library; returns rows and the unfold timing."""
    import warnings

    from cardiac_unfold.mesh import read_mesh, vtkxml, write_mesh
    from cardiac_unfold.unfold.la import unfold_la

    mesh = read_mesh(out_vtp)
    V, F, pd = mesh.V, mesh.F, dict(mesh.point_data)
    rows = []

    def row(lib, op, fn, path=None):
        w, c = _best(fn, repeat)
        size = path.stat().st_size / 1e6 if path is not None and path.exists() else None
        rows.append({"library": lib, "op": op, "wall_s": w, "cpu_s": c, "size_mb": size})

    p = tmp / "ours.vtp"
    row("cardiac-unfold (NumPy VTK XML, zlib 1)", "write", lambda: write_mesh(mesh, p), p)
    row("cardiac-unfold (NumPy VTK XML, zlib 1)", "read", lambda: read_mesh(p))
    p0 = tmp / "ours_raw.vtp"
    row(
        "cardiac-unfold (NumPy VTK XML, uncompressed)",
        "write",
        lambda: vtkxml.write_vtk_xml(p0, V, F, pd, {}, compress=None),
        p0,
    )
    row("cardiac-unfold (NumPy VTK XML, uncompressed)", "read", lambda: read_mesh(p0))

    import vtkmodules.vtkIOXML  # noqa: F401  (import outside the timing)

    sys.path.insert(0, str(HERE))
    from igl_la import read_vtk, write_vtk

    pv_ = tmp / "vtk.vtp"
    row(
        "VTK XML reader/writer (appended raw, zlib 1)",
        "write",
        lambda: write_vtk(str(pv_), V, F, pd),
        pv_,
    )
    row("VTK XML reader/writer (appended raw, zlib 1)", "read", lambda: read_vtk(str(pv_)))
    import pyvista as pv

    from cardiac_unfold.mesh.io import to_pyvista

    pp = tmp / "pyvista.vtp"
    row("pyvista (save/read, its defaults)", "write", lambda: to_pyvista(mesh).save(str(pp)), pp)
    row("pyvista (save/read, its defaults)", "read", lambda: pv.read(str(pp)))
    try:
        import meshio
    except ImportError:
        meshio = None
    if meshio is not None:
        pm = tmp / "meshio.vtu"  # meshio writes VTK XML as .vtu only
        mm = meshio.Mesh(V, [("triangle", F)], point_data=pd)
        row(f"meshio {meshio.__version__} (.vtu, zlib)", "write", lambda: mm.write(str(pm)), pm)
        row(f"meshio {meshio.__version__} (.vtu, zlib)", "read", lambda: meshio.read(str(pm)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        inp = read_mesh(out_vtp).replace(point_data={})
        best = None
        for _ in range(max(2, repeat // 2)):
            res = unfold_la(inp, boundary="disc")
            if best is None or res.timings["total"] < best["total"]:
                best = dict(res.timings)
    return rows, best


def import_costs(rounds: int) -> list:
    """Wall/CPU of processes that only import, median over rounds (interleaved)."""
    py = sys.executable
    cases = {
        "B: numpy, scipy.sparse": "import numpy, scipy.sparse",
        "cardiac_unfold.mesh (read_mesh, write_mesh)": "import scipy.sparse, cardiac_unfold.mesh",
        "+ vtkmodules.vtkIOXML": "import scipy.sparse, vtkmodules.vtkIOXML",
        "+ pyvista": "import scipy.sparse, pyvista",
        "+ meshio": "import scipy.sparse, meshio",
    }
    got: dict[str, list] = {k: [] for k in cases}
    for _ in range(rounds):
        for k, code in cases.items():
            got[k].append(_run([py, "-c", code]))
    return [
        {
            "what": k,
            "wall_s": float(np.median([w for w, _ in v])),
            "cpu_s": float(np.median([c for _, c in v])),
        }
        for k, v in got.items()
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--vertices", type=int, default=200_000)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if not B003.exists():
        raise SystemExit(f"{B003} not found: the b003 atrium lives in ../shared/data")
    import cardiac_unfold

    load0 = os.getloadavg()
    print(
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {platform.processor() or platform.machine()},"
        f" {os.cpu_count()} CPUs; Python {platform.python_version()}, NumPy {np.__version__};"
        f" cardiac-unfold {cardiac_unfold.__version__}; load average {load0[0]:.1f}"
    )
    tmp = Path(tempfile.mkdtemp(prefix="bench_cli_"))
    try:
        sys.path.insert(0, str(HERE))
        from bench_la_unfold import hemisphere

        from cardiac_unfold.mesh import Mesh, write_mesh

        # hemisphere(n) makes ~0.87 n vertices
        V, F = hemisphere(int(args.vertices / 0.87))
        hemi = write_mesh(Mesh(V, F), tmp / "hemisphere.vtp")
        print(f"hemisphere: {len(V):,} vertices, {len(F):,} triangles")
        cli, py = _cli(), sys.executable
        igl_ok = subprocess.run([py, "-c", "import igl"], capture_output=True).returncode == 0
        cmds = {
            "B": [py, "-c", "import numpy, scipy.sparse"],
            "info b003": cli + ["info", str(B003)],
            "la b003": cli + ["la", str(B003), "-o", str(tmp / "b003_la.vtp")],
            "la 200k": cli + ["la", str(hemi), "--boundary", "disc", "-o", str(tmp / "h_la.vtp")],
        }
        if igl_ok:
            igl = [py, str(HERE / "igl_la.py"), str(hemi)]
            cmds["libigl 200k (VTK I/O)"] = igl + [str(tmp / "h_igl.vtp")]
            cmds["libigl 200k (our I/O)"] = igl + [
                str(tmp / "h_igl2.vtp"),
                "--io",
                "cardiac-unfold",
            ]
        for c in cmds.values():  # warm-up: page cache, numba/pyc caches
            _run(c)
        runs: dict[str, list] = {k: [] for k in cmds}
        for _ in range(args.rounds):
            for k, c in cmds.items():
                runs[k].append(_run(c))
        med = {
            k: (float(np.median([w for w, _ in v])), float(np.median([c for _, c in v])))
            for k, v in runs.items()
        }

        def ratio(a, b, i):
            return float(np.median([x[i] / y[i] for x, y in zip(runs[a], runs[b])]))

        print(
            f"\n{args.rounds} rounds; median wall / CPU seconds, and the median of the per-round ratios"
        )
        print("| command | wall s | CPU s | ratio (wall) | ratio (CPU) | target |")
        print("|---|---|---|---|---|---|")
        targets = {"info b003": ("B", 2.0), "la b003": ("B", 3.0)}
        if igl_ok:
            targets["la 200k"] = ("libigl 200k (VTK I/O)", 0.5)
        out = {"commands": {}, "ratios": {}}
        for k in cmds:
            w, c = med[k]
            if k in targets:
                ref, t = targets[k]
                rw, rc = ratio(k, ref, 0), ratio(k, ref, 1)
                print(
                    f"| {k} | {w:.3f} | {c:.3f} | {rw:.2f} × {ref} | {rc:.2f} × {ref} | ≤ {t} × |"
                )
                out["ratios"][k] = {"vs": ref, "wall": rw, "cpu": rc, "target": t}
            elif k.startswith("libigl") and k != "libigl 200k (VTK I/O)":
                print(
                    f"| {k} | {w:.3f} | {c:.3f} | la 200k = {ratio('la 200k', k, 0):.2f} × |"
                    f" {ratio('la 200k', k, 1):.2f} × | |"
                )
            else:
                print(f"| {k} | {w:.3f} | {c:.3f} | | | |")
            out["commands"][k] = {"wall_s": w, "cpu_s": c}
        rows, timing = io_alternatives(tmp / "h_la.vtp", tmp, repeat=args.rounds)
        w_ours = rows[0]["wall_s"]
        print(
            f"\nunfold_la 200k in process (best): total {timing['total']:.3f} s;"
            f" VTP write {w_ours:.3f} s = {100 * w_ours / timing['total']:.0f} % of it (target ≤ 25 %)"
        )
        print("\n| library | op | wall s | CPU s | file MB |")
        print("|---|---|---|---|---|")
        for r in rows:
            size = f"{r['size_mb']:.1f}" if r["size_mb"] else ""
            print(f"| {r['library']} | {r['op']} | {r['wall_s']:.3f} | {r['cpu_s']:.3f} | {size} |")
        imp = import_costs(args.rounds)
        print("\n| import only | wall s | CPU s |")
        print("|---|---|---|")
        for r in imp:
            print(f"| {r['what']} | {r['wall_s']:.3f} | {r['cpu_s']:.3f} |")
        load1 = os.getloadavg()
        print(f"\nload average at the end: {load1[0]:.1f} (start {load0[0]:.1f})")
        out.update(io=rows, unfold_timings=timing, imports=imp, load=[load0[0], load1[0]])
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
