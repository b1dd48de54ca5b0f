"""Delayed-enhancement MRI (DE-MRI / LGE) projected onto an LA surface (Karim et al. 2014, §4.1).

Method
------
The image is read in physical space (SimpleITK: a voxel index ``ijk`` lies at
``origin + direction @ (spacing * ijk)`` mm, the ITK/LPS patient frame), so the mesh must be in the
same patient millimetres as the image. For each vertex the intensity is sampled along its outward
normal ``n`` at ``p + t n`` for ``t`` from ``window_mm[0]`` to ``window_mm[1]`` (default −1 to +3 mm:
1 mm into the blood pool, to catch a surface that sits slightly outside the endocardium, and 3 mm
outward, through the 2–3 mm atrial wall) every ``step_mm`` (default half the smallest voxel size,
at most 0.25 mm). Sampling is trilinear, in index space through the inverse of the direction
matrix (``scipy.ndimage.map_coordinates``, order 1), vectorised over all samples. The samples of
one vertex are reduced by their maximum (maximum-intensity projection, MIP: the method of the
paper's ref. [29], also CemrgApp's) or, optionally, their mean → ``de_intensity`` (float32, image
units).

A sample is *inside* the image when its fractional index lies within the grid of voxel centres
(where trilinear interpolation is defined). A vertex whose window leaves the image gets NaN (it is
not part of the measured wall); an image that covers no vertex is an error that says whether the
mesh looks like it is in another unit (m, cm) or another frame (RAS instead of LPS, voxel
indices).

Normalisation (the paper's colour scale): ``de_sd = (I − μ) / σ``, the number of standard
deviations above the blood-pool mean, and the image-intensity ratio ``de_iir = I / μ`` (Benito et al.
2017). The blood pool is

* from a mask (segmentation of the LA blood pool, any non-zero label unless ``mask_labels`` says
  which), eroded by ``margin_mm`` (Euclidean distance transform in mm) so that partial-volume
  voxels at the wall are left out; the mask may be on another grid than the DE image: the pool
  is the DE voxels whose centres fall in an eroded mask voxel (nearest), with their own values
  (interpolating between voxels would average the noise and shrink σ, by half on an offset grid);
* without a mask, from the inside of the surface: DE voxel centres (on a stride keeping at most
  :data:`MAX_POOL_SAMPLES`) at least ``margin_mm`` inside the surface, a point being inside when
  the direction from its closest surface point to it is against that triangle's outward normal
  (cosine < −0.5; this leaves out points whose closest point is on an open rim, such as those
  beyond the mitral valve).

μ and σ are the mean and standard deviation (ddof 1) of those samples. ``de_scar`` (uint8 0/1) is
``de_sd ≥ threshold_sd`` (default 3.3 SD) or, with ``threshold_iir``, ``de_iir ≥ threshold_iir``
(1.32 is the dense-scar cut-off of Benito et al.); NaN intensities are never scar. Scar area is
the sum of the barycentric vertex areas (one third of each incident triangle) of scar vertices,
in mm²; ``scar_percent`` is 100 × scar area / area of the vertices that were sampled (the measured
wall).

References
----------
Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 2014;38(4):251-266 (§4.1, Fig. 14).
Benito EM, et al. Left atrial fibrosis quantification by late gadolinium-enhanced magnetic
resonance: a new method to standardize the thresholds for reproducibility. Europace
2017;19(8):1272-9 (IIR; 1.2 fibrosis, 1.32 dense scar).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cardiac_unfold.errors import InputFileError, OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.prepare.volume import (
    VOLUME_SUFFIXES,
    LabelVolume,
    is_volume_path,
    read_label_volume,
)

__all__ = [
    "DEFAULT_WINDOW_MM",
    "DEFAULT_THRESHOLD_SD",
    "DEFAULT_MARGIN_MM",
    "BloodPool",
    "DEProjection",
    "read_image",
    "sample_image",
    "sample_along_normals",
    "blood_pool",
    "project_image",
    "write_image",
]

#: sampling window along the outward normal, mm (−1: into the pool; +3: through the wall)
DEFAULT_WINDOW_MM = (-1.0, 3.0)
#: scar threshold in SDs above the blood-pool mean
DEFAULT_THRESHOLD_SD = 3.3
#: blood-pool erosion from the wall / mask border, mm (clears partial volume of 2 mm slices)
DEFAULT_MARGIN_MM = 3.0
#: at most this many voxel centres are tested for the blood pool without a mask
MAX_POOL_SAMPLES = 400_000
#: samples per chunk of trilinear interpolation (bounds memory: ~24 bytes per sample)
_CHUNK = 2_000_000


def read_image(path) -> LabelVolume:
    """Read a 3D scalar image (``.nii``, ``.nii.gz``, ``.nrrd``, ``.mha``, ``.mhd``) in physical space.

    The image comes back as a :class:`~cardiac_unfold.prepare.volume.LabelVolume` (the same
    SimpleITK reader as label volumes; its ``labels`` array holds the intensities, indexed
    ``[i, j, k]``), with spacing (mm), origin (mm) and direction.

    Raises
    ------
    InputFileError
        Missing, unreadable, not 3D, several components per voxel, not a numeric image.
    """
    path = Path(path)
    if not is_volume_path(path):
        raise InputFileError(
            f"{path}: not an image suffix; expected one of {', '.join(VOLUME_SUFFIXES)}"
        )
    img = read_label_volume(path)
    if not (np.issubdtype(img.labels.dtype, np.number) and img.labels.dtype != np.bool_):
        raise InputFileError(f"{path}: voxel type {img.labels.dtype}; expected a scalar image")
    return img


def _as_image(image, what: str) -> LabelVolume:
    if isinstance(image, LabelVolume):
        return image
    if isinstance(image, str | Path):
        return read_image(image)
    raise OptionError(f"{what} is a {type(image).__name__}; expected a path or a LabelVolume")


def _inside(img: LabelVolume, ijk: np.ndarray) -> np.ndarray:
    """Whether fractional indices ``(k, 3)`` lie within the grid of voxel centres."""
    shape = np.asarray(img.labels.shape, dtype=np.float64)
    eps = 1e-6
    return ((ijk >= -eps) & (ijk <= shape - 1.0 + eps)).all(axis=1)


def sample_image(image: LabelVolume, points) -> np.ndarray:
    """Trilinear image values at physical points ``(k, 3)`` mm → ``(k,)`` float64, NaN outside.

    Exact for an image that is linear in the physical coordinates (trilinear interpolation
    reproduces any function linear in each index, and the index is affine in the position).
    """
    from scipy.ndimage import map_coordinates

    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    data = image.labels
    if not np.issubdtype(data.dtype, np.floating):
        data = data.astype(np.float32 if data.itemsize <= 2 else np.float64)  # ints: exact
    out = np.full(P.shape[0], np.nan)
    for s in range(0, P.shape[0], _CHUNK):
        ijk = image.physical_to_index(P[s : s + _CHUNK])
        ok = _inside(image, ijk)
        if ok.any():
            # interpolated in double precision whatever the voxel type
            out[s : s + _CHUNK][ok] = map_coordinates(
                data, ijk[ok].T, output=np.float64, order=1, mode="nearest", prefilter=False
            )
    return out


def sample_along_normals(
    image: LabelVolume,
    V,
    N,
    *,
    window_mm=DEFAULT_WINDOW_MM,
    step_mm: float | None = None,
    projection: str = "max",
) -> tuple[np.ndarray, np.ndarray]:
    """Reduce the image along each vertex normal: ``V + t N``, ``t`` in ``window_mm``.

    Parameters
    ----------
    image : LabelVolume
    V : (n, 3) float64, mm
    N : (n, 3) float64, unit outward normals
    window_mm : (a, b), mm
        From ``a`` to ``b`` along the normal, ``a < b`` (negative: inward).
    step_mm : float, mm, optional
        Sample spacing; default half the smallest voxel size, at most 0.25 mm. The end points of
        the window are always sampled.
    projection : {"max", "mean"}

    Returns
    -------
    values : (n,) float64, image units; NaN where the window leaves the image
    t_mm : (k,) float64, mm
        The sample offsets along the normal.
    """
    a, b = _window(window_mm)
    if projection not in ("max", "mean"):
        raise OptionError(f"projection {projection!r}; use max (MIP) or mean")
    if step_mm is None:
        step_mm = min(0.25, 0.5 * float(np.min(image.spacing)))
    if not (np.isfinite(step_mm) and step_mm > 0):
        raise OptionError(f"step {step_mm!r} mm; expected a positive number of mm")
    k = max(2, int(np.ceil((b - a) / step_mm - 1e-9)) + 1)
    t = np.linspace(a, b, k)
    V = np.asarray(V, dtype=np.float64)
    N = np.asarray(N, dtype=np.float64)
    out = np.full(V.shape[0], np.nan)
    step = max(1, _CHUNK // k)  # vertices per chunk: at most _CHUNK samples in memory
    for s in range(0, V.shape[0], step):
        P = V[s : s + step, None, :] + t[None, :, None] * N[s : s + step, None, :]
        S = sample_image(image, P.reshape(-1, 3)).reshape(P.shape[0], k)
        full = np.isfinite(S).all(axis=1)
        red = S[full].max(axis=1) if projection == "max" else S[full].mean(axis=1)
        out[s : s + step][full] = red
    return out, t


def _window(window_mm) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in window_mm)
    except (TypeError, ValueError):
        raise OptionError(f"window {window_mm!r}; expected two numbers A,B in mm") from None
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise OptionError(
            f"window {a:g},{b:g} mm: expected A < B (e.g. -1,3: 1 mm inward to 3 mm outward)"
        )
    return a, b


@dataclass(frozen=True)
class BloodPool:
    """Blood-pool statistics used to normalise the DE intensities.

    Attributes
    ----------
    mean, sd : float, image units
    n_samples : int
        Voxel centres used.
    source : str
        ``"mask"`` or ``"surface"``.
    margin_mm : float, mm
        Erosion from the mask border / distance from the surface.
    """

    mean: float
    sd: float
    n_samples: int
    source: str
    margin_mm: float

    def to_dict(self) -> dict:
        return {
            "mean": self.mean,
            "sd": self.sd,
            "n_samples": self.n_samples,
            "source": self.source,
            "margin_mm": self.margin_mm,
        }


def _check_margin(margin_mm) -> float:
    m = float(margin_mm)
    if not (np.isfinite(m) and m >= 0):
        raise OptionError(f"margin {margin_mm!r} mm; expected a number of mm >= 0")
    return m


def _pool_from_mask(image: LabelVolume, mask: LabelVolume, labels, margin_mm: float) -> np.ndarray:
    from scipy.ndimage import distance_transform_edt

    lab = np.asarray(mask.labels)
    fg = np.isin(lab, np.asarray(labels)) if labels is not None else lab != 0
    if not fg.any():
        which = f"labels {', '.join(str(x) for x in labels)}" if labels is not None else "non-zero"
        raise InputFileError(
            f"the blood-pool mask has no {which} voxels (present: "
            f"{', '.join(str(x) for x in mask.present_labels()[:12]) or 'none'}); give the LA"
            " segmentation or the right --mask-label"
        )
    if margin_mm > 0:
        # distance of each foreground voxel centre to the nearest background one, in mm; a voxel
        # deeper than the margin is kept (the grid's outside counts as background)
        d = distance_transform_edt(np.pad(fg, 1), sampling=mask.spacing)[1:-1, 1:-1, 1:-1]
        core = d > margin_mm
        if not core.any():
            raise OptionError(
                f"the blood-pool mask is empty after eroding it by {margin_mm:g} mm (it is at most"
                f" {float(d.max()):.1f} mm deep); pass a smaller --margin-mm"
            )
    else:
        core = fg
    # the DE voxels whose centres fall in a core voxel of the mask (nearest mask voxel): their own
    # values, never interpolated ones (interpolation between voxels averages the noise away and
    # would shrink the SD, on another grid by up to half)
    ijk = np.argwhere(core)
    corners_m = np.array(np.meshgrid(*zip(ijk.min(axis=0) - 0.5, ijk.max(axis=0) + 0.5),
                                     indexing="ij")).reshape(3, -1).T
    G = _grid_in_box(image, mask.index_to_physical(corners_m), 4 * MAX_POOL_SAMPLES)
    vals = np.empty(0)
    if G is not None:
        m_ijk = np.rint(mask.physical_to_index(image.index_to_physical(G))).astype(np.int64)
        ok = ((m_ijk >= 0) & (m_ijk < np.asarray(core.shape))).all(axis=1)
        hit = np.zeros(G.shape[0], dtype=bool)
        hit[ok] = core[tuple(m_ijk[ok].T)]
        vals = np.asarray(image.labels[tuple(G[hit].T)], dtype=np.float64)
    if vals.size == 0:
        raise InputFileError(
            "the blood-pool mask does not overlap the DE image (no DE voxel lies in the eroded"
            " mask): the mask must be in the same patient space as the image"
        )
    return vals


def _grid_in_box(image: LabelVolume, corners_xyz: np.ndarray, max_count: int):
    """Voxel indices ``(k, 3)`` of ``image`` covering the physical points' bounding box, on a
    regular stride keeping at most about ``max_count``; None when the box misses the image."""
    ijk = image.physical_to_index(corners_xyz)
    shape = np.asarray(image.labels.shape)
    lo, hi = np.floor(ijk.min(axis=0)), np.ceil(ijk.max(axis=0))
    if (hi < 0).any() or (lo > shape - 1).any():
        return None
    i0 = np.clip(lo, 0, shape - 1).astype(int)
    i1 = np.clip(hi, 0, shape - 1).astype(int)
    total = int(np.prod(i1 - i0 + 1))
    stride = max(1, int(np.ceil((total / max_count) ** (1.0 / 3.0))))
    axes = [np.arange(i0[d], i1[d] + 1, stride) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _pool_from_surface(image: LabelVolume, V, F, sign: float, margin_mm: float) -> np.ndarray:
    from cardiac_unfold.mapping.locate import SurfaceLocator

    lo = V.min(axis=0)
    hi = V.max(axis=0)
    # the image's voxels covering the mesh's bounding box
    corners_xyz = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
    G = _grid_in_box(image, corners_xyz, MAX_POOL_SAMPLES)
    if G is None:
        return np.empty(0)
    X = image.index_to_physical(G)
    box = ((X >= lo) & (X <= hi)).all(axis=1)
    G, X = G[box], X[box]
    if X.shape[0] == 0:
        return np.empty(0)
    hit = SurfaceLocator(V, F).nearest(X)
    Nf = geometry.face_normals(V, F) * sign
    dist = hit.distance_mm
    cos = np.einsum("ij,ij->i", X - hit.point, Nf[hit.face]) / np.maximum(dist, 1e-12)
    inside = (cos < -0.5) & (dist >= max(margin_mm, 1e-9))
    vals = image.labels[tuple(G[inside].T)]
    return np.asarray(vals, dtype=np.float64)


def blood_pool(
    image: LabelVolume,
    mesh: Mesh | None = None,
    *,
    mask: LabelVolume | None = None,
    mask_labels=None,
    margin_mm: float = DEFAULT_MARGIN_MM,
    normal_sign: float = 1.0,
) -> BloodPool:
    """Blood-pool mean and SD of ``image``: from ``mask`` (eroded by ``margin_mm``) or, without
    one, from the voxels at least ``margin_mm`` inside ``mesh`` (see the module notes).

    Raises
    ------
    OptionError
        Neither a mask nor a mesh; margin negative; nothing left after erosion.
    InputFileError
        The mask is empty or does not overlap the image; the surface encloses no voxel of the
        image (an open patch, or a mesh outside the image): pass a mask.
    """
    margin_mm = _check_margin(margin_mm)
    if mask is not None:
        vals = _pool_from_mask(image, mask, mask_labels, margin_mm)
        source = "mask"
    elif mesh is not None:
        vals = _pool_from_surface(image, mesh.V, mesh.F, normal_sign, margin_mm)
        source = "surface"
        if vals.size < 10:
            raise InputFileError(
                f"no blood pool: only {vals.size} image voxels lie more than {margin_mm:g} mm inside"
                " the surface (an open patch, a thin mesh, or a mesh that does not face outward);"
                " pass the LA segmentation as --mask"
            )
    else:
        raise OptionError("the blood pool needs a mask or the surface")
    if vals.size < 2:
        raise InputFileError(f"the blood pool has {vals.size} voxel(s); at least 2 are needed")
    mu = float(vals.mean())
    sd = float(vals.std(ddof=1))
    if not (np.isfinite(sd) and sd > 0):
        raise InputFileError(
            f"the blood pool is constant ({mu:g} over {vals.size} voxels): the SD scale is"
            " undefined; is this the DE-MRI image?"
        )
    return BloodPool(mean=mu, sd=sd, n_samples=int(vals.size), source=source, margin_mm=margin_mm)


@dataclass(frozen=True, eq=False)
class DEProjection:
    """The DE-MRI projected onto a surface (see the module notes for every definition).

    Attributes
    ----------
    intensity : (n,) float32, image units
        MIP (or mean) along the normal; NaN where the window leaves the image.
    sd : (n,) float32, SDs above the blood-pool mean
    iir : (n,) float32, intensity / blood-pool mean
    scar : (n,) uint8, 0/1
    pool : BloodPool
    window_mm : (float, float), mm
    step_mm : float, mm
    projection : str
    rule : str
        ``"sd"`` or ``"iir"``.
    threshold : float
        In SDs (rule ``sd``) or as a ratio (rule ``iir``).
    scar_area_mm2, wall_area_mm2 : float, mm²
    scar_percent : float, %
    covered_fraction : float
        Fraction of the vertices whose whole window lies in the image.
    normals_flipped : bool
        The mesh's faces point inward: its normals were negated to sample outward.
    """

    intensity: np.ndarray = field(repr=False)
    sd: np.ndarray = field(repr=False)
    iir: np.ndarray = field(repr=False)
    scar: np.ndarray = field(repr=False)
    pool: BloodPool
    window_mm: tuple[float, float]
    step_mm: float
    projection: str
    rule: str
    threshold: float
    scar_area_mm2: float
    wall_area_mm2: float
    scar_percent: float
    covered_fraction: float
    normals_flipped: bool

    def to_dict(self) -> dict:
        return {
            "scar_area_mm2": self.scar_area_mm2,
            "scar_percent": self.scar_percent,
            "blood_pool_mean": self.pool.mean,
            "blood_pool_sd": self.pool.sd,
            "blood_pool": self.pool.to_dict(),
            "wall_area_mm2": self.wall_area_mm2,
            "n_scar_vertices": int(self.scar.sum()),
            "n_vertices": int(self.scar.size),
            "covered_fraction": self.covered_fraction,
            "window_mm": list(self.window_mm),
            "step_mm": self.step_mm,
            "projection": self.projection,
            "threshold": {"rule": self.rule, "value": self.threshold},
            "normals_flipped": self.normals_flipped,
            "intensity_units": "image units (de_intensity); SDs above the blood-pool mean (de_sd);"
            " ratio to the blood-pool mean (de_iir)",
        }

    def to_mesh(self, mesh: Mesh, *, prefix: str = "de") -> Mesh:
        """``mesh`` with ``{prefix}_intensity``, ``_sd``, ``_iir``, ``_scar`` added.

        Raises
        ------
        OptionError
            ``mesh`` already has one of these arrays (inputs are never overwritten).
        """
        arrays = {
            f"{prefix}_intensity": self.intensity,
            f"{prefix}_sd": self.sd,
            f"{prefix}_iir": self.iir,
            f"{prefix}_scar": self.scar,
        }
        clash = [k for k in arrays if k in mesh.point_data]
        if clash:
            raise OptionError(
                f"the mesh already carries {', '.join(clash)} (an earlier projection?); input"
                " arrays are never overwritten: project onto the original mesh or choose another"
                " --prefix"
            )
        return mesh.with_point_data(**arrays)


def _bbox_text(lo, hi) -> str:
    return ", ".join(f"{a} [{lo[k]:.1f}, {hi[k]:.1f}]" for k, a in enumerate("xyz"))


def _overlap_hint(image: LabelVolume, V: np.ndarray) -> str:
    """Why a mesh may miss the image: another unit, another frame, voxel indices."""

    def covered(P):
        return float(_inside(image, image.physical_to_index(P)).mean())

    hints = []
    for s, unit in ((1000.0, "m"), (10.0, "cm"), (0.001, "µm")):
        if covered(V * s) > 0.5:
            hints.append(
                f"the mesh looks like it is in {unit}, not mm: pass --units {unit}"
                if unit != "µm"
                else "the image spacing looks like it is in m, not mm"
            )
    if covered(V * np.array([-1.0, -1.0, 1.0])) > 0.5:
        hints.append(
            "the mesh fits the image with x and y negated: it is in RAS (e.g. from nibabel or"
            " 3D Slicer) while the image is read in ITK's LPS; convert the mesh to LPS"
        )
    if covered(image.index_to_physical(V)) > 0.5:
        hints.append("the mesh looks like it is in voxel indices; convert it to physical mm")
    return "; ".join(hints) or (
        "are the mesh and the image of the same scan, in the same patient space (mm)?"
    )


def project_image(
    mesh: Mesh,
    image,
    *,
    mask=None,
    mask_labels=None,
    window_mm=DEFAULT_WINDOW_MM,
    step_mm: float | None = None,
    projection: str = "max",
    margin_mm: float = DEFAULT_MARGIN_MM,
    threshold_sd: float | None = None,
    threshold_iir: float | None = None,
    min_covered: float = 0.0,
) -> DEProjection:
    """Project a DE-MRI image onto a surface: MIP along the normal, blood-pool normalisation, scar.

    Parameters
    ----------
    mesh : Mesh
        The LA surface (endocardial), in the image's patient space, mm; open or closed.
    image : LabelVolume or path
        The DE-MRI (:func:`read_image`).
    mask : LabelVolume or path, optional
        Blood-pool segmentation (any grid in the same space). Without it the pool is the inside
        of the surface.
    mask_labels : sequence of int, optional
        Labels of ``mask`` that are blood pool (default: every non-zero voxel).
    window_mm : (a, b), mm
        Sampling window along the outward normal (default −1, +3 mm).
    step_mm : float, mm, optional
        Sample spacing along the normal (default min(0.25, half the smallest voxel)).
    projection : {"max", "mean"}
    margin_mm : float, mm
        Blood-pool erosion (default 3 mm).
    threshold_sd, threshold_iir : float, optional
        Scar rule: ``de_sd ≥ threshold_sd`` (default 3.3) or ``de_iir ≥ threshold_iir``; not both.
    min_covered : float
        Error if fewer than this fraction of the vertices is covered by the image (default 0:
        any overlap is accepted; no overlap is always an error).

    Returns
    -------
    DEProjection

    Raises
    ------
    InputFileError
        The image does not overlap the mesh (with a hint: units, RAS/LPS, voxel indices); the
        blood pool cannot be found (see :func:`blood_pool`).
    OptionError
        Bad window, step, projection, margin or threshold.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.la(edge_mm=2.5)
    >>> de = phantoms.de_mri_la(ph, spacing_mm=(1.0, 1.0, 1.0), noise_sd=5.0)
    >>> res = project_image(ph.mesh, de.image)
    >>> res.pool.source, bool(res.scar.any())
    ('surface', True)
    """
    if threshold_sd is not None and threshold_iir is not None:
        raise OptionError("give one scar rule: a threshold in SD or in IIR, not both")
    if threshold_iir is not None:
        rule, thr = "iir", float(threshold_iir)
    else:
        rule, thr = "sd", float(DEFAULT_THRESHOLD_SD if threshold_sd is None else threshold_sd)
    if not np.isfinite(thr) or (rule == "iir" and thr <= 0):
        raise OptionError(f"scar threshold {thr!r}; expected a finite number (IIR > 0)")
    window = _window(window_mm)
    margin_mm = _check_margin(margin_mm)
    img = _as_image(image, "image")
    msk = _as_image(mask, "mask") if mask is not None else None
    V, F = mesh.V, mesh.F
    # outward normals: a surface whose cones from its centroid have negative volume faces inward
    sign = 1.0 if geometry.signed_volume(V, F, geometry.area_centroid(V, F)) >= 0 else -1.0
    N = geometry.vertex_normals(V, F) * sign
    vals, t = sample_along_normals(
        img, V, N, window_mm=window, step_mm=step_mm, projection=projection
    )
    valid = np.isfinite(vals)
    covered = float(valid.mean()) if valid.size else 0.0
    if not valid.any():
        vlo, vhi = V.min(axis=0), V.max(axis=0)
        shape = np.asarray(img.labels.shape) - 1.0
        box = img.index_to_physical(
            np.array(np.meshgrid(*zip((0, 0, 0), shape), indexing="ij")).reshape(3, -1).T
        )
        raise InputFileError(
            f"the image does not overlap the mesh (no vertex's sampling window lies in it): mesh"
            f" {_bbox_text(vlo, vhi)} mm, image {_bbox_text(box.min(0), box.max(0))} mm;"
            f" {_overlap_hint(img, V)}"
        )
    if covered < min_covered:
        raise InputFileError(
            f"the image covers only {100 * covered:.1f} % of the mesh's vertices; at least"
            f" {100 * min_covered:.0f} % required"
        )
    pool = blood_pool(
        img, mesh, mask=msk, mask_labels=mask_labels, margin_mm=margin_mm, normal_sign=sign
    )
    sd = (vals - pool.mean) / pool.sd
    iir = vals / pool.mean if pool.mean > 0 else np.full_like(vals, np.nan)
    score = sd if rule == "sd" else iir
    scar = np.zeros(vals.shape[0], dtype=np.uint8)
    scar[valid & (np.nan_to_num(score, nan=-np.inf) >= thr)] = 1
    va = geometry.vertex_areas(V, F)
    scar_area = float(va[scar == 1].sum())
    wall = float(va[valid].sum())
    return DEProjection(
        intensity=vals.astype(np.float32),
        sd=sd.astype(np.float32),
        iir=iir.astype(np.float32),
        scar=scar,
        pool=pool,
        window_mm=window,
        step_mm=float(t[1] - t[0]),
        projection=projection,
        rule=rule,
        threshold=thr,
        scar_area_mm2=scar_area,
        wall_area_mm2=wall,
        scar_percent=100.0 * scar_area / wall if wall > 0 else 0.0,
        covered_fraction=covered,
        normals_flipped=sign < 0,
    )


def write_image(image: LabelVolume, path) -> Path:
    """Write an image (intensities in ``labels``, spacing, origin, direction) with SimpleITK,
    atomically: ``.nii``, ``.nii.gz``, ``.nrrd`` or ``.mha`` (single-file formats).

    Examples
    --------
    >>> import tempfile, os
    >>> img = LabelVolume(np.zeros((3, 4, 5), np.float32), (1.0, 1.0, 2.0), (0, 0, 0), np.eye(3))
    >>> p = write_image(img, os.path.join(tempfile.mkdtemp(), "x.nii.gz"))
    >>> read_image(p).labels.shape
    (3, 4, 5)
    """
    import os
    import shutil
    import tempfile

    from cardiac_unfold.errors import require

    path = Path(path)
    name = path.name.lower()
    if not name.endswith((".nii", ".nii.gz", ".nrrd", ".mha")):
        raise InputFileError(f"{path}: write .nii, .nii.gz, .nrrd or .mha (one file)")
    if not path.parent.exists():
        raise InputFileError(f"{path}: output folder {path.parent} does not exist")
    sitk = require("SimpleITK", "volume", "writing images")
    img = sitk.GetImageFromArray(np.ascontiguousarray(np.asarray(image.labels).transpose(2, 1, 0)))
    img.SetSpacing([float(x) for x in image.spacing])
    img.SetOrigin([float(x) for x in image.origin])
    img.SetDirection([float(x) for x in np.asarray(image.direction).ravel()])
    tmpdir = tempfile.mkdtemp(prefix=".write_image.", dir=path.parent)
    try:
        tmp = os.path.join(tmpdir, path.name)
        sitk.WriteImage(img, tmp, True)
        os.replace(tmp, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return path
