"""Positions → map, for the live server: the unfold's one :class:`UnfoldMap`, its locator ready.

A live position costs one exact closest-point query (the compiled BVH where numba is installed,
extra ``fast``; else the KD-tree) and one barycentric interpolation of the map: ~0.1–0.3 ms on a
phantom, measured in ``benchmarks/bench_live.py``. Positions that arrive together (one TCP read
holding several messages) are mapped in one vectorised call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cardiac_unfold.anatomy import OSTIUM_CODES
from cardiac_unfold.errors import MeshError, OptionError
from cardiac_unfold.mapping.locate import SurfaceLocator, UnfoldMap, bvh_available
from cardiac_unfold.mesh.core import Mesh

__all__ = ["LiveMapper", "MapView", "DEFAULT_CONTACT_MM"]

#: a position this close to the wall (mm) is "in contact"
DEFAULT_CONTACT_MM = 3.0
#: scalar layers shown by default, first one present wins
SCALAR_CANDIDATES = ("de_sd", "bipolar_mV", "unipolar_mV", "lat_ms", "wall_thickness", "scar")


@dataclass(frozen=True)
class MapView:
    """What the page draws: the map's triangles, their colours and the labels.

    Attributes
    ----------
    kind : str
        ``"la"`` (map in mm) or ``"lv"`` (bull's-eye, unit disc).
    uv : (n, 2) float64
    faces : (m, 3) int64
    face_rgb : (m, 3) uint8
    labels : list of dict
        ``{"text", "u", "v"}``: hole names (LA) or segment numbers (LV).
    layer : str or None
        Name of the scalar layer, if one is shown; ``layer_range`` its (min, max).
    """

    kind: str
    uv: np.ndarray
    faces: np.ndarray
    face_rgb: np.ndarray
    labels: list
    layer: str | None
    layer_range: tuple[float, float] | None

    def to_json(self) -> dict:
        lo = self.uv.min(axis=0)
        hi = self.uv.max(axis=0)
        return {
            "kind": self.kind,
            "bounds": [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])],
            "uv": np.round(self.uv, 5).ravel().tolist(),
            "faces": self.faces.ravel().tolist(),
            "face_rgb": self.face_rgb.ravel().tolist(),
            "labels": self.labels,
            "layer": self.layer,
            "layer_range": list(self.layer_range) if self.layer_range else None,
        }


_RAMP = np.array(  # yellow → red (low → high), as the DE/scar maps of render/
    [[255, 255, 204], [254, 217, 118], [253, 141, 60], [227, 26, 28], [128, 0, 38]], float
)
_SEGMENT_RGB = np.array(
    [[141, 211, 199], [255, 255, 179], [190, 186, 218], [251, 128, 114], [128, 177, 211],
     [253, 180, 98], [179, 222, 105], [252, 205, 229], [217, 217, 217], [188, 128, 189],
     [204, 235, 197], [255, 237, 111]], dtype=float,
)  # fmt: skip


def _ramp(t: np.ndarray) -> np.ndarray:
    t = np.clip(np.nan_to_num(t, nan=0.0), 0, 1) * (len(_RAMP) - 1)
    i = np.minimum(t.astype(int), len(_RAMP) - 2)
    f = (t - i)[:, None]
    return (_RAMP[i] * (1 - f) + _RAMP[i + 1] * f).astype(np.uint8)


class LiveMapper:
    """Map live 3D positions (mm) onto an unfold: map place, distance, contact, segment.

    Parameters
    ----------
    mesh : Mesh
        An output of ``cardiac-unfold la`` (point array ``uv``) or ``lv`` (``bullseye``).
    map_array : str, optional
        The 2D map's point array (default ``uv``, else ``bullseye``).
    contact_mm : float, mm
        Positions at most this far from the wall are flagged ``in_contact``.
    scalar : str, optional
        Point array shown as a colour layer (default: the first of :data:`SCALAR_CANDIDATES`).

    Examples
    --------
    >>> import numpy as np
    >>> from cardiac_unfold.mesh import Mesh
    >>> V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    >>> lm = LiveMapper(Mesh(V, [[0, 1, 2]], point_data={"uv": V[:, :2]}))
    >>> r = lm.map([2.0, 3.0, 1.0])      # 1 mm above the triangle
    >>> r["u"].tolist(), r["v"].tolist(), r["distance_mm"].tolist(), r["in_contact"].tolist()
    ([2.0], [3.0], [1.0], [True])
    """

    def __init__(self, mesh: Mesh, *, map_array: str | None = None,
                 contact_mm: float = DEFAULT_CONTACT_MM, scalar: str | None = None):
        if not (np.isfinite(contact_mm) and contact_mm >= 0):
            raise OptionError(f"--contact-mm {contact_mm!r}; expected a distance ≥ 0 mm")
        self.umap = UnfoldMap.from_mesh(mesh, map_array)
        name = map_array or ("uv" if "uv" in mesh.point_data else "bullseye")
        self.kind = "lv" if name == "bullseye" or "aha_segment" in mesh.point_data else "la"
        self.contact_mm = float(contact_mm)
        # the one reusable locator of this UnfoldMap, built now (BVH: numba compiles once, ~0.5 s)
        # so the first live position is as fast as the rest; the KD-tree without extra 'fast'
        self.umap.surface = SurfaceLocator(
            self.umap.V, self.umap.F, backend="bvh" if bvh_available() else "kdtree"
        )
        self.umap.to_uv(self.umap.V[:1])
        self.umap.to_xyz(self.umap.uv[:1])
        seg = mesh.point_data.get("aha_segment")
        self.segment = None if seg is None else np.asarray(seg).astype(np.int64).ravel()
        self.view = self._view(mesh, scalar)

    # ---------------------------------------------------------------------------------------
    def map(self, xyz) -> dict[str, np.ndarray]:
        """Positions (k, 3) mm → arrays ``u, v, distance_mm, face, in_contact[, segment]``."""
        P = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        hit = self.umap.surface.nearest(P)
        from cardiac_unfold.mapping.transfer import interpolate

        uv = interpolate(self.umap.uv, self.umap.F, hit.face, hit.bary)
        out = {
            "u": uv[:, 0],
            "v": uv[:, 1],
            "distance_mm": hit.distance_mm,
            "face": hit.face,
            "in_contact": hit.distance_mm <= self.contact_mm,
        }
        if self.segment is not None:
            corner = np.argmax(hit.bary, axis=1)
            out["segment"] = self.segment[self.umap.F[hit.face, corner]]
        return out

    def pick(self, u: float, v: float) -> dict:
        """A map point → its surface point (mm), or ``None`` values outside the map."""
        res = self.umap.to_xyz(np.array([[u, v]], dtype=np.float64))
        f = int(res.face[0])
        if f < 0:
            return {"u": u, "v": v, "x": None, "y": None, "z": None, "face": -1}
        x, y, z = (float(c) for c in res.xyz[0])
        return {"u": u, "v": v, "x": x, "y": y, "z": z, "face": f}

    # ---------------------------------------------------------------------------------------
    def _view(self, mesh: Mesh, scalar: str | None) -> MapView:
        uv, F = self.umap.uv, self.umap.F
        pd = mesh.point_data
        if scalar is not None and scalar not in pd:
            have = ", ".join(pd) or "none"
            raise MeshError(f"--scalar {scalar!r}: the unfold has no such point array ({have})")
        if scalar is None:
            scalar = next((s for s in SCALAR_CANDIDATES if s in pd), None)
        labels: list[dict] = []
        rng = None
        if scalar is not None:
            s = np.asarray(pd[scalar], dtype=np.float64)
            if s.ndim != 1 or s.shape[0] != uv.shape[0]:
                raise MeshError(f"--scalar {scalar!r} is not one value per vertex")
            fs = np.nanmean(s[F], axis=1) if np.isfinite(s).any() else np.zeros(len(F))
            lo, hi = np.nanpercentile(s, [2, 98]) if np.isfinite(s).any() else (0.0, 1.0)
            rng = (float(lo), float(hi))
            rgb = _ramp((fs - lo) / (hi - lo if hi > lo else 1.0))
        elif self.segment is not None:
            fseg = self.segment[F].max(axis=1)
            rgb = _SEGMENT_RGB[(fseg - 1) % len(_SEGMENT_RGB)].astype(np.uint8)
        else:
            rgb = np.full((len(F), 3), 205, np.uint8)
        if self.segment is not None:
            for k in np.unique(self.segment[self.segment > 0]):
                c = uv[self.segment == k].mean(axis=0)
                labels.append({"text": str(int(k)), "u": float(c[0]), "v": float(c[1])})
        if "ostium" in pd:
            ost = np.asarray(pd["ostium"]).astype(np.int64).ravel()
            names = {v: k for k, v in OSTIUM_CODES.items()}
            for code in np.unique(ost[ost > 1]):
                c = uv[ost == code].mean(axis=0)
                text = names.get(int(code), str(int(code)))
                labels.append({"text": text, "u": float(c[0]), "v": float(c[1])})
        return MapView(self.kind, uv, F, rgb, labels, scalar, rng)
