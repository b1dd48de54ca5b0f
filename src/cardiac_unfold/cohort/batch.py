"""Run a cohort: every case of a manifest through its single-case command, in parallel.

Three ways to run the same :func:`~cardiac_unfold.cohort.case.run_case`:

* ``jobs=1``: one after the other in this process;
* ``jobs=N`` (default: the CPUs this process may use, at most the number of cases): a pool of N
  local worker processes (``spawn``, so no VTK or BLAS state is inherited), each holding one case
  at a time, so memory is bounded by N cases; each worker's BLAS/OpenMP pools are limited to one
  thread (N single-threaded cases use N cores without oversubscribing them);
* ``scheduler="tcp://HOST:PORT"``: a running Dask cluster (``dask.distributed``, the optional
  extra ``cohort``). Its workers need this package and the manifest's files at the same paths
  (a shared file system) and should run one thread each (``dask worker ADDRESS --nthreads 1``):
  a worker thread holds one case.

Results come back as cases finish; ``summary.csv`` is rewritten (atomically) after each one, so an
interrupted batch leaves a summary of what finished, and a re-run skips it. The summary's rows
follow the manifest's order whatever order cases finish in, so local and Dask runs of one manifest
give the same file apart from ``seconds``.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cardiac_unfold.cohort.case import CaseResult, run_case, skipped_result
from cardiac_unfold.cohort.manifest import Case
from cardiac_unfold.errors import InputFileError, MissingDependencyError, OptionError

SUMMARY = "summary.csv"
#: the published columns, then the extra ones (cohort docs)
COLUMNS = ("id", "status", "error", "n_vertices", "n_flipped", "seconds")
EXTRA_COLUMNS = (
    "pipeline", "n_faces", "conformal_mean", "conformal_p95", "area_mean_abs_log2", "n_warnings",
    "cpu_seconds",
)
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass(frozen=True)
class BatchResult:
    """A finished batch.

    Attributes
    ----------
    results : tuple of CaseResult
        In the manifest's order.
    seconds : float
        Wall time of the whole batch (s).
    workers : int
        Cases run at the same time (local processes or Dask worker threads).
    where : str
        ``"serial"``, ``"processes"`` or the Dask scheduler's address.
    summary : Path
    """

    results: tuple[CaseResult, ...]
    seconds: float
    workers: int
    where: str
    summary: Path

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.results)

    @property
    def cases_per_minute(self) -> float:
        """Cases run (not skipped) per minute of wall time."""
        n = len(self.results) - self.count("skipped")
        return 60.0 * n / self.seconds if self.seconds > 0 else float("nan")


def default_jobs(n_cases: int) -> int:
    """The CPUs this process may use (``os.sched_getaffinity``), at most ``n_cases``, at least 1."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, n_cases))


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}" if v == v else ""
    return str(v)


def write_summary(path, results) -> Path:
    """``summary.csv``: :data:`COLUMNS` then :data:`EXTRA_COLUMNS`, one row per case (atomic)."""
    from cardiac_unfold.mesh import write_atomic

    cols = (*COLUMNS, *EXTRA_COLUMNS)

    def writer(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in results:
                d = r.to_dict()
                w.writerow([_fmt(d[c]) for c in cols])

    return write_atomic(path, writer)


def read_summary(path) -> list[dict]:
    """Rows of a ``summary.csv`` as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@contextlib.contextmanager
def _worker_environment():
    """Environment the spawned workers inherit: one BLAS/OpenMP thread each (set before their
    numpy loads, unless the user set these), no stage lines."""
    new = {k: os.environ.get(k, "1") for k in _THREAD_VARS}
    new["CARDIAC_UNFOLD_PROGRESS"] = "0"
    old = {k: os.environ.get(k) for k in new}
    os.environ.update(new)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _clean_partials(outdir: Path) -> None:
    """Remove what interrupted runs left (hidden ``.<id>.*.partial`` / ``.old`` folders)."""
    for p in outdir.glob(".*.partial"):
        shutil.rmtree(p, ignore_errors=True)
    for p in outdir.glob(".*.old"):
        shutil.rmtree(p, ignore_errors=True)


def _serial(cases, outdir, force):
    for c in cases:
        yield c, run_case(c, outdir, force=force)


def _processes(cases, outdir, force, jobs):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        with _worker_environment():  # the workers start on the first submits
            futures = {pool.submit(run_case, c, outdir, force=force): c for c in cases}
        try:
            for fut in as_completed(futures):
                c = futures[fut]
                try:
                    yield c, fut.result()
                except BrokenProcessPool:
                    yield c, CaseResult(c.id, c.pipeline, "failed",
                                        error="its worker process died (out of memory or killed)")
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _dask_client(scheduler: str):
    try:
        from distributed import Client
    except ImportError:
        raise MissingDependencyError(
            "--scheduler needs dask.distributed: pip install 'cardiac-unfold[cohort]'"
        ) from None
    if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise OptionError(f"--scheduler {scheduler!r}: expected an address such as tcp://HOST:8786")
    try:
        return Client(scheduler, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise OptionError(
            f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); start one with"
            " 'dask scheduler' and workers with 'dask worker ADDRESS --nthreads 1'"
        ) from None


def _dask(cases, outdir, force, client):
    from distributed import as_completed

    futures = {
        client.submit(run_case, c, str(outdir), force=force, pure=False, key=f"case-{c.id}-{os.getpid()}-{time.time_ns()}"): c
        for c in cases
    }
    try:
        for fut in as_completed(list(futures), loop=client.loop):
            c = futures[fut]
            try:
                yield c, fut.result()
            except Exception as exc:  # the worker itself failed (died, lost): record, go on
                yield c, CaseResult(c.id, c.pipeline, "failed",
                                    error=f"dask worker failed: {type(exc).__name__}: {exc}")
    except BaseException:
        client.cancel(list(futures))
        raise


def run_batch(
    cases: list[Case],
    outdir,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    on_result: Callable[[CaseResult], None] | None = None,
) -> BatchResult:
    """Run every case (module notes) into ``OUTDIR/<id>`` and write ``OUTDIR/summary.csv``.

    Parameters
    ----------
    cases : list of Case
        From :func:`~cardiac_unfold.cohort.manifest.read_manifest`.
    outdir : path
        Created if missing (its parent must exist).
    jobs : int, optional
        Local worker processes (default :func:`default_jobs`); 1 runs in this process.
    scheduler : str, optional
        A Dask scheduler address (``tcp://HOST:PORT``); ``jobs`` is then ignored.
    force : bool
        Redo cases that are done.
    on_result : callable, optional
        Called with each :class:`CaseResult` as it finishes (progress).

    Returns
    -------
    BatchResult
        A failed case is a result, never an exception.
    """
    outdir = Path(outdir)
    if not outdir.parent.exists():
        raise InputFileError(f"output folder's parent '{outdir.parent}' does not exist; create it first")
    if outdir.exists() and not outdir.is_dir():
        raise InputFileError(f"output '{outdir}' is a file; give a folder")
    if jobs is not None and jobs < 1:
        raise OptionError(f"--jobs {jobs}: expected 1 or more worker processes")
    outdir.mkdir(exist_ok=True)
    _clean_partials(outdir)
    t0 = time.perf_counter()
    # finished cases are skipped here, without a worker (a fingerprint is a few file hashes)
    skipped = {} if force else {c.id: skipped_result(c, outdir) for c in cases}
    todo = [c for c in cases if skipped.get(c.id) is None]
    client = None
    if scheduler is not None:
        client = _dask_client(scheduler) if todo else None
        workers = (sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())
                   if client is not None else 0)
        stream, where = (_dask(todo, outdir, force, client) if todo else iter(())), scheduler
    else:
        workers = jobs or default_jobs(len(todo))
        if workers == 1 or len(todo) <= 1:
            stream, where = _serial(todo, outdir, force), "serial"
        else:
            stream, where = _processes(todo, outdir, force, workers), "processes"
    stream = itertools.chain(((c, skipped[c.id]) for c in cases if c.id not in
                              {t.id for t in todo}), stream)
    done: dict[str, CaseResult] = {}
    summary = outdir / SUMMARY
    try:
        for c, res in stream:
            done[c.id] = res
            write_summary(summary, [done[k.id] for k in cases if k.id in done])
            if on_result is not None:
                on_result(res)
    finally:
        if client is not None:
            client.close()
    results = tuple(done[c.id] for c in cases)
    write_summary(summary, results)
    return BatchResult(results=results, seconds=time.perf_counter() - t0, workers=workers,
                       where=where, summary=summary)
