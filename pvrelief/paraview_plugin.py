"""ParaView plugin: the pvrelief filter in ParaView's Filters menu.

This file is meant to be loaded by ParaView, not imported by Python programs
(outside ParaView it raises ``ImportError``). ParaView's Python must be able to
import ``pvrelief`` and its dependencies, with ParaView's VTK: the README's
ParaView section says how (``scripts/paraview-env.sh DIR`` for Debian's
ParaView 5.11, then ``DIR/bin/pvpython`` or ``DIR/bin/paraview``). Then either

- in the GUI: *Tools > Manage Plugins > Load New...*, choose this file
  (``paraview_plugin.py`` in the folder that
  ``python -c "import pvrelief, os; print(os.path.dirname(pvrelief.__file__))"``
  prints), and tick *Auto Load* to keep it; the filter appears as
  *Filters > pvrelief > Relief Analysis*;
- in ``pvpython``: ``LoadPlugin("/path/to/paraview_plugin.py", ns=globals())``,
  then ``relief = ReliefAnalysis(Input=source, Scales=[35, 55, 75])``.

The proxy's properties map one to one onto :class:`pvrelief.pipeline.ReliefFilter`:
``HeightArray``, ``ReliefScale`` (0: automatic), ``Scales`` (any number of
sample counts), ``Directions``, ``SampleSpacing`` (0: automatic),
``VerticalScale`` (0: automatic), ``Backend``, ``ScaleWeights`` (one per scale,
or none: all 1), ``UseFeatureFilter`` with ``FeatureThresholds`` (low, high),
``Gamma`` and ``Beta``. As in the filter, changing a combine parameter re-runs
only the combination.
"""

try:
    from paraview.util.vtkAlgorithm import smdomain, smhint, smproperty, smproxy
except ImportError as error:  # plain Python: say what this file is for
    raise ImportError(
        "pvrelief.paraview_plugin is a ParaView plugin: load it in ParaView "
        "(Tools > Manage Plugins > Load New) or with paraview.simple.LoadPlugin; "
        "in plain VTK pipelines use pvrelief.pipeline.ReliefFilter"
    ) from error

from pvrelief import params
from pvrelief.pipeline import ReliefFilter

_BACKENDS = (
    '<StringListDomain name="list">'
    + "".join(f'<String value="{name}"/>' for name in params.BACKENDS)
    + "</StringListDomain>"
)


@smproxy.filter(name="pvreliefReliefAnalysis", label="Relief Analysis")
@smhint.xml('<ShowInMenu category="pvrelief" />')
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData", "vtkImageData"], composite_data_supported=False)
class ReliefAnalysis(ReliefFilter):
    """Surface relief analysis (Ammann et al. 2012): multi-scale cubic fits of the relief,
    combined into memberships, curvatures, visibility and enhanced normals (relief_* arrays)."""

    def __init__(self):
        super().__init__()
        self._use_feature_filter = True
        self._feature_thresholds = (0.0, 0.0)  # (0, 0): automatic thresholds
        # the repeated properties' elements, as ParaView sends them
        self._lengths, self._scales, self._weights = [], [], []

    # ParaView calls each setter with the property's elements as arguments; the
    # number of elements is the number of parameters after ``self``.
    @smproperty.doublevector(name="Beta", default_values=params.BETA)
    @smdomain.doublerange(min=0.0, max=4.0)
    def SetBeta(self, beta):
        super().SetBeta(beta)

    @smproperty.doublevector(name="Gamma", default_values=params.GAMMA)
    @smdomain.doublerange(min=0.0, max=4.0)
    def SetGamma(self, gamma):
        super().SetGamma(gamma)

    # Thresholds of the feature filter's strength std(eta) |F|; 0 0: chosen from the data ("auto", the default)
    @smproperty.doublevector(name="FeatureThresholds", default_values=[0.0, 0.0])
    def SetFeatureThresholds(self, low, high):
        self._feature_thresholds = (low, high)
        self._apply_feature_filter()

    @smproperty.intvector(name="UseFeatureFilter", default_values=1)
    @smdomain.xml('<BooleanDomain name="bool"/>')
    def SetUseFeatureFilter(self, enabled):
        self._use_feature_filter = bool(enabled)
        self._apply_feature_filter()

    def _apply_feature_filter(self):
        automatic = self._feature_thresholds == (0.0, 0.0)
        super().SetFeatureFilter(("auto" if automatic else self._feature_thresholds) if self._use_feature_filter
                                 else None)

    # Repeated properties: ParaView clears them, then adds their elements one by one.
    # (no weights by default: all 1, for any number of scales)
    @smproperty.doublevector(name="ScaleWeights", number_of_elements=0, command="AddScaleWeight",
                             clean_command="ClearScaleWeights", repeat_command=1, number_of_elements_per_command=1)
    @smdomain.doublerange(min=0.0, max=1.0)
    def AddScaleWeight(self, weight):
        self._weights.append(weight)
        super().SetScaleWeights(*self._weights)

    def ClearScaleWeights(self):
        self._weights = []
        super().SetScaleWeights(None)

    @smproperty.doublevector(name="VerticalScale", default_values=0.0)
    def SetVerticalScale(self, vertical_scale):
        super().SetVerticalScale("auto" if vertical_scale == 0 else vertical_scale)

    @smproperty.stringvector(name="Backend", default_values=params.BACKEND)
    @smdomain.xml(_BACKENDS)
    def SetBackend(self, backend):
        super().SetBackend(backend)

    @smproperty.doublevector(name="SampleSpacing", default_values=0.0)
    def SetSampleSpacing(self, spacing):
        super().SetSampleSpacing(spacing)

    @smproperty.intvector(name="Directions", default_values=params.DIRECTIONS)
    @smdomain.intrange(min=1, max=32)
    def SetDirections(self, directions):
        super().SetDirections(directions)

    # The scales as lengths in the data's unit (none: chosen from the data), or as sample counts (they replace
    # the lengths while they are given).
    @smproperty.doublevector(name="ScaleLengths", number_of_elements=0, command="AddScaleLength",
                             clean_command="ClearScaleLengths", repeat_command=1, number_of_elements_per_command=1)
    def AddScaleLength(self, length):
        self._lengths.append(length)
        if len(set(self._lengths)) == len(self._lengths):  # a repeated value waits for the next element
            super().SetScaleLengths(*self._lengths)

    def ClearScaleLengths(self):
        self._lengths = []
        if self.GetScales() is None:
            super().SetScaleLengths(None)

    @smproperty.intvector(name="Scales", number_of_elements=0, command="AddScale", clean_command="ClearScales",
                          repeat_command=1, number_of_elements_per_command=1)
    def AddScale(self, scale):
        self._scales.append(scale)
        if len(set(self._scales)) == len(self._scales):  # a repeated value waits for the next element
            super().SetScales(*self._scales)

    def ClearScales(self):
        self._scales = []
        super().SetScales(None)

    @smproperty.doublevector(name="ReliefScale", default_values=0.0)
    def SetReliefScale(self, scale):
        super().SetReliefScale(scale)

    @smproperty.stringvector(name="HeightArray", default_values="")
    def SetHeightArray(self, name):
        super().SetHeightArray(name)
