"""Plausibility gate: an opening (and a layout) that fails its own checks is an error.

Before an LA is flattened its opening is checked (:func:`check_opening`); after a standard layout
its arrangement (:func:`check_layout`). ``cardiac-unfold la`` and ``prepare`` stop with one
``error:`` line naming the first failing loop and the option that fixes it, unless ``--force``
is given (then the failures are printed as notes and kept in the JSON sidecar under
``plausibility``).

The bounds, and how they were chosen (leave-one-out over the closed real atria of
``../shared/data`` — b002, Nuñez, SUM, each opened by labels or points and zero-click — and the
LA phantom; the table is in ``docs/prepare.md``, produced by ``benchmarks/prepare_loo.py``):

* a vein or appendage ostium is at most :data:`MAX_OSTIUM_PERIMETER_MM` around. The largest
  measured is 97 mm (b002 zero-click, its RSPV), then 89 mm (b002's RSPV along its zig-zag label
  border); an LA body is 160–190 mm around. With each case left out, "1.1 × the largest of the
  others" gives 98–107 mm; 100 mm passes every case and refuses the 122 mm and 147 mm cuts that
  prompted the gate;
* one vein or appendage cut removes at most :data:`MAX_OSTIUM_AREA_FRACTION` of the surface
  (checked while cutting, in :func:`~cardiac_unfold.prepare.cut.open_la`). Label regions measure
  1.9–8.0 % per vein or appendage on b002 and Nuñez, 9 % on the phantom and 16.4 % for the
  family's big appendage (``phantoms.LA_VARIANTS``); 25 % (1.5 × the largest) refuses the LAA cut
  that removed half an atrium;
* the opened LA keeps at least :data:`MIN_KEPT_FRACTION` of the input area. Kept shares measured:
  0.43–0.73 (the phantom's and SUM's long veins keep the least); "0.9 × the smallest of the others"
  gives 0.39–0.41. The shipped 0.3 sits below, as a last net: a cut that eats the body is caught
  first by the two bounds above;
* the MV rim is longer than every pulmonary-vein loop and it is the loop the MV cut made (by
  construction of :func:`~cardiac_unfold.prepare.cut.open_la`: never "the longest loop");
* the map itself (:func:`check_map`, every ``la`` run): no folded triangles — a map that is not
  one-to-one somewhere is an error naming the option that avoids it.
"""

from __future__ import annotations

from dataclasses import dataclass

from cardiac_unfold.errors import LandmarkError

__all__ = [
    "MAX_OSTIUM_PERIMETER_MM",
    "MAX_OSTIUM_AREA_FRACTION",
    "MIN_KEPT_FRACTION",
    "PlausibilityError",
    "Failure",
    "check_opening",
    "check_layout",
    "check_map",
    "enforce",
    "summary",
]

#: Largest perimeter of a vein or appendage ostium, mm.
MAX_OSTIUM_PERIMETER_MM = 100.0
#: Largest share of the LA surface one vein or appendage cut may remove.
MAX_OSTIUM_AREA_FRACTION = 0.25
#: Smallest share of the input's area an opened LA keeps.
MIN_KEPT_FRACTION = 0.3

_PV = ("LSPV", "LIPV", "RSPV", "RIPV")


class PlausibilityError(LandmarkError):
    """The opening or the layout fails its own plausibility check."""


@dataclass(frozen=True)
class Failure:
    """One failed check: what, on which loop, and the option that fixes it."""

    check: str
    loop: str
    message: str
    fix: str

    def to_dict(self) -> dict:
        return {"check": self.check, "loop": self.loop, "message": self.message, "fix": self.fix}


def check_opening(opened, input_area_mm2: float | None = None) -> list[Failure]:
    """Check an :class:`~cardiac_unfold.prepare.cut.OpenedLA` (module docstring).

    Parameters
    ----------
    opened : OpenedLA
    input_area_mm2 : float, mm², optional
        Area of the surface before opening (for the kept-area check).

    Returns
    -------
    list of Failure
        Empty when every check passes.
    """
    from cardiac_unfold.mesh.geometry import surface_area

    out: list[Failure] = []
    info = opened.info
    if "MV" not in info:
        out.append(Failure("mv", "MV", "no MV rim", "give the valve with --mv-plane"))
        return out
    mv = info["MV"]
    for nm, c in info.items():
        if nm == "MV" or nm.startswith("DEFECT"):
            continue
        if c.perimeter_mm > MAX_OSTIUM_PERIMETER_MM:
            out.append(Failure(
                "ostium-perimeter", nm,
                f"the {nm} loop is {c.perimeter_mm:.0f} mm around (a vein or appendage ostium is at"
                f" most {MAX_OSTIUM_PERIMETER_MM:g} mm): its cut reaches into the body",
                f"give a point farther inside the {nm} (--pv {nm}:X,Y,Z) or a plane (--cut {nm}:...)",
            ))
        if nm in _PV and c.perimeter_mm >= mv.perimeter_mm:
            out.append(Failure(
                "mv-longest", nm,
                f"the {nm} loop ({c.perimeter_mm:.0f} mm) is not shorter than the MV rim"
                f" ({mv.perimeter_mm:.0f} mm)",
                f"check the MV (--mv-plane PX,PY,PZ:NX,NY,NZ) and the {nm} cut",
            ))
    if input_area_mm2:
        kept = surface_area(opened.mesh.V, opened.mesh.F) / float(input_area_mm2)
        if kept < MIN_KEPT_FRACTION:
            worst = max((c for n, c in info.items() if n != "MV"), key=lambda c: c.perimeter_mm,
                        default=mv)
            out.append(Failure(
                "kept-area", worst.name,
                f"the opened LA keeps {100 * kept:.0f}% of the input's area (at least"
                f" {100 * MIN_KEPT_FRACTION:g}% is expected); the largest cut is {worst.name}",
                f"check the {worst.name} cut (--pv/--cut {worst.name}) and the MV (--mv-plane)",
            ))
    return out


def check_layout(layout) -> list[Failure]:
    """Check a standard layout: every named vein in its quadrant."""
    if layout is None or layout.quadrants_ok:
        return []
    return [Failure(
        "quadrants", "PV",
        "the veins are not in their quadrants of the standard layout (LSPV upper-left, LIPV"
        " lower-left, RSPV upper-right, RIPV lower-right)",
        "check the vein names (--pv NAME:X,Y,Z, --labels, or --mirrored-frame for a left-handed"
        " frame)",
    )]


def check_map(unfold, layout_name: str | None = None) -> list[Failure]:
    """Check the flattened map: no folded (flipped) triangles."""
    n = int(getattr(unfold, "n_flipped", 0))
    if n == 0:
        return []
    if getattr(unfold, "boundary", None) == "bspline":
        why = unfold.fold_reason() if hasattr(unfold, "fold_reason") else ""
        fix = (f"{why + ': ' if why else ''}an appendage or a vein sleeve left on bulges away from"
               " the smooth B-spline surface; cut it at its ostium (give the closed LA, with --pv"
               " NAME:X,Y,Z for that vein or appendage) or use --engine mesh (its default map does"
               " not fold)")
    elif layout_name == "template":
        fix = "use --layout standard (its map does not fold), or check the vein names"
    elif getattr(unfold, "method", "harmonic") != "harmonic":
        fix = "use the default --method harmonic (fold-free)"
    else:
        fix = "use --method mvc (mean-value weights: never fold with a convex boundary)"
    return [Failure(
        "folds", "map",
        f"{n} of {unfold.F.shape[0]} triangles are folded (flipped) in the 2D map: it is not"
        " one-to-one there",
        fix,
    )]


def enforce(failures: list[Failure], *, force: bool) -> None:
    """Raise :class:`PlausibilityError` for the first failure unless ``force``."""
    if failures and not force:
        f = failures[0]
        more = f" ({len(failures) - 1} more check(s) failed)" if len(failures) > 1 else ""
        raise PlausibilityError(
            f"implausible result: {f.message}{more}; {f.fix}; or pass --force to write it anyway"
        )


def summary(failures: list[Failure]) -> dict:
    """JSON for the sidecar."""
    return {"ok": not failures, "failures": [f.to_dict() for f in failures]}
