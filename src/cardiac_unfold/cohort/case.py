"""One case of a batch: the single-case command, run in this process, into a folder of its own.

:func:`run_case` is what a worker runs (a local process or a Dask worker). It builds the argument
list ``INPUT -o unfold.vtp --json unfold.json [--rv RV] OPTIONS`` and parses it with the
single-case command's own parser (``cardiac-unfold la`` or ``lv``: the same ``add_parser``), then
calls that command's ``run`` — the code the command line runs, not a copy of it. A manifest
``image`` is first projected onto the input by ``cardiac-unfold project-image`` in the same way.

**Atomic cases.** Everything is written into a hidden folder ``OUTDIR/.<id>.<random>.partial``;
only when the command succeeded and its outputs were read back is the record ``case.json`` written
there and the folder renamed to ``OUTDIR/<id>`` (an existing one, with ``--force``, is swapped out
and removed after the rename). An interrupted or failed case leaves no ``OUTDIR/<id>`` behind
(a failure of a forced re-run keeps the earlier output), so a case folder is always complete.

**Resuming.** A case is *done* when ``OUTDIR/<id>/case.json`` says ``ok`` and holds the same
fingerprint: the pipeline, the option text (as tokens), the SHA-256 of every input file (input,
rv, image) and the package version. Done cases are ``skipped`` and report the numbers of the run
that made them.

**Errors.** A :class:`~cardiac_unfold.errors.CardiacUnfoldError` or an ``OSError`` becomes the
case's one-line error, exactly as the command line would print it; any other exception is a bug
and is recorded as ``internal error (TypeName: message)``. A case never raises.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib
import io
import json
import os
import shlex
import shutil
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

from cardiac_unfold.cohort.manifest import Case
from cardiac_unfold.errors import CardiacUnfoldError, OptionError

OUTPUT = "unfold.vtp"
SIDECAR = "unfold.json"
RECORD = "case.json"
LOG = "log.txt"
PROJECTED = "projected.vtp"
#: options of each command that name extra outputs: allowed as bare file names, written in the
#: case folder (``--png map.png`` → ``OUTDIR/<id>/map.png``)
OUTPUT_OPTIONS = {"la": ("flat", "png"), "lv": ("png", "veins_out")}
#: the 2D map of each pipeline's output (point array)
MAP_ARRAY = {"la": "uv", "lv": "bullseye"}
STATUSES = ("ok", "failed", "skipped")


@dataclass(frozen=True)
class CaseResult:
    """What one case did (one row of ``summary.csv``).

    Attributes
    ----------
    id, pipeline : str
    status : str
        ``ok``, ``failed`` or ``skipped`` (done before with the same fingerprint).
    error : str
        The one-line error of a failed case ('' otherwise).
    n_vertices, n_faces : int or None
        Of the output mesh.
    n_flipped : int or None
        Folded triangles of the 2D map, as the command's sidecar reports it.
    seconds : float or None
        Wall time of the case (s); for a skipped case, of the run that made it.
    conformal_mean, conformal_p95 : float or None
        Angle distortion σ1/σ2 of the 2D map (1 = none), 3D-area-weighted mean and 95th percentile
        (:func:`cardiac_unfold.metrics.distortion.distortion`).
    area_mean_abs_log2 : float or None
        Area distortion: area-weighted mean of |log2(A2D/A3D / s)| (0 = none, 1 = a factor of 2).
    n_warnings : int
        Warnings the command gave (listed in ``case.json``).
    cpu_seconds : float or None
        CPU time of the worker process during the case (s, all its threads): the case's cost
        without the waiting that other load on the machine adds to ``seconds``.
    """

    id: str
    pipeline: str
    status: str
    error: str = ""
    n_vertices: int | None = None
    n_flipped: int | None = None
    seconds: float | None = None
    n_faces: int | None = None
    conformal_mean: float | None = None
    conformal_p95: float | None = None
    area_mean_abs_log2: float | None = None
    n_warnings: int = 0
    cpu_seconds: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


class _Parser(argparse.ArgumentParser):
    """The command's parser, raising instead of exiting (a worker must never exit)."""

    def error(self, message):  # noqa: D401
        raise OptionError(f"options: {message}")

    def exit(self, status=0, message=None):
        raise OptionError(f"options: {(message or '').strip() or 'asked to exit (e.g. --help)'}")


def command(name: str):
    """The parser and ``run`` of the single-case command ``name`` (module ``cli/<name>.py``)."""
    mod = importlib.import_module(f"cardiac_unfold.cli.{name}")
    sub = _Parser(prog="cardiac-unfold").add_subparsers(parser_class=_Parser)
    return mod.add_parser(sub), mod.run


def file_digest(path) -> str:
    """SHA-256 of a file (hex), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def option_tokens(case: Case) -> list[str]:
    try:
        return shlex.split(case.options or "")
    except ValueError as exc:
        raise OptionError(f"options {case.options!r}: {exc} (quote paths with spaces)") from None


def fingerprint(case: Case) -> dict:
    """What a finished case must match to be skipped (module notes)."""
    from cardiac_unfold import __version__

    files = {}
    for k in ("input", "rv", "image"):
        p = getattr(case, k)
        if p is not None:
            if not Path(p).is_file():
                raise OptionError(f"{k} '{p}' does not exist")
            files[k] = {"path": p, "sha256": file_digest(p)}
    return {
        "pipeline": case.pipeline,
        "options": option_tokens(case),
        "files": files,
        "version": __version__,
    }


def read_record(folder) -> dict | None:
    """The record of a finished case folder, or None (missing, unreadable, or outputs missing)."""
    folder = Path(folder)
    try:
        rec = json.loads((folder / RECORD).read_text())
    except (OSError, ValueError):
        return None
    if rec.get("status") != "ok" or not (folder / OUTPUT).is_file() or not (folder / SIDECAR).is_file():
        return None
    return rec


def skipped_result(case: Case, outdir) -> CaseResult | None:
    """The ``skipped`` result of a case already done in ``outdir`` (same fingerprint), else None
    (also when an input file is missing: running the case reports that)."""
    rec = read_record(Path(outdir) / case.id)
    if rec is None:
        return None
    try:
        fp = fingerprint(case)
    except (CardiacUnfoldError, OSError):
        return None
    if rec.get("fingerprint") != fp:
        return None
    kept = {k: rec.get(k) for k in CaseResult.__dataclass_fields__ if k not in ("status", "error")}
    return CaseResult(**{**kept, "status": "skipped", "error": ""})


def _argv(case: Case, src: str, tmp: Path) -> list[str]:
    argv = [src, "-o", str(tmp / OUTPUT), "--json", str(tmp / SIDECAR)]
    if case.rv:
        if case.pipeline != "lv":
            raise OptionError(f"the rv column is for lv cases; this case's pipeline is {case.pipeline}")
        argv += ["--rv", case.rv]
    return argv + option_tokens(case)


def _parse(case: Case, src: str, tmp: Path):
    parser, run = command(case.pipeline)
    args = parser.parse_args(_argv(case, src, tmp))
    if Path(args.output) != tmp / OUTPUT:
        raise OptionError("options set -o/--output; the batch writes OUTDIR/<id>/unfold.vtp: drop it")
    if args.json is None or Path(args.json) != tmp / SIDECAR:
        raise OptionError("options set --json; the batch writes OUTDIR/<id>/unfold.json: drop it")
    if case.rv and any(t == "--rv" or t.startswith("--rv=") for t in option_tokens(case)):
        raise OptionError("options set --rv; give the RV in the manifest's rv column only")
    for dest in OUTPUT_OPTIONS[case.pipeline]:
        value = getattr(args, dest, None)
        if value is None:
            continue
        if Path(value).name != value:
            raise OptionError(
                f"options: --{dest.replace('_', '-')} {value}: give a bare file name; it is written"
                " in the case folder OUTDIR/<id>/"
            )
        setattr(args, dest, str(tmp / value))
    return args, run


def _project(case: Case, tmp: Path) -> str:
    """``cardiac-unfold project-image INPUT IMAGE -o projected.vtp``: the DE-MRI onto the input."""
    parser, run = command("project_image")
    out = tmp / PROJECTED
    run(parser.parse_args([case.input, case.image, "-o", str(out)]))
    return str(out)


def _measure(case: Case, tmp: Path) -> dict:
    """Read the outputs back: counts, flips (the sidecar's), distortion of the 2D map."""
    import numpy as np

    from cardiac_unfold.mesh import read_mesh
    from cardiac_unfold.metrics.distortion import distortion

    mesh = read_mesh(tmp / OUTPUT)
    side = json.loads((tmp / SIDECAR).read_text())
    uv = np.asarray(mesh.point_data[MAP_ARRAY[case.pipeline]], dtype=np.float64)[:, :2]
    d = distortion(mesh.V, mesh.F, uv).summary()
    return {
        "n_vertices": mesh.n_vertices,
        "n_faces": mesh.n_faces,
        "n_flipped": int(side["n_flipped"]),
        "conformal_mean": d["conformal"]["mean"],
        "conformal_p95": d["conformal"]["p95"],
        "area_mean_abs_log2": d["area_ratio_normalised"]["mean_abs_log2"],
    }


def _publish(tmp: Path, final: Path) -> None:
    """Rename the finished folder onto ``final``; an existing one is swapped out, then removed."""
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
        os.rmdir(old)
        os.rename(final, old)
    os.rename(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, CardiacUnfoldError):
        return " ".join(str(exc).split())
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return f"{where}{exc.strerror or exc}"
    return f"internal error ({type(exc).__name__}: {' '.join(str(exc).split())})"


def run_case(case: Case, outdir, *, force: bool = False) -> CaseResult:
    """Run one case into ``OUTDIR/<id>`` (module notes); never raises for a bad case.

    Parameters
    ----------
    case : Case
    outdir : path
        The batch's output folder (must exist).
    force : bool
        Redo a case that is already done.

    Returns
    -------
    CaseResult
    """
    outdir = Path(outdir)
    final = outdir / case.id
    t0, c0 = time.perf_counter(), time.process_time()
    tmp = None
    try:
        done = None if force else skipped_result(case, outdir)
        if done is not None:
            return done
        fp = fingerprint(case)
        tmp = Path(tempfile.mkdtemp(prefix=f".{case.id}.", suffix=".partial", dir=outdir))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; a case folder is an ordinary one
        log = io.StringIO()
        with (
            contextlib.redirect_stdout(log),
            contextlib.redirect_stderr(log),  # stage lines off: a StringIO is no terminal
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always")
            src = _project(case, tmp) if case.image else case.input
            args, run = _parse(case, src, tmp)
            rc = int(run(args) or 0)
        if rc != 0:
            raise OptionError(f"the {case.pipeline} command returned {rc}")
        msgs = list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
        (tmp / LOG).write_text(log.getvalue() + "".join(f"warning: {m}\n" for m in msgs))
        res = CaseResult(
            id=case.id,
            pipeline=case.pipeline,
            status="ok",
            seconds=time.perf_counter() - t0,
            cpu_seconds=time.process_time() - c0,
            n_warnings=len(msgs),
            **_measure(case, tmp),
        )
        record = {**res.to_dict(), "fingerprint": fp, "warnings": msgs,
                  "case": asdict(case), "units": {"seconds": "s"}}
        (tmp / RECORD).write_text(json.dumps(record, indent=2) + "\n")
        _publish(tmp, final)
        tmp = None
        return res
    except Exception as exc:  # a case never stops the batch: its one-line error is the result
        return CaseResult(id=case.id, pipeline=case.pipeline, status="failed", error=_one_line(exc),
                          seconds=time.perf_counter() - t0)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
