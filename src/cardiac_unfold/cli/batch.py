"""``cardiac-unfold batch MANIFEST.csv -o OUTDIR``: unfold a cohort, case by case, in parallel."""

from __future__ import annotations

import sys

from cardiac_unfold.cli._common import _progress_enabled, formatter

HELP = """\
Run every case of a manifest through its single-case command ('la' or 'lv': the same parser and
code as on the command line), in parallel local processes (--jobs) or on a Dask cluster
(--scheduler). Each case writes OUTDIR/<id>/unfold.vtp, its JSON sidecar unfold.json, case.json
(what was run, counts, distortion, timings, warnings) and log.txt (what the command printed),
atomically: a case folder exists only once the case is complete. OUTDIR/summary.csv has one row per
case: id,status,error,n_vertices,n_flipped,seconds, then pipeline, n_faces, conformal_mean,
conformal_p95 (sigma1/sigma2 of the 2D map, 1 = angles kept), area_mean_abs_log2 (0 = areas kept)
n_warnings and cpu_seconds. status is ok, failed (error: the case's one-line error) or skipped (finished
before with the same options and input files). A failed case never stops the others; the exit code
is 0 when the batch ran, even if cases failed.

MANIFEST.csv: header id,pipeline,input and optionally options,rv,image. pipeline is la or lv;
options is the command's option text; rv the RV surface (lv); image a DE-MRI projected onto the
input first (project-image). Relative paths in input, rv and image are relative to the manifest.

examples:
  # manifest.csv:
  #   id,pipeline,input,options
  #   p001,la,meshes/p001.vtp,--layout template
  #   p002,la,meshes/p002.vtp,--layout template --mv-plane /data/p002/mitralplane.csv
  cardiac-unfold batch manifest.csv -o cohort/ --jobs 2
  cardiac-unfold batch manifest.csv -o cohort/            # again: finished cases are skipped
  cardiac-unfold batch manifest.csv -o cohort/ --force    # redo them all
  cardiac-unfold batch manifest.csv -o cohort/ --scheduler tcp://10.0.0.5:8786
  cardiac-unfold group cohort/ --array scar -o cohort_maps/

Dask (pip install 'cardiac-unfold[cohort]'): start 'dask scheduler' and on each node 'dask worker
tcp://HOST:8786 --nthreads 1' (one case per worker thread); workers need this package and the
manifest's files at the same paths.
"""


def add_parser(sub):
    p = sub.add_parser(
        "batch",
        help="unfold a cohort listed in a manifest CSV (local processes or Dask)",
        description=HELP,
        formatter_class=formatter,
    )
    p.add_argument("manifest", metavar="MANIFEST", help="CSV: id,pipeline,input[,options,rv,image]")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes, one case each at a time (default: the CPUs available, at"
        " most the number of cases; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="run on this Dask scheduler instead of local processes (extra 'cohort')",
    )
    p.add_argument("--force", action="store_true", help="redo cases that are already finished")
    return p


def run(args) -> int:
    from cardiac_unfold.cohort.batch import run_batch
    from cardiac_unfold.cohort.manifest import read_manifest
    from cardiac_unfold.errors import OptionError

    if args.scheduler is not None and args.jobs is not None:
        raise OptionError("--jobs and --scheduler exclude each other: the cluster has its workers")
    cases = read_manifest(args.manifest)
    bar = _Progress(len(cases))
    try:
        res = run_batch(cases, args.output, jobs=args.jobs, scheduler=args.scheduler,
                        force=args.force, on_result=bar.update)
    finally:
        bar.close()
    n_ok, n_failed, n_skipped = (res.count(s) for s in ("ok", "failed", "skipped"))
    rate = f", {res.cases_per_minute:.1f} cases/min" if n_ok + n_failed else ""
    print(
        f"batch of {len(cases)} cases: {n_ok} ok, {n_failed} failed, {n_skipped} skipped in"
        f" {res.seconds:.1f} s on {res.workers} {'Dask worker threads' if args.scheduler else 'processes' if res.workers > 1 else 'process'}"
        f"{rate}; wrote {res.summary}"
    )
    return 0


class _Progress:
    """A progress bar on stderr (a terminal only, see ``_progress_enabled``), counts of ok /
    failed / skipped; one line per case on stdout (failed cases with their error)."""

    def __init__(self, total: int):
        from tqdm import tqdm

        self.counts = {"ok": 0, "failed": 0, "skipped": 0}
        self.bar = tqdm(total=total, unit="case", file=sys.stderr, disable=not _progress_enabled(),
                        dynamic_ncols=True)

    def update(self, r) -> None:
        from tqdm import tqdm

        self.counts[r.status] += 1
        line = f"{r.id}: {r.status}"
        if r.status == "failed":
            line += f": {r.error}"
        elif r.status == "ok":
            line += f" ({r.n_vertices} vertices, {r.n_flipped} flipped, {r.seconds:.1f} s)"
        tqdm.write(line, file=sys.stdout)
        self.bar.set_postfix(self.counts, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()
