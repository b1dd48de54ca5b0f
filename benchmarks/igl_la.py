"""The libigl comparison for ``bench_cli.py``: the same harmonic map as ``cardiac-unfold la
--boundary disc`` as a plain script, with the same files in and out.

Reads a ``.vtp`` surface, maps its longest boundary loop to the unit circle by arc length
(``igl.map_vertices_to_circle``), solves the fixed-boundary harmonic problem with cotangent
weights (``igl.harmonic``, k = 1) and writes the surface with point arrays ``uv`` (float64, scaled
so that the 2D area equals the 3D area, as ``la`` does) and ``source_id`` (int64).

``--io vtk`` (default) reads and writes with VTK's own XML reader/writer (appended, zlib), what a
libigl user would write; ``--io cardiac-unfold`` uses ``cardiac_unfold.mesh.read_mesh`` /
``write_mesh``, so that only the map differs.

Usage::

    python benchmarks/igl_la.py IN.vtp OUT.vtp [--io vtk|cardiac-unfold]
"""

from __future__ import annotations

import argparse

import numpy as np


def read_vtk(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    d = r.GetOutput()
    V = vtk_to_numpy(d.GetPoints().GetData()).astype(np.float64)
    F = vtk_to_numpy(d.GetPolys().GetConnectivityArray()).reshape(-1, 3).astype(np.int64)
    return V, F


def write_vtk(path, V, F, arrays):
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    d = vtkPolyData()
    p = vtkPoints()
    p.SetData(numpy_to_vtk(V, deep=True))
    d.SetPoints(p)
    c = vtkCellArray()
    c.SetData(
        numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(F) + 1, 3, dtype=np.int64), deep=True),
        numpy_to_vtkIdTypeArray(np.ascontiguousarray(F, dtype=np.int64).ravel(), deep=True),
    )
    d.SetPolys(c)
    for k, a in arrays.items():
        va = numpy_to_vtk(np.ascontiguousarray(a), deep=True)
        va.SetName(k)
        d.GetPointData().AddArray(va)
    w = vtkXMLPolyDataWriter()
    w.SetFileName(path)
    w.SetInputData(d)
    w.SetDataModeToAppended()
    w.EncodeAppendedDataOff()
    w.SetCompressorTypeToZLib()
    w.SetCompressionLevel(1)
    assert w.Write() == 1


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("out")
    ap.add_argument("--io", choices=["vtk", "cardiac-unfold"], default="vtk")
    a = ap.parse_args()
    import igl

    if a.io == "vtk":
        V, F = read_vtk(a.mesh)
    else:
        from cardiac_unfold.mesh import read_mesh

        m = read_mesh(a.mesh)
        V, F = m.V, m.F
    loops = igl.boundary_loop_all(F)
    rim = np.asarray(max(loops, key=len), dtype=np.int64)
    bc = igl.map_vertices_to_circle(V, rim)
    uv = igl.harmonic(V, F, rim, bc, 1)
    a3 = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    e1, e2 = uv[F[:, 1]] - uv[F[:, 0]], uv[F[:, 2]] - uv[F[:, 0]]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    uv = uv * np.sqrt(a3.sum() / a2.sum())
    arrays = {"uv": uv, "source_id": np.arange(len(V), dtype=np.int64)}
    if a.io == "vtk":
        write_vtk(a.out, V, F, arrays)
    else:
        from cardiac_unfold.mesh import Mesh, write_mesh

        write_mesh(Mesh(V, F, point_data=arrays), a.out)


if __name__ == "__main__":
    main()
