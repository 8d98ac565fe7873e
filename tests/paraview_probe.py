"""What ParaView's own readers make of XDMF files, run by ParaView's Python (pvpython),
for tests/test_xdmf.py:

    pvpython tests/paraview_probe.py FILE.xmf ...

prints one JSON line: for each file and each reader (the one File > Open picks,
XDMFReader and Xdmf3ReaderS), the time steps and, at each, the class of the data, its
number of points, its point arrays (name: components), the first point, the sum of the
Density and the first ParticleIDs.
"""

import json
import sys

from paraview import servermanager, simple
from vtkmodules.util.numpy_support import vtk_to_numpy

READERS = {"open": lambda path: simple.OpenDataFile(path),
           "XDMFReader": lambda path: simple.XDMFReader(FileNames=[path]),
           "Xdmf3ReaderS": lambda path: simple.Xdmf3ReaderS(FileName=[path])}


def probe(path, make):
    reader = make(path)
    times = reader.TimestepValues
    times = [times] if isinstance(times, float) else list(times or [])
    steps = []
    for t in times:
        reader.UpdatePipeline(t)
        data = servermanager.Fetch(reader)
        while data.IsA("vtkMultiBlockDataSet"):  # (a reader that wraps the grid in blocks)
            data = data.GetBlock(0)
        points = data.GetPointData()
        arrays = {points.GetArrayName(k): points.GetArray(k).GetNumberOfComponents()
                  for k in range(points.GetNumberOfArrays())}
        steps.append({"class": data.GetClassName(), "points": data.GetNumberOfPoints(), "arrays": arrays,
                      "first_point": vtk_to_numpy(data.GetPoints().GetData())[0].tolist(),
                      "density_sum": float(vtk_to_numpy(points.GetArray("Density")).sum()),
                      "first_ids": vtk_to_numpy(points.GetArray("ParticleIDs"))[:3].tolist()})
    name = reader.GetXMLName()
    simple.Delete(reader)
    return {"reader": name, "times": times, "steps": steps}


print(json.dumps({path: {name: probe(path, make) for name, make in READERS.items()} for path in sys.argv[1:]}))
