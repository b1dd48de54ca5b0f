"""The one mesh type: vertices in mm, triangles, named point and cell arrays."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from cardiac_unfold.errors import MeshError


def as_points(P, dim: int = 3, *, name: str = "points", rows: str = "k",
              what: str = "coordinates", single: bool = True) -> np.ndarray:
    """Validate and return points as a C-contiguous ``(rows, dim) float64`` array.

    ``single=True`` accepts one point of shape ``(dim,)`` as one row. The one validation of point
    arrays for the whole package (vertices, query points, catheter tips).

    Raises
    ------
    MeshError
        Non-numeric, wrong shape, or rows with NaN/inf.
    """
    try:
        P = np.asarray(P, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{name} is not numeric: {exc}; expected a ({rows}, {dim}) array") from exc
    if single and P.shape == (dim,):
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != dim:
        raise MeshError(f"{name} has shape {P.shape}; expected ({rows}, {dim}) {what}")
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise MeshError(
            f"{name} has {idx.size} rows with NaN or inf coordinates (first: {idx[:5].tolist()});"
            " remove or repair them first"
        )
    return np.ascontiguousarray(P)


def as_vertices(V, *, name: str = "V") -> np.ndarray:
    """Validate and return vertices as a C-contiguous ``(n, 3) float64`` array (mm).

    Raises
    ------
    MeshError
        Wrong shape, non-numeric, empty, or containing NaN/inf.
    """
    V = as_points(V, 3, name=name, rows="n", what="vertex coordinates in mm", single=False)
    if V.shape[0] == 0:
        raise MeshError(f"{name} is empty: the mesh has no vertices")
    return V


def as_uv(uv, n: int, *, name: str = "uv") -> np.ndarray:
    """Validate and return a 2D map as a C-contiguous ``(n, 2) float64`` array (mm), one position
    per vertex. A constant third column (how VTK often stores 2D coordinates) is dropped.

    The one validation of maps (metrics, point location, the unfold file).

    Raises
    ------
    MeshError
        Non-numeric, wrong shape or row count, or rows with NaN/inf.
    """
    try:
        a = np.asarray(uv, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{name} is not numeric: {exc}; expected an ({n}, 2) array in mm") from exc
    if a.ndim == 2 and a.shape[1] == 3 and a.shape[0] and np.all(a[:, 2] == a[0, 2]):
        a = a[:, :2]  # VTK often stores 2D coordinates with a constant third component
    if a.ndim != 2 or a.shape[1] != 2:
        raise MeshError(
            f"{name} has shape {a.shape}; expected (n, 2) map coordinates, one row per vertex"
        )
    if a.shape[0] != n:
        raise MeshError(f"{name} has {a.shape[0]} rows but the mesh has {n} vertices; expected"
                        f" ({n}, 2), one 2D map position per vertex (mm)")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise MeshError(
            f"{name} has {idx.size} vertices with NaN or inf map coordinates"
            f" (first: {idx[:5].tolist()}); every vertex needs a finite 2D position"
        )
    return np.ascontiguousarray(a)


def as_faces(F, n_vertices: int, *, name: str = "F") -> np.ndarray:
    """Validate and return triangles as a C-contiguous ``(m, 3) int64`` array.

    Raises
    ------
    MeshError
        Wrong shape, non-integer values, empty, negative or out-of-range indices.
    """
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3:
        hint = ": triangulate the mesh first" if F.ndim == 2 and F.shape[1] > 3 else ""
        raise MeshError(f"{name} has shape {F.shape}; expected (m, 3) triangle indices{hint}")
    if F.shape[0] == 0:
        raise MeshError(f"{name} is empty: the mesh has no triangles")
    if not np.issubdtype(F.dtype, np.integer):
        if (
            np.issubdtype(F.dtype, np.floating)
            and np.isfinite(F).all()
            and (F == np.round(F)).all()
        ):
            F = F.astype(np.int64)
        else:
            raise MeshError(f"{name} has dtype {F.dtype}; expected integer vertex indices")
    F = F.astype(np.int64, copy=False)
    lo, hi = int(F.min()), int(F.max())
    if lo < 0:
        raise MeshError(
            f"{name} has negative vertex index {lo}; indices must be in [0, {n_vertices})"
        )
    if hi >= n_vertices:
        raise MeshError(
            f"{name} refers to vertex {hi} but the mesh has only {n_vertices} vertices;"
            " the file is corrupt or V and F do not belong together"
        )
    return np.ascontiguousarray(F)


def _freeze(arrays: Mapping[str, np.ndarray] | None, count: int, kind: str,
            frozen: Mapping[str, np.ndarray] | None = None) -> Mapping:
    """Read-only copies of ``arrays``, each checked to have ``count`` rows. ``frozen``: the arrays
    of a mesh with the same ``count``; one of them passed again is already a checked read-only
    copy and is shared, not copied."""
    out = {}
    frozen = frozen or {}
    for key, value in (arrays or {}).items():
        if value is frozen.get(key):
            out[str(key)] = value
            continue
        a = np.asarray(value)
        if a.shape[:1] != (count,):
            raise MeshError(
                f"{kind} array '{key}' has {a.shape[0] if a.ndim else 0} rows; expected {count}"
                f" (one per {'vertex' if kind == 'point' else 'triangle'})"
            )
        a = a.copy()
        a.setflags(write=False)
        out[str(key)] = a
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle surface in millimetres with named per-vertex and per-triangle arrays.

    Instances are immutable: arrays are read-only copies, so no function can modify a caller's
    input in place. Use :meth:`replace` / :meth:`with_point_data` to derive new meshes.

    Parameters
    ----------
    V : (n, 3) float64, mm
        Vertex coordinates.
    F : (m, 3) int64
        Triangle vertex indices, 0-based.
    point_data : mapping of str to (n, ...) arrays, optional
    cell_data : mapping of str to (m, ...) arrays, optional

    Examples
    --------
    >>> import numpy as np
    >>> m = Mesh(np.eye(3), [[0, 1, 2]], point_data={"t": [1.0, 2.0, 3.0]})
    >>> m.n_vertices, m.n_faces
    (3, 1)
    """

    V: np.ndarray
    F: np.ndarray
    point_data: Mapping[str, np.ndarray] = field(default_factory=dict)
    cell_data: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        V = as_vertices(self.V)
        F = as_faces(self.F, V.shape[0])
        V = V.copy()
        F = F.copy()
        V.setflags(write=False)
        F.setflags(write=False)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "point_data", _freeze(self.point_data, V.shape[0], "point"))
        object.__setattr__(self, "cell_data", _freeze(self.cell_data, F.shape[0], "cell"))

    @property
    def n_vertices(self) -> int:
        return int(self.V.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.F.shape[0])

    def replace(self, **changes) -> Mesh:
        """Return a copy with some of ``V``, ``F``, ``point_data``, ``cell_data`` replaced.

        Arrays passed on unchanged from this mesh (read-only, already checked) are shared, not
        copied or checked again: deriving a mesh with one new array costs that array only."""
        kw = dict(V=self.V, F=self.F, point_data=self.point_data, cell_data=self.cell_data)
        kw.update(changes)
        if kw["V"] is not self.V or kw["F"] is not self.F:
            return Mesh(**kw)
        new = object.__new__(Mesh)
        object.__setattr__(new, "V", self.V)
        object.__setattr__(new, "F", self.F)
        for name, count, kind in (("point_data", self.n_vertices, "point"),
                                  ("cell_data", self.n_faces, "cell")):
            mine = getattr(self, name)
            arrays = kw[name]
            object.__setattr__(new, name, mine if arrays is mine else _freeze(arrays, count, kind, mine))
        return new

    def with_point_data(self, **arrays) -> Mesh:
        """Return a copy with point arrays added or replaced."""
        return self.replace(point_data={**self.point_data, **arrays})

    def with_cell_data(self, **arrays) -> Mesh:
        """Return a copy with cell arrays added or replaced."""
        return self.replace(cell_data={**self.cell_data, **arrays})

    def submesh(self, keep_faces: np.ndarray) -> Mesh:
        """Keep the given faces and the vertices they use, in input order.

        Point arrays are sliced; the ``source_id`` array (int64) gives, for each output vertex,
        its index in *this* mesh's source (composed with an existing ``source_id`` if present).

        Parameters
        ----------
        keep_faces : (m,) bool or (k,) int
        """
        keep_faces = np.asarray(keep_faces)
        if keep_faces.dtype == bool:
            keep_faces = np.flatnonzero(keep_faces)
        F = self.F[keep_faces]
        used = np.zeros(self.n_vertices, dtype=bool)
        used[F.ravel()] = True
        vid = np.flatnonzero(used)
        remap = np.full(self.n_vertices, -1, dtype=np.int64)
        remap[vid] = np.arange(vid.size)
        pd = {k: v[vid] for k, v in self.point_data.items()}
        pd["source_id"] = self.source_id()[vid]
        cd = {k: v[keep_faces] for k, v in self.cell_data.items()}
        return Mesh(self.V[vid], remap[F], point_data=pd, cell_data=cd)

    def source_id(self) -> np.ndarray:
        """Index of each vertex in the original input: the ``source_id`` array or ``arange(n)``."""
        if "source_id" in self.point_data:
            return np.asarray(self.point_data["source_id"], dtype=np.int64)
        return np.arange(self.n_vertices, dtype=np.int64)

    def __repr__(self) -> str:
        pa = ", ".join(self.point_data) or "-"
        ca = ", ".join(self.cell_data) or "-"
        return f"Mesh(n_vertices={self.n_vertices}, n_faces={self.n_faces}, point_data=[{pa}], cell_data=[{ca}])"
