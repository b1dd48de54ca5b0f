"""Naming LA openings from their geometry (prepare/naming.py).

Truth: the LA phantom's constructed ostia (right-handed LPS frame) and the labelled real atria
(LASC b002, Nuñez: mirrored frames, see docs/prepare.md). The rules must give the same names under
rigid motions, and the mirror image with ``mirrored_frame=True``.
"""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold import phantoms
from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.prepare.naming import name_openings

NAMES = ["LSPV", "LIPV", "RSPV", "RIPV", "LAA"]


@pytest.fixture(scope="module")
def ph():
    return phantoms.la(closed=True, edge_mm=3.0)


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))  # proper rotation


def test_phantom_ostia_named(ph):
    C = np.array([ph.ostia[n].center for n in NAMES])
    got = name_openings(ph.mv.center, C)
    assert [o.name for o in got] == NAMES
    assert all(0 < o.confidence <= 1 for o in got)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_rigid_motion_and_order_do_not_change_names(ph, seed):
    R = _rotation(seed)
    t = np.random.default_rng(seed).normal(scale=50, size=3)
    perm = np.random.default_rng(seed).permutation(5)
    C = np.array([ph.ostia[n].center for n in NAMES]) @ R.T + t
    got = name_openings(ph.mv.center @ R.T + t, C[perm])
    assert [o.name for o in got] == [NAMES[i] for i in perm]


def test_mirror_image_needs_mirrored_frame(ph):
    M = np.diag([-1.0, 1.0, 1.0])  # a left-handed copy: the anatomy is the same, the frame is not
    C = np.array([ph.ostia[n].center for n in NAMES]) @ M
    mv = ph.mv.center @ M
    assert [o.name for o in name_openings(mv, C, mirrored_frame=True)] == NAMES
    # read as a right-handed frame, left/right still follow the LAA; superior/inferior swap
    swapped = [o.name for o in name_openings(mv, C)]
    assert swapped == ["LIPV", "LSPV", "RIPV", "RSPV", "LAA"]


def test_without_laa_side_from_mv(ph):
    C = np.array([ph.ostia[n].center for n in NAMES[:4]])
    # move the MV 10 mm to the left (real atria: 9-23 mm), the phantom's is central
    got = name_openings(ph.mv.center + [10.0, 0, 0], C)
    assert [o.name for o in got] == NAMES[:4]


def test_appendage_point_gives_side(ph):
    C = np.array([ph.ostia[n].center for n in NAMES[:4]])
    got = name_openings(ph.mv.center - [10.0, 0, 0], C, appendage=ph.ostia["LAA"].center)
    assert [o.name for o in got] == NAMES[:4]  # the LAA wins over a misleading MV offset


def test_common_trunk_and_middle_vein(ph):
    C = {n: ph.ostia[n].center for n in NAMES}
    trunk = (C["LSPV"] + C["LIPV"]) / 2
    # three veins and the appendage on the surface (an open LA that kept its LAA): a pair and
    # a common trunk. (Four holes of an LA opened elsewhere are read as four veins: a trunk +
    # LAA hole set is not told apart from two pairs by position alone; docs/prepare.md.)
    got = name_openings(ph.mv.center, [trunk, C["RSPV"], C["RIPV"]], appendage=C["LAA"])
    assert [o.name for o in got] == ["LCPV", "RSPV", "RIPV"]
    middle = (C["RSPV"] + C["RIPV"]) / 2 + [-6.0, 4.0, 0.0]
    got = name_openings(ph.mv.center, [*[C[n] for n in NAMES], middle])
    assert [o.name for o in got] == [*NAMES, "RMPV"]


def test_four_openings_with_a_known_trunk_are_trunk_pair_and_appendage(ph):
    C = {n: ph.ostia[n].center for n in NAMES}
    trunk = (C["LSPV"] + C["LIPV"]) / 2
    openings = [C["RIPV"], trunk, C["LAA"], C["RSPV"]]
    # without knowing the trunk, four openings are read as four veins (two pairs)
    assert "LAA" not in [o.name for o in name_openings(ph.mv.center, openings)]
    got = name_openings(ph.mv.center, openings, trunks=[False, True, False, False])
    assert [o.name for o in got] == ["RIPV", "LCPV", "LAA", "RSPV"]
    # a mirror image with mirrored_frame: the same names
    M = np.diag([-1.0, 1.0, 1.0])
    got = name_openings(ph.mv.center @ M, np.array(openings) @ M, mirrored_frame=True,
                        trunks=[False, True, False, False])
    assert [o.name for o in got] == ["RIPV", "LCPV", "LAA", "RSPV"]


def test_too_few_openings(ph):
    with pytest.raises(LandmarkError, match="at least three"):
        name_openings(ph.mv.center, [ph.ostia["LSPV"].center, ph.ostia["RSPV"].center])
