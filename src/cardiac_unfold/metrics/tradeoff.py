"""The angle/area trade-off of the default LA map over λ.

For each λ the surface is unfolded again (:func:`cardiac_unfold.unfold.la.unfold_la`, default
method) and two numbers are taken from the per-triangle Jacobians
(:func:`cardiac_unfold.metrics.distortion.distortion`), both weighted by 3D area:

* the **area error**, mean |log2(2D area / 3D area)| (0 = every triangle keeps its area; uv is
  scaled so that the total areas match);
* the **angle error**, mean σ1/σ2 (1 = angles kept).

λ = 1 is the angle-faithful harmonic map, λ = 0 the area-faithful one; on the real atria the
curve is monotone (``docs/la_unfold.md``). Triangles of zero 2D area (three MV-rim vertices on
one side of the square) have no logarithm and are left out of both means.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics.distortion import distortion

#: λ values of the default curve
LAMBDAS = (1.0, 0.75, 0.5, 0.25, 0.0)


@dataclass(frozen=True)
class TradeOff:
    """One curve: ``lam``, ``area_error`` (mean |log2 A2/A3|), ``angle_error`` (mean σ1/σ2),
    ``n_flipped`` and ``seconds`` per λ, all (k,) arrays."""

    lam: np.ndarray
    area_error: np.ndarray
    angle_error: np.ndarray
    n_flipped: np.ndarray
    seconds: np.ndarray

    @property
    def monotone(self) -> bool:
        """Area error falls and angle error rises as λ falls (strictly)."""
        o = np.argsort(-self.lam)
        return bool(np.all(np.diff(self.area_error[o]) < 0) and np.all(np.diff(self.angle_error[o]) > 0))

    def to_dict(self) -> dict:
        return {
            "definition": "per lambda: mean |log2(A2D/A3D)| and mean sigma1/sigma2, 3D-area weighted",
            "lambda": self.lam.tolist(),
            "mean_abs_log2_area_ratio": self.area_error.tolist(),
            "mean_sigma1_over_sigma2": self.angle_error.tolist(),
            "n_flipped": self.n_flipped.tolist(),
            "seconds": self.seconds.tolist(),
            "monotone": self.monotone,
        }


def map_errors(V, F, uv) -> tuple[float, float]:
    """(mean |log2(A2/A3)|, mean σ1/σ2) of a map, weighted by 3D area (module notes)."""
    d = distortion(V, F, uv)
    a3 = geometry.face_areas(V, F)
    r = np.abs(geometry.face_areas(uv, F)) / np.where(a3 > 0, a3, np.nan)
    r *= a3.sum() / np.abs(geometry.face_areas(uv, F)).sum()
    ok = np.isfinite(r) & (r > 0) & np.isfinite(d.conformal)
    w = a3[ok] / a3[ok].sum()
    return float(w @ np.abs(np.log2(r[ok]))), float(w @ d.conformal[ok])


def tradeoff_curve(mesh: Mesh, *, lams=LAMBDAS, **unfold_kw) -> TradeOff:
    """Unfold ``mesh`` at each λ and measure both errors (module notes).

    Parameters
    ----------
    mesh : Mesh
        An LA opened at the MV (e.g. an output of ``cardiac-unfold la``).
    lams : sequence of float in [0, 1]
    **unfold_kw
        Passed to :func:`~cardiac_unfold.unfold.la.unfold_la` (``start_xyz``, ``view``, …).

    Returns
    -------
    TradeOff
    """
    import time
    import warnings

    from cardiac_unfold.mesh import CardiacUnfoldWarning
    from cardiac_unfold.unfold.la import unfold_la

    rows = []
    for lam in lams:
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CardiacUnfoldWarning)  # counted below
            res = unfold_la(mesh, lam=float(lam), **unfold_kw)
        a, g = map_errors(res.V, res.F, res.uv)
        rows.append((float(lam), a, g, res.n_flipped, time.perf_counter() - t))
    c = [np.array(x) for x in zip(*rows)]
    return TradeOff(c[0], c[1], c[2], c[3].astype(np.int64), c[4])


__all__ = ["LAMBDAS", "TradeOff", "map_errors", "tradeoff_curve"]
