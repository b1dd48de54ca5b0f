"""The atrial frame (left, posterior, superior) from the named veins, and the regions of
Karim et al. 2014 (roof, anterior, posterior, left, right, inferior) it defines.

Moved from :mod:`cardiac_unfold.metrics.regions` (which re-exports every name); the method is in
that module's docstring, section *Regions*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.metrics.geodesic import (
    farthest_point_sampling,
)
from cardiac_unfold.metrics.openings import PV_NAMES, AtrialOpenings

#: region names in label order (label = index); the first five are the paper's
REGIONS = ("roof", "anterior", "posterior", "left", "right", "inferior")
PAPER_REGIONS = REGIONS[:5]


# ---------------------------------------------------------------------------------------------
# frame and regions
@dataclass(frozen=True)
class AtrialFrame:
    """Anatomical directions of one LA (unit vectors in the mesh's coordinates) and its centre.

    Attributes
    ----------
    origin : (3,) float64, mm
        Area-weighted centroid of the surface.
    left, posterior, superior : (3,) float64
        Orthonormal axes (see the module notes).
    handedness : str
        ``"right"`` if superior = left × posterior (vein names agree with a right-handed patient
        frame), else ``"left"``.
    """

    origin: np.ndarray
    left: np.ndarray
    posterior: np.ndarray
    superior: np.ndarray
    handedness: str

    def to_dict(self) -> dict:
        return {
            k: (np.asarray(getattr(self, k)).tolist() if k != "handedness" else self.handedness)
            for k in ("origin", "left", "posterior", "superior", "handedness")
        }


def atrial_frame(V, F, openings: AtrialOpenings) -> AtrialFrame:
    """The region frame of :func:`region_labels` from the four named veins and the MV rim.

    Raises
    ------
    LandmarkError
        One of LSPV, LIPV, RSPV, RIPV is not named (the message says how to name it).
    """
    missing = openings.missing_veins()
    if missing:
        raise LandmarkError(
            f"regions need the four pulmonary veins; {', '.join(missing)} not named"
            f" (naming: {openings.naming}); pass --ostia JSON with their centroids, or"
            " --left-dir/--superior-dir to name four unlabelled holes by position"
        )
    nm = openings.named()
    C = {k: np.asarray(nm[k].centroid_mm, dtype=np.float64) for k in PV_NAMES}
    left = C["LSPV"] + C["LIPV"] - C["RSPV"] - C["RIPV"]
    left /= np.linalg.norm(left)
    P4 = np.array([C[k] for k in PV_NAMES])
    c = P4.mean(axis=0)
    mv = np.asarray(openings.rim_centroid_mm, dtype=np.float64)
    _, sv, vt = np.linalg.svd(P4 - c)
    post = vt[2] - (vt[2] @ left) * left
    if np.linalg.norm(post) < 0.3:  # veins nearly in a line: fall back on the MV direction
        post = (c - mv) - ((c - mv) @ left) * left
    post /= np.linalg.norm(post)
    if post @ (c - mv) < 0:
        post = -post
    sup = np.cross(left, post)
    s_veins = C["LSPV"] + C["RSPV"] - C["LIPV"] - C["RIPV"]
    hand = "right"
    if sup @ s_veins < 0:
        sup, hand = -sup, "left"
    origin = geometry.area_centroid(V, F)
    return AtrialFrame(origin=origin, left=left, posterior=post, superior=sup, handedness=hand)


def region_labels(V, frame: AtrialFrame) -> np.ndarray:
    """Region of every vertex, ``(n,) int64`` indexing :data:`REGIONS` (module notes)."""
    D = np.asarray(V, dtype=np.float64) - frame.origin
    D /= np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-12)
    S = np.stack(
        [
            D @ frame.superior,
            -(D @ frame.posterior),
            D @ frame.posterior,
            D @ frame.left,
            -(D @ frame.left),
            -(D @ frame.superior),
        ],
        axis=1,
    )
    return np.argmax(S, axis=1).astype(np.int64)


def region_landmarks(
    V,
    F,
    labels,
    *,
    per_region: int = 8,
    margin_mm: float = 2.0,
    boundary_vertices: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """``per_region`` landmark vertices per region by farthest-point sampling.

    Candidates are the region's vertices at least ``margin_mm`` (3D) from every boundary vertex.
    """
    V = np.asarray(V)
    if boundary_vertices is None:
        boundary_vertices = np.unique(topology.boundary_halfedges(F))
    ok = np.ones(V.shape[0], dtype=bool)
    if boundary_vertices.size:
        d, _ = cKDTree(V[boundary_vertices]).query(V)
        ok = d >= margin_mm
    out = {}
    for r, name in enumerate(REGIONS):
        cand = np.flatnonzero((labels == r) & ok)
        out[name] = cand[farthest_point_sampling(V[cand], per_region)] if cand.size else cand
    return out
