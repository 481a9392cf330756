"""A ParaView-style pipeline in plain VTK: reader -> ReliefFilter -> writer.

    python examples/vtk_pipeline.py [MESH_OR_RASTER.vtp|.vti]

``pvrelief.pipeline.ReliefFilter`` is a ``VTKPythonAlgorithmBase``: it connects
to any VTK source or reader and produces a dataset of the input's type with the
``relief_*`` arrays. ParaView users get the same filter from the plugin
``pvrelief/paraview_plugin.py`` (Filters > pvrelief > Relief Analysis); in
``pvpython`` the script below reads almost the same with ``paraview.simple``.

With no argument the source is the built-in tablet, fed through a
``vtkTrivialProducer`` as a reader would. The script writes ``tablet_relief.vtp``
(or ``.vti``) for ParaView and shows that changing a combine parameter
re-runs the cheap combination only.

Set ``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run (the tests do).
"""

import os
import sys
import time

from vtkmodules.vtkCommonExecutionModel import vtkTrivialProducer
from vtkmodules.vtkIOXML import (
    vtkXMLImageDataReader,
    vtkXMLImageDataWriter,
    vtkXMLPolyDataReader,
    vtkXMLPolyDataWriter,
)

import pvrelief
from pvrelief.pipeline import ReliefFilter

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"

# Source: a VTK XML reader, or the built-in tablet through a trivial producer.
if len(sys.argv) > 1:
    path = sys.argv[1]
    source = vtkXMLImageDataReader() if path.endswith(".vti") else vtkXMLPolyDataReader()
    source.SetFileName(path)
    stem = os.path.splitext(os.path.basename(path))[0]
else:
    source = vtkTrivialProducer()
    source.SetOutput(pvrelief.datasets.load_tablet(resolution=64 if SMALL else 256))
    stem = "tablet"

# Filter: parameters as VTK setters (or keywords / snake-case properties).
relief = ReliefFilter()
relief.SetInputConnection(source.GetOutputPort())
relief.SetScales(*((9, 15, 21) if SMALL else (35, 55, 75)))
relief.SetDirections(8)
relief.SetGamma(1.0)

# Sink: an XML writer, which ParaView and pyvista.read open.
source.Update()  # to know the type of dataset, hence the writer
output_is_image = bool(source.GetOutputDataObject(0).IsA("vtkImageData"))
writer = vtkXMLImageDataWriter() if output_is_image else vtkXMLPolyDataWriter()
writer.SetInputConnection(relief.GetOutputPort())
out_path = f"{stem}_relief.{'vti' if output_is_image else 'vtp'}"
writer.SetFileName(out_path)

start = time.perf_counter()
if not writer.Write():
    sys.exit(f"pipeline failed: {relief.GetLastError()}")
print(f"analysis and combination: {time.perf_counter() - start:.2f} s, wrote {out_path}")

# A combine parameter: the pipeline re-executes, but the cached fits are reused.
relief.SetScaleWeights(0.0, 1.0, 1.0)  # drop the finest scale
start = time.perf_counter()
relief.Update()
print(f"new scale weights, combination only: {time.perf_counter() - start:.2f} s")

output = relief.GetOutputDataObject(0)
arrays = [output.GetPointData().GetArrayName(i) for i in range(output.GetPointData().GetNumberOfArrays())]
print("point arrays:", ", ".join(name for name in arrays if name.startswith("relief_")))
