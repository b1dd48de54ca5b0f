"""The product's front door: ``make demo`` runs the fullest pipeline that exists on the built-in
phantoms and writes meshes, figures and a JSON summary to ``out/demo/``.

Each stage is a function that adds its outputs to the summary; a stage that fails stops the demo
with a non-zero exit (the demo is also a smoke test).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

from cardiac_unfold import phantoms
from cardiac_unfold.cli._common import write_json
from cardiac_unfold.mesh import write_mesh
from cardiac_unfold.mesh.checks import inspect_mesh


def stage_phantoms(out: Path, summary: dict) -> None:
    """Every phantom as a .vtp with its ``info`` as JSON."""
    rows = {}
    for name in phantoms.PHANTOM_NAMES:
        mesh = phantoms.make_phantom(name)
        path = write_mesh(mesh, out / "phantoms" / f"{name}.vtp")
        rep = inspect_mesh(mesh)
        write_json(out / "phantoms" / f"{name}_info.json", rep.to_dict())
        rows[name] = {
            "file": str(path.relative_to(out)),
            "n_vertices": rep.n_vertices,
            "n_faces": rep.n_faces,
            "area_mm2": round(rep.area_mm2, 2),
            "n_loops": len(rep.loops),
        }
    summary["phantoms"] = rows


STAGES = [stage_phantoms]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cardiac_unfold.demo", description=__doc__)
    ap.add_argument("-o", "--out", default="out/demo", help="output folder (default out/demo)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "phantoms").mkdir(parents=True, exist_ok=True)
    summary: dict = {"units": {"3d": "mm", "uv": "mm", "area": "mm²"}, "stages": {}}
    for stage in STAGES:
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stage(out, summary)
        summary["stages"][stage.__name__.removeprefix("stage_")] = {
            "seconds": round(time.perf_counter() - t0, 3),
            "warnings": [str(w.message) for w in caught],
        }
        print(
            f"[demo] {stage.__name__.removeprefix('stage_'):<12} done in {time.perf_counter() - t0:.2f} s"
        )
    write_json(out / "summary.json", summary)
    print(f"[demo] wrote {out}/summary.json")
    print(json.dumps(summary["stages"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
