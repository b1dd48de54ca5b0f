"""Cohorts: many cases through the single-case commands, and group maps over them.

``manifest`` reads the case list, ``case`` runs one case (the ``la`` / ``lv`` command, in this
process, into a folder of its own, atomically), ``batch`` runs them all (local processes or a Dask
cluster), ``group`` resamples a point array of every case onto one 2D grid (mean, SD, frequency),
``synthetic`` writes a phantom cohort with known scar frequencies. docs/cohorts.md.
"""

from cardiac_unfold.cohort.batch import BatchResult, run_batch
from cardiac_unfold.cohort.case import CaseResult, run_case
from cardiac_unfold.cohort.manifest import Case, read_manifest

__all__ = ["BatchResult", "Case", "CaseResult", "read_manifest", "run_batch", "run_case"]
