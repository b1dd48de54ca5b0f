"""Label volume → closed, smooth, labelled LA surface in patient millimetres.

A segmentation (``.nii``, ``.nii.gz``, ``.nrrd``, ``.nhdr``, ``.mha``, ``.mhd`` + raw/zraw) is read
with SimpleITK, keeping its spacing, origin and direction matrix: a voxel index ``ijk`` lies at
``origin + direction @ (spacing * ijk)`` mm. The blood pool (the LA body, veins and appendage
labels, or a threshold) is contoured, smoothed without shrinking and labelled per vertex.

Pipeline of :func:`surface_from_labels`
--------------------------------------
1. foreground mask: the requested labels (default: the LASC labels 36, 37, 76–79 that are present,
   else every non-zero voxel), or ``value >= threshold``;
2. the mask is blurred (Gaussian, σ = ``sigma_mm``, default half the largest voxel size; this
   removes the voxel staircase, moving a flat boundary by < 0.01 mm and a 6 mm vein wall by
   ≈ σ²/2r ≈ 0.03 mm) and resampled onto an isotropic grid of spacing ``edge_mm / 0.9`` along the
   volume's own axes (trilinear);
3. marching cubes at 0.5 (scikit-image, Lewiner), mapped to patient mm by the direction matrix;
   outward orientation is enforced (a direction matrix with det −1 mirrors the mesh);
4. the largest connected component is kept (islands and internal cavities go);
5. :func:`smooth_taubin` (λ|μ, no shrinking) and one tangential relaxation pass improve the
   marching-cubes triangles;
6. ``autolabels``: each vertex takes the label of the nearest foreground voxel centre (KD-tree in
   mm among the foreground voxels that touch the background).

References
----------
Lorensen WE, Cline HE. Marching cubes. SIGGRAPH 1987. Lewiner T et al. Efficient implementation of
marching cubes' cases with topological guarantees. J Graphics Tools 2003.
Taubin G. A signal processing approach to fair surface design. SIGGRAPH 1995.
Tobon-Gomez C et al. Benchmark for algorithms segmenting the left atrium from 3D CT and MRI
datasets. IEEE TMI 34(7), 2015 (the LASC'13 label convention and ``autolabels``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError, require
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.geometry import face_normals, signed_volume, vertex_normals
from cardiac_unfold.mesh.topology import connected_face_components, unique_edges

__all__ = [
    "VOLUME_SUFFIXES",
    "LabelVolume",
    "is_volume_path",
    "read_label_volume",
    "surface_from_labels",
    "smooth_taubin",
]

#: File suffixes read as label volumes (everything else is read as a mesh).
VOLUME_SUFFIXES = (".nii", ".nii.gz", ".nrrd", ".nhdr", ".mha", ".mhd")

#: LASC'13 labels of the LA blood pool (36 body, 37 LAA, 76 RIPV, 77 RSPV, 78 LIPV, 79 LSPV).
LA_LABELS = (36, 37, 76, 77, 78, 79)


def is_volume_path(path) -> bool:
    """Whether ``path`` names a label volume by its suffix (see :data:`VOLUME_SUFFIXES`)."""
    name = str(path).lower()
    return any(name.endswith(s) for s in VOLUME_SUFFIXES)


@dataclass(frozen=True, eq=False)
class LabelVolume:
    """A label image and where its voxels are in patient space.

    Attributes
    ----------
    labels : (nx, ny, nz) int array
        Indexed ``[i, j, k]`` (x fastest in the file), i.e. SimpleITK's array transposed.
    spacing : (3,) float64, mm
    origin : (3,) float64, mm
        Position of voxel (0, 0, 0).
    direction : (3, 3) float64
        Columns are the directions of the i, j, k axes in patient space.
    """

    labels: np.ndarray
    spacing: np.ndarray
    origin: np.ndarray
    direction: np.ndarray

    def __post_init__(self):
        lab = np.asarray(self.labels)
        if lab.ndim != 3:
            raise InputFileError(f"label volume has {lab.ndim} dimensions; expected a 3D image")
        sp_ = np.asarray(self.spacing, dtype=np.float64).reshape(3)
        if not (np.isfinite(sp_).all() and (sp_ > 0).all()):
            raise InputFileError(f"label volume spacing {sp_.tolist()} mm is not positive")
        D = np.asarray(self.direction, dtype=np.float64).reshape(3, 3)
        if abs(abs(np.linalg.det(D)) - 1.0) > 1e-3:
            raise InputFileError(
                f"label volume direction matrix has determinant {np.linalg.det(D):.4g}; expected ±1"
                " (orthonormal axes)"
            )
        for name, a in (("labels", lab), ("spacing", sp_), ("origin",
                        np.asarray(self.origin, dtype=np.float64).reshape(3)), ("direction", D)):
            a = a.copy()
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def affine(self) -> np.ndarray:
        """(4, 4) float64: homogeneous map from voxel index ``ijk`` to patient mm."""
        A = np.eye(4)
        A[:3, :3] = self.direction * self.spacing[None, :]
        A[:3, 3] = self.origin
        return A

    def index_to_physical(self, ijk) -> np.ndarray:
        """Voxel indices ``(n, 3)`` (may be fractional) → patient coordinates ``(n, 3)`` mm."""
        ijk = np.asarray(ijk, dtype=np.float64)
        return self.origin + (ijk * self.spacing) @ self.direction.T

    def physical_to_index(self, xyz) -> np.ndarray:
        """Patient coordinates ``(n, 3)`` mm → fractional voxel indices ``(n, 3)``."""
        xyz = np.asarray(xyz, dtype=np.float64)
        return np.linalg.solve(self.direction, (xyz - self.origin).T).T / self.spacing

    def present_labels(self) -> tuple[int, ...]:
        """The non-zero label values in the volume, ascending."""
        u = np.unique(self.labels)
        return tuple(int(x) for x in u if x != 0)


def read_label_volume(path) -> LabelVolume:
    """Read a 3D label image with SimpleITK, keeping spacing, origin and direction.

    Parameters
    ----------
    path : str or Path
        ``.nii``, ``.nii.gz``, ``.nrrd``, ``.nhdr``, ``.mha`` or ``.mhd`` (+ ``.raw``/``.zraw``).

    Returns
    -------
    LabelVolume

    Raises
    ------
    InputFileError
        Missing or unreadable file, not 3D, more than one component per voxel.
    MissingDependencyError
        SimpleITK is not installed (``pip install 'cardiac-unfold[volume]'``).
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{path}: no such file")
    if not is_volume_path(path):
        raise InputFileError(
            f"{path}: not a label volume suffix; expected one of {', '.join(VOLUME_SUFFIXES)}"
        )
    sitk = require("SimpleITK", "volume", "reading label volumes")
    try:
        img = sitk.ReadImage(str(path))
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[-1][:200] if str(exc).strip() else "unknown error"
        raise InputFileError(f"{path}: SimpleITK could not read the volume ({first})") from exc
    if img.GetDimension() != 3:
        raise InputFileError(f"{path}: a {img.GetDimension()}D image; expected a 3D label volume")
    if img.GetNumberOfComponentsPerPixel() != 1:
        raise InputFileError(
            f"{path}: {img.GetNumberOfComponentsPerPixel()} components per voxel; expected one label"
        )
    arr = sitk.GetArrayFromImage(img)  # (z, y, x)
    return LabelVolume(
        labels=np.ascontiguousarray(arr.transpose(2, 1, 0)),
        spacing=np.asarray(img.GetSpacing()),
        origin=np.asarray(img.GetOrigin()),
        direction=np.asarray(img.GetDirection()).reshape(3, 3),
    )


def _adjacency(F: np.ndarray, n: int) -> sp.csr_matrix:
    E = unique_edges(F)
    A = sp.coo_matrix((np.ones(2 * E.shape[0]), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])),
                      shape=(n, n)).tocsr()
    return A


def smooth_taubin(V, F, *, n_iter: int = 10, lam: float = 0.5, mu: float = -0.53) -> np.ndarray:
    """Taubin λ|μ smoothing with umbrella (uniform) weights; removes noise without shrinking.

    Each iteration applies ``V += λ L V`` then ``V += μ L V`` with ``L V = mean(neighbours) − V``.
    With λ = 0.5, μ = −0.53 the pass-band frequency is k_PB = 1/λ + 1/μ ≈ 0.11: smooth shape is
    kept (a sphere keeps its radius within 0.5 % after 10 iterations), vertex-scale noise goes.
    Boundary vertices (if any) are smoothed along with the rest.

    Parameters
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    n_iter : int
        Number of λ|μ pairs.
    lam, mu : float
        0 < λ < −μ.

    Returns
    -------
    (n, 3) float64, mm
        New vertex positions (the input is not modified).

    References
    ----------
    Taubin G. A signal processing approach to fair surface design. SIGGRAPH 1995.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> m = phantoms.hemisphere(radius_mm=20.0, n_vertices=500)
    >>> smooth_taubin(m.V, m.F, n_iter=2).shape == m.V.shape
    True
    """
    if not (0.0 < lam < -mu):
        raise OptionError(f"Taubin smoothing needs 0 < lam < -mu; got lam={lam}, mu={mu}")
    if n_iter < 0:
        raise OptionError(f"n_iter={n_iter}; expected >= 0")
    V = np.array(V, dtype=np.float64)
    A = _adjacency(np.asarray(F), V.shape[0])
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = sp.diags(1.0 / np.maximum(deg, 1.0)) @ A
    for _ in range(int(n_iter)):
        V = V + lam * (W @ V - V)
        V = V + mu * (W @ V - V)
    return V


def _tangential_relax(V: np.ndarray, F: np.ndarray, *, step: float = 0.5) -> np.ndarray:
    """Move each vertex toward the mean of its neighbours *within its tangent plane*.

    Evens out marching-cubes triangle sizes and removes slivers without moving the surface
    (the normal component of the move is dropped)."""
    A = _adjacency(F, V.shape[0])
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = sp.diags(1.0 / np.maximum(deg, 1.0)) @ A
    N = vertex_normals(V, F)
    d = W @ V - V
    d -= np.einsum("ij,ij->i", d, N)[:, None] * N
    return V + step * d


def _boundary_voxels(mask: np.ndarray) -> np.ndarray:
    """Foreground voxels with at least one 6-neighbour in the background, ``(k, 3)`` indices."""
    m = np.pad(mask, 1)
    inner = m[1:-1, 1:-1, 1:-1]
    touch = np.zeros_like(inner)
    for ax in range(3):
        for s in (-1, 1):
            touch |= ~np.roll(m, s, axis=ax)[1:-1, 1:-1, 1:-1]
    return np.argwhere(inner & touch)


def surface_from_labels(volume, *, labels=None, threshold: float | None = None,
                        edge_mm: float = 1.0, sigma_mm: float | None = None,
                        smooth_iterations: int = 10) -> Mesh:
    """Closed, smooth surface of a label volume's blood pool, labelled per vertex, in patient mm.

    Parameters
    ----------
    volume : LabelVolume or str or Path
        A :class:`LabelVolume` or a file for :func:`read_label_volume`.
    labels : sequence of int, optional
        Foreground labels. Default: the LASC LA labels (36 body, 37 LAA, 76–79 veins) that are
        present, else every non-zero voxel.
    threshold : float, optional
        Instead of ``labels``: foreground is ``value >= threshold`` (binary masks, probability maps).
    edge_mm : float, mm
        Target mean edge length (0.3–5 mm; default 1 mm).
    sigma_mm : float, mm, optional
        Gaussian blur of the mask before contouring (default: half the largest voxel spacing).
    smooth_iterations : int
        Taubin λ|μ iterations (default 10).

    Returns
    -------
    Mesh
        Closed, manifold, one component, outward-oriented triangles; point array ``autolabels``
        (int64): label of the nearest foreground voxel (the threshold case: the voxel value,
        rounded).

    Raises
    ------
    LandmarkError
        None of the requested labels is in the volume, or the foreground is empty.
    OptionError
        Both ``labels`` and ``threshold`` given, or ``edge_mm`` out of range.

    Examples
    --------
    >>> import numpy as np
    >>> lab = np.zeros((24, 24, 24), np.uint8)
    >>> ii, jj, kk = np.indices(lab.shape)
    >>> lab[(ii - 12) ** 2 + (jj - 12) ** 2 + (kk - 12) ** 2 < 64] = 36
    >>> m = surface_from_labels(LabelVolume(lab, (1, 1, 1), (0, 0, 0), np.eye(3)), edge_mm=1.0)
    >>> sorted(set(m.point_data["autolabels"].tolist()))
    [36]
    """
    from scipy.ndimage import gaussian_filter, map_coordinates
    from scipy.spatial import cKDTree

    skm = require("skimage.measure", "volume", "contouring label volumes")
    vol = volume if isinstance(volume, LabelVolume) else read_label_volume(volume)
    h_edge = float(edge_mm)
    if not (np.isfinite(h_edge) and 0.3 <= h_edge <= 5.0):
        raise OptionError(f"edge_mm={edge_mm}; expected a target edge length of 0.3 to 5 mm")
    lab = vol.labels
    if labels is not None and threshold is not None:
        raise OptionError("give either labels or threshold, not both")
    if threshold is not None:
        mask = lab >= threshold
        what = f"voxels >= {threshold}"
    else:
        present = set(vol.present_labels())
        if labels is None:
            fg = [x for x in LA_LABELS if x in present] or sorted(present)
        else:
            fg = [int(x) for x in np.atleast_1d(labels)]
            missing = [x for x in fg if x not in present]
            if len(missing) == len(fg):
                raise LandmarkError(
                    f"the volume holds labels {sorted(present)[:12]} but none of the requested"
                    f" {fg}; pick labels that are present (LASC: 36 body, 37 LAA, 76-79 veins)"
                    " or use a threshold"
                )
        mask = np.isin(lab, fg)
        what = f"labels {fg}"
    if not mask.any():
        raise LandmarkError(f"the volume has no foreground ({what}); check the labels or threshold")

    # crop to the foreground (+ margin), remembering the index offset
    idx = np.argwhere(mask)
    pad = 3
    lo = idx.min(axis=0) - pad
    hi = idx.max(axis=0) + pad + 1
    offset = lo.copy()
    m = np.zeros(tuple(hi - lo), dtype=np.float32)
    src_lo = np.maximum(lo, 0)
    src_hi = np.minimum(hi, lab.shape)
    dst = tuple(slice(a - o, b - o) for a, b, o in zip(src_lo, src_hi, lo))
    m[dst] = mask[tuple(slice(a, b) for a, b in zip(src_lo, src_hi))]
    lab_crop = np.zeros(m.shape, dtype=lab.dtype)
    lab_crop[dst] = lab[tuple(slice(a, b) for a, b in zip(src_lo, src_hi))]

    spacing = vol.spacing
    sig = float(sigma_mm) if sigma_mm is not None else 0.5 * float(spacing.max())
    if sig > 0:
        m = gaussian_filter(m, sigma=sig / spacing, mode="constant")
    # isotropic resampling grid along the volume axes (mm from the crop origin)
    h = h_edge / 0.9
    extent = (np.asarray(m.shape) - 1) * spacing
    n_grid = np.floor(extent / h).astype(int) + 1
    axes = [np.arange(n) * h / s for n, s in zip(n_grid, spacing)]  # in crop voxel units
    G = np.meshgrid(*axes, indexing="ij")
    g = map_coordinates(m, [G[0].ravel(), G[1].ravel(), G[2].ravel()], order=1, mode="constant")
    g = g.reshape(tuple(n_grid))
    g = np.pad(g, 1)  # the contour is closed even if the foreground touches the crop
    g[np.abs(g - 0.5) < 1e-6] = 0.5 + 1e-6  # no grid node exactly on the level
    Vg, F, _, _ = skm.marching_cubes(g, 0.5, spacing=(h, h, h), allow_degenerate=False)
    Vg = Vg - h  # undo the padding: mm from the crop origin along the volume axes
    V = vol.index_to_physical(offset + Vg / spacing)
    F = F.astype(np.int64)

    comp = connected_face_components(F, V.shape[0])
    F = F[comp == 0]
    used = np.unique(F)
    remap = np.full(V.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    V, F = V[used], remap[F]

    # outward orientation (positive enclosed volume)
    if signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()

    V = smooth_taubin(V, F, n_iter=smooth_iterations)
    V = _tangential_relax(V, F)
    V = smooth_taubin(V, F, n_iter=2)
    _drop_inverted_check(V, F)

    # labels: nearest foreground voxel centre that touches the background
    fg_mask = np.isin(lab_crop, fg) if threshold is None else lab_crop >= threshold
    bvox = _boundary_voxels(fg_mask)
    P = vol.index_to_physical(bvox + offset)
    _, nn = cKDTree(P).query(V)
    vals = lab_crop[tuple(bvox[nn].T)]
    autolabels = np.rint(vals).astype(np.int64)
    return Mesh(V, F, point_data={"autolabels": autolabels})


def _drop_inverted_check(V: np.ndarray, F: np.ndarray) -> None:
    """Smoothing must not have produced degenerate output (a bug, not a user error)."""
    N = face_normals(V, F, unit=False)
    if not np.isfinite(N).all():  # pragma: no cover
        raise RuntimeError("surface smoothing produced non-finite coordinates")
