"""Gaps in the scar that encircles the pulmonary veins after isolation (PVI).

Method
------
The ring around a group of veins — a PV pair (``left`` = LSPV + LIPV, ``right`` = RSPV + RIPV:
joint, wide-area encirclement, the default) or each vein alone (independent encirclement) — is
measured on the surface, then shown on the unfold:

1. D = geodesic distance from the group's ostium rims (heat method,
   :class:`~cardiac_unfold.metrics.geodesic.HeatGeodesics`, one factorization for every group);
2. the *ring* is the iso-line D = (r0 + r1) / 2 of the *band* r0 ≤ D ≤ r1 (default 2–12 mm: the
   antral region where PVI lesions are placed), chained into polylines (one closed loop when the
   ring goes all around; open pieces where it runs into another hole or the mitral valve) and
   resampled every ``step_mm`` of 3D arc length; pieces shorter than the band's width (small loops
   around a local extremum of D) are not ring;
3. each band vertex goes to the nearest ring sample (within the band's half width plus one edge),
   i.e. to its position ``s`` (mm) along the ring; a ring position is *blocked* where a scar vertex
   of the band lies within 0.75 mean edge lengths of it along the ring — scar anywhere across the
   band's width closes it there;
4. *gaps* are the maximal runs of unblocked ring positions at least ``min_gap_mm`` long (default
   2 mm, about one LGE voxel and more than one edge of a 1.5 mm mesh); a gap that ends where an
   open ring piece ends (at another hole) is flagged ``at_boundary``. Ring positions with no
   *valid* band vertex near them (outside the image's field of view) are unmeasured: neither
   scar nor gap, and a gap next to them is flagged ``at_boundary`` too.

Reported per ring: the ring length (mm), ``scar_fraction`` (blocked length / measured length), the
gaps (length along the ring in mm, centre in 3D and on the map, start and end, and, when the four
veins are named, the atrial region of the centre — roof, anterior, posterior, left, right,
inferior, :func:`~cardiac_unfold.metrics.regions.region_labels`). ``1 − scar_fraction`` plays the
role of Nuñez-García et al.'s relative gap measure (the proportion of the ring not closed by
scar); their gap is the minimal path through healthy tissue, ours the arc of the ring that such a
path crosses.

Limits: scar on the carina between the two veins of a pair is in the band but close to the ring
only at the carina's ends, where it can close the ring. A ring that the band's other holes cut
(an appendage ridge closer than r1 to a vein) has open pieces.

References
----------
Nuñez-Garcia M, Camara O, O'Neill MD, Razavi R, Chubb H, Butakoff C. Mind the gap: quantification
of incomplete ablation patterns after pulmonary vein isolation using minimum path search. Med
Image Anal 2019;51:1-12.
Karim R, et al. Surface flattening of the human left atrium and proof-of-concept clinical
applications. Comput Med Imaging Graph 2014;38(4):251-266 (§4.1, Fig. 14).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, depth_first_order
from scipy.spatial import cKDTree

from cardiac_unfold.errors import InputFileError, LandmarkError, OptionError
from cardiac_unfold.mesh import geometry
from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.metrics.regions import REGIONS, isoline_segments

__all__ = ["PAIRS", "DEFAULT_BAND_MM", "Gap", "ScarRing", "ring_gaps", "gap_summary"]

#: the PV groups of joint (pair) encirclement
PAIRS = {"left": ("LSPV", "LIPV"), "right": ("RSPV", "RIPV")}
#: distances from the ostium rims (mm) between which the ring is searched
DEFAULT_BAND_MM = (2.0, 12.0)


@dataclass(frozen=True)
class Gap:
    """An arc of a ring without scar.

    Attributes
    ----------
    length_mm : float, mm
        Along the ring (3D arc length).
    centre_xyz, start_xyz, end_xyz : (3,) float64, mm
    centre_uv : (2,) float64, mm, or None
    s_mm : (float, float), mm
        Start and end along the ring piece (``start > end`` when it wraps through 0).
    piece : int
        Index of the ring piece.
    region : str or None
        Atrial region of the centre (needs the four veins named).
    at_boundary : bool
        The gap reaches the end of an open ring piece (another hole) or of the measured part of
        the ring (no data beyond: the gap may be longer).
    """

    length_mm: float
    centre_xyz: np.ndarray
    start_xyz: np.ndarray
    end_xyz: np.ndarray
    centre_uv: np.ndarray | None
    s_mm: tuple[float, float]
    piece: int
    region: str | None
    at_boundary: bool

    def to_dict(self) -> dict:
        return {
            "length_mm": self.length_mm,
            "centre_mm": self.centre_xyz.tolist(),
            "start_mm": self.start_xyz.tolist(),
            "end_mm": self.end_xyz.tolist(),
            "centre_uv_mm": None if self.centre_uv is None else self.centre_uv.tolist(),
            "s_mm": list(self.s_mm),
            "piece": self.piece,
            "region": self.region,
            "at_boundary": self.at_boundary,
        }


@dataclass(frozen=True, eq=False)
class ScarRing:
    """The ring around one vein group and its scar coverage (module notes).

    Attributes
    ----------
    name : str
        ``"left"``, ``"right"`` or a vein name.
    veins : tuple of str
    band_mm : (float, float), mm
    length_mm : float, mm
        Total ring length (all pieces).
    measured_length_mm : float, mm
        The part of it with data (``valid`` band vertices near it).
    scar_fraction : float
        Blocked length / measured length.
    gaps : tuple of Gap
        Longest first.
    xyz : (k, 3) float64, mm; uv : (k, 2) float64, mm or None
        The ring samples; ``piece`` (k,) int the piece of each, ``s`` (k,) float64 its arc
        length along the piece (mm), ``blocked`` (k,) bool, ``measured`` (k,) bool.
    closed : tuple of bool
        Per piece: whether it is a closed loop.
    """

    name: str
    veins: tuple[str, ...]
    band_mm: tuple[float, float]
    length_mm: float
    measured_length_mm: float
    scar_fraction: float
    gaps: tuple[Gap, ...]
    xyz: np.ndarray = field(repr=False)
    uv: np.ndarray | None = field(repr=False)
    piece: np.ndarray = field(repr=False)
    s: np.ndarray = field(repr=False)
    blocked: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    closed: tuple[bool, ...] = ()

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "veins": list(self.veins),
            "band_mm": list(self.band_mm),
            "ring_length_mm": self.length_mm,
            "measured_length_mm": self.measured_length_mm,
            "scar_fraction": self.scar_fraction,
            "gap_fraction": 1.0 - self.scar_fraction,
            "n_gaps": len(self.gaps),
            "gap_length_mm": float(sum(g.length_mm for g in self.gaps)),
            "n_pieces": len(self.closed),
            "closed": all(self.closed) and len(self.closed) == 1,
            "gaps": [g.to_dict() for g in self.gaps],
        }


def _chain(seg: np.ndarray, seg_uv: np.ndarray | None, tol: float):
    """Iso-line segments ``(s, 2, 3)`` → ordered pieces: list of (xyz (k, 3), uv, closed)."""
    P = seg.reshape(-1, 3)
    tree = cKDTree(P)
    pairs = tree.query_pairs(tol, output_type="ndarray")
    n = P.shape[0]
    # merge coincident end points (the same edge crossing seen from its two triangles)
    G = (
        sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        if len(pairs)
        else sp.coo_matrix((n, n))
    )
    _, node = connected_components(G, directed=False)
    m = int(node.max()) + 1
    a, b = node[0::2], node[1::2]
    keep = a != b
    a, b = a[keep], b[keep]
    A = sp.coo_matrix((np.ones(a.size), (a, b)), shape=(m, m)).tocsr()
    A = ((A + A.T) > 0).astype(np.int8)
    ncomp, comp = connected_components(A, directed=False)
    first = np.zeros(m, dtype=np.int64)
    first[node] = np.arange(n)  # one end point per node
    Puv = None if seg_uv is None else seg_uv.reshape(-1, 2)
    deg = np.asarray(A.sum(axis=1)).ravel()
    out = []
    for c in range(ncomp):
        nodes = np.flatnonzero(comp == c)
        if nodes.size < 2:
            continue
        ends = nodes[deg[nodes] == 1]
        start = int(ends[0]) if ends.size else int(nodes[0])
        order, _ = depth_first_order(A, start, directed=False, return_predecessors=True)
        closed = ends.size == 0 and A[order[-1], order[0]] > 0
        idx = first[order]
        out.append((P[idx], None if Puv is None else Puv[idx], bool(closed)))
    return out


def _resample(Q: np.ndarray, Qu, closed: bool, step: float):
    """Points every ``step`` mm of arc length along a polyline (closed: back to the start)."""
    if closed:
        Q = np.vstack([Q, Q[:1]])
        Qu = None if Qu is None else np.vstack([Qu, Qu[:1]])
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))]
    L = float(s[-1])
    k = max(2, int(np.ceil(L / step)))
    t = (np.arange(k) + 0.5) * (L / k) if closed else np.linspace(0.0, L, k)
    X = np.stack([np.interp(t, s, Q[:, d]) for d in range(3)], axis=1)
    U = None if Qu is None else np.stack([np.interp(t, s, Qu[:, d]) for d in range(2)], axis=1)
    return X, U, t, L


def _runs(mask: np.ndarray, closed: bool) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) indices; a closed ring's run may wrap (first > last)."""
    if not mask.any():
        return []
    if mask.all():
        return [(0, mask.size - 1)]
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    starts = list(np.flatnonzero(d == 1))
    ends = list(np.flatnonzero(d == -1) - 1)
    if closed and mask[0] and mask[-1] and len(starts) > 1:
        starts[0] = starts.pop()  # the last run continues through index 0
        ends.pop()
    return list(zip(starts, ends))


def _reached(S, piece, closed, Ls, j, w: float) -> np.ndarray:
    """Ring samples within ``w`` mm along their piece of the samples ``j`` (the nearest ring
    samples of some band vertices), across the seam of closed pieces."""
    out = np.zeros(S.size, dtype=bool)
    for p, (cl, L) in enumerate(zip(closed, Ls)):
        on = piece == p
        sv = np.sort(S[j[piece[j] == p]])
        if sv.size == 0:
            continue
        sq = S[on]
        k = np.clip(np.searchsorted(sv, sq), 1, max(sv.size - 1, 1))
        near = np.minimum(np.abs(sq - sv[k - 1]), np.abs(sq - sv[np.minimum(k, sv.size - 1)]))
        if cl:
            near = np.minimum(near, np.abs(sq - sv[0] + L))
            near = np.minimum(near, np.abs(sq - sv[-1] - L))
        out[on] = near <= w
    return out


def ring_gaps(
    mesh: Mesh,
    scar,
    openings,
    *,
    uv=None,
    groups: str = "pairs",
    band_mm=DEFAULT_BAND_MM,
    min_gap_mm: float = 2.0,
    step_mm: float = 0.5,
    valid=None,
    geodesics=None,
) -> tuple[ScarRing, ...]:
    """The scar ring around each PV pair (or each vein) and its gaps (module notes).

    Parameters
    ----------
    mesh : Mesh
        The opened LA (e.g. an ``la`` output); its holes are the ostia.
    scar : (n,) array
        Per-vertex scar, 0/1 (or any values: > 0.5 is scar). NaN is not scar.
    openings : AtrialOpenings
        With the veins named (:func:`~cardiac_unfold.metrics.regions.find_openings`).
    uv : (n, 2) float64, mm, optional
        The unfold: the ring and the gaps also get their places on the map.
    groups : {"pairs", "veins"}
        Joint encirclement of each ipsilateral pair, or of each vein alone.
    band_mm : (r0, r1), mm
        Distances from the rims between which the ring lies, 0 ≤ r0 < r1.
    min_gap_mm : float, mm
        Shorter unblocked arcs are not gaps.
    step_mm : float, mm
        Ring sample spacing.
    valid : (n,) bool, optional
        Vertices with data (e.g. ``isfinite(de_intensity)``: inside the image's field of view);
        default every vertex whose ``scar`` is not NaN. Ring positions with no valid band vertex
        are *unmeasured*: neither scar nor gap.
    geodesics : optional
        An object with ``distances(sources) -> (n, k)`` (default
        :class:`~cardiac_unfold.metrics.geodesic.HeatGeodesics` of the mesh).

    Returns
    -------
    tuple of ScarRing, one per group whose veins are all named

    Raises
    ------
    OptionError
        Bad band, step, gap length or groups.
    InputFileError
        ``scar`` does not have one value per vertex.
    LandmarkError
        No group has its veins named.
    """
    from cardiac_unfold.metrics.geodesic import HeatGeodesics
    from cardiac_unfold.metrics.regions import atrial_frame, region_labels

    try:
        r0, r1 = (float(x) for x in band_mm)
    except (TypeError, ValueError):
        raise OptionError(f"band {band_mm!r}; expected two distances R0,R1 in mm") from None
    if not (np.isfinite(r0) and np.isfinite(r1) and 0 <= r0 < r1):
        raise OptionError(f"band {r0:g},{r1:g} mm: expected 0 <= R0 < R1 (e.g. 2,12)")
    for nm, v in (("min_gap_mm", min_gap_mm), ("step_mm", step_mm)):
        if not (np.isfinite(v) and v > 0):
            raise OptionError(f"{nm}={v!r}; expected a positive number of mm")
    if groups not in ("pairs", "veins"):
        raise OptionError(f"groups={groups!r}; use pairs (joint encirclement) or veins")
    V, F = mesh.V, mesh.F
    s_arr = np.asarray(scar, dtype=np.float64).reshape(-1)
    if s_arr.shape[0] != V.shape[0]:
        raise InputFileError(
            f"scar has {s_arr.shape[0]} values for {V.shape[0]} vertices; expected one per vertex"
        )
    is_scar = np.nan_to_num(s_arr, nan=0.0) > 0.5
    valid = np.isfinite(s_arr) if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    if valid.shape[0] != V.shape[0]:
        raise InputFileError(
            f"valid has {valid.shape[0]} values for {V.shape[0]} vertices; expected one per vertex"
        )
    named = openings.named()
    todo = (
        [(k, v) for k, v in PAIRS.items() if all(x in named for x in v)]
        if groups == "pairs"
        else [(x, (x,)) for x in ("LSPV", "LIPV", "RSPV", "RIPV") if x in named]
    )
    if not todo:
        raise LandmarkError(
            f"no pulmonary vein group is named (naming: {openings.naming}); the gap analysis"
            " needs the veins: unfold with 'cardiac-unfold la' (which names the holes) first"
        )
    hg = geodesics or HeatGeodesics(V, F)
    D = hg.distances([np.concatenate([named[x].vertices for x in vs]) for _, vs in todo])
    h = float(geometry.edge_lengths(V, F).mean())
    w = 0.75 * h
    mid, half = 0.5 * (r0 + r1), 0.5 * (r1 - r0)
    try:
        frame = atrial_frame(V, F, openings)
    except LandmarkError:
        frame = None
    uv = None if uv is None else np.asarray(uv, dtype=np.float64)
    out = []
    for c, (name, veins) in enumerate(todo):
        seg, seg_uv = isoline_segments(V, F, D[:, c], mid, extra=uv)
        pieces = _chain(seg, seg_uv, 1e-7 * max(1.0, float(np.ptp(V))))
        Xs, Us, Ss, Ps, Ls, closed = [], [], [], [], [], []
        for Q, Qu, cl in pieces:
            X, U, t, L = _resample(Q, Qu, cl, step_mm)
            if L < r1 - r0:  # a small loop around a local extremum of D, not the ring
                continue
            Xs.append(X)
            Us.append(U)
            Ss.append(t)
            Ps.append(np.full(t.size, len(Ps)))
            Ls.append(L)
            closed.append(cl)
        if not Xs:
            continue
        X = np.vstack(Xs)
        U = None if uv is None else np.vstack(Us)
        S = np.concatenate(Ss)
        piece = np.concatenate(Ps)
        band = np.flatnonzero(np.abs(D[:, c] - mid) <= half)
        dist, j = cKDTree(X).query(V[band])
        ok = dist <= half + h
        band, j = band[ok], j[ok]
        blocked = _reached(S, piece, closed, Ls, j[is_scar[band] & valid[band]], w)
        measured = blocked | _reached(S, piece, closed, Ls, j[valid[band]], w)
        total = float(sum(Ls))
        ds = np.concatenate(
            [
                np.full(t.size, L / max(t.size - (0 if cl else 1), 1))
                for t, L, cl in zip(Ss, Ls, closed)
            ]
        )
        seen = float(ds[measured].sum())
        frac = float(ds[blocked].sum() / seen) if seen > 0 else 0.0
        gaps = []
        for p in range(len(Xs)):
            on = np.flatnonzero(piece == p)
            # a closed ring with unmeasured parts is cut there: runs do not wrap through them
            wraps = closed[p] and bool(measured[on].all())
            for a, b in _runs(measured[on] & ~blocked[on], wraps):
                n_s = (b - a + 1) if b >= a else (on.size - a + b + 1)
                length = float(n_s * ds[on[0]])
                if length < min_gap_mm:
                    continue
                ia, ib = on[a], on[b]
                im = on[(a + n_s // 2) % on.size]
                region = REGIONS[int(region_labels(X[im][None], frame)[0])] if frame else None
                gaps.append(
                    Gap(
                        length_mm=length,
                        centre_xyz=X[im].copy(),
                        start_xyz=X[ia].copy(),
                        end_xyz=X[ib].copy(),
                        centre_uv=None if U is None else U[im].copy(),
                        s_mm=(float(S[ia]), float(S[ib])),
                        piece=p,
                        region=region,
                        at_boundary=(not closed[p] and (a == 0 or b == on.size - 1))
                        or not measured[on[(a - 1) % on.size]]
                        or not measured[on[(b + 1) % on.size]],
                    )
                )
        gaps.sort(key=lambda g: -g.length_mm)
        out.append(
            ScarRing(
                name=name,
                veins=tuple(veins),
                band_mm=(r0, r1),
                length_mm=total,
                measured_length_mm=seen,
                scar_fraction=frac,
                gaps=tuple(gaps),
                xyz=X,
                uv=U,
                piece=piece,
                s=S,
                blocked=blocked,
                measured=measured,
                closed=tuple(closed),
            )
        )
    return tuple(out)


def gap_summary(rings) -> dict:
    """JSON-ready: one entry per ring and the totals."""
    return {
        "rings": [r.to_dict() for r in rings],
        "n_gaps": int(sum(len(r.gaps) for r in rings)),
        "gap_length_mm": float(sum(g.length_mm for r in rings for g in r.gaps)),
    }
