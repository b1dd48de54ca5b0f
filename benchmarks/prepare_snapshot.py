"""Snapshot every ostium ring and hole name, to prove a change to the finder keeps them exactly.

For every real atrium of ``benchmarks/prepare_verify.py`` (closed: zero-click rings, names and the
opened mesh; open: the appendage search of the hole naming, the names, their confidences and the
default ``uv``) and the LA phantom family (closed and open variants), the full results are pickled;
``--compare`` checks two snapshots for bit-identical arrays (``np.array_equal``) and equal names.

    .venv/bin/python benchmarks/prepare_snapshot.py /tmp/after.pkl
    PYTHONPATH=/tmp/before/src .venv/bin/python benchmarks/prepare_snapshot.py /tmp/before.pkl
    .venv/bin/python benchmarks/prepare_snapshot.py --compare /tmp/before.pkl /tmp/after.pkl

(``/tmp/before/src``: e.g. ``git archive <commit> src | tar -x -C /tmp/before``.)
"""

from __future__ import annotations

import argparse
import pickle
import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _ring(r):
    if r is None:
        return None
    return dict(centroid=r.centroid, normal=r.normal, radius=r.radius_mm, level=r.distance_mm,
                ring=r.ring, vein_faces=r.vein_faces, profile_t=r.profile_t,
                profile_r=r.profile_r, source=r.source, seed=r.seed_vertex)


def snapshot() -> dict:
    sys.path.insert(0, str(HERE))
    import prepare_verify as pv

    from cardiac_unfold import phantoms
    from cardiac_unfold.errors import CardiacUnfoldError
    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.prepare.auto import find_appendage, find_openings
    from cardiac_unfold.prepare.cut import open_la
    from cardiac_unfold.unfold.layout import hole_confidences, hole_names, unfold_la_standard

    out = {}
    warnings.simplefilter("ignore")
    closed = list(pv.closed_cases())
    closed += [(f"phantom {v.name}", phantoms.la(closed=True, edge_mm=1.5, variant=v).mesh, {},
                False) for v in phantoms.LA_VARIANTS]
    for name, mesh, kw, mirrored in closed:
        m = mesh.replace(point_data={})
        try:
            z = find_openings(m, mirrored_frame=mirrored, mv_plane=kw.get("mv_plane"))
            out[name + ": zero-click"] = ([(o.name, o.confidence, o.reason, o.tip, _ring(o.ring))
                                          for o in z.openings], z.rejected)
        except CardiacUnfoldError as exc:
            out[name + ": zero-click"] = str(exc)
        try:
            op = open_la(m, auto=True, mirrored_frame=mirrored, **kw)
            out[name + ": opened"] = (op.mesh.V, op.mesh.F,
                                      {k: np.asarray(v) for k, v in op.mesh.point_data.items()})
        except CardiacUnfoldError as exc:
            out[name + ": opened"] = str(exc)
        print(name, flush=True)
    opened = [(n, read_mesh(pv.D / p), mirrored) for n, p, mirrored in pv.OPEN]
    opened += [(f"phantom open {v.name}", phantoms.la(closed=False, edge_mm=1.5, variant=v).mesh,
                False) for v in phantoms.LA_VARIANTS]
    for name, mesh, mirrored in opened:
        out[name + ": appendage"] = _ring(find_appendage(mesh))
        try:
            res, _ = unfold_la_standard(mesh, mirrored_frame=mirrored, keep_largest=True)
            out[name + ": names"] = (hole_names(res, mirrored_frame=mirrored),
                                     hole_confidences(res, mirrored_frame=mirrored),
                                     hole_names(res, geometry=True, mirrored_frame=mirrored),
                                     res.uv)
        except CardiacUnfoldError as exc:
            out[name + ": names"] = str(exc)
        print(name, flush=True)
    return out


def _equal(x, y) -> bool:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return np.array_equal(np.asarray(x), np.asarray(y))
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_equal(x[k], y[k]) for k in x)
    if isinstance(x, (list, tuple)):
        return len(x) == len(y) and all(_equal(p, q) for p, q in zip(x, y))
    return x == y


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--compare", action="store_true", help="compare two snapshots")
    args = ap.parse_args()
    if not args.compare:
        args.files[0].write_bytes(pickle.dumps(snapshot()))
        return
    a, b = (pickle.loads(f.read_bytes()) for f in args.files[:2])
    if a.keys() != b.keys():
        raise SystemExit(f"different cases: {sorted(a.keys() ^ b.keys())}")
    bad = [k for k in a if not _equal(a[k], b[k])]
    print(f"{len(a)} results: " + ("bit-identical" if not bad else f"DIFFER: {bad}"))
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
