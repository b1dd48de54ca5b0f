"""The fixed 2D boundary of an LA unfold and the temporary filling of its holes.

* :func:`rim_parameter` / :func:`boundary_positions`: the MV rim is spread over the square or the
  circle by arc length, starting at a chosen rim vertex, in the loop's own direction (the surface
  on the left), so that triangles keep their orientation in 2D.
* :func:`default_start`: the documented, rigid-motion invariant default start vertex.
* :func:`hole_fans`: every other boundary loop (PV ostium, LAA, defect) is closed *for the solve
  only* by a fan to a virtual vertex at the loop's length-weighted centroid, so that the linear
  system is that of a topological disc; the fans are never part of an output.
* :class:`Hole`: what is reported about each hole (its centroid:
  :func:`cardiac_unfold.mesh.geometry.loop_centroid`).

References
----------
Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput. Med. Imaging Graph. 38(4):251-266, 2014, §2.1.4 (MV rim matched with the
2D boundary; ostia kept as holes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cardiac_unfold.errors import TopologyError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.geometry import hole_fans, loop_centroid  # hole_fans: re-exported

BOUNDARIES = ("square", "disc")


def _edge_lengths(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    P = V[loop]
    return np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)


def rim_parameter(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Normalised arc length of each loop vertex from ``loop[0]``, ``(k,)`` in [0, 1)."""
    ln = _edge_lengths(V, loop)
    total = ln.sum()
    if not total > 0:
        raise TopologyError("the mitral-valve rim has zero length; the mesh is degenerate there")
    return np.r_[0.0, np.cumsum(ln)[:-1]] / total


def boundary_positions(t: np.ndarray, shape: str) -> np.ndarray:
    """Points of the unit square or the unit circle at normalised arc length ``t``.

    Parameters
    ----------
    t : (k,) float64 in [0, 1), increasing
    shape : {"square", "disc"}
        ``"square"``: [0, 1]², counter-clockwise from the corner (0, 0) along the u axis; each
        side holds the rim vertices whose arc length falls in its quarter, and the four rim
        vertices nearest the quarter points are snapped onto the corners, so the 2D domain is
        exactly the square. ``"disc"``: the unit circle centred at the origin, counter-clockwise
        from angle 0 (the point (1, 0)).

    Returns
    -------
    (k, 2) float64, in units of the normalised domain
    """
    t = np.asarray(t, dtype=np.float64)
    if shape == "disc":
        a = 2.0 * np.pi * t
        return np.stack([np.cos(a), np.sin(a)], axis=1)
    if shape != "square":
        raise ValueError(f"unknown boundary shape {shape!r}")
    k = t.size
    if k < 4:
        raise TopologyError(
            f"the mitral-valve rim has {k} vertices; a square boundary needs at least 4"
        )
    # corner c (c = 0..3) gets the vertex whose arc length is nearest c/4; indices strictly increase
    corners = np.zeros(5, dtype=np.int64)
    for c in (1, 2, 3):
        i = int(np.argmin(np.abs(t - c / 4.0)))
        corners[c] = min(max(i, corners[c - 1] + 1), k - (4 - c))
    corners[4] = k
    tt = np.r_[t, 1.0]
    s = np.empty(k, dtype=np.float64)  # position along the square's perimeter, in [0, 4)
    for c in range(4):
        a, b = corners[c], corners[c + 1]
        s[a:b] = c + (tt[a:b] - tt[a]) / (tt[b] - tt[a])
    side = np.floor(s).astype(np.int64)
    f = s - side
    start = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    direction = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    return start[side] + f[:, None] * direction[side]


def rim_plane_normal(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Unit normal of the rim's least-squares plane (sign: right-hand rule along the loop)."""
    P = V[loop] - loop_centroid(V, loop)
    n = np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)  # vector area: robust, oriented
    ln = np.linalg.norm(n)
    if ln > 0:
        return n / ln
    _, _, vt = np.linalg.svd(P, full_matrices=False)
    return vt[2]


def default_start(V: np.ndarray, F: np.ndarray, loop: np.ndarray, *, areas=None) -> int:
    """The documented default start vertex of the rim (a position in ``loop``).

    With ``c`` the rim centroid (:func:`~cardiac_unfold.mesh.geometry.loop_centroid`), ``n`` the
    normal of the rim plane and ``g`` the area-weighted centroid of the surface, let ``d`` be
    ``g − c`` projected onto the rim plane: the direction in which the chamber leans over its
    valve. The start is the rim vertex farthest along ``d``. Both centroids are integrals over the surface, so the choice is stable
    under remeshing and noise and follows any rigid motion. If the surface is symmetric about the
    rim axis (``|d|`` below 1e-6 of the rim's radius, e.g. a hemisphere) the rim vertex farthest
    from ``c`` is taken instead (ties: the lowest position).

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    loop : (k,) int64
        The rim.
    areas : (m,) float64, mm², optional
        ``geometry.face_areas(V, F)`` if already computed.

    Returns
    -------
    int
        Index into ``loop``.
    """
    c = loop_centroid(V, loop)
    n = rim_plane_normal(V, loop)
    g = geometry.area_centroid(V, F, areas)
    d = (g - c) - np.dot(g - c, n) * n
    R = V[loop] - c
    radius = float(np.sqrt((R * R).sum(axis=1).mean()))
    if np.linalg.norm(d) > 1e-6 * max(radius, np.finfo(float).tiny):
        return int(np.argmax(R @ d))
    return int(np.argmax((R * R).sum(axis=1)))


@dataclass(frozen=True)
class Hole:
    """One hole of an unfolded surface (a PV ostium, the LAA, or a defect).

    Attributes
    ----------
    vertices : (k,) int64
        The hole's boundary loop in the output mesh's vertex numbering, in surface orientation.
    n_vertices : int
    perimeter_mm : float, mm
    centroid_mm : tuple of 3 floats, mm
        Length-weighted centroid of the loop
        (:func:`~cardiac_unfold.mesh.geometry.loop_centroid`).
    label : int or float or None
        Most common value of the ``autolabels`` array (LASC convention: 76-79 veins, 37 LAA)
        over the ring of triangles touching the hole (their vertices for a point array, the
        triangles for a cell array); None without ``autolabels``.
    """

    vertices: np.ndarray = field(repr=False, compare=False)
    n_vertices: int
    perimeter_mm: float
    centroid_mm: tuple[float, float, float]
    label: int | float | None = None

    def __post_init__(self):
        v = np.array(self.vertices, dtype=np.int64)
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)

    def to_dict(self) -> dict:
        return {
            "n_vertices": self.n_vertices,
            "perimeter_mm": self.perimeter_mm,
            "centroid_mm": list(self.centroid_mm),
            "label": self.label,
        }


def ring_label(F: np.ndarray, loop: np.ndarray, point_labels=None, cell_labels=None):
    """Most common label over the triangles that touch ``loop`` (ties: the smallest value)."""
    if cell_labels is None and point_labels is None:
        return None
    on = np.zeros(int(F.max()) + 1, dtype=bool)
    on[loop] = True
    ring = on[F].any(axis=1)
    if cell_labels is not None:
        vals = np.asarray(cell_labels)[ring]
    else:
        vals = np.asarray(point_labels)[np.unique(F[ring])]
    vals = vals[np.isfinite(vals)] if vals.dtype.kind == "f" else vals
    if vals.size == 0:
        return None
    u, cnt = np.unique(vals.ravel(), return_counts=True)
    best = u[int(np.argmax(cnt))]
    if float(best).is_integer():
        return int(best)
    return float(best)


__all__ = [
    "BOUNDARIES",
    "Hole",
    "boundary_positions",
    "default_start",
    "hole_fans",
    "rim_parameter",
    "rim_plane_normal",
    "ring_label",
]
