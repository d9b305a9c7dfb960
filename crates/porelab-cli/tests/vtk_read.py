"""Reads porelab .vtp files with the VTK library (the reader ParaView uses) and
prints, per file: points, point-array names, and the radius range. Exits 1 on any
file VTK cannot read."""
import sys

import vtk

for path in sys.argv[1:]:
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    out = r.GetOutput()
    if r.GetErrorCode() != 0 or out is None or out.GetNumberOfPoints() == 0:
        print(f"{path}: VTK could not read it", file=sys.stderr)
        sys.exit(1)
    pd = out.GetPointData()
    names = [pd.GetArrayName(k) for k in range(pd.GetNumberOfArrays())]
    lo, hi = pd.GetArray("radius").GetRange()
    print(f"{path} points={out.GetNumberOfPoints()} verts={out.GetNumberOfVerts()} arrays={','.join(names)} radius={lo!r},{hi!r}")
