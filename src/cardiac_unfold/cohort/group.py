"""Group maps: one point array of every case of a batch on one 2D grid; mean, SD, frequency.

**Common frame.** LA cases must all have been unfolded with one ``--layout`` (``template``: the
veins and the LAA on fixed circles; or ``standard``: start and orientation from the ostia, holes
where the anatomy puts them) and one ``--boundary``. Each map's ``uv`` (mm) is divided by its
square's side (disc: radius), so every case lies on the unit square [0, 1]² (disc: the unit disc
around 0); maps drawn in the ``endo`` view are mirrored back (u ↦ 1 − u; disc: u ↦ −u) so that all
are seen from outside, as the template is defined. LV cases use their ``bullseye`` coordinates
(unit disc, apex at 0, anterior +y, septum −x).

**Resampling.** The grid has ``grid × grid`` pixel centres over the domain's bounding box. For
each case, the triangle of its 2D map containing each pixel centre is found
(:class:`~cardiac_unfold.mapping.locate.PlanarLocator`) and the array is interpolated there
linearly (barycentric, :func:`~cardiac_unfold.mapping.transfer.interpolate`); pixels in a hole,
outside the map, or where the value is NaN are missing for that case. Cases are read one at a time
(memory: one case plus a few grids).

**Statistics per pixel** over the cases that cover it (``n``): ``mean``, ``sd`` (sample standard
deviation, n − 1; NaN where n < 2) and ``frequency``: the fraction of those cases whose value is
above ``threshold`` (``below=True``: below it), e.g. the fraction of patients with scar (a 0/1
array, threshold 0.5: inside the patch's boundary, which linear interpolation puts half-way along
the edges leaving it) or with bipolar voltage < 0.5 mV. Pixels covered by fewer than
``min_cases`` cases (default: half the cases) are NaN in all three (holes, and the edges of holes
whose place varies).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cardiac_unfold.cohort.case import MAP_ARRAY, OUTPUT, SIDECAR, read_record
from cardiac_unfold.errors import InputFileError, OptionError

GRID = 200


@dataclass(frozen=True, eq=False)
class GroupMaps:
    """Cohort maps of one point array on a common grid (module notes).

    Attributes
    ----------
    pipeline : str
        ``"la"`` or ``"lv"``.
    frame : str
        ``"template"``, ``"standard"`` (LA layouts) or ``"bullseye"`` (LV).
    domain : str
        ``"square"`` (unit square) or ``"disc"`` (unit disc around 0).
    array : str
    x, y : (grid,) float64
        Pixel centres (unit-square or unit-disc coordinates, dimensionless).
    mean, sd : (grid, grid) float64
        In the array's unit; row i is ``y[i]``, column j is ``x[j]``.
    frequency : (grid, grid) float64
        Fraction (0–1) of covering cases above (or below) ``threshold``.
    n : (grid, grid) int64
        Cases covering each pixel.
    case_ids : tuple of str
    threshold : float
    below : bool
    min_cases : int
    holes : dict of str to (2,) float
        Mean centre of each named hole over the cases (same coordinates as x, y; LA only).
    template : dict or None
        The template's circles (name → ((u, v), radius)), for the template frame.
    """

    pipeline: str
    frame: str
    domain: str
    array: str
    x: np.ndarray
    y: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    frequency: np.ndarray
    n: np.ndarray
    case_ids: tuple[str, ...]
    threshold: float
    below: bool
    min_cases: int
    holes: dict = field(default_factory=dict)
    template: dict | None = None

    @property
    def n_cases(self) -> int:
        return len(self.case_ids)

    def sample(self, name: str, points) -> np.ndarray:
        """Values of map ``name`` (``mean``, ``sd``, ``frequency``, ``n``) at the pixels nearest
        ``points`` (k, 2) (same coordinates as x, y)."""
        P = np.atleast_2d(np.asarray(points, dtype=np.float64))
        h = self.x[1] - self.x[0]
        i = np.clip(np.rint((P[:, 1] - self.y[0]) / h).astype(int), 0, self.y.size - 1)
        j = np.clip(np.rint((P[:, 0] - self.x[0]) / h).astype(int), 0, self.x.size - 1)
        return getattr(self, name)[i, j]

    def to_dict(self) -> dict:
        """JSON-ready description (no grids)."""
        return {
            "pipeline": self.pipeline,
            "frame": self.frame,
            "domain": self.domain,
            "array": self.array,
            "n_cases": self.n_cases,
            "case_ids": list(self.case_ids),
            "grid": int(self.x.size),
            "threshold": self.threshold,
            "below": self.below,
            "min_cases": self.min_cases,
            "holes": {k: [float(a) for a in v] for k, v in self.holes.items()},
            "definitions": {
                "mean": f"mean of {self.array} over the cases covering the pixel (unit of the array)",
                "sd": "sample standard deviation (n - 1) over those cases (unit of the array)",
                "frequency": f"fraction of those cases with {self.array} {'<' if self.below else '>'}"
                f" {self.threshold:g} (0-1)",
                "n": "cases covering the pixel (map there, value finite)",
                "coordinates": "unit square [0, 1]^2 (LA square: uv / side), unit disc (LA disc: uv /"
                " radius; LV: bullseye); epi view",
            },
        }

    def save(self, folder) -> dict:
        """Write ``<array>_group.npz`` (x, y, mean, sd, frequency, n) and ``<array>_group.json``
        into ``folder`` (atomically); returns the paths."""
        from cardiac_unfold.cli._common import write_json
        from cardiac_unfold.mesh import write_atomic

        folder = Path(folder)
        npz = folder / f"{self.array}_group.npz"

        def writer(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, x=self.x, y=self.y, mean=self.mean, sd=self.sd,
                                    frequency=self.frequency, n=self.n,
                                    case_ids=np.array(self.case_ids))

        write_atomic(npz, writer)
        js = write_json(folder / f"{self.array}_group.json", self.to_dict())
        return {"npz": npz, "json": js}


def finished_cases(outdir) -> list[tuple[str, Path]]:
    """(id, folder) of every finished case in a batch's output folder, sorted by id."""
    outdir = Path(outdir)
    if not outdir.is_dir():
        raise InputFileError(f"'{outdir}' is not a folder; give the OUTDIR of 'cardiac-unfold batch'")
    out = []
    for d in sorted(p for p in outdir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        rec = read_record(d)
        if rec is not None:
            out.append((rec["id"], d))
    return out


def _frame(pipeline: str, side: dict, cid: str) -> tuple[str, str]:
    if pipeline == "lv":
        return "bullseye", "disc"
    lay = side.get("layout")
    if not lay:
        raise OptionError(
            f"case {cid} was unfolded without --layout: group maps need every LA case in one layout;"
            " add '--layout template' (or 'standard') to the manifest's options and re-run the batch"
            " with --force"
        )
    return ("template" if "template" in lay else "standard"), side["domain"]["shape"]


def _unit_coordinates(pipeline: str, mesh, side: dict, domain: str) -> np.ndarray:
    uv = np.asarray(mesh.point_data[MAP_ARRAY[pipeline]], dtype=np.float64)[:, :2]
    if pipeline == "lv":
        return uv
    if domain == "square":
        uv = uv / side["domain"]["side_mm"]
        if side.get("view") == "endo":
            uv = np.c_[1.0 - uv[:, 0], uv[:, 1]]
    else:
        uv = uv / side["domain"]["radius_mm"]
        if side.get("view") == "endo":
            uv = np.c_[-uv[:, 0], uv[:, 1]]
    return uv


def _values(mesh, array: str, cid: str) -> np.ndarray:
    if array not in mesh.point_data:
        have = ", ".join(sorted(mesh.point_data)) or "none"
        raise OptionError(f"--array {array}: case {cid} has no such point array (it has {have})")
    v = np.asarray(mesh.point_data[array])
    if v.ndim != 1 or v.dtype.kind not in "biuf":
        raise OptionError(f"--array {array}: expected one number per vertex, case {cid} has shape"
                          f" {v.shape} {v.dtype}")
    return v.astype(np.float64)


def group_maps(
    outdir,
    array: str,
    *,
    grid: int = GRID,
    threshold: float = 0.5,
    below: bool = False,
    min_cases: int | None = None,
    pipeline: str | None = None,
) -> GroupMaps:
    """Mean, SD and frequency maps of point array ``array`` over the finished cases of a batch.

    Parameters
    ----------
    outdir : path
        The output folder of ``cardiac-unfold batch`` (its ``<id>/`` case folders).
    array : str
        Point array of the case outputs (e.g. ``scar``, ``bipolar_mV``, ``lat_ms``).
    grid : int
        Pixels per side (default 200).
    threshold : float
        Frequency threshold, in the array's unit.
    below : bool
        Count values below ``threshold`` instead of above.
    min_cases : int, optional
        Pixels covered by fewer cases are NaN (default: half the cases, rounded up).
    pipeline : str, optional
        ``la`` or ``lv``; required only when OUTDIR holds both.

    Returns
    -------
    GroupMaps
    """
    from cardiac_unfold.anatomy import OPENING_NAMES, OSTIUM_CODES
    from cardiac_unfold.mapping.locate import PlanarLocator
    from cardiac_unfold.mapping.transfer import interpolate
    from cardiac_unfold.mesh import read_mesh

    if not (isinstance(grid, int | np.integer) and 8 <= grid <= 4000):
        raise OptionError(f"--grid {grid}: expected 8 to 4000 pixels per side")
    if not np.isfinite(threshold):
        raise OptionError(f"--threshold {threshold}: expected a finite number")
    cases = finished_cases(outdir)
    recs = {cid: json.loads((d / "case.json").read_text()) for cid, d in cases}
    kinds = sorted({r["pipeline"] for r in recs.values()})
    if not cases:
        raise InputFileError(f"'{outdir}' holds no finished case (no <id>/case.json with status ok);"
                             " run 'cardiac-unfold batch' first")
    if pipeline is None:
        if len(kinds) > 1:
            raise OptionError(f"'{outdir}' holds la and lv cases; choose one with --pipeline")
        pipeline = kinds[0]
    elif pipeline not in kinds:
        raise OptionError(f"--pipeline {pipeline}: '{outdir}' holds only {', '.join(kinds)} cases")
    cases = [(cid, d) for cid, d in cases if recs[cid]["pipeline"] == pipeline]
    if min_cases is None:
        min_cases = math.ceil(len(cases) / 2)
    if not 1 <= min_cases <= len(cases):
        raise OptionError(f"--min-cases {min_cases}: expected 1 to {len(cases)} (the cases)")

    frame = domain = None
    n = mean = m2 = hits = None
    centres: dict[str, list] = {}
    inv = {c: k for k, c in OSTIUM_CODES.items() if k in OPENING_NAMES}
    for cid, d in cases:
        side = json.loads((d / SIDECAR).read_text())
        f = _frame(pipeline, side, cid)
        if frame is None:
            frame, domain = f
            lo = 0.0 if domain == "square" else -1.0
            x = lo + (1.0 - lo) * (np.arange(grid) + 0.5) / grid
            X, Y = np.meshgrid(x, x)
            P = np.c_[X.ravel(), Y.ravel()]
            n = np.zeros(P.shape[0], dtype=np.int64)
            mean, m2, hits = np.zeros(P.shape[0]), np.zeros(P.shape[0]), np.zeros(P.shape[0], np.int64)
        elif f != (frame, domain):
            raise OptionError(
                f"case {cid} is in the {f[0]} layout on a {f[1]}, the others in the {frame} layout"
                f" on a {domain}: re-run the batch with one --layout and --boundary for every case"
            )
        mesh = read_mesh(d / OUTPUT)
        uv = _unit_coordinates(pipeline, mesh, side, domain)
        vals = _values(mesh, array, cid)
        hit = PlanarLocator(uv, mesh.F).locate(P)
        v = interpolate(vals, mesh.F, hit.face, hit.bary)
        ok = np.isfinite(v)
        # Welford's update, vectorised over the pixels this case covers
        n[ok] += 1
        delta = v[ok] - mean[ok]
        mean[ok] += delta / n[ok]
        m2[ok] += delta * (v[ok] - mean[ok])
        hits[ok] += (v[ok] < threshold) if below else (v[ok] > threshold)
        if "ostium" in mesh.point_data and pipeline == "la":
            code = np.asarray(mesh.point_data["ostium"])
            for c in np.unique(code):
                if int(c) in inv:
                    centres.setdefault(inv[int(c)], []).append(uv[code == c].mean(axis=0))
    shown = n >= min_cases
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_ = np.where(shown, mean, np.nan)
        sd = np.where(shown & (n >= 2), np.sqrt(m2 / np.maximum(n - 1, 1)), np.nan)
        freq = np.where(shown, hits / np.maximum(n, 1), np.nan)
    shape = (grid, grid)
    template = None
    if frame == "template":
        from cardiac_unfold.unfold.template import TEMPLATE

        template = dict(TEMPLATE)
    return GroupMaps(
        pipeline=pipeline,
        frame=frame,
        domain=domain,
        array=array,
        x=x,
        y=x.copy(),
        mean=mean_.reshape(shape),
        sd=sd.reshape(shape),
        frequency=freq.reshape(shape),
        n=n.reshape(shape),
        case_ids=tuple(cid for cid, _ in cases),
        threshold=float(threshold),
        below=bool(below),
        min_cases=int(min_cases),
        holes={k: np.mean(v, axis=0) for k, v in centres.items()},
        template=template,
    )
