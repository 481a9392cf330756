"""The ParaView plugin loaded and run in ParaView's own Python (pvpython).

Needs ParaView (``apt-get install paraview``) and an environment made by
``scripts/paraview-env.sh DIR``, named by ``PVRELIEF_PARAVIEW_ENV=DIR``; CI
(``.ci/run``) makes both. Skipped otherwise.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PVPYTHON = shutil.which("pvpython")
ENV = os.environ.get("PVRELIEF_PARAVIEW_ENV")
pytestmark = [
    pytest.mark.skipif(PVPYTHON is None, reason="ParaView's pvpython is not installed"),
    pytest.mark.skipif(not ENV, reason="PVRELIEF_PARAVIEW_ENV (an environment of scripts/paraview-env.sh) not set"),
]

# Runs in pvpython: the plugin through LoadPlugin, as the GUI's plugin manager loads it, then the
# filter on a mesh (decomposed first) and on a height field named by HeightArray.
SCRIPT = r"""
import json, sys
from paraview import simple, servermanager
import pvrelief
plugin = pvrelief.__file__.replace("__init__.py", "paraview_plugin.py")
simple.LoadPlugin(plugin, remote=False, ns=globals())
print("print works after loading")
results = {"pyvista": __import__("pyvista").__version__}
# bumps 4 edges across (a bare sphere has no relief at its tessellation: analysed unmagnified, featureless)
bumps = simple.Calculator(Input=simple.Sphere(ThetaResolution=48, PhiResolution=48), ResultArrayName="bump",
                          Function="0.02*sin(30*coordsX)*sin(30*coordsY)*sin(30*coordsZ)")
sphere = simple.WarpByScalar(Input=bumps, Scalars=["POINTS", "bump"], ScaleFactor=1.0)
mesh = ReliefAnalysis(Input=sphere, Scales=[9, 15, 21], Directions=4, Backend=sys.argv[1])
# what the plugin gained: any number of scales and their weights, the vertical scale
two = ReliefAnalysis(Input=sphere, Scales=[9, 15], ScaleWeights=[1.0, 0.5], VerticalScale=2.0, Directions=4,
                     Backend=sys.argv[1])
wavelet = simple.Wavelet(WholeExtent=[-24, 24, -24, 24, 0, 0])
grid = ReliefAnalysis(Input=wavelet, HeightArray="RTData", Scales=[9, 15, 21], Directions=4, Backend=sys.argv[1])
for name, proxy in (("mesh", mesh), ("grid", grid), ("two", two)):
    data = servermanager.Fetch(proxy)
    points = data.GetPointData()
    arrays = {}
    for i in range(points.GetNumberOfArrays()):
        array = points.GetArray(i)
        arrays[array.GetName()] = [array.GetNumberOfTuples(), array.GetNumberOfComponents(),
                                   [array.GetRange(c) for c in range(array.GetNumberOfComponents())]]
    fields = data.GetFieldData()
    results[name] = {"class": data.GetClassName(), "n_points": data.GetNumberOfPoints(), "arrays": arrays,
                     "fields": {fields.GetArray(i).GetName(): [fields.GetArray(i).GetValue(k) for k in
                                range(fields.GetArray(i).GetNumberOfValues())]
                                for i in range(fields.GetNumberOfArrays()) if fields.GetArray(i) is not None}}
sys.stdout.write("RESULT " + json.dumps(results) + "\n")
"""


@pytest.mark.parametrize("backend", ["numpy", "opencl"])
def test_filter_runs_in_pvpython(tmp_path, backend):
    script = tmp_path / "relief.py"
    script.write_text(SCRIPT)
    # The environment's launcher of ParaView's pvpython (as the README says to run it).
    pvpython = Path(ENV) / "bin" / "pvpython"
    run = subprocess.run([str(pvpython), str(script), backend], capture_output=True, text=True, timeout=600)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output[-3000:]
    # PyVista's own output window would swallow ParaView's prints and loop on its messages.
    assert "print works after loading" in output
    assert "PyVista error" not in output
    results = json.loads(next(line for line in run.stdout.splitlines() if line.startswith("RESULT "))[7:])
    for name, kind, n in (("mesh", "vtkPolyData", 48 * 46 + 2), ("grid", "vtkImageData", 49 * 49)):
        result = results[name]
        assert result["class"] == kind and result["n_points"] == n
        arrays = result["arrays"]
        for array, components in (("relief_membership", 3), ("relief_alpha", 1), ("relief_visibility", 1),
                                  ("relief_curvature", 1), ("relief_normal", 3), ("relief_height", 1)):
            assert arrays[array][:2] == [n, components], (name, array)
        # Memberships are weights in [0, 1]; visibility a fraction; curvature of both signs on the wavelet.
        assert all(-1e-6 <= low <= high <= 1.0 + 1e-6 for low, high in arrays["relief_membership"][2])
        low, high = arrays["relief_visibility"][2][0]
        assert 0.0 <= low < high <= 1.0 + 1e-6
    two = results["two"]
    assert two["fields"]["relief_scales"] == [9, 15] and two["fields"]["relief_vertical_scale"] == [2.0]
    assert two["fields"]["relief_scale_weights"] == [1.0, 0.5]
    assert two["arrays"]["relief_scale_weight"][:2] == [48 * 46 + 2, 2]
    low, high = results["grid"]["arrays"]["relief_curvature"][2][0]
    assert low < 0.0 < high
    print(sys.version, results["pyvista"])
