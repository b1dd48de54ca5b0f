"""The layout part of the plausibility gate (prepare/gate.py::check_layout).

A template hole left away from its template place makes the map incomparable across patients,
which is what the template layout is for, so it is a failure (an error in ``la`` unless
``--force``), not a warning.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from cardiac_unfold.prepare import gate


@dataclass
class _Hole:
    name: str
    centre_error_mm: float


@dataclass
class _Layout:
    quadrants_ok: bool = True
    holes: tuple = ()


def test_standard_layout_in_quadrants_passes():
    assert gate.check_layout(_Layout()) == []
    assert gate.check_layout(None) == []


def test_veins_out_of_quadrants_fail():
    (f,) = gate.check_layout(_Layout(quadrants_ok=False))
    assert f.check == "quadrants" and "--mirrored-frame" in f.fix


def test_template_holes_at_their_place_pass():
    holes = (_Hole("LSPV", 0.0), _Hole("LAA", 0.84), _Hole("RIPV", 0.99))
    assert gate.check_layout(_Layout(holes=holes)) == []


def test_template_hole_off_its_place_fails_naming_it_and_the_fix():
    holes = (_Hole("LSPV", 28.6), _Hole("RSPV", 0.1), _Hole("LAA", 41.7))
    (f,) = gate.check_layout(_Layout(holes=holes))
    assert f.check == "template" and f.loop == "LSPV, LAA"
    assert "LAA 41.7 mm off" in f.message and "RSPV" not in f.message
    assert "--layout standard" in f.fix
    # exactly at the bound is off (the bound is "within 1 mm")
    (g,) = gate.check_layout(_Layout(holes=(_Hole("LIPV", gate.MAX_TEMPLATE_CENTRE_ERROR_MM),)))
    assert g.loop == "LIPV"
    with pytest.raises(gate.PlausibilityError, match="LAA 41.7 mm off"):
        gate.enforce([f], force=False)
    gate.enforce([f], force=True)  # --force keeps the map and reports the failure
