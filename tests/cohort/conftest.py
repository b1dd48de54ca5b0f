"""One small synthetic cohort (8 phantoms, one broken), run once locally, shared by the tests."""

from __future__ import annotations

import pytest

from cardiac_unfold.cohort import read_manifest, run_batch
from cardiac_unfold.cohort.synthetic import synthetic_cohort

#: seed 17: 8 cases of 4 anatomies, the posterior / roof / inferior patches in 6 / 2 / 1 of the 7
#: readable ones; case_003 (in the middle) is garbage on purpose
SEED = 17
N_CASES = 8
BROKEN = (3,)


@pytest.fixture(scope="session")
def cohort(tmp_path_factory):
    return synthetic_cohort(tmp_path_factory.mktemp("cohort"), N_CASES, seed=SEED,
                            edge_range_mm=(2.5, 3.0), broken=BROKEN)


@pytest.fixture(scope="session")
def local_run(cohort, tmp_path_factory):
    """The cohort run with two local worker processes."""
    out = tmp_path_factory.mktemp("batch") / "out"
    return run_batch(read_manifest(cohort.manifest), out, jobs=2), out
