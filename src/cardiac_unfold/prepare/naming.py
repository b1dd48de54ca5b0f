"""Name the openings of a left atrium from their geometry: MV, four PVs, LAA, extra veins.

Used where nothing else names them: the holes of an LA opened by another tool (``la --layout``,
``la --name-holes``) and the protrusions found on a closed LA without labels or points
(zero-click, :mod:`cardiac_unfold.prepare.auto`). Labels and ``--pv`` names always take
precedence.

Rules (each measured on the labelled atria of ``../shared/data`` — LASC b002, Nuñez, SUM — and
the LA phantom family; ``docs/prepare.md`` has the leave-one-out table):

1. **MV** — the opening that was placed (plane, point, automatic), else the loop named MV, else
   the one near ``--mv-near``, else the longest loop. The main axis ``a`` runs from the MV centroid
   to the centroid of the other openings (Williams et al. 2017).
2. **LAA** — the appendage lies beside the valve, the veins on the far side and in pairs: among
   ≥ 5 openings the LAA maximises ``low / 4 mm − tight / 8 mm``, ``low`` its height below the
   lowest other opening along the axis from the MV through the others (real atria: LAA +11 and
   +19 mm, every vein negative; phantom: LAA +7.5, RIPV +8.7) and ``tight`` the summed
   within-pair distances of the best 2 + 2 pairing of the rest (LAA left out: 32 and 43 mm, the
   smallest; phantom 50 mm against 46 for LIPV). Either cue alone fails on one case; together
   they name every case. With an appendage found on the surface (an open LA that kept its
   LAA) its tip is used instead and every hole is a vein.
   **2b.** A common trunk known from the surface (two far ends beyond one ostium, zero-click)
   stands for two veins: four openings with one trunk are the trunk, a pair (the closest two of
   the other three: 26 mm on the common-trunk phantom, against 35 and 43 mm) and the LAA.
3. **Pairs** — the veins split into a left and a right group by the 2 + 2 partition with the
   smallest within-pair distances (within 15–25 mm, across ≥ 28 mm on every case). A fifth vein
   joins the nearer group and is named ``RMPV``/``LMPV`` (``ostium`` code 7); three veins are a
   pair and a common trunk (``LCPV``/``RCPV``, code 7 and standing for both veins of its side).
4. **Left / right** — the left group is the one nearer the LAA (ratio of distances 0.5–0.7 on
   every case). Without an LAA, the one on the MV's side of the vein midline (the MV lies 9–23 mm
   to the left of it on the real atria; the phantom is symmetric, 0.3 mm, so this cue is weak and
   its confidence says so).
5. **Superior / inferior** — within each group along ``w = a × l`` (``l`` the unit right→left
   direction ⊥ ``a``): the veins of a pair are 12–22 mm apart along ``w`` on every case. Its sign
   is a matter of handedness: in a right-handed patient frame (LPS, RAS — the frames DICOM,
   NIfTI/ITK physical space and the mapping systems use) the superior vein is on the −``w`` side.
   A mirrored frame (e.g. a volume whose direction matrix was lost: the LASC, SUM and Nuñez data
   in ``../shared/data`` are such frames) swaps superior and inferior; nothing in the shape
   itself tells a mirrored atrium from a real one, so ``mirrored_frame=True`` says so when known.

Each name comes with a confidence in [0, 1]: ``m / (m + s)`` of the margin ``m`` that decided it
and a scale ``s`` of the same quantity (listed in :data:`SCALES_MM`); the MV placed by the user or
by a cut has confidence 1.

References
----------
Williams SE et al. Standardized unfold mapping: a technique to permit left atrial regional data
display and analysis. J Interv Card Electrophysiol 50:125–131, 2017.
Ho SY, Cabrera JA, Sanchez-Quintana D. Left atrial anatomy revisited. Circ Arrhythm
Electrophysiol 5:220–228, 2012 (LAA antero-lateral beside the MV; veins posterior, in pairs).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from cardiac_unfold.errors import LandmarkError
from cardiac_unfold.mesh.geometry import unit as _unit

__all__ = ["OpeningName", "name_openings", "best_pairing", "SCALES_MM"]

#: Scales of the margins that make each confidence (mm; 0.5 means the margin equals the scale).
SCALES_MM = {"laa": 4.0, "pairs": 8.0, "side_laa": 8.0, "side_mv": 10.0, "si": 4.0}


@dataclass(frozen=True)
class OpeningName:
    """The name given to one opening.

    Attributes
    ----------
    index : int
        Index of the opening in the list given to :func:`name_openings`.
    name : str
        ``LSPV``, ``LIPV``, ``RSPV``, ``RIPV``, ``LAA``, ``LCPV``/``RCPV`` (a common trunk),
        ``LMPV``/``RMPV`` (a middle vein) or ``OTHER``.
    confidence : float
        In [0, 1] (module docstring).
    reason : str
        The rule and the margin that decided it, in words.
    """

    index: int
    name: str
    confidence: float
    reason: str

    def to_dict(self) -> dict:
        return {"name": self.name, "confidence": round(float(self.confidence), 3),
                "reason": self.reason}


def _conf(margin: float, scale: float) -> float:
    m = max(0.0, float(margin))
    return m / (m + scale)


def best_pairing(C: np.ndarray):
    """Best split of 4 points into 2 + 2 (smallest sum of within-pair distances) and the margin
    (mm) to the second best: ``((i, j), (k, l)), margin_mm``."""
    D = np.linalg.norm(C[:, None] - C[None], axis=2)
    opts = [((0, 1), (2, 3)), ((0, 2), (1, 3)), ((0, 3), (1, 2))]
    score = [D[p] + D[q] for p, q in opts]
    order = np.argsort(score)
    return opts[order[0]], float(score[order[1]] - score[order[0]]) / 2


def name_openings(mv_centroid, openings, *, appendage=None, mirrored_frame: bool = False,
                  trunks=None):
    """Name the openings of an LA other than the MV (module docstring).

    Parameters
    ----------
    mv_centroid : (3,) float, mm
    openings : (k, 3) float, mm
        Centroid of each opening other than the MV (holes of an open LA, or ostia found on a
        closed one).
    appendage : (3,) float, mm, optional
        A point of the LAA when it is part of the surface (not one of ``openings``).
    mirrored_frame : bool
        The coordinates are a mirrored (left-handed) frame: superior and inferior swap.
    trunks : (k,) bool, optional
        Openings known to be a common trunk (zero-click: two far ends beyond one ostium,
        :func:`~cardiac_unfold.prepare.auto.protrusion_rings`). Four openings with one trunk are
        the trunk, a pair and the LAA (rule 2b).

    Returns
    -------
    list of OpeningName
        One per opening, in the order given.

    Raises
    ------
    LandmarkError
        Fewer than three openings besides the MV: not enough to tell the veins apart.

    Examples
    --------
    >>> from cardiac_unfold import phantoms
    >>> ph = phantoms.la(closed=True, edge_mm=3.0)
    >>> names = ["LSPV", "LIPV", "RSPV", "RIPV", "LAA"]
    >>> C = np.array([ph.ostia[n].center for n in names])
    >>> [o.name for o in name_openings(ph.mv.center, C)] == names
    True
    """
    cmv = np.asarray(mv_centroid, dtype=np.float64).reshape(3)
    C = np.asarray(openings, dtype=np.float64).reshape(-1, 3)
    k = C.shape[0]
    have_app = appendage is not None
    if k < 3:
        raise LandmarkError(
            f"the LA has {k} opening(s) besides the MV; at least three (the pulmonary veins) are"
            " needed to name them from their geometry: give names with --pv NAME:X,Y,Z or --labels"
        )
    out: dict[int, OpeningName] = {}
    veins = list(range(k))
    laa_pos = None
    trunk = np.zeros(k, dtype=bool) if trunks is None else np.asarray(trunks, dtype=bool).reshape(k)
    if have_app:
        laa_pos = np.asarray(appendage, dtype=np.float64).reshape(3)
    elif k == 4 and trunk.sum() == 1:
        # a common trunk stands for two veins: the other three are a pair and the appendage,
        # the one left out of their closest pair
        rest = [i for i in range(k) if not trunk[i]]
        D = np.linalg.norm(C[rest][:, None] - C[rest][None], axis=2) + np.eye(3) * 1e9
        a, b = np.unravel_index(np.argmin(D), D.shape)
        i = rest[3 - a - b]
        dd = np.sort(D[np.triu_indices(3, 1)])
        margin = float(dd[1] - dd[0])
        out[i] = OpeningName(i, "LAA", _conf(margin, SCALES_MM["pairs"]),
                             "outside the vein pair beside a common trunk"
                             f" (pair {dd[0]:.0f} mm apart, next {dd[1]:.0f} mm)")
        veins.remove(i)
        laa_pos = C[i]
    elif k >= 5:
        # two cues, each in units of its scale: the appendage lies lowest along the axis from
        # the MV through the *other* openings, and leaving it out gives the tightest 2 + 2
        # pairing of the rest (the veins come in pairs; the LAA stands apart)
        score = np.empty(k)
        for i in range(k):
            rest = [j for j in range(k) if j != i]
            ai = _unit(C[rest].mean(axis=0) - cmv)
            hi = (C - cmv) @ ai
            low = hi[rest].min() - hi[i]
            tight = np.inf
            for sub in itertools.combinations(rest, 4):
                (p, q), _ = best_pairing(C[list(sub)])
                tight = min(tight, np.linalg.norm(C[sub[p[0]]] - C[sub[p[1]]])
                            + np.linalg.norm(C[sub[q[0]]] - C[sub[q[1]]]))
            score[i] = low / SCALES_MM["laa"] - tight / SCALES_MM["pairs"]
        order = np.argsort(-score)
        i = int(order[0])
        margin = float(score[i] - score[order[1]])
        out[i] = OpeningName(i, "LAA", margin / (margin + 1.0),
                             "beside the MV, outside the vein pairs"
                             f" (score {margin:.2f} above the next opening)")
        veins.remove(i)
        laa_pos = C[i]
    V4 = veins
    extra: list[int] = []
    if len(veins) > 4:
        # the four that pair best; the others are extra (middle) veins
        best = None
        for sub in itertools.combinations(veins, 4):
            pr, mg = best_pairing(C[list(sub)])
            D = sum(np.linalg.norm(C[sub[p[0]]] - C[sub[p[1]]]) for p in pr)
            if best is None or D < best[0]:
                best = (D, sub)
        V4 = list(best[1])
        extra = [i for i in veins if i not in V4]
    if len(V4) == 4:
        (p, q), margin = best_pairing(C[V4])
        g1, g2 = [V4[p[0]], V4[p[1]]], [V4[q[0]], V4[q[1]]]
        pair_conf = _conf(margin, SCALES_MM["pairs"])
    else:  # three veins: the closest two are a pair, the third a common trunk
        D = np.linalg.norm(C[V4][:, None] - C[V4][None], axis=2) + np.eye(3) * 1e9
        i, j = np.unravel_index(np.argmin(D), D.shape)
        if trunk[V4].sum() == 1:  # the known trunk is the single one
            t = int(np.flatnonzero(trunk[V4])[0])
            i, j = [x for x in range(3) if x != t]
        g1 = [V4[i], V4[j]]
        g2 = [V4[3 - i - j]]
        dd = np.sort(D[np.triu_indices(3, 1)])
        margin = float(dd[1] - dd[0])
        pair_conf = _conf(margin, SCALES_MM["pairs"])
    c1, c2 = C[g1].mean(axis=0), C[g2].mean(axis=0)
    a = _unit(C[veins].mean(axis=0) - cmv)
    if laa_pos is not None:
        d1, d2 = np.linalg.norm(laa_pos - c1), np.linalg.norm(laa_pos - c2)
        left_is_1 = d1 < d2
        side_conf = _conf(abs(d2 - d1), SCALES_MM["side_laa"])
        side_reason = f"nearer the LAA ({min(d1, d2):.0f} vs {max(d1, d2):.0f} mm)"
    else:
        mid = (c1 + c2) / 2
        s = float((cmv - mid) @ _unit(c1 - c2))
        left_is_1 = s > 0
        side_conf = _conf(abs(s), SCALES_MM["side_mv"])
        side_reason = f"on the MV's side of the vein midline ({abs(s):.1f} mm; no LAA found)"
    left, right = (g1, g2) if left_is_1 else (g2, g1)
    lr = C[left].mean(axis=0) - C[right].mean(axis=0)
    lr = _unit(lr - (lr @ a) * a)
    w = np.cross(a, lr)
    sup_sign = 1.0 if mirrored_frame else -1.0  # superior on the -w side in a right-handed frame
    frame = "mirrored" if mirrored_frame else "right-handed"
    mid_of = {}
    for i in extra:  # a fifth vein joins the nearer group; the middle one along w is the extra
        dl = np.linalg.norm(C[i] - C[left].mean(axis=0))
        dr = np.linalg.norm(C[i] - C[right].mean(axis=0))
        (left if dl < dr else right).append(i)
        mid_of[i] = _conf(abs(dl - dr), SCALES_MM["side_laa"])
    for side, group in (("L", left), ("R", right)):
        if len(group) == 1:
            i = group[0]
            out[i] = OpeningName(i, f"{side}CPV", min(side_conf, pair_conf),
                                 f"common trunk, {side_reason if side == 'L' else 'opposite it'}")
            continue
        ww = (C[group] - C[group].mean(axis=0)) @ w * sup_sign
        order = [group[j] for j in np.argsort(-ww)]
        sup, inf = order[0], order[-1]
        gap = float(ww.max() - ww.min())
        si_conf = _conf(gap, SCALES_MM["si"])
        conf = min(side_conf, pair_conf, si_conf)
        why = (f"{'left' if side == 'L' else 'right'} pair ({side_reason if side == 'L' else 'opposite the left pair'}),"
               f" {gap:.0f} mm apart across the MV→veins axis ({frame} frame)")
        out[sup] = OpeningName(sup, f"{side}SPV", conf, "superior of the " + why)
        out[inf] = OpeningName(inf, f"{side}IPV", conf, "inferior of the " + why)
        for i in order[1:-1]:
            out[i] = OpeningName(i, f"{side}MPV", min(conf, max(mid_of.values(), default=conf)),
                                 f"a middle vein between the {side}SPV and the {side}IPV")
    return [out[i] for i in range(k)]
