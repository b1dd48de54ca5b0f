"""CRT guidance overlays on the LV bull's-eye (Ma et al. 2012, §2.2 and §4.1).

Everything here is carried onto the map by the one transform of the unfold,
:class:`cardiac_unfold.unfold.lv.BullseyeTransform` (kept by a :class:`Navigator` together with
one :class:`~cardiac_unfold.mapping.locate.SurfaceLocator` of the LV):

* **Coronary veins** (:func:`map_veins`): the vertices of a vein surface or of centreline
  polylines are mapped one by one (each by its own projection onto the centre curve and its
  angle: a vein on the epicardium lands where the wall under it is, seen from the centre curve).
  The mapped points are re-triangulated by an unconstrained 2D Delaunay triangulation and every
  triangle with an edge longer than ``√3 × voxel_mm`` is removed (the paper's edge-length rule:
  marching-cubes edges are at most a voxel diagonal). *Choice:* the edge is measured in 3D,
  between the two vein points it joins, so points that only come close on the map (two branches,
  a vein on both sides of the septal line φ = 180° where the display angle wraps, or beyond the
  rim) are never joined; and triangles with a vertex beyond the rim (r > 1, the atrioventricular
  groove above the base) are not part of the disc's vein mesh (the centrelines keep those points,
  the figure clips them at the rim). Default ``voxel_mm``: the median edge length of the vein
  input (its own sampling stands for the image it came from).
* **Scar** (:func:`scar_overlay`): the triangles whose three vertices are scar form the 2D scar
  mesh; per AHA segment the scar area (barycentric vertex areas, mm²) and its percentage.
* **Leads** (:meth:`Navigator.locate`): 3D electrode positions → bull's-eye position, AHA segment,
  distance to the LV surface (exact closest point, mm). A position farther than ``far_mm`` from
  the surface is flagged (``far``) with its distance, never silently snapped. *Choice of the map
  position:* ``mapping="radial"`` (default) maps the position itself with the bull's-eye
  transform, exactly as the veins are mapped, so a lead inside a vein lands on the mapped vein;
  ``mapping="nearest"`` takes the map position of the nearest LV surface point (for a lead in an
  epicardial vein 8 mm off the endocardium that point lies along the wall normal, not along the
  radius, and moves the lead on the map relative to its vein: on the phantom up to 0.66 mm on the
  coronary sinus, against ≤ 0.007 mm for ``radial``).
* **Navigation error** (paper §4.1): the 2D distance between each mapped lead and the nearest
  mapped vein centreline, in mm by the bull's-eye scale (radius 1 = the apex–mitral distance along
  the long axis, ``mm_per_unit``), and its mean ± SD over the leads near the surface (the paper:
  2.2 ± 0.9 mm over 602 positions).

References
----------
Ma Y, Karim R, Housden RJ, et al. Cardiac unfold: a novel technique for image-guided cardiac
catheterization procedures. IPCAI 2012, LNCS 7330, §2.2 (CS, scar, leads) and §4.1 (accuracy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError, MeshError, OptionError
from cardiac_unfold.mapping.locate import SurfaceLocator, bvh_available
from cardiac_unfold.mesh import geometry, topology
from cardiac_unfold.mesh.core import Mesh, as_points
from cardiac_unfold.unfold import aha

__all__ = [
    "Polylines",
    "VeinMap",
    "ScarOverlay",
    "LeadMap",
    "Navigator",
    "read_veins",
    "map_veins",
    "scar_overlay",
    "DEFAULT_FAR_MM",
]

#: leads farther than this from the LV surface are flagged: a lead in a coronary vein lies on
#: the epicardium, one wall thickness (≤ 12–15 mm, hypertrophy included) from an endocardial
#: surface; farther, it is not on this LV (or the registration is off)
DEFAULT_FAR_MM = 15.0


# ------------------------------------------------------------------------------------------------
# inputs
@dataclass(frozen=True, eq=False)
class Polylines:
    """Centreline polylines in 3D.

    Attributes
    ----------
    points : (n, 3) float64, mm
    lines : tuple of (k_i,) int64 arrays
        Vertex indices of each polyline, in order.
    names : tuple of str
        One name per polyline (``branch`` column of a CSV, else ``"1"``, ``"2"``, …).
    """

    points: np.ndarray
    lines: tuple
    names: tuple = ()

    def __post_init__(self):
        P = as_points(self.points, 3, name="vein points")
        object.__setattr__(self, "points", P)
        lines = tuple(np.asarray(line, dtype=np.int64) for line in self.lines)
        for i, line in enumerate(lines):
            if line.ndim != 1 or line.size < 2:
                raise MeshError(f"polyline {i} has {line.size} points; a polyline needs ≥ 2")
            if line.min() < 0 or line.max() >= P.shape[0]:
                raise MeshError(f"polyline {i} indexes a point outside 0..{P.shape[0] - 1}")
        object.__setattr__(self, "lines", lines)
        names = tuple(self.names) or tuple(str(i + 1) for i in range(len(lines)))
        if len(names) != len(lines):
            raise MeshError(f"{len(names)} names for {len(lines)} polylines")
        object.__setattr__(self, "names", names)

    def segments(self) -> np.ndarray:
        """(s, 2) int64: the vertex pairs of every polyline segment."""
        if not self.lines:
            return np.zeros((0, 2), dtype=np.int64)
        return np.concatenate([np.stack([ln[:-1], ln[1:]], axis=1) for ln in self.lines])


def read_veins(path, *, units: str = "mm") -> Polylines | Mesh:
    """Read coronary veins: centreline polylines or a vein surface.

    * ``.vtp`` / ``.vtk`` holding lines: :class:`Polylines` (one per VTK line cell).
    * any mesh file holding triangles: a :class:`~cardiac_unfold.mesh.core.Mesh` (vein surface).

    Raises
    ------
    InputFileError
        Missing or unreadable file, no lines and no triangles. (CSV centrelines are read by
        the command line, ``cardiac-unfold lv --veins veins.csv``.)
    """
    from cardiac_unfold.mesh.io import _suffix, _vtk_read_quietly, read_mesh

    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file (--veins)")
    scale = {"mm": 1.0, "cm": 10.0, "m": 1000.0}.get(units)
    if scale is None:
        raise OptionError(f"units={units!r}; expected mm, cm or m")
    suffix = _suffix(path)
    if suffix in (".vtp", ".vtk"):
        data, text = _vtk_read_quietly(path)
        if data is not None and "ERROR" not in text and getattr(data, "n_lines", 0):
            lines_arr = np.asarray(data.lines)
            lines, i = [], 0
            while i < lines_arr.size:  # VTK's cell array: (count, ids...) per line
                k = int(lines_arr[i])
                lines.append(lines_arr[i + 1 : i + 1 + k])
                i += k + 1
            return Polylines(np.asarray(data.points, dtype=np.float64) * scale, tuple(lines))
    mesh = read_mesh(path, units=units)
    return mesh


# ------------------------------------------------------------------------------------------------
# the navigator: one transform, one locator
@dataclass(frozen=True, eq=False)
class LeadMap:
    """Lead (electrode) positions on the bull's-eye.

    Attributes
    ----------
    ids : tuple of str
    t : (k,) float64
        Time stamps from the input (NaN when not given).
    xyz : (k, 3) float64, mm
        The positions.
    uv : (k, 2) float64
        Bull's-eye position (unit disc; radius > 1 beyond the rim).
    segment : (k,) int64
        AHA segment at ``uv``; 0 beyond the rim.
    distance_mm : (k,) float64, mm
        Distance to the LV surface (exact closest point).
    surface_point : (k, 3) float64, mm
        That closest point.
    far : (k,) bool
        ``distance_mm > far_mm``: flagged, not on this LV.
    error_mm : (k,) float64, mm
        Distance on the map to the nearest mapped vein centreline (× ``mm_per_unit``); NaN
        without veins.
    far_mm : float, mm
    mapping : str
        ``"radial"`` or ``"nearest"`` (see the module docstring).
    """

    ids: tuple
    t: np.ndarray
    xyz: np.ndarray
    uv: np.ndarray
    segment: np.ndarray
    distance_mm: np.ndarray
    surface_point: np.ndarray
    far: np.ndarray
    error_mm: np.ndarray
    far_mm: float = DEFAULT_FAR_MM
    mapping: str = "radial"

    def navigation_error(self) -> dict:
        """``{"mean", "sd", "n"}`` of ``error_mm`` over the leads that are not ``far`` (mm;
        sample SD, ddof = 1; None when fewer than 1 / 2 values)."""
        e = self.error_mm[~self.far & np.isfinite(self.error_mm)]
        return {
            "mean": float(e.mean()) if e.size else None,
            "sd": float(e.std(ddof=1)) if e.size > 1 else None,
            "n": int(e.size),
        }

    def to_list(self) -> list[dict]:
        """One JSON-ready entry per lead (the published ``leads`` keys, plus more)."""

        def num(x):
            return float(x) if np.isfinite(x) else None

        out = []
        for i, name in enumerate(self.ids):
            seg = int(self.segment[i])
            out.append(
                {
                    "id": name,
                    "t": num(self.t[i]),
                    "x": float(self.xyz[i, 0]),
                    "y": float(self.xyz[i, 1]),
                    "z": float(self.xyz[i, 2]),
                    "u": num(self.uv[i, 0]),
                    "v": num(self.uv[i, 1]),
                    "segment": seg,
                    "segment_name": aha.SEGMENT_NAMES.get(seg, "beyond the basal rim"),
                    "distance_mm": float(self.distance_mm[i]),
                    "far": bool(self.far[i]),
                    "error_mm": num(self.error_mm[i]),
                }
            )
        return out


class Navigator:
    """Positions → bull's-eye, with the transform and one surface locator kept ready.

    Build once per unfold (the compiled BVH: ~0.5 s the first time numba compiles it), then map
    one position or many: one position takes ~0.4 ms (0.08 ms the exact closest point, 0.26 ms
    the transform; measured by ``benchmarks/bench_navigator.py``). Without numba
    (extra ``fast``) the KD-tree locator is used: ~1.2 ms per position. The live-navigation
    server streams catheter positions into :meth:`position`.

    Parameters
    ----------
    result : Bullseye
        An output of :func:`cardiac_unfold.unfold.lv.bullseye`.
    far_mm : float, mm
        Positions farther from the LV surface are flagged (default :data:`DEFAULT_FAR_MM`).
    mapping : {"radial", "nearest"}
        How a position gets its map place (see the module docstring).

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> from cardiac_unfold.unfold.lv import bullseye
    >>> ph = phantoms.lv_rv(n_vertices=1500)
    >>> nav = Navigator(bullseye(ph.lv, ph.rv))
    >>> p = nav.position(30.0, 0.0, 50.0)   # lateral wall (s = −x), 2/3 up
    >>> p["segment"], round(p["distance_mm"], 1) < 15
    (12, True)
    """

    def __init__(self, result, *, far_mm: float = DEFAULT_FAR_MM, mapping: str = "radial"):
        if result.transform is None:
            raise OptionError("this Bullseye has no transform; make it with bullseye()")
        if not (np.isfinite(far_mm) and far_mm > 0):
            raise OptionError(f"far_mm={far_mm!r}; expected a positive distance in mm")
        if mapping not in ("radial", "nearest"):
            raise OptionError(f"mapping={mapping!r}; expected 'radial' or 'nearest'")
        self.result = result
        self.transform = result.transform
        self.far_mm = float(far_mm)
        self.mapping = mapping
        mesh = result.mesh
        # one SurfaceLocator, built now: the compiled BVH where numba is installed (extra fast;
        # 0.15 ms for one query against 0.9 ms for the KD-tree path, measured on the phantom;
        # its ~0.5 s start-up is paid here, once), else the KD-tree
        self._locator = SurfaceLocator(
            mesh.V, mesh.F, backend="bvh" if bvh_available() else "kdtree"
        )
        self._locator.nearest(mesh.V[:1])  # compile / build before the first live position

    def _uv_segment(self, X: np.ndarray, hit) -> tuple[np.ndarray, np.ndarray]:
        if self.mapping == "radial":
            r, phi = self.transform.polar(X)
        else:
            from cardiac_unfold.mapping.transfer import interpolate

            uv = interpolate(self.result.uv, self.result.mesh.F, hit.face, hit.bary)
            r, phi = np.hypot(uv[:, 0], uv[:, 1]), np.arctan2(uv[:, 1], uv[:, 0])
        uv = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        seg = aha.segments_from_polar(
            np.minimum(r, 1.0),
            np.degrees(phi),
            segments=self.result.segments,
            apex_cap=self.result.apex_cap,
        )
        return uv, np.where(r > 1.0 + 1e-9, 0, seg)

    def locate(self, xyz, *, ids=None, t=None, veins: VeinMap | None = None) -> LeadMap:
        """Map positions (k, 3) mm; with ``veins``, their navigation error (mm)."""
        X = as_points(xyz, 3, name="lead positions")
        k = X.shape[0]
        hit = self._locator.nearest(X)
        uv, seg = self._uv_segment(X, hit)
        err = np.full(k, np.nan)
        if veins is not None:
            err = veins.distance_on_map_mm(uv)
        ids = tuple(str(i) for i in ids) if ids is not None else tuple(str(i + 1) for i in range(k))
        if len(ids) != k:
            raise MeshError(f"{len(ids)} ids for {k} positions")
        tt = np.full(k, np.nan) if t is None else np.asarray(t, dtype=np.float64)
        return LeadMap(
            ids=ids,
            t=tt,
            xyz=X,
            uv=uv,
            segment=seg.astype(np.int64),
            distance_mm=hit.distance_mm,
            surface_point=hit.point,
            far=hit.distance_mm > self.far_mm,
            error_mm=err,
            far_mm=self.far_mm,
            mapping=self.mapping,
        )

    def position(self, x: float, y: float, z: float) -> dict:
        """One position → ``{"u", "v", "segment", "distance_mm", "face", "far"}`` (fast path)."""
        X = np.array([[x, y, z]], dtype=np.float64)
        hit = self._locator.nearest(X)
        uv, seg = self._uv_segment(X, hit)
        d = float(hit.distance_mm[0])
        return {
            "u": float(uv[0, 0]),
            "v": float(uv[0, 1]),
            "segment": int(seg[0]),
            "distance_mm": d,
            "face": int(hit.face[0]),
            "far": d > self.far_mm,
        }


# ------------------------------------------------------------------------------------------------
# veins
@dataclass(frozen=True, eq=False)
class VeinMap:
    """Coronary veins on the bull's-eye.

    Attributes
    ----------
    xyz : (n, 3) float64, mm
        The vein vertices (surface or centreline points).
    uv : (n, 2) float64
        Their bull's-eye positions (radius > 1 beyond the rim).
    lines : tuple of (k_i,) int64
        Centrelines (indices into ``xyz``); empty for a vein surface.
    names : tuple of str
    triangles : (m, 3) int64
        The 2D vein mesh: Delaunay triangles of ``uv`` kept by the edge-length rule, none with a
        vertex beyond the rim.
    voxel_mm, threshold_mm : float, mm
        The voxel size and the rule's threshold √3 · voxel.
    n_delaunay : int
        Delaunay triangles before the rule.
    n_removed_long : int
        Removed for an edge longer than the threshold (in 3D).
    n_beyond_rim : int
        Vein vertices beyond the rim (r > 1).
    distance_mm : (n,) float64, mm
        Distance of each vein vertex to the LV surface.
    mm_per_unit : float, mm
        The bull's-eye scale (radius 1 in mm).
    """

    xyz: np.ndarray
    uv: np.ndarray
    lines: tuple
    names: tuple
    triangles: np.ndarray
    voxel_mm: float
    threshold_mm: float
    n_delaunay: int
    n_removed_long: int
    n_beyond_rim: int
    distance_mm: np.ndarray = field(repr=False)
    mm_per_unit: float = 1.0

    def centreline_segments(self) -> np.ndarray:
        """(s, 2) int64 vertex pairs of the centrelines (or, for a vein surface, of the 2D vein
        mesh's edges)."""
        if self.lines:
            return np.concatenate([np.stack([ln[:-1], ln[1:]], axis=1) for ln in self.lines])
        if self.triangles.size:
            return topology.unique_edges(self.triangles)
        return np.zeros((0, 2), dtype=np.int64)

    def distance_on_map_mm(self, uv) -> np.ndarray:
        """Distance (mm, by ``mm_per_unit``) on the map from points ``uv`` (k, 2) to the nearest
        mapped centreline (paper §4.1). Exact: nearest point on the 2D segments."""
        uv = as_points(uv, 2, name="uv")
        seg = self.centreline_segments()
        if seg.size == 0:
            return np.full(uv.shape[0], np.nan)
        d, _, _ = geometry.nearest_on_segments(uv, self.uv[seg[:, 0]], self.uv[seg[:, 1]])
        return d * self.mm_per_unit

    def to_dict(self) -> dict:
        """JSON-ready summary (no per-point arrays)."""
        r = np.hypot(self.uv[:, 0], self.uv[:, 1])
        return {
            "n_points": int(self.xyz.shape[0]),
            "n_lines": len(self.lines),
            "names": list(self.names),
            "voxel_mm": self.voxel_mm,
            "threshold_mm": self.threshold_mm,
            "n_triangles": int(self.triangles.shape[0]),
            "n_delaunay": self.n_delaunay,
            "n_removed_edge_rule": self.n_removed_long,
            "n_beyond_rim": self.n_beyond_rim,
            "distance_to_lv_mm": {
                "median": float(np.median(self.distance_mm)),
                "max": float(self.distance_mm.max()),
            },
            "max_radius": float(r.max()),
        }

    def to_mesh(self) -> Mesh:
        """The 2D vein mesh as a Mesh with points (u, v, 0) (bull's-eye units) and point arrays
        ``xyz_mm`` (the 3D vein point) and ``distance_mm``; its centrelines are written as line
        cells by :meth:`write`."""
        P = np.c_[self.uv, np.zeros(self.uv.shape[0])]
        return Mesh(
            P,
            self.triangles.reshape(-1, 3),
            point_data={"xyz_mm": self.xyz, "distance_mm": self.distance_mm},
        )

    def write(self, path) -> Path:
        """Write the 2D vein mesh (triangles) and mapped centrelines (lines) as one ``.vtp``/
        ``.vtk`` PolyData (atomically): points (u, v, 0), arrays ``xyz_mm``, ``distance_mm``."""
        import pyvista as pv

        from cardiac_unfold.mesh.io import _suffix, write_atomic

        path = Path(path)
        if _suffix(path) not in (".vtp", ".vtk"):
            raise OptionError(f"{path}: the mapped veins are written as .vtp or .vtk")
        P = np.c_[self.uv, np.zeros(self.uv.shape[0])]
        faces = np.c_[np.full(self.triangles.shape[0], 3), self.triangles].ravel()
        lines = (
            np.concatenate([np.r_[ln.size, ln] for ln in self.lines])
            if self.lines
            else np.zeros(0, dtype=np.int64)
        )
        poly = pv.PolyData(
            P, faces=faces if faces.size else None, lines=lines if lines.size else None
        )
        poly.point_data["xyz_mm"] = self.xyz
        poly.point_data["distance_mm"] = self.distance_mm

        def writer(tmp: Path) -> None:
            poly.save(str(tmp), binary=True)

        return write_atomic(path, writer)


def map_veins(
    navigator: Navigator, veins: Polylines | Mesh, *, voxel_mm: float | None = None
) -> VeinMap:
    """Map coronary veins onto the bull's-eye (Ma et al. 2012, §2.2).

    Parameters
    ----------
    navigator : Navigator
        The unfold's transform and locator.
    veins : Polylines or Mesh
        Centrelines, or a vein surface (its vertices are mapped; its triangles are not used).
    voxel_mm : float, mm, optional
        Voxel size of the image the veins came from; the edge-length rule removes Delaunay
        triangles with a 3D edge longer than √3 · voxel_mm. Default: the median edge length of
        the vein input.

    Returns
    -------
    VeinMap
    """
    from scipy.spatial import Delaunay

    if isinstance(veins, Polylines):
        X, lines, names = veins.points, veins.lines, veins.names
        seg = veins.segments()
    elif isinstance(veins, Mesh):
        X, lines, names = veins.V, (), ()
        seg = topology.unique_edges(veins.F)
    else:
        raise MeshError(f"veins is a {type(veins).__name__}; expected Polylines or a Mesh")
    if X.shape[0] < 2:
        raise MeshError("the veins have fewer than 2 points")
    if voxel_mm is None:
        el = np.linalg.norm(X[seg[:, 1]] - X[seg[:, 0]], axis=1)
        el = el[el > 0]
        if el.size == 0:
            raise MeshError("every vein edge has zero length; pass --voxel-mm")
        voxel_mm = float(np.median(el))
    elif not (np.isfinite(voxel_mm) and voxel_mm > 0):
        raise OptionError(f"voxel_mm={voxel_mm!r}; expected a positive voxel size in mm")
    thr = math.sqrt(3.0) * float(voxel_mm)
    uv = navigator.transform(X)
    r = np.hypot(uv[:, 0], uv[:, 1])
    hit = navigator._locator.nearest(X)
    tri = np.zeros((0, 3), dtype=np.int64)
    n_del = n_long = 0
    if X.shape[0] >= 3:
        try:
            tri = Delaunay(uv).simplices.astype(np.int64)
        except Exception:  # scipy's QhullError: all points collinear (a single straight vein)
            tri = np.zeros((0, 3), dtype=np.int64)
        n_del = int(tri.shape[0])
        if n_del:
            a, b, c = (X[tri[:, k]] for k in range(3))
            longest = np.maximum.reduce(
                [
                    np.linalg.norm(b - a, axis=1),
                    np.linalg.norm(c - b, axis=1),
                    np.linalg.norm(a - c, axis=1),
                ]
            )
            keep = longest <= thr
            n_long = int((~keep).sum())
            keep &= (r[tri] <= 1.0).all(axis=1)
            tri = tri[keep]
            A = geometry.face_areas(uv, tri)
            tri[A < 0] = tri[A < 0][:, ::-1]  # counter-clockwise on the map
    return VeinMap(
        xyz=X,
        uv=uv,
        lines=tuple(lines),
        names=tuple(names),
        triangles=tri,
        voxel_mm=float(voxel_mm),
        threshold_mm=thr,
        n_delaunay=n_del,
        n_removed_long=n_long,
        n_beyond_rim=int((r > 1.0).sum()),
        distance_mm=hit.distance_mm,
        mm_per_unit=float(navigator.result.mm_per_unit),
    )


# ------------------------------------------------------------------------------------------------
# scar
@dataclass(frozen=True, eq=False)
class ScarOverlay:
    """Scar on the bull's-eye.

    Attributes
    ----------
    faces : (m,) bool
        LV triangles whose three vertices are scar (the 2D scar mesh: ``F[faces]`` on ``uv``).
    area_mm2 : float, mm²
        Scar area (barycentric vertex areas of the scar vertices).
    percent : float
        Of the LV's area.
    per_segment_percent : (segments,) float64
        Scar share of each AHA segment's area, %.
    per_segment_area_mm2 : (segments,) float64, mm²
    """

    faces: np.ndarray
    area_mm2: float
    percent: float
    per_segment_percent: np.ndarray
    per_segment_area_mm2: np.ndarray

    def to_dict(self) -> dict:
        return {
            "n_faces": int(self.faces.sum()),
            "area_mm2": self.area_mm2,
            "percent": self.percent,
            "per_segment_percent": self.per_segment_percent.tolist(),
            "per_segment_area_mm2": self.per_segment_area_mm2.tolist(),
        }


def scar_overlay(result, scar) -> ScarOverlay:
    """The 2D scar mesh and per-segment scar percentages of a per-vertex binary scar array.

    Parameters
    ----------
    result : Bullseye
    scar : (n,) bool or 0/1 numbers
        One value per LV vertex (of ``result.mesh``); NaN counts as no scar.

    Raises
    ------
    MeshError
        Wrong length, or values other than 0/1 (pass a threshold first).
    """
    mesh = result.mesh
    s = np.asarray(scar)
    if s.shape != (mesh.n_vertices,):
        raise MeshError(
            f"scar has shape {s.shape}; expected ({mesh.n_vertices},), one value per LV vertex"
        )
    if s.dtype.kind == "b":
        b = s
    else:
        x = s.astype(np.float64)
        fin = np.isfinite(x)
        if not np.isin(x[fin], (0.0, 1.0)).all():
            bad = np.unique(x[fin][~np.isin(x[fin], (0.0, 1.0))])[:5]
            raise MeshError(
                f"scar values must be 0 or 1 (found {bad.tolist()}); threshold the array first"
            )
        b = fin & (x == 1.0)
    st = aha.scar_statistics(mesh.V, mesh.F, result.aha_segment, b, segments=result.segments)
    return ScarOverlay(
        faces=b[mesh.F].all(axis=1),
        area_mm2=st["area_mm2"],
        percent=st["percent"],
        per_segment_percent=np.asarray(st["per_segment_percent"]),
        per_segment_area_mm2=np.asarray(st["per_segment_area_mm2"]),
    )
