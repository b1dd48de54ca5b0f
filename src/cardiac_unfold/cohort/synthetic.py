"""A synthetic LA cohort with known scar frequencies (tests, the benchmark and the demo).

Each case is an open LA phantom (:func:`cardiac_unfold.phantoms.la`) of a random anatomy from
:data:`~cardiac_unfold.phantoms.LA_VARIANTS` (vein lengths, appendage size, a right middle vein, a
tilted valve: :data:`VARIANTS`), a random mesh resolution (``edge_mm``) and a random
anisotropic scaling of the whole atrium (each axis by a factor in ``scale_range``). Its point
array ``scar`` (uint8 0/1) holds scar patches: patch *k* (:data:`PATCHES`: a direction from the
LA centre, a radius) is present in a case with probability ``p_k``, drawn independently; present,
it marks every vertex within ``radius_mm`` (3D distance, before the scaling) of the surface point
in that direction. So the truth of the group scar-frequency map at patch *k* is its realised
frequency (cases with the patch / cases), itself Binomial(n, p_k) / n around ``p_k``.

All randomness comes from ``numpy.random.default_rng(seed)``: one seed, one cohort.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cardiac_unfold.cohort.manifest import Case, write_manifest


@dataclass(frozen=True)
class Patch:
    """A scar patch of the synthetic cohort: direction from the LA centre (LPS), radius (mm),
    probability of being present in a case."""

    name: str
    direction: tuple[float, float, float]
    radius_mm: float
    probability: float


#: posterior wall (between the veins), roof, and the inferior posterior wall near the valve; their
#: centres are ≥ 16 mm apart (3D, before scaling), more than the sum of any two radii: each
#: patch's centre lies in no other patch
PATCHES = (
    Patch("posterior", (0.0, 1.0, 0.0), 8.0, 0.7),
    Patch("roof", (0.0, 0.35, 1.0), 7.0, 0.4),
    Patch("inferior", (0.0, 0.6, -0.8), 6.0, 0.15),
)
#: anatomies drawn (indices into LA_VARIANTS): all but the common left trunk (its one left ostium
#: moves the standard layout's posterior wall by up to 0.15 of the side, measured: the patches
#: would no longer overlap between cases) and the 35° sideways valve (its phantom does not open at
#: every resolution)
VARIANTS = (0, 1, 2, 3, 4, 5, 7, 8)
#: the options every synthetic case is unfolded with: the standard layout (the template layout
#: refuses these phantoms: their appendage is superior, the template's below the left veins, and
#: carrying it there folds 13–16 % of the triangles; docs/cohorts.md), the default harmonic map
OPTIONS = "--layout standard"


@dataclass(frozen=True)
class SyntheticCohort:
    """A written synthetic cohort and its truth.

    Attributes
    ----------
    manifest : Path
    cases : tuple of Case
    patches : tuple of Patch
    present : (n_cases, n_patches) bool
        Which patch each case has.
    centre_vertex : (n_cases, n_patches) int64
        Index (in the case's input mesh) of each patch's centre vertex.
    variant : tuple of str
        The anatomy of each case.
    edge_mm : (n_cases,) float64, mm
    scale : (n_cases, 3) float64
        The scaling of each case's x, y, z.
    broken : tuple of str
        Ids of the cases made unreadable on purpose.
    """

    manifest: Path
    cases: tuple[Case, ...]
    patches: tuple[Patch, ...]
    present: np.ndarray
    centre_vertex: np.ndarray
    variant: tuple[str, ...]
    edge_mm: np.ndarray
    scale: np.ndarray
    broken: tuple[str, ...]

    def frequency(self) -> np.ndarray:
        """Realised frequency of each patch over the readable cases, (n_patches,)."""
        ok = np.array([c.id not in self.broken for c in self.cases])
        return self.present[ok].mean(axis=0)

    def patch_positions(self, batch_dir) -> tuple[np.ndarray, np.ndarray]:
        """Mean and SD (over the readable cases) of each patch centre's place on the map.

        Read from the batch output ``batch_dir/<id>/unfold.vtp`` (+ ``unfold.json``) of this
        cohort: the centre vertex found through ``source_id``, its ``uv`` divided by the side.
        Returns ``(mean, sd)``, each (n_patches, 2), in fractions of the side.
        """
        import json

        from cardiac_unfold.mesh import read_mesh

        out = Path(batch_dir)
        pos = []
        for i, c in enumerate(self.cases):
            if c.id in self.broken:
                continue
            m = read_mesh(out / c.id / "unfold.vtp")
            side = json.loads((out / c.id / "unfold.json").read_text())["domain"]["side_mm"]
            sid = np.asarray(m.point_data["source_id"])
            rows = [np.flatnonzero(sid == v)[0] for v in self.centre_vertex[i]]
            pos.append(np.asarray(m.point_data["uv"])[rows] / side)
        return np.mean(pos, axis=0), np.std(pos, axis=0)


def _centre_vertex(V: np.ndarray, direction) -> int:
    """The vertex in ``direction`` from the centre (largest cosine with it)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    return int(np.argmax((V @ d) / np.linalg.norm(V, axis=1)))


def synthetic_cohort(
    folder,
    n_cases: int,
    *,
    seed: int = 0,
    patches=PATCHES,
    edge_range_mm=(1.8, 3.0),
    scale_range=(0.85, 1.15),
    broken=(),
    options: str = OPTIONS,
) -> SyntheticCohort:
    """Write ``n_cases`` LA phantoms with scar patches and their manifest into ``folder``.

    Parameters
    ----------
    folder : path
        Created if missing; receives ``case_NNN.vtp`` and ``manifest.csv``.
    n_cases : int
    seed : int
    patches : tuple of Patch
    edge_range_mm : (float, float), mm
        Mesh resolution (mean edge length) drawn uniformly in this range.
    scale_range : (float, float)
        Per-axis scaling drawn uniformly in this range.
    broken : sequence of int
        Indices of cases whose mesh file is replaced by garbage (a case that must fail).
    options : str
        The ``la`` options of every case.

    Returns
    -------
    SyntheticCohort

    Examples
    --------
    >>> import tempfile
    >>> sc = synthetic_cohort(tempfile.mkdtemp(), 2, seed=1, edge_range_mm=(3, 3))
    >>> sc.present.shape, [c.pipeline for c in sc.cases]
    ((2, 3), ['la', 'la'])
    """
    from cardiac_unfold import phantoms
    from cardiac_unfold.mesh import write_mesh

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    cases, present, centres, names, edges, scales = [], [], [], [], [], []
    for i in range(n_cases):
        while True:  # a resolution at which this anatomy's phantom opens (construction check)
            v = phantoms.LA_VARIANTS[int(rng.choice(VARIANTS))]
            edge = float(rng.uniform(*edge_range_mm))
            try:
                ph = phantoms.la(edge_mm=edge, seed=int(rng.integers(1 << 16)), variant=v)
                break
            except RuntimeError:
                continue
        S = rng.uniform(*scale_range, size=3)
        has = rng.random(len(patches)) < np.array([p.probability for p in patches])
        V = ph.mesh.V
        scar = np.zeros(V.shape[0], dtype=np.uint8)
        cv = np.array([_centre_vertex(V, p.direction) for p in patches], dtype=np.int64)
        for p, c, on in zip(patches, cv, has):
            if on:
                scar[np.linalg.norm(V - V[c], axis=1) <= p.radius_mm] = 1
        mesh = ph.mesh.replace(V=V * S).with_point_data(scar=scar)
        cid = f"case_{i:03d}"
        path = folder / f"{cid}.vtp"
        write_mesh(mesh, path)
        if i in broken:
            path.write_bytes(b"this is not a VTK file\n")
        cases.append(Case(cid, "la", str(path.resolve()), options, line=i + 2))
        present.append(has)
        centres.append(cv)
        names.append(v.name)
        edges.append(edge)
        scales.append(S)
    manifest = write_manifest(folder / "manifest.csv", cases)
    return SyntheticCohort(
        manifest=manifest,
        cases=tuple(cases),
        patches=tuple(patches),
        present=np.array(present, dtype=bool).reshape(n_cases, len(patches)),
        centre_vertex=np.array(centres, dtype=np.int64).reshape(n_cases, len(patches)),
        variant=tuple(names),
        edge_mm=np.array(edges),
        scale=np.array(scales).reshape(n_cases, 3),
        broken=tuple(f"case_{i:03d}" for i in broken),
    )
