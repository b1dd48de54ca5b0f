"""The mitral-valve plane: from a file, from text, or found automatically.

A MV plane is a :class:`~cardiac_unfold.prepare.cut.Plane` whose normal points from the atrium into
the ventricle (the side that is cut away).

Automatic MV (:func:`auto_mitral_plane`)
----------------------------------------
The MV lies on the side of the LA body opposite the pulmonary veins. Following the standardised
unfold map of Williams et al. (2017), whose main axis runs from the centroid of the PV ostia through
the body centroid:

* ``c`` = area-weighted centroid of the body (the surface without the vein and appendage cuts);
* direction ``d = unit(c − mean of the PV ostium centroids)`` (the LAA is left out: it lies beside
  the valve, not opposite it); with ``mv_near`` (a point on or near the valve) ``d = unit(mv_near −
  c)`` instead;
* ``L`` = extent of the body along ``d`` from ``c`` (largest ``(x − c) · d``);
* the plane passes through ``c + fraction · L · d`` with normal ``d``; ``fraction`` = 0.70 by
  default, moved outward in steps of 0.03 (up to 0.91) by :func:`~cardiac_unfold.prepare.cut.open_la`
  while the cut would touch a vein or appendage opening.

Measured on the real data in ``../shared/data`` (``tests/prepare``): the direction is within 13°
(LASC b002, its ``mitralplane.csv``) and 3° (Nuñez et al., its MV clip) of the reference valve
normal, and those valves sit at 0.78 and 0.65 of the body extent along their normal — hence 0.70.
The LA phantom of :mod:`cardiac_unfold.phantoms` puts its valve antero-inferior (normal
(0, −0.6, −0.8)), 43° from this axis: pass ``mv_near`` there, or give the plane.

References
----------
Williams SE, Tobon-Gomez C, Zuluaga MA, et al. Standardized unfold mapping: a technique to permit
left atrial regional data display and analysis. J Interv Card Electrophysiol 50:125–131, 2017.
Tobon-Gomez C et al. Benchmark for algorithms segmenting the left atrium from 3D CT and MRI
datasets. IEEE TMI 34(7), 2015 (``mitralplane.csv``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import area_centroid
from cardiac_unfold.prepare.landmarks import Plane, _triple

__all__ = ["read_mitral_plane", "parse_mv_plane", "auto_mitral_plane"]


def read_mitral_plane(path) -> Plane:
    """Read a MV plane file such as LASC'13's ``mitralplane.csv``.

    The format (LASC, checked on case b002): line 1 the normal ``nx,ny,nz``, line 2 a point
    ``x,y,z`` (mm), optional line 3 the ``insideout`` flag of the VTK clip that LASC applies
    (``1``: the side the normal points to is removed — the ventricle; ``0``: the other side, so the
    normal is flipped here).

    Returns
    -------
    Plane
        Normal pointing into the ventricle.

    Raises
    ------
    InputFileError
        Missing file or not in that format.
    """
    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "no such file"
        raise InputFileError(f"{path}: {what} (expected a MV plane file: normal, point)")
    rows = [ln.strip() for ln in path.read_text(encoding="latin-1").splitlines() if ln.strip()]
    try:
        normal = _triple(rows[0], "normal")
        point = _triple(rows[1], "point")
    except (IndexError, OptionError) as exc:
        raise InputFileError(
            f"{path}: not a MV plane file (line 1 the normal nx,ny,nz, line 2 a point x,y,z in mm):"
            f" {exc}"
        ) from exc
    flag = 1
    if len(rows) > 2:
        first = rows[2].split(",")[0].strip()
        if first not in ("0", "1"):
            raise InputFileError(f"{path}: line 3 must be the insideout flag 0 or 1, not '{rows[2]}'")
        flag = int(first)
    return Plane(point, normal if flag == 1 else -normal)


def parse_mv_plane(text: str) -> Plane:
    """``PX,PY,PZ:NX,NY,NZ`` (a point in mm and the normal into the ventricle), or a file path.

    Raises
    ------
    OptionError, InputFileError
    """
    text = str(text).strip()
    if ":" in text and not Path(text).exists():
        parts = text.split(":")
        if len(parts) != 2:
            raise OptionError(f"--mv-plane '{text}' is not PX,PY,PZ:NX,NY,NZ or a file")
        return Plane(_triple(parts[0], "MV plane point"), _triple(parts[1], "MV plane normal"))
    if Path(text).exists():
        return read_mitral_plane(text)
    raise OptionError(
        f"--mv-plane '{text}' is neither PX,PY,PZ:NX,NY,NZ nor an existing file (like LASC's"
        " mitralplane.csv)"
    )


def auto_mitral_plane(mesh: Mesh, removed, pv_centroids, *, mv_near=None,
                      fraction: float = 0.70) -> Plane:
    """MV plane opposite the pulmonary veins (see the module docstring).

    Parameters
    ----------
    mesh : Mesh
        The closed LA surface.
    removed : (m,) bool
        Faces of the vein and appendage cuts (left out of the body).
    pv_centroids : (k, 3) float, mm
        Centroids of the pulmonary-vein ostia (k ≥ 1).
    mv_near : (3,) float, mm, optional
        A point on or near the valve; sets the direction instead of the veins.
    fraction : float
        Where the plane sits, as a fraction of the body's extent from its centroid (0 < f < 1).

    Returns
    -------
    Plane
        Normal pointing into the ventricle.

    Raises
    ------
    LandmarkError
        No vein ostium (and no ``mv_near``) to orient the valve by.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.la(closed=True, edge_mm=3.0)
    >>> pl = auto_mitral_plane(ph.mesh, np.zeros(ph.mesh.n_faces, bool), np.zeros((0, 3)),
    ...                        mv_near=ph.mv.center)
    >>> bool(pl.normal @ ph.mv.normal > 0.95)
    True
    """
    if not 0.0 < fraction < 1.0:
        raise OptionError(f"fraction={fraction}; expected 0 < fraction < 1")
    V, F = mesh.V, mesh.F
    body = ~np.asarray(removed, dtype=bool)
    c = area_centroid(V, F[body])
    if mv_near is not None:
        q = np.asarray(mv_near, dtype=np.float64).reshape(-1)
        if q.shape != (3,) or not np.isfinite(q).all():
            raise OptionError(f"mv_near {mv_near!r} is not three finite coordinates (mm)")
        d = q - c
        what = "the point near the valve"
    else:
        P = np.asarray(pv_centroids, dtype=np.float64).reshape(-1, 3)
        if P.shape[0] == 0:
            raise LandmarkError(
                "no mitral valve found: the automatic MV needs the vein ostia (cut the veins with"
                " --labels, --pv or --cut) or a point near it; or give --mv-plane"
            )
        d = c - P.mean(axis=0)
        what = "the vein ostia"
    nd = float(np.linalg.norm(d))
    if nd < 1e-6:
        raise LandmarkError(
            f"no mitral valve found: {what} coincide with the body centroid; give --mv-plane"
        )
    d = d / nd
    ext = float(((V[np.unique(F[body])] - c) @ d).max())
    return Plane(c + fraction * ext * d, d)
