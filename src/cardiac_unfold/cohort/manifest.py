"""The cohort manifest: one CSV row per case.

Header ``id,pipeline,input`` and optionally ``options``, ``rv``, ``image`` (any order, extra
columns ignored). ``pipeline`` is ``la`` or ``lv``; ``options`` is the single-case command's own
option text (``--layout template --boundary square``), parsed later by that command's parser;
``rv`` is the RV surface of an ``lv`` case; ``image`` a DE-MRI projected onto the input first
(``cardiac-unfold project-image``). Relative paths in ``input``, ``rv`` and ``image`` are relative
to the manifest's folder (paths inside ``options`` are taken as given: relative to where the batch
runs). Ids name the case folders ``OUTDIR/<id>``: letters, digits, ``.``, ``_``, ``-``, unique.

A malformed manifest (missing columns, bad or duplicate ids, unknown pipeline) is an error for the
whole batch; a missing input file is not: it fails that case only, like any other per-case error.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

from cardiac_unfold.errors import InputFileError, OptionError

#: the pipelines a case can run: the single-case commands of the same name
PIPELINES = ("la", "lv")
REQUIRED = ("id", "pipeline", "input")
OPTIONAL = ("options", "rv", "image")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True)
class Case:
    """One row of a manifest, with its paths resolved.

    Attributes
    ----------
    id : str
        Names the output folder ``OUTDIR/<id>``.
    pipeline : str
        ``"la"`` or ``"lv"``.
    input : str
        The mesh or volume the single-case command reads (absolute path).
    options : str
        The single-case command's option text ('' for none).
    rv : str or None
        RV surface (``lv`` only; absolute path).
    image : str or None
        DE-MRI projected onto ``input`` before unfolding (absolute path).
    line : int
        Line of the manifest (1 = header), for messages.
    """

    id: str
    pipeline: str
    input: str
    options: str = ""
    rv: str | None = None
    image: str | None = None
    line: int = 0


def read_manifest(path) -> list[Case]:
    """Read and check a manifest CSV (module notes for the format).

    Raises
    ------
    InputFileError
        The file is missing or not a CSV with the required header.
    OptionError
        A row has an empty or invalid id, a duplicate id, or an unknown pipeline.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "m.csv").write_text("id,pipeline,input,options\\nc1,la,c1.vtp,--layout template\\n")
    >>> [(c.id, c.pipeline, c.options) for c in read_manifest(d / "m.csv")]
    [('c1', 'la', '--layout template')]
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"manifest '{p}' does not exist (expected a CSV with header id,pipeline,input)")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputFileError(f"manifest '{p}' is not a UTF-8 text file; expected a CSV") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise InputFileError(f"manifest '{p}' is empty; expected a header id,pipeline,input")
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputFileError(
            f"manifest '{p}': header has no column {', '.join(missing)}; expected"
            f" id,pipeline,input and optionally {','.join(OPTIONAL)} (got {','.join(header)})"
        )
    col = {h: i for i, h in enumerate(header)}
    base = p.resolve().parent
    cases: list[Case] = []
    seen: dict[str, int] = {}
    for k, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue  # blank line
        cell = {h: (row[i].strip() if i < len(row) else "") for h, i in col.items()}
        get = lambda name, cell=cell: cell.get(name, "")  # noqa: E731
        cid, pipe, inp = get("id"), get("pipeline").lower(), get("input")
        if not _ID.match(cid):
            raise OptionError(
                f"manifest '{p}' line {k}: id {cid!r} is not a folder name; use letters, digits,"
                " '.', '_' and '-' (starting with a letter or digit)"
            )
        if cid in seen:
            raise OptionError(f"manifest '{p}' line {k}: id {cid!r} repeats line {seen[cid]}; ids must be unique")
        seen[cid] = k
        if pipe not in PIPELINES:
            raise OptionError(
                f"manifest '{p}' line {k} ({cid}): pipeline {pipe!r}; expected one of {', '.join(PIPELINES)}"
            )
        if not inp:
            raise OptionError(f"manifest '{p}' line {k} ({cid}): the input column is empty")

        def resolve(v: str) -> str | None:
            return str((base / v).resolve()) if v else None

        cases.append(
            Case(
                id=cid,
                pipeline=pipe,
                input=resolve(inp),
                options=get("options"),
                rv=resolve(get("rv")),
                image=resolve(get("image")),
                line=k,
            )
        )
    if not cases:
        raise InputFileError(f"manifest '{p}' lists no cases (only a header)")
    return cases


def write_manifest(path, cases) -> Path:
    """Write cases as a manifest CSV (atomically), paths as given in each :class:`Case`."""
    from cardiac_unfold.mesh import write_atomic

    def writer(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([*REQUIRED, *OPTIONAL])
            for c in cases:
                w.writerow([c.id, c.pipeline, c.input, c.options, c.rv or "", c.image or ""])

    return write_atomic(path, writer)
