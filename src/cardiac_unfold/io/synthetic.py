"""A synthetic electroanatomical study with known answers: the closed LA phantom as a mapping
system would export it — voltage and activation arrays, a low-voltage patch, sparse mapping
points, a catheter trace, and (``rough=True``) the topology faults of real mapping-system shells.

Used by the tests, ``docs/mapping_systems.md`` and ``make demo``; :func:`write_carto_export`
writes it as a CARTO 3 export folder that :func:`cardiac_unfold.io.carto.read_carto_export` reads.

Fields (patient LPS frame of :func:`cardiac_unfold.phantoms.la`, mm):

* ``bipolar_mV``: 3.0 mV healthy wall; a low-voltage patch on the posterior wall centred at
  ``patch_centre`` (the surface point nearest (0, 40, 2) mm, between the veins): 0.2 mV within
  ``patch_radius_mm`` = 8 mm, rising linearly to 3.0 mV at 16 mm (the 0.5–1.5 mV border zone is
  the ring 8.9–11.6 mm). Euclidean distance in 3D.
* ``unipolar_mV`` = 1.5 × bipolar + 2.0 mV.
* ``lat_ms``: activation from the Bachmann's-bundle region (the surface point nearest
  (−10, −20, 25) mm), Euclidean distance / 1.0 mm/ms (so LAT in ms equals distance in mm).

Faults (``rough=True``): three zero-area triangles closing zero-width T-junction cracks (an edge
split at its midpoint on one side only; written to a ``.mesh`` with 3 decimals they become
slivers of ~1e-4 of the mean triangle area, as in real exports), one duplicated triangle, and a 1.5 mm tetrahedron touching
the wall at one vertex (a non-manifold vertex, as a stray catheter-contact blob leaves it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cardiac_unfold.mesh import Mesh

__all__ = ["MappingLA", "mapping_la", "write_carto_export"]

HEALTHY_MV = 3.0
SCAR_MV = 0.2
PATCH_RADIUS_MM = 8.0
PATCH_EDGE_MM = 16.0
CV_MM_PER_MS = 1.0


@dataclass(frozen=True)
class MappingLA:
    """``mesh`` (closed shell with ``bipolar_mV``, ``unipolar_mV``, ``lat_ms``; no labels),
    ``points`` (k, 3) mm and ``point_values`` (dict of (k,) arrays: sparse mapping points on the
    wall, 0.5 mm off it), ``trace`` (t, 3) mm (a catheter sweeping the posterior wall across the
    patch, 40 samples, in pairs 0.5 mm and 6 mm off the wall along its normal), ``patch_centre`` (3,) mm, ``n_faults`` (dict: what ``rough`` added)."""

    mesh: Mesh
    points: np.ndarray
    point_values: dict
    trace: np.ndarray
    patch_centre: np.ndarray
    n_faults: dict


def _fields(V: np.ndarray, patch_centre: np.ndarray, lat_origin: np.ndarray) -> dict:
    d = np.linalg.norm(V - patch_centre, axis=1)
    ramp = np.clip((d - PATCH_RADIUS_MM) / (PATCH_EDGE_MM - PATCH_RADIUS_MM), 0.0, 1.0)
    bip = SCAR_MV + (HEALTHY_MV - SCAR_MV) * ramp
    return {
        "bipolar_mV": bip,
        "unipolar_mV": 1.5 * bip + 2.0,
        "lat_ms": np.linalg.norm(V - lat_origin, axis=1) / CV_MM_PER_MS,
    }


def _roughen(V: np.ndarray, F: np.ndarray, rng: np.random.Generator):
    """Add the documented faults; returns V, F and counts."""
    V = V.copy()
    F = [tuple(f) for f in F]
    # 1) T-junction cracks closed by zero-area triangles, on three edges far apart

    used = set()
    n_degenerate = 0
    order = rng.permutation(len(F))
    for fi in order:
        if n_degenerate == 3:
            break
        a, b, c = F[fi]
        if used & {a, b, c}:
            continue
        m = len(V)
        V = np.vstack([V, (V[a] + V[b]) / 2])
        # split (a, b, c) into (a, m, c) and (m, b, c); the neighbour across a-b keeps its edge b-a,
        # so the crack a-m-b / b-a is closed by the zero-area triangle (a, b, m), oriented to match
        F[fi] = (a, m, c)
        F.append((m, b, c))
        F.append((a, b, m))
        used |= {a, b, c}
        n_degenerate += 1
    # 2) one duplicated triangle
    F.append(F[int(order[-1])])
    # 3) a tetrahedron touching the wall at one vertex (non-manifold vertex)
    v = F[int(order[-2])][0]
    n = V[v] - V.mean(axis=0)
    n /= np.linalg.norm(n)
    t1 = np.cross(n, [0.0, 0.0, 1.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    base = V[v] + 1.5 * n
    p = len(V)
    V = np.vstack([V, base + 0.8 * t1, base - 0.4 * t1 + 0.7 * t2, base - 0.4 * t1 - 0.7 * t2])
    F += [(v, p, p + 1), (v, p + 1, p + 2), (v, p + 2, p), (p, p + 2, p + 1)]
    return (
        V,
        np.array(F, dtype=np.int64),
        {"zero_area": n_degenerate, "duplicate": 1, "non_manifold_vertex": 1},
    )


def mapping_la(
    *, edge_mm: float = 2.0, rough: bool = False, n_points: int = 400, seed: int = 0
) -> MappingLA:
    """The synthetic mapping study (see the module docstring).

    Parameters
    ----------
    edge_mm : float
        Mean edge of the phantom shell, mm (:func:`cardiac_unfold.phantoms.la`).
    rough : bool
        Add the mapping-system faults.
    n_points : int
        Mapping points, drawn uniformly over the wall vertices (seeded).
    seed : int
    """
    from cardiac_unfold import phantoms

    shell = phantoms.la(closed=True, edge_mm=edge_mm).mesh
    V, F = shell.V, shell.F
    rng = np.random.default_rng(seed)
    patch_centre = V[np.argmin(np.linalg.norm(V - [0.0, 40.0, 2.0], axis=1))]
    lat_origin = V[np.argmin(np.linalg.norm(V - [-10.0, -20.0, 25.0], axis=1))]
    faults = {}
    if rough:
        V, F, faults = _roughen(V, F, rng)
    mesh = Mesh(V, F, point_data=_fields(V, patch_centre, lat_origin))
    idx = rng.choice(shell.n_vertices, size=min(n_points, shell.n_vertices), replace=False)
    from cardiac_unfold.mesh.geometry import vertex_normals

    N = vertex_normals(shell.V, shell.F)
    P = shell.V[idx] - 0.5 * N[idx]  # the catheter tip just inside the blood pool
    values = _fields(P, patch_centre, lat_origin)
    # a trace across the posterior wall: 40 samples, alternately touching and 6 mm into the pool
    s = np.linspace(-1, 1, 40)
    targets = patch_centre + np.c_[12 * s, np.zeros(40), 5 * np.sin(3 * s)]
    near = np.argmin(np.linalg.norm(shell.V[None] - targets[:, None], axis=2), axis=1)
    off = np.where(np.arange(40) % 4 < 2, 0.5, 6.0)
    trace = shell.V[near] - off[:, None] * N[near]
    return MappingLA(mesh, P, values, trace, patch_centre, faults)


def write_carto_export(study: MappingLA, folder, *, map_name: str = "1-LA") -> Path:
    """Write ``study`` as a minimal CARTO 3 export: ``<map>.mesh`` (Bipolar, Unipolar, LAT),
    ``<map>_car.txt`` (version 5, its mapping points), the study XML, and one sensor position
    trace ``<map>_P1_NAVISTAR_CONNECTOR_Sensor_Positions.txt`` (20 ms apart). ``folder`` is created."""
    from cardiac_unfold.io.carto import write_carto_mesh
    from cardiac_unfold.mesh import write_atomic

    folder = Path(folder)
    folder.mkdir(parents=False, exist_ok=True)
    pd = study.mesh.point_data
    write_carto_mesh(
        study.mesh,
        folder / f"{map_name}.mesh",
        colours={"Unipolar": pd["unipolar_mV"], "Bipolar": pd["bipolar_mV"], "LAT": pd["lat_ms"]},
    )
    P, pv = study.points, study.point_values
    rows = [f"VERSION_5_0 {map_name}"]
    for i, p in enumerate(P):
        vals = [
            0,
            i + 1,
            0,
            *np.round(p, 4),
            0,
            0,
            1,
            round(pv["unipolar_mV"][i], 4),
            round(pv["bipolar_mV"][i], 4),
            round(pv["lat_ms"][i], 2),
            100.0,
            0,
        ]
        rows.append("\t".join(["P", *map(str, vals)]))
    text = "\r\n".join(rows) + "\r\n"
    write_atomic(folder / f"{map_name}_car.txt", lambda t: t.write_text(text, encoding="latin-1"))
    xml = (
        f'<Study name="synthetic">\r\n<Units Distance="mm" Angle="radian" />\r\n<Maps Count="1">\r\n'
        '<ColoringTable Count="3"><Coloring Id="0" Name="Unipolar" Units="mV" />'
        '<Coloring Id="1" Name="Bipolar" Units="mV" /><Coloring Id="2" Name="LAT" Units="ms" />'
        f'</ColoringTable>\r\n<Map Name="{map_name}" Index="1" NumFiles="1" FileNames="{map_name}.mesh">'
        f'<CartoPoints Count="0" /></Map>\r\n</Maps>\r\n</Study>\r\n'
    )
    write_atomic(folder / "Study synthetic.xml", lambda t: t.write_text(xml, encoding="utf-8"))
    tr = ["Sensor_Positions_2.0", "Sensor#\tTime\tX\tY\tZ"]
    tr += [f"1\t{20 * i}\t{x:.4f}\t{y:.4f}\t{z:.4f}\t" for i, (x, y, z) in enumerate(study.trace)]
    ttext = "\r\n".join(tr) + "\r\n"
    write_atomic(
        folder / f"{map_name}_P1_NAVISTAR_CONNECTOR_Sensor_Positions.txt",
        lambda t: t.write_text(ttext),
    )
    return folder
