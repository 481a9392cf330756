"""``ReliefFilter``: decompose, analyze and combine as one VTK pipeline algorithm.

The filter takes a ``vtkPolyData`` or a ``vtkImageData`` and produces a dataset
of the same type carrying the analysis arrays (``relief_fits`` ...) and the
combined arrays (``relief_membership``, ``relief_curvature`` ...). It calls the
public functions :func:`pvrelief.decompose` (only when the input has no heights),
:func:`pvrelief.analyze` and :func:`pvrelief.combine`, so its results are those of
the Python API.

The analysis is the expensive step. It is cached: changing only a combine
parameter (scale weights, feature filter, gamma, beta) re-runs ``combine`` on the
stored fits; changing the input or an analysis parameter re-runs everything.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np
from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonCore import vtkOutputWindow
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkImageData
from vtkmodules.vtkCommonExecutionModel import vtkAlgorithm, vtkStreamingDemandDrivenPipeline

from pvrelief import _validate, params, workflow


def _optional_positive(value, name):
    # ``None`` (and 0, the "automatic" value of a GUI field) mean: let pvrelief choose.
    if value is None or (isinstance(value, numbers.Real) and not isinstance(value, bool) and value == 0):
        return None
    return _validate.check_positive_float(value, name)


class ReliefFilter(VTKPythonAlgorithmBase):
    """Relief analysis and combination as a VTK algorithm (one input, one output).

    The input is a relief dataset as the README's input contract describes: a
    ``vtkPolyData`` base surface or a 2D ``vtkImageData`` height field with the
    point array ``relief_height``. A ``vtkPolyData`` without it is taken as a
    detailed surface and decomposed first (:func:`pvrelief.decompose` with
    ``scale=ReliefScale``). ``SetHeightArray(name)`` takes the heights from
    another point array instead (a DEM reader's elevation, for instance).

    Parameters are set with VTK-style setters, or the snake-case properties and
    constructor keywords of the same names (``ReliefFilter(gamma=0.5)``,
    ``relief.scale_weights = (1, 0, 1)``), which validate their argument (raising
    ``TypeError``/``ValueError`` at once) and call ``Modified()`` when the value
    changes:

    ============================  ===============================  ===========================
    setter                        pvrelief argument                stages it re-runs
    ============================  ===============================  ===========================
    ``SetHeightArray(name)``      heights taken from ``name``      all
    ``SetReliefScale(L)``         ``decompose(scale=L)``           all, if decomposing
    ``SetScales(*n)``             ``analyze(scales=n)``            analyze, combine
    ``SetDirections(d)``          ``analyze(directions=d)``        analyze, combine
    ``SetSampleSpacing(dt)``      ``analyze(spacing=dt)``          analyze, combine
    ``SetVerticalScale(s)``       ``analyze(vertical_scale=s)``    analyze, combine
    ``SetBackend(name)``          ``backend`` of both              analyze, combine
    ``SetScaleWeights(*w)``       ``combine(scale_weights=w)``     combine
    ``SetFeatureFilter(lo, hi)``  ``combine(feature_filter=...)``  combine
    ``SetGamma(g)``               ``combine(gamma=g)``             combine
    ``SetBeta(b)``                ``combine(beta=b)``              combine
    ============================  ===============================  ===========================

    ``None`` (or ``0`` for ``ReliefScale`` and ``SampleSpacing``) selects
    pvrelief's default; ``SetScaleWeights()`` and ``SetFeatureFilter(None)``
    clear the option. Bad input found while executing (no heights, a dataset
    that ``analyze`` rejects) makes ``Update()`` return ``False``, with a one-line
    message on VTK's error output and in ``GetLastError()``.

    Examples
    --------
    A height field from a VTK source, analysed in a VTK pipeline:

    >>> from vtkmodules.vtkImagingCore import vtkRTAnalyticSource
    >>> from pvrelief.pipeline import ReliefFilter
    >>> source = vtkRTAnalyticSource()
    >>> source.SetWholeExtent(-40, 40, -40, 40, 0, 0)
    >>> relief = ReliefFilter(height_array="RTData", scales=(9, 15))
    >>> relief.SetInputConnection(source.GetOutputPort())
    >>> relief.SetGamma(0.5)
    >>> relief.Update()  # doctest: +SKIP
    True
    >>> relief.GetOutput().GetPointData().HasArray("relief_membership")  # doctest: +SKIP
    1
    """

    def __init__(self, **parameters):
        # outputType vtkDataSet: RequestDataObject makes the output of the input's type.
        super().__init__(nInputPorts=1, inputType="vtkDataSet", nOutputPorts=1, outputType="vtkDataSet")
        self._height_array = ""
        self._backend = params.BACKEND
        self._analysis_parameters = params.AnalysisParameters()
        self._combine_parameters = params.CombineParameters()
        # (key, dataset) of the last analysis and the last combination.
        self._analysis = None
        self._combined = None
        self._last_error = ""
        for name, value in parameters.items():
            if not hasattr(type(self), name):
                raise TypeError(f"ReliefFilter() got an unexpected keyword argument {name!r}")
            setattr(self, name, value)

    # -- parameters -----------------------------------------------------------------
    def _set(self, attribute, value):
        if getattr(self, attribute) != value:
            setattr(self, attribute, value)
            self.Modified()

    def SetHeightArray(self, name):
        """Take the heights from the point array ``name`` ("" or None: ``relief_height``)."""
        name = "" if name is None else name
        if not isinstance(name, str):
            raise TypeError(f"height_array must be a str (a point-array name), got {name!r}")
        self._set("_height_array", name)

    def GetHeightArray(self):
        return self._height_array

    def _analysis_set(self, **value):
        # through params.parameters: scales given as counts replace lengths, and lengths replace counts
        self._set("_analysis_parameters", params.parameters(self._analysis_parameters, **value)[0])

    def _combine_set(self, **value):
        self._set("_combine_parameters", dataclasses.replace(self._combine_parameters, **value))

    @property
    def analysis_parameters(self) -> params.AnalysisParameters:
        """The analysis's parameters as one object (assigning one sets them all)."""
        return self._analysis_parameters

    @analysis_parameters.setter
    def analysis_parameters(self, value):
        self._set("_analysis_parameters", params.parameters(analysis=value)[0])

    @property
    def combine_parameters(self) -> params.CombineParameters:
        """The combination's parameters as one object (assigning one sets them all)."""
        return self._combine_parameters

    @combine_parameters.setter
    def combine_parameters(self, value):
        self._set("_combine_parameters", params.parameters(combination=value)[1])

    def SetReliefScale(self, scale):
        """Feature size of the decomposition, in the input's units (None or 0: automatic)."""
        self._analysis_set(relief_scale=_optional_positive(scale, "relief_scale"))

    def GetReliefScale(self):
        return self._analysis_parameters.relief_scale

    def SetScaleLengths(self, *lengths):
        """Scales as lengths in the data's unit, e.g. ``SetScaleLengths(2.0, 4.0, 8.0)``; ``"auto"``, None or no
        argument: chosen from the data (:func:`pvrelief.analyze`)."""
        if len(lengths) == 1 and (lengths[0] is None or isinstance(lengths[0], str)):
            lengths = params.SCALE_LENGTHS if lengths[0] is None else lengths[0]
        elif len(lengths) == 1 and not isinstance(lengths[0], numbers.Real):
            lengths = tuple(lengths[0])  # also accept one sequence
        self._analysis_set(scale_lengths=lengths or params.SCALE_LENGTHS)

    def GetScaleLengths(self):
        return self._analysis_parameters.scale_lengths

    def SetScales(self, *scales):
        """Scales as sample counts: odd integers >= 5, e.g. ``SetScales(35, 55, 75)`` (they replace the lengths);
        None or no argument: the lengths decide."""
        if len(scales) == 1 and (scales[0] is None or not isinstance(scales[0], numbers.Integral)):
            scales = None if scales[0] is None else tuple(scales[0])  # also accept one sequence
        self._analysis_set(scales=scales or None)

    def GetScales(self):
        return self._analysis_parameters.scales

    def SetDirections(self, directions):
        """Number of slicing directions ``D`` (>= 1)."""
        self._analysis_set(directions=directions)

    def GetDirections(self):
        return self._analysis_parameters.directions

    def SetSampleSpacing(self, spacing):
        """Distance ``dt`` between samples along a slice (None or 0: half the mean edge)."""
        self._analysis_set(spacing=_optional_positive(spacing, "spacing"))

    def GetSampleSpacing(self):
        return self._analysis_parameters.spacing

    def SetVerticalScale(self, vertical_scale):
        """``"auto"`` or a factor > 0 on the heights for the analysis only (1: the paper; docs/math.md 6.1)."""
        self._analysis_set(vertical_scale=vertical_scale)

    def GetVerticalScale(self):
        return self._analysis_parameters.vertical_scale

    def SetBackend(self, backend):
        """``"auto"``, ``"opencl"`` or ``"numpy"``, for both analyze and combine."""
        self._set("_backend", params.check_backend(backend))

    def GetBackend(self):
        return self._backend

    def SetScaleWeights(self, *weights):
        """The user's per-scale weights ``alpha_j``, one per scale; no argument or None: all 1."""
        if len(weights) == 1 and (weights[0] is None or not isinstance(weights[0], numbers.Real)):
            weights = () if weights[0] is None else tuple(weights[0])
        self._combine_set(scale_weights=weights or None)

    def GetScaleWeights(self):
        return self._combine_parameters.scale_weights

    def SetFeatureFilter(self, *thresholds):
        """Turn on the feature filter (eq. 8) between ``low`` and ``high`` (or ``"auto"``); None turns it off."""
        if len(thresholds) == 1 and not isinstance(thresholds[0], numbers.Real):
            thresholds = () if thresholds[0] is None else thresholds[0]
        if isinstance(thresholds, str):
            self._combine_set(feature_filter=thresholds)
            return
        thresholds = tuple(thresholds)
        if thresholds and len(thresholds) != 2:  # the setter's arguments
            raise ValueError(f"feature_filter must be None or a pair (low, high), got {thresholds!r}")
        self._combine_set(feature_filter=thresholds or None)

    def GetFeatureFilter(self):
        return self._combine_parameters.feature_filter

    def SetGamma(self, gamma):
        """Exponent ``gamma`` of the radiance-scaling curvature (eq. 12), >= 0."""
        self._combine_set(gamma=gamma)

    def GetGamma(self):
        return self._combine_parameters.gamma

    def SetBeta(self, beta):
        """Normal enhancement ``beta`` (> 1 exaggerates, < 1 attenuates), >= 0."""
        self._combine_set(beta=beta)

    def GetBeta(self):
        return self._combine_parameters.beta

    # Pythonic spellings of the same parameters: ``relief.gamma = 0.5``.
    height_array = property(GetHeightArray, SetHeightArray)
    relief_scale = property(GetReliefScale, SetReliefScale)
    scale_lengths = property(GetScaleLengths, SetScaleLengths)
    scales = property(GetScales, SetScales)
    directions = property(GetDirections, SetDirections)
    sample_spacing = property(GetSampleSpacing, SetSampleSpacing)
    vertical_scale = property(GetVerticalScale, SetVerticalScale)
    backend = property(GetBackend, SetBackend)
    scale_weights = property(GetScaleWeights, SetScaleWeights)
    feature_filter = property(GetFeatureFilter, SetFeatureFilter)
    gamma = property(GetGamma, SetGamma)
    beta = property(GetBeta, SetBeta)

    def SetInputData(self, dataset):
        """Analyse ``dataset`` (a ``vtkPolyData``/``vtkImageData`` or PyVista dataset) directly."""
        self.SetInputDataObject(0, dataset)

    def GetOutput(self):
        """The output dataset (``vtkPolyData`` or ``vtkImageData``, as the input)."""
        return self.GetOutputDataObject(0)

    # -- pipeline passes ------------------------------------------------------------
    def FillInputPortInformation(self, port, info):
        info.Set(vtkAlgorithm.INPUT_REQUIRED_DATA_TYPE(), "vtkPolyData")
        info.Append(vtkAlgorithm.INPUT_REQUIRED_DATA_TYPE(), "vtkImageData")
        return 1

    def RequestDataObject(self, request, inInfo, outInfo):
        # The output is of the input's type: PolyData in, PolyData out; ImageData likewise.
        source = vtkDataObject.GetData(inInfo[0], 0)
        if source is None:
            return 0
        output = vtkDataObject.GetData(outInfo, 0)
        if output is None or output.GetClassName() != source.GetClassName():
            output = source.NewInstance()
            outInfo.GetInformationObject(0).Set(vtkDataObject.DATA_OBJECT(), output)
        return 1

    def RequestUpdateExtent(self, request, inInfo, outInfo):
        # Slices reach across the whole surface: always ask for all of a grid.
        info = inInfo[0].GetInformationObject(0)
        whole = vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT()
        if info.Has(whole):
            info.Set(vtkStreamingDemandDrivenPipeline.UPDATE_EXTENT(), info.Get(whole), 6)
        return 1

    def RequestData(self, request, inInfo, outInfo):
        # Bad input is reported in one line (VTK's error output, ParaView's Output
        # Messages, GetLastError()); anything else is a bug and keeps its traceback.
        self._last_error = ""
        try:
            return self._execute(inInfo, outInfo)
        except (ValueError, TypeError) as error:
            self._last_error = f"{type(error).__name__}: {error}"
            vtkOutputWindow.GetInstance().DisplayErrorText(f"ReliefFilter: {self._last_error}\n")
            return 0

    def GetLastError(self):
        """The message of the last failed execution ("" after a success)."""
        return self._last_error

    def _execute(self, inInfo, outInfo):
        import pyvista as pv

        source = vtkDataObject.GetData(inInfo[0], 0)
        output = vtkDataObject.GetData(outInfo, 0)
        decomposing = self._height_array in ("", "relief_height") and not source.GetPointData().HasArray(
            "relief_height"
        )
        analysis = self._analysis_parameters
        if not decomposing and not isinstance(source, vtkImageData):  # a decomposition's, or a height field's
            analysis = dataclasses.replace(analysis, relief_scale=None)
        analysis_key = (
            # The C++ object and its modification time (Python wrappers come and go).
            source.GetAddressAsString("vtkObject"),
            source.GetMTime(),
            self._height_array,
            analysis,
            self._backend,
        )
        combine_key = (analysis_key, self._combine_parameters)

        if self._combined is None or self._combined[0] != combine_key:
            if self._analysis is None or self._analysis[0] != analysis_key:
                self._analysis = None  # free the old fits before computing new ones
                self._combined = None
                self.UpdateProgress(0.0)
                relief = self._relief_dataset(pv.wrap(source))
            else:
                relief = self._analysis[1]  # carries the fits: only combined again
            combined = workflow.relief(
                relief,
                analysis=analysis,
                combination=self._combine_parameters,
                backend=self._backend,
                progress=lambda done, total: self.UpdateProgress(done / total),
            )
            if self._analysis is None:
                self._analysis = (analysis_key, combined)
            self._combined = (combine_key, combined)
        result = self._combined[1]
        if result.GetClassName() != output.GetClassName():
            raise TypeError(f"combine returned a {result.GetClassName()} for a {output.GetClassName()} input")
        output.ShallowCopy(result)
        self.UpdateProgress(1.0)
        return 1

    def _relief_dataset(self, data):
        """The input as the workflow's input: heights renamed, fits of an earlier analysis dropped."""
        name = self._height_array
        data = data.copy(deep=False)  # never touch the upstream dataset's arrays
        if "relief_fits" in data.point_data:  # analysed again with this filter's parameters
            data.point_data.remove("relief_fits")
        if name and name != "relief_height":
            if name not in data.point_data:
                raise ValueError(
                    f"height_array {name!r} is not a point array of the input "
                    f"(it has {', '.join(map(repr, data.point_data.keys())) or 'none'})"
                )
            data.point_data["relief_height"] = np.asarray(data.point_data[name])
        elif "relief_height" not in data.point_data and isinstance(data, vtkImageData):
            raise ValueError(
                "an ImageData input needs the point array 'relief_height' "
                "or SetHeightArray(name) naming its heights"
            )
        return data


class ReliefDeformFilter(VTKPythonAlgorithmBase):
    """A relief re-expressed on a moved base, as a VTK algorithm (two inputs, one output): no re-analysis.

    Input 0 is the relief (``vtkPolyData``: the output of :class:`ReliefFilter`,
    a saved analysis, anything with ``relief_height``), input 1 its base moved
    (any ``vtkPointSet`` with the same points in the same order: the relief
    through a ``vtkTransformFilter``, a ``vtkWarpVector``, a simulation's
    step). The output is :func:`pvrelief.deform` of input 0 on the points of
    input 1. What does not depend on the points
    (:class:`pvrelief.deform.Deformation`) is made once per relief: a new pose
    on input 1 costs new normals and frames only.

    Examples
    --------
    >>> import numpy as np
    >>> import pyvista as pv
    >>> import pvrelief
    >>> from vtkmodules.vtkCommonTransforms import vtkTransform
    >>> from vtkmodules.vtkFiltersGeneral import vtkTransformFilter
    >>> relief = pvrelief.datasets.load_tablet(resolution=48)
    >>> turn = vtkTransform()
    >>> turn.RotateZ(90)
    >>> moved = vtkTransformFilter()
    >>> moved.SetInputData(relief)
    >>> moved.SetTransform(turn)
    >>> deform = pvrelief.ReliefDeformFilter()
    >>> deform.SetInputDataObject(0, relief)
    >>> deform.SetInputConnection(1, moved.GetOutputPort())
    >>> _ = deform.Update()
    >>> normal = pv.wrap(deform.GetOutput())["relief_base_normal"][0]
    >>> bool(np.allclose(normal, relief["relief_base_normal"][0] @ [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-5))
    True
    """

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkPointSet", nOutputPorts=1, outputType="vtkPolyData")
        self._deformation = None  # (the relief's key, its Deformation)
        self._last_error = ""

    def GetOutput(self):
        """The output ``vtkPolyData``."""
        return self.GetOutputDataObject(0)

    def GetLastError(self):
        """The message of the last failed execution ("" after a success)."""
        return self._last_error

    @property
    def deformation(self):
        """The :class:`pvrelief.deform.Deformation` of the current relief (``None`` before the first update)."""
        return None if self._deformation is None else self._deformation[1]

    def FillInputPortInformation(self, port, info):
        info.Set(vtkAlgorithm.INPUT_REQUIRED_DATA_TYPE(), "vtkPolyData" if port == 0 else "vtkPointSet")
        return 1

    def RequestData(self, request, inInfo, outInfo):
        import pyvista as pv

        from pvrelief.deform import Deformation

        self._last_error = ""
        try:
            relief = vtkDataObject.GetData(inInfo[0], 0)
            moved = vtkDataObject.GetData(inInfo[1], 0)
            key = (relief.GetAddressAsString("vtkObject"), relief.GetMTime())
            wrapped = pv.wrap(relief)
            if self._deformation is None or self._deformation[0] != key:
                self._deformation = None
                self._deformation = (key, Deformation(wrapped))
            result = self._deformation[1].apply(wrapped, pv.wrap(moved).points)
        except (ValueError, TypeError) as error:
            self._last_error = f"{type(error).__name__}: {error}"
            vtkOutputWindow.GetInstance().DisplayErrorText(f"ReliefDeformFilter: {self._last_error}\n")
            return 0
        vtkDataObject.GetData(outInfo, 0).ShallowCopy(result)
        return 1
