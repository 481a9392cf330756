"""ReliefFilter in plain VTK pipelines, and the structure of the ParaView plugin.

The pipeline mechanics (types, caching, parameters, errors) are tested with
recording stand-ins for decompose/analyze/combine, so they test the filter and
nothing else; the tests marked ``needs_core`` run the real functions.
"""

import ast
import importlib
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPolyData, vtkUnstructuredGrid
from vtkmodules.vtkFiltersSources import vtkPlaneSource
from vtkmodules.vtkImagingCore import vtkRTAnalyticSource

import pvrelief
from pvrelief import params
from pvrelief.pipeline import ReliefFilter

PLUGIN = Path(pvrelief.__file__).with_name("paraview_plugin.py")

# TODO(lead): remove this mark once analyze and combine are on main.
needs_core = pytest.mark.skipif(
    not (hasattr(pvrelief, "combine") and hasattr(pvrelief, "analyze")),
    reason="needs pvrelief.analyze and pvrelief.combine (issues 2 and 3)",
)

# TODO(lead): remove this mark once decompose is on main.
needs_decompose = pytest.mark.skipif(
    not (hasattr(pvrelief, "decompose") and hasattr(pvrelief, "combine")),
    reason="needs pvrelief.decompose and pvrelief.combine (issues 3 and 4)",
)


class Recorder:
    """Stand-ins for the three public functions (as the workflow calls them) that record how they were called."""

    def __init__(self):
        self.calls = {"decompose": [], "analyze": [], "combine": []}

    def decompose(self, mesh, *, scale=None, **progress):
        self.calls["decompose"].append({"scale": scale})
        base = mesh.copy()
        base.point_data["relief_height"] = base.points[:, 2].copy()
        return base

    def analyze_with(self, dataset, parameters, *, backend, **progress):
        self.calls["analyze"].append(
            {"scales": parameters.scales, "directions": parameters.directions, "spacing": parameters.spacing,
             "backend": backend, "heights": np.array(dataset["relief_height"])}
        )
        out = dataset.copy()
        n = parameters.directions * parameters.n_scales * 5
        out.point_data["relief_fits"] = np.zeros((out.n_points, n), np.float32)
        return out

    def combine_with(self, analysis, checked, *, backend):
        self.calls["combine"].append(
            {"scale_weights": checked.scale_weights, "feature_filter": checked.feature_filter,
             "gamma": checked.gamma, "beta": checked.beta}
        )
        out = analysis.copy()
        out.point_data["relief_curvature"] = (checked.gamma * np.asarray(out["relief_height"])).astype(np.float32)
        return out

    def count(self):
        return {name: len(calls) for name, calls in self.calls.items()}


@pytest.fixture
def recorder(monkeypatch):
    rec = Recorder()
    for name in ("decompose", "analyze_with", "combine_with"):
        monkeypatch.setattr(pvrelief.workflow, name, getattr(rec, name))
    return rec


def wavelet(size=20):
    source = vtkRTAnalyticSource()
    source.SetWholeExtent(-size, size, -size, size, 0, 0)
    return source


def point_array(dataset, name):
    return np.asarray(pv.wrap(dataset).point_data[name])


# -- the pipeline, with stand-ins ----------------------------------------------------


def test_image_pipeline_output_type_and_arrays(recorder):
    source = wavelet()
    relief = ReliefFilter(height_array="RTData", scales=(9, 15), directions=4, gamma=0.5)
    relief.SetInputConnection(source.GetOutputPort())
    assert relief.Update()
    out = relief.GetOutput()
    assert isinstance(out, vtkImageData)
    assert out.GetDimensions() == (41, 41, 1)
    rtdata = point_array(source.GetOutput(), "RTData")
    (call,) = recorder.calls["analyze"]
    assert call["scales"] == (9, 15) and call["directions"] == 4 and call["spacing"] is None
    np.testing.assert_array_equal(call["heights"], rtdata)
    assert point_array(out, "relief_fits").shape == (41 * 41, 4 * 2 * 5)
    np.testing.assert_allclose(point_array(out, "relief_curvature"), 0.5 * rtdata, rtol=1e-6)
    # The upstream dataset is left as it was.
    assert not source.GetOutput().GetPointData().HasArray("relief_height")
    assert recorder.count()["decompose"] == 0


def test_combine_parameter_reruns_combine_only(recorder):
    source = wavelet()
    relief = ReliefFilter(height_array="RTData")
    relief.SetInputConnection(source.GetOutputPort())
    relief.Update()
    relief.Update()  # nothing changed: nothing runs
    assert recorder.count() == {"decompose": 0, "analyze": 1, "combine": 1}
    for change in (
        lambda: relief.SetGamma(2.0),
        lambda: relief.SetBeta(0.5),
        lambda: relief.SetScaleWeights(1.0, 0.0, 1.0),
        lambda: relief.SetFeatureFilter(0.1, 0.4),
    ):
        before = relief.GetMTime()
        change()
        assert relief.GetMTime() > before
        relief.Update()
    assert recorder.count() == {"decompose": 0, "analyze": 1, "combine": 5}
    last = recorder.calls["combine"][-1]
    assert last == {"scale_weights": (1.0, 0.0, 1.0), "feature_filter": (0.1, 0.4), "gamma": 2.0, "beta": 0.5}
    np.testing.assert_allclose(
        point_array(relief.GetOutput(), "relief_curvature"), 2.0 * point_array(source.GetOutput(), "RTData"),
        rtol=1e-6,
    )


@pytest.mark.parametrize(
    "change",
    [
        lambda relief, source: relief.SetScales(9, 15),
        lambda relief, source: relief.SetDirections(4),
        lambda relief, source: relief.SetSampleSpacing(0.5),
        lambda relief, source: relief.SetBackend("numpy"),
        lambda relief, source: source.SetMaximum(100.0),  # the input changes upstream
    ],
)
def test_analysis_parameter_or_input_reruns_analysis(recorder, change):
    source = wavelet()
    relief = ReliefFilter(height_array="RTData")
    relief.SetInputConnection(source.GetOutputPort())
    relief.Update()
    change(relief, source)
    relief.Update()
    assert recorder.count() == {"decompose": 0, "analyze": 2, "combine": 2}


def test_setting_the_same_value_does_not_modify(recorder):
    relief = ReliefFilter()
    before = relief.GetMTime()
    relief.SetScaleLengths("auto")
    relief.SetScales(None)
    relief.SetGamma(1.0)
    relief.SetFeatureFilter("auto")
    relief.SetScaleWeights()
    relief.sample_spacing = 0  # 0 is "automatic", the default
    assert relief.GetMTime() == before


def test_properties_and_setters_agree():
    relief = ReliefFilter()
    relief.scales = [15, 9]
    assert relief.GetScales() == (9, 15)
    relief.SetFeatureFilter((0.2, 0.3))
    assert relief.feature_filter == (0.2, 0.3)
    relief.scale_weights = None
    assert relief.GetScaleWeights() is None
    relief.relief_scale = 2.5
    assert relief.GetReliefScale() == 2.5


def test_polydata_with_heights_is_analysed_as_is(recorder):
    mesh = pv.Plane(i_resolution=10, j_resolution=10).triangulate()
    mesh.point_data["relief_height"] = np.linspace(0, 1, mesh.n_points)
    relief = ReliefFilter()
    relief.SetInputData(mesh)
    assert relief.Update()
    assert isinstance(relief.GetOutput(), vtkPolyData)
    assert recorder.count() == {"decompose": 0, "analyze": 1, "combine": 1}
    np.testing.assert_array_equal(recorder.calls["analyze"][0]["heights"], mesh["relief_height"])


def test_polydata_without_heights_is_decomposed(recorder):
    plane = vtkPlaneSource()
    plane.SetResolution(8, 8)
    relief = ReliefFilter(relief_scale=3.0)
    relief.SetInputConnection(plane.GetOutputPort())
    assert relief.Update()
    assert recorder.calls["decompose"] == [{"scale": 3.0}]
    assert isinstance(relief.GetOutput(), vtkPolyData)
    assert relief.GetOutput().GetPointData().HasArray("relief_curvature")
    # A combine parameter reuses the decomposition too; the relief scale does not.
    relief.SetGamma(0.3)
    relief.Update()
    assert recorder.count() == {"decompose": 1, "analyze": 1, "combine": 2}
    relief.SetReliefScale(4.0)
    relief.Update()
    assert recorder.count() == {"decompose": 2, "analyze": 2, "combine": 3}


def test_relief_scale_is_ignored_when_heights_are_given(recorder):
    mesh = pv.Plane(i_resolution=6, j_resolution=6).triangulate()
    mesh.point_data["relief_height"] = np.zeros(mesh.n_points)
    relief = ReliefFilter()
    relief.SetInputData(mesh)
    relief.Update()
    relief.SetReliefScale(4.0)
    relief.Update()
    assert recorder.count() == {"decompose": 0, "analyze": 1, "combine": 1}


def test_image_without_heights_fails_with_a_clear_message(recorder):
    relief = ReliefFilter()
    source = wavelet()  # keep a reference: a port does not keep its algorithm alive
    relief.SetInputConnection(source.GetOutputPort())
    assert not relief.Update()
    assert "needs the point array 'relief_height'" in relief.GetLastError()
    relief.SetHeightArray("NoSuchArray")
    assert not relief.Update()
    assert "'NoSuchArray' is not a point array" in relief.GetLastError()
    assert "'RTData'" in relief.GetLastError()
    relief.SetHeightArray("RTData")
    assert relief.Update()
    assert relief.GetLastError() == ""
    assert recorder.count()["analyze"] == 1


def test_errors_of_the_core_functions_are_reported(recorder, monkeypatch):
    def reject(dataset, parameters, **kwargs):
        raise ValueError("scales too large for this mesh")

    monkeypatch.setattr(pvrelief.workflow, "analyze_with", reject)
    source = wavelet()
    relief = ReliefFilter(height_array="RTData")
    relief.SetInputConnection(source.GetOutputPort())
    assert not relief.Update()
    assert relief.GetLastError() == "ValueError: scales too large for this mesh"


def test_other_dataset_types_are_rejected(recorder, capfd):
    relief = ReliefFilter()
    relief.SetInputData(vtkUnstructuredGrid())
    assert not relief.Update()  # the executive refuses the input type
    capfd.readouterr()
    assert recorder.count()["analyze"] == 0


@pytest.mark.parametrize(
    "setter, args, error",
    [
        ("SetScales", (34, 55), ValueError),
        ("SetScales", (3,), ValueError),
        ("SetDirections", (0,), ValueError),
        ("SetDirections", (2.5,), TypeError),
        ("SetBackend", ("cuda",), ValueError),
        ("SetGamma", (-1.0,), ValueError),
        ("SetBeta", ("big",), TypeError),
        ("SetScaleWeights", (1.0, -0.5), ValueError),
        ("SetFeatureFilter", (0.5, 0.1), ValueError),
        ("SetFeatureFilter", (0.5,), ValueError),
        ("SetReliefScale", (-2.0,), ValueError),
        ("SetSampleSpacing", (float("nan"),), ValueError),
        ("SetHeightArray", (3,), TypeError),
    ],
)
def test_bad_parameters_raise_and_leave_the_filter_unchanged(setter, args, error):
    relief = ReliefFilter()
    before = relief.GetMTime()
    with pytest.raises(error):
        getattr(relief, setter)(*args)
    assert relief.GetMTime() == before


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError, match="gama"):
        ReliefFilter(gama=0.5)


# -- the pipeline, with the real functions -------------------------------------------


def test_real_analysis_in_a_vtk_pipeline(monkeypatch):
    # Real analyze (a wavelet from a VTK source as the height field), stand-in combine.
    rec = Recorder()
    monkeypatch.setattr(pvrelief.workflow, "combine_with", rec.combine_with)
    source = wavelet(12)
    relief = ReliefFilter(height_array="RTData", scales=(5, 9), directions=2, backend="numpy")
    relief.SetInputConnection(source.GetOutputPort())
    assert relief.Update(), relief.GetLastError()
    out = pv.wrap(relief.GetOutput())
    heights = pvrelief.height_field(
        point_array(source.GetOutput(), "RTData").reshape(25, 25), spacing=1.0
    )
    expected = pvrelief.analyze(heights, scales=(5, 9), directions=2, backend="numpy")
    np.testing.assert_allclose(out["relief_fits"], expected["relief_fits"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(out.field_data["relief_scales"], [5, 9])
    # The cached fits are reused by a combine parameter.
    fits = np.array(out["relief_fits"])
    monkeypatch.setattr(pvrelief.workflow, "analyze_with", lambda *a, **k: pytest.fail("analysis re-ran"))
    relief.SetGamma(3.0)
    assert relief.Update()
    np.testing.assert_array_equal(pv.wrap(relief.GetOutput())["relief_fits"], fits)
    assert len(rec.calls["combine"]) == 2



@needs_core
def test_real_pipeline_matches_the_python_api(monkeypatch):
    grid = pvrelief.height_field(
        np.sin(np.linspace(0, 6 * np.pi, 48))[None, :] * np.ones((32, 1)), spacing=0.25
    )
    relief = ReliefFilter(scales=(9, 15), directions=4, gamma=0.5, backend="numpy")
    relief.SetInputData(grid)
    assert relief.Update()
    expected = pvrelief.combine(
        pvrelief.analyze(grid, scales=(9, 15), directions=4, backend="numpy"), gamma=0.5, backend="numpy"
    )
    out = pv.wrap(relief.GetOutput())
    for name in expected.point_data.keys():
        np.testing.assert_allclose(out[name], expected[name], rtol=1e-5, atol=1e-6, err_msg=name)

    # A combine parameter re-executes the filter without a new analysis.
    analyses = []
    real_analyze = pvrelief.workflow.analyze_with
    monkeypatch.setattr(pvrelief.workflow, "analyze_with", lambda *a, **k: analyses.append(1) or real_analyze(*a, **k))
    before = np.array(out["relief_curvature"])
    relief.SetGamma(2.0)
    assert relief.Update()
    assert analyses == []
    assert not np.allclose(pv.wrap(relief.GetOutput())["relief_curvature"], before)


@needs_core
def test_real_pipeline_on_the_tablet():
    tablet = pvrelief.datasets.load_tablet(resolution=(64, 32))
    relief = ReliefFilter(scales=(9, 15), directions=4)
    relief.SetInputData(tablet)
    assert relief.Update()
    out = pv.wrap(relief.GetOutput())
    assert out.n_points == tablet.n_points
    assert {"relief_fits", "relief_membership", "relief_curvature"} <= set(out.point_data.keys())


# -- the ParaView plugin ---------------------------------------------------------------


def plugin_class_node():
    tree = ast.parse(PLUGIN.read_text())
    classes = [node for node in tree.body if isinstance(node, ast.ClassDef)]
    is_filter = lambda c: any(ast.unparse(d).startswith("smproxy.filter") for d in c.decorator_list)  # noqa: E731
    (cls,) = [c for c in classes if is_filter(c)]
    return cls


def test_plugin_structure():
    cls = plugin_class_node()
    assert [ast.unparse(base) for base in cls.bases] == ["ReliefFilter"]
    decorators = [ast.unparse(d) for d in cls.decorator_list]
    assert any(d.startswith("smproperty.input(") for d in decorators)
    (datatype,) = [d for d in cls.decorator_list if ast.unparse(d).startswith("smdomain.datatype")]
    types_ = ast.literal_eval(next(k.value for k in datatype.keywords if k.arg == "dataTypes"))
    assert set(types_) == {"vtkPolyData", "vtkImageData"}

    properties = {}
    for node in cls.body:
        if isinstance(node, ast.FunctionDef):
            for deco in node.decorator_list:
                if isinstance(deco, ast.Call) and ast.unparse(deco.func).startswith("smproperty."):
                    # defaults are literals or pvrelief.params' values
                    kwargs = {k.arg: eval(ast.unparse(k.value), {"params": params}) for k in deco.keywords}
                    default = kwargs.get("default_values")
                    properties[kwargs["name"]] = (node.name, default)
                    # ParaView asserts that the element count (given, or the number of
                    # parameters after self) matches the defaults, and calls the setter
                    # with that many arguments.
                    assert node.args.vararg is None or "number_of_elements" in kwargs, node.name
                    count = kwargs.get("number_of_elements", len(node.args.args) - 1)
                    if default is not None:
                        assert count == (len(default) if isinstance(default, list) else 1), node.name
                    if kwargs.get("repeat_command"):  # a list: cleared, then one element per call
                        assert kwargs["number_of_elements_per_command"] == len(node.args.args) - 1 == 1
                        assert kwargs["command"] == node.name and kwargs["clean_command"] in cls_methods(cls)
                        properties[kwargs["name"]] = ("Set" + kwargs["name"], default)
    # Every property is set through a method of the same name (a list through its Add and Clear methods) ...
    assert all(method == "Set" + name for name, (method, _) in properties.items())
    # ... that is a ReliefFilter setter, except the feature filter, split in two for the GUI.
    filter_setters = {name for name in dir(ReliefFilter) if name.startswith("Set")}
    own = {"SetUseFeatureFilter", "SetFeatureThresholds"}
    assert {method for method, _ in properties.values()} - own <= filter_setters
    wanted = ("ScaleLengths", "Scales", "Directions", "ReliefScale", "ScaleWeights", "Gamma", "Beta", "Backend",
              "SampleSpacing", "HeightArray", "VerticalScale")
    assert {"Set" + p for p in wanted} <= {m for m, _ in properties.values()}
    # The GUI defaults are the filter's defaults.
    relief = ReliefFilter()
    assert properties["Scales"][1] is None and relief.GetScales() is None  # the lengths decide ...
    assert properties["ScaleLengths"][1] is None and relief.GetScaleLengths() == "auto"  # ... chosen from the data
    assert properties["UseFeatureFilter"][1] == 1 and properties["FeatureThresholds"][1] == [0.0, 0.0]
    assert properties["Directions"][1] == relief.GetDirections()
    assert properties["Gamma"][1] == relief.GetGamma() and properties["Beta"][1] == relief.GetBeta()
    assert properties["Backend"][1] == relief.GetBackend()
    assert properties["ScaleWeights"][1] is None and relief.GetScaleWeights() is None  # all 1, for any scales
    assert properties["VerticalScale"][1] == 0.0 and relief.GetVerticalScale() == "auto"  # 0: automatic


def cls_methods(cls):
    return {node.name for node in cls.body if isinstance(node, ast.FunctionDef)}


def test_plugin_is_not_importable_outside_paraview():
    sys.modules.pop("pvrelief.paraview_plugin", None)
    with pytest.raises(ImportError, match="ParaView plugin"):
        importlib.import_module("pvrelief.paraview_plugin")


def _fake_paraview(monkeypatch):
    """Decorators that record their arguments and return what they decorate."""
    recorded = []

    class Decorators:
        def __getattr__(self, kind):
            def factory(*args, **kwargs):
                def decorate(obj):
                    recorded.append((kind, getattr(obj, "__name__", None), args, kwargs))
                    return obj
                return decorate
            return factory

    module = types.ModuleType("paraview.util.vtkAlgorithm")
    for name in ("smproxy", "smproperty", "smdomain", "smhint"):
        setattr(module, name, Decorators())
    monkeypatch.setitem(sys.modules, "paraview", types.ModuleType("paraview"))
    monkeypatch.setitem(sys.modules, "paraview.util", types.ModuleType("paraview.util"))
    monkeypatch.setitem(sys.modules, "paraview.util.vtkAlgorithm", module)
    monkeypatch.delitem(sys.modules, "pvrelief.paraview_plugin", raising=False)
    return recorded


def test_plugin_class_drives_the_filter(monkeypatch, recorder):
    recorded = _fake_paraview(monkeypatch)
    plugin = importlib.import_module("pvrelief.paraview_plugin")
    monkeypatch.delitem(sys.modules, "pvrelief.paraview_plugin")
    proxy = {"name": "pvreliefReliefAnalysis", "label": "Relief Analysis"}
    assert ("filter", "ReliefAnalysis", (), proxy) in recorded

    relief = plugin.ReliefAnalysis()
    # ParaView calls the setters with the property's elements as arguments.
    relief.SetHeightArray("RTData")
    relief.SetScales(9, 15, 21)
    relief.SetScaleWeights(1.0, 0.5, 0.0)
    assert relief.GetFeatureFilter() == "auto"  # the checkbox on, thresholds 0 0: automatic
    relief.SetUseFeatureFilter(0)
    relief.SetFeatureThresholds(0.1, 0.6)
    assert relief.GetFeatureFilter() is None  # not until the checkbox is on
    relief.SetUseFeatureFilter(1)
    assert relief.GetFeatureFilter() == (0.1, 0.6)
    source = wavelet()  # keep a reference: a port does not keep its algorithm alive
    relief.SetInputConnection(source.GetOutputPort())
    assert relief.Update()
    assert recorder.calls["analyze"][0]["scales"] == (9, 15, 21)
    assert recorder.calls["combine"][0]["feature_filter"] == (0.1, 0.6)
    relief.SetUseFeatureFilter(0)
    relief.Update()
    assert recorder.calls["combine"][-1]["feature_filter"] is None
    assert recorder.count()["analyze"] == 1


@needs_decompose
def test_real_pipeline_decomposes_a_detailed_surface():
    detailed = pvrelief.datasets.load_tablet(resolution=(96, 48), detailed=True)
    relief = ReliefFilter(scales=(9, 15), directions=4, relief_scale=5.0)
    relief.SetInputData(detailed)
    assert relief.Update(), relief.GetLastError()
    out = pv.wrap(relief.GetOutput())
    assert {"relief_height", "relief_fits", "relief_membership"} <= set(out.point_data.keys())
    # The letters come out as relief: the recovered heights are lower in the cuts.
    cut = detailed["inscription"] == 1
    assert out["relief_height"][~cut].mean() - out["relief_height"][cut].mean() > 0.2
