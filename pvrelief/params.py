"""Every parameter's default and check, in one place.

The public functions, the CLI, the viewer, :class:`pvrelief.ReliefFilter`, the
ParaView plugin and :mod:`pvrelief.tiled` take their defaults from here and
validate through the ``check_*`` functions below, so that an option means the
same and fails the same way wherever it is given. Each check raises
``TypeError`` for the wrong kind of value and ``ValueError`` for a value out of
range, naming the argument and what was expected.

Examples
--------
>>> from pvrelief import params
>>> params.SCALE_LENGTHS, params.STYLE, params.LAMBDA, params.ENHANCEMENT
('auto', 'combined', 4.0, 1.0)
>>> params.check_scales([9, 5])
(5, 9)
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace

import numpy as np

from pvrelief._validate import check_allocation, check_choice, check_positive_float, check_positive_int

# -- decompose ---------------------------------------------------------------------------------
#: ``scale`` of :func:`pvrelief.decompose` when not given, as a fraction of the bounding-box diagonal. Chosen on the
#: legibility suite's tune scans (mean AUC): 0.5 / 0.6 / 0.75 / 0.85 / 1% gave 0.879 / 0.8845 / 0.8865 / 0.8855 /
#: 0.8825 (docs/math.md 1.1); igea against igea Loop-subdivided once, memberships 0.0196 apart (0.0194 at 1%).
RELIEF_SCALE_FRACTION = 0.0075

# -- analyze -----------------------------------------------------------------------------------
#: The scales as lengths (``scale_lengths``): ``"auto"`` chooses them from the data
#: (:mod:`pvrelief.analysis.scales`): multiples of a height field's detail length, fractions of a mesh's
#: bounding-box diagonal.
SCALE_LENGTHS = "auto"
#: Sample counts ``N_j`` of the fits: ``None`` derives them from :data:`SCALE_LENGTHS` and the spacing.
SCALES = None
#: The automatic scale lengths of a height field, in detail lengths (the narrowest relief it carries).
GRID_SCALE_MULTIPLES = (7.5, 12.5, 20.0)
#: A height field's sample spacing with automatic lengths, in detail lengths (never below its cell): the same
#: surface at any sampling is fitted with the same samples (7, 11 and 17 of them with the multiples above).
GRID_SPACING_PER_DETAIL = 1.25
#: The automatic scale lengths of a mesh, as fractions of its bounding-box diagonal.
MESH_SCALE_FRACTIONS = (0.012, 0.021, 0.03)
#: The most samples the largest automatic scale takes: beyond it the sample spacing widens (finer samples
#: only cost time; a cubic fitted to so many is smooth).
MAX_AUTO_SAMPLES = 81
#: A height field's landform (``relief_scale="auto"``): its heights smoothed over this many times the
#: largest scale length (docs/math.md 6.6), taken out before the fits (chosen on the legibility suite's
#: tune half).
LANDFORM_FACTOR = 0.5
#: A height field's automatic lengths are shrunk (alike) until the longest is at most its shorter side over
#: this: on a raster of about their size most slices would be lopsided, and their fits invalid (a 100 x 100
#: raster of smooth bumps got lengths of 52-140 cells: 45% of its fits valid, dark blocks in its corners).
SIDES_PER_AUTO_LENGTH = 3.0
assert len(GRID_SCALE_MULTIPLES) == len(MESH_SCALE_FRACTIONS)  # n_scales of "auto" holds for both
#: Slicing directions ``D`` over half a turn.
DIRECTIONS = 8
#: Where the analysis and the combination run.
BACKENDS = ("auto", "opencl", "numpy")
BACKEND = "auto"
#: The factor on the heights for the analysis only (docs/math.md 6.1): "auto" or a number > 0.
VERTICAL_SCALE = "auto"
#: The largest sample count of a scale: slices of thousands of samples are far beyond the relief a fit
#: describes (the paper's scales are tens), and the analysis' buffers grow with the largest one.
MAX_SCALE = 10001
#: The most slicing directions: 0.5 degree apart over half a turn, far finer than a fit's slice resolves,
#: while the analysis' time and memory grow with their count.
MAX_DIRECTIONS = 360
#: The range of a cell size or sample spacing: the float32 analysis (OpenCL) raises sample offsets to the
#: sixth power, which leave float32's range beyond about 1e-13 and 1e13 (features lost); a margin of 1000.
SPACING_RANGE = (1e-10, 1e10)
#: Below this RMS relief, in mean edge lengths, a surface that :func:`pvrelief.decompose` split is smooth at its
#: tessellation (at the default relief scale a tessellated sphere's is 6.5e-5, a torus's 1.6e-4; the scans of the
#: bench data's 0.2-1; a cylinder's 1e-3 and an ellipsoid's 1.3e-2, where the base does not quite follow the ends'
#: bends; at a relief scale of 1%: 1e-4, 6e-4, 0.3-1, 1.2e-3, 5e-3): its "relief" is its
#: facets' departure from the base, which the automatic vertical scale would magnify 1e5 times into features.
#: Such a surface is analysed at vertical scale 1 (:func:`pvrelief.workflow.relief`).
SMOOTH_RELIEF_PER_EDGE = 1e-3
#: The range of a given vertical scale: on a unit relief, 1e12 flattens every feature in float32, and at 1e-300
#: the rescaled heights are 0 in float32 and the combination fails (a margin of 1000 within what works).
VERTICAL_SCALE_RANGE = (1e-9, 1e9)

# -- tiles -----------------------------------------------------------------------------------
#: On an in-process scheduler, a raster of at most this many tiles bound for a GeoTIFF is analysed in one piece,
#: in memory (:func:`pvrelief.tiled.render.render_raster`): about what the threads hold at once on a few cores,
#: without the halos and Dask's start-up.
IN_ONE_PIECE_TILES = 4

# -- combine -----------------------------------------------------------------------------------
#: The user's ``alpha_j``: ``None`` is 1 for every scale.
SCALE_WEIGHTS = None
#: The feature filter (eq. 8) between two thresholds of its quantity std(eta) |F|; ``"auto"`` (the default):
#: thresholds from the data (:data:`FEATURE_FILTER_QUANTILES`), so that colour marks the features that stand out
#: and not every small hollow (docs/math.md 6.6); ``None``: no filter.
FEATURE_FILTER = "auto"
#: Where the feature filter drops a point, the share of their strength the tone's quantities keep (visibility,
#: radiance-scaling curvature, the normal's turn), so that the tone still marks the shape faintly; the colours
#: (``relief_alpha``) are filtered wholly (docs/math.md 6.4).
FILTER_TONE_FLOOR = 0.1
#: Exponent of the radiance-scaling attenuation (eq. 12).
GAMMA = 1.0
#: Normal enhancement of the slerp.
BETA = 1.0
#: The mean weight per fit at which a combined value is fully trusted: below it, the outputs fade
#: linearly towards their fall-back with the total weight (docs/math.md 6.3; a fixed constant).
CONFIDENCE_WEIGHT = 0.4
#: ``feature_filter="auto"``: the thresholds are these quantiles of the filter's quantity over the (point, scale)
#: pairs that hold a feature (feature confidence >= 1/2; docs/math.md 6.4).
FEATURE_FILTER_QUANTILES = (0.4, 0.8)
#: The least automatic threshold of the filter's (dimensionless) quantity, and both where no point holds a
#: feature: the scans and DEMs of the bench data get 0.03-0.08 and 0.14-0.31; a constant raster's rounding noise
#: (1e-30) ranked among itself would otherwise be kept as features, and speckle it.
MIN_FEATURE_MEASURE = 1e-4
#: ``feature_filter="auto"`` on more points than this: the quantiles are those of a fixed random sample of this many
#: points (the same for every analysis of as many points), so that a mesh combined block by block
#: (:mod:`pvrelief.blocks`) gets the thresholds of its combination whole; as many cells as the window whose
#: thresholds the tiles of :mod:`pvrelief.tiled` share.
FEATURE_FILTER_SAMPLE = 512 * 512
#: A height field of more cells than :data:`FEATURE_FILTER_SAMPLE` takes the quantiles of about this many: whole rows
#: (:func:`pvrelief.combine.reference.filter_strips`), fitted once more, apart, for them. A quarter of the points'
#: sample: on TM1 (10^6 cells) the thresholds move by under 1%, and the pass costs a quarter as much.
GRID_FILTER_SAMPLE = 256 * 256
#: The largest accepted scale weight (keeps every sum finite in float32).
MAX_SCALE_WEIGHT = 1e6

# -- shading -----------------------------------------------------------------------------------
#: The largest side of a picture, in pixels (OpenGL's usual largest render buffer).
MAX_PICTURE_SIDE = 16384
#: The smallest side of a picture, in pixels: a narrower one frames the object into a few pixels (and shows the
#: background).
MIN_PICTURE_SIDE = 16
#: About what a picture costs per pixel while it is drawn: the render buffers (colour and depth), the copies
#: of the screenshot and of the saved image, or the top-down path's float arrays per pixel.
PICTURE_BYTES_PER_PIXEL = 64
#: The shading style of every picture (see :mod:`pvrelief.shading.styles`).
STYLE = "combined"
#: Accessibility exponent. The paper's Figure 9 takes 8; on scans that darkens the bust's own forms (eye sockets,
#: nostrils) as much as its carving: chosen on the legibility suite's tune half, 1 / 2 / 3 / 4 / 5 / 6 / 8 gave the
#: scans 0.8815 / 0.882 / 0.8825 / 0.8825 / 0.882 / 0.8805 / 0.878 (mean AUC), the height fields at most 0.003 apart;
#: the tune mean 0.8996 at 8, 0.9004 at 4 (docs/math.md 6.6).
LAMBDA = 4.0
#: Radiance-scaling strength: at 0.5 the style showed 1 % more detail than plain on a DEM (TM1), at 1 5 %
#: (benchmarks/bench_style_detail.py), the combined style's legibility unchanged.
ENHANCEMENT = 1.0
#: Colour of Lambertian shading.
BASE_COLOR = (0.86, 0.86, 0.84)
#: The light of the per-cell shading of rasters: azimuth (degrees clockwise from north), altitude.
LIGHT = (315.0, 45.0)
#: A light's altitude in degrees, from raking light (along the ground or the picture) to overhead.
LIGHT_ALTITUDES = (0.0, 90.0)
#: How a glTF file holds the vertex positions and normals (:func:`pvrelief.gltf.save_glb`).
GLTF_ENCODINGS = ("quantized", "float", "draco")


def check_scale_lengths(scale_lengths) -> tuple[float, ...] | str:
    """Return ``"auto"`` or ``scale_lengths`` as a sorted tuple of distinct finite lengths > 0.

    Examples
    --------
    >>> from pvrelief import params
    >>> params.check_scale_lengths([20, 5.5])
    (5.5, 20.0)
    """
    if isinstance(scale_lengths, str):
        if scale_lengths == "auto":
            return scale_lengths
        raise ValueError(f"scale_lengths must be 'auto' or a sequence of lengths > 0, got {scale_lengths!r}")
    if isinstance(scale_lengths, numbers.Real) and not isinstance(scale_lengths, bool):
        scale_lengths = (scale_lengths,)
    if not isinstance(scale_lengths, Iterable) or isinstance(scale_lengths, bytes):
        raise TypeError(f"scale_lengths must be 'auto' or a sequence of lengths > 0, got {scale_lengths!r}")
    values = [check_spacing(value, "scale_lengths") for value in scale_lengths]
    if not values:
        raise ValueError("scale_lengths must contain at least one length")
    if len(set(values)) != len(values):
        raise ValueError(f"scale_lengths must not repeat a value, got {values}")
    return tuple(sorted(values))


def check_relief_scale(relief_scale) -> float | None:
    """Return ``relief_scale`` as ``None`` (automatic) or a finite length >= 0 (0: no landform taken out)."""
    if relief_scale is None:
        return None
    return check_positive_float(relief_scale, "relief_scale", allow_zero=True)


def check_scales(scales) -> tuple[int, ...]:
    """Return ``scales`` as a sorted tuple of odd sample counts >= 5."""
    if isinstance(scales, numbers.Integral):
        scales = (scales,)
    if not isinstance(scales, Iterable) or isinstance(scales, (str, bytes)):
        raise TypeError(f"scales must be a sequence of odd integers >= 5, got {scales!r}")
    values = list(scales)
    if not values:
        raise ValueError("scales must contain at least one sample count")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"scales must contain integers, got {value!r}")
        if value < 5 or value % 2 == 0:
            raise ValueError(f"scales must be odd integers >= 5 (sample counts), got {value}")
        if value > MAX_SCALE:
            raise ValueError(f"scales must be at most {MAX_SCALE} samples, got {value}")
    if len(set(values)) != len(values):
        raise ValueError(f"scales must not repeat a value, got {values}")
    return tuple(sorted(int(v) for v in values))


def check_scales_extent(scales, spacing: float, extent: float, *, given: str = "scales") -> None:
    """Raise ``ValueError`` when a scale's half support ``(N - 1) / 2 * spacing`` exceeds ``extent``.

    ``extent`` is a height field's diagonal: no slice through any point
    reaches that far, so such a scale only costs memory and time (its buffers
    grow with it) for the fits of a smaller one. ``given`` says what set the
    scales, for the message: ``"scales"`` (counts), ``"scale_lengths"`` or
    ``"auto"`` (the automatic lengths).
    """
    largest = max(scales)
    reach = (largest - 1) // 2 * spacing
    if reach <= extent:
        return
    fitting = 2 * int(extent / spacing) + 1  # the most samples (odd) whose slice stays within the extent
    if given == "scale_lengths" and fitting < 5:  # the lengths widened the spacing: they are what is too long
        raise ValueError(f"scale_lengths: the longest, {(largest - 1) * spacing:g}, goes beyond the data's extent "
                         f"({extent:g} across): give lengths of at most {extent:g}")
    if fitting < 5:
        raise ValueError(f"dataset: the height field is {extent:g} across (its diagonal), too small to analyse: "
                         f"the shortest slice, 5 samples of {spacing:g}, reaches {2 * spacing:g} on each side")
    slice_ = f"{largest} samples of {spacing:g} reach {reach:g} on each side"
    beyond = f"beyond the data's extent ({extent:g} across)"
    if given == "auto":
        raise ValueError(f"dataset: the height field is too small for the automatic scales, whose longest slice "
                         f"({slice_}) goes {beyond}: give scales= of at most {fitting} samples")
    if given == "scale_lengths":
        raise ValueError(f"scale_lengths: the longest, {(largest - 1) * spacing:g} ({slice_}), goes {beyond}: give "
                         f"shorter lengths, or scales= of at most {fitting} samples")
    raise ValueError(f"scales: {slice_}, {beyond}: give scales of at most {fitting} samples")


def check_spacing(spacing, name: str = "spacing") -> float:
    """Return ``spacing`` (a cell size or a sample spacing) as a float in :data:`SPACING_RANGE`."""
    value = check_positive_float(spacing, name)
    low, high = SPACING_RANGE
    if not low <= value <= high:
        raise ValueError(f"{name} must be between {low:g} and {high:g} (the float32 analysis), got {value:g}: "
                         f"give the lengths in another unit")
    return value


def check_picture_size(size, name: str = "size") -> tuple[int, int]:
    """Return ``size`` as ``(width, height)`` in pixels, each in ``[MIN_PICTURE_SIDE, MAX_PICTURE_SIDE]``, that fits
    in memory."""
    message = f"{name} must be a pair (width, height) of pixel counts, got {size!r}"
    if isinstance(size, (str, bytes)):
        raise TypeError(message)
    try:
        values = list(size)
    except TypeError:
        raise TypeError(message) from None
    if len(values) != 2:
        raise ValueError(message)
    width, height = (check_positive_int(v, name) for v in values)
    if min(width, height) < MIN_PICTURE_SIDE:
        raise ValueError(f"{name} must be at least {MIN_PICTURE_SIDE} pixels a side (the object is framed to fit the "
                         f"picture: in fewer it shows next to nothing), got {width} x {height}")
    if max(width, height) > MAX_PICTURE_SIDE:
        raise ValueError(f"{name} must be at most {MAX_PICTURE_SIDE} pixels a side, got {width} x {height}")
    check_allocation(width * height * PICTURE_BYTES_PER_PIXEL, f"{name}: a picture of {width} x {height} pixels")
    return width, height


def check_directions(directions) -> int:
    """Return ``directions`` as an ``int`` in ``[1, MAX_DIRECTIONS]``."""
    value = check_positive_int(directions, "directions")
    if value > MAX_DIRECTIONS:
        raise ValueError(f"directions must be at most {MAX_DIRECTIONS}, got {value}")
    return value


def check_vertical_scale(vertical_scale) -> str | float:
    """Return ``"auto"`` or ``vertical_scale`` as a finite ``float`` > 0."""
    message = f"vertical_scale must be 'auto' or a number > 0, got {vertical_scale!r}"
    if isinstance(vertical_scale, str):
        if vertical_scale == "auto":
            return vertical_scale
        raise ValueError(message)
    if isinstance(vertical_scale, bool) or not isinstance(vertical_scale, numbers.Real):
        raise TypeError(message)
    value = float(vertical_scale)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(message)
    low, high = VERTICAL_SCALE_RANGE
    if not low <= value <= high:
        raise ValueError(f"vertical_scale must be 'auto' or between {low:g} and {high:g} (the float32 analysis), "
                         f"got {value:g}")
    return value


def check_backend(backend) -> str:
    """Return ``backend`` if it is one of :data:`BACKENDS`."""
    return check_choice(backend, "backend", BACKENDS)


def check_scale_weights(scale_weights, n_scales: int | None = None) -> np.ndarray | None:
    """Return ``scale_weights`` as a float64 array (``None`` stays ``None``: all 1).

    Each weight is finite, in ``[0, MAX_SCALE_WEIGHT]``; with ``n_scales``
    there must be one per scale.
    """
    if scale_weights is None:
        return None
    expected = "a sequence of numbers" if n_scales is None else f"a sequence of {n_scales} numbers"
    if isinstance(scale_weights, (str, bytes, numbers.Number)):
        raise TypeError(f"scale_weights must be {expected}, got {scale_weights!r}")
    try:
        weights = np.array(scale_weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"scale_weights must be {expected}, got {scale_weights!r}") from None
    if weights.ndim != 1 or (n_scales is not None and weights.shape != (n_scales,)):
        count = "one weight per scale" if n_scales is None else f"one weight per scale ({n_scales})"
        raise ValueError(f"scale_weights must have {count}, got shape {weights.shape}")
    if not np.all(np.isfinite(weights)) or np.any(weights < 0) or np.any(weights > MAX_SCALE_WEIGHT):
        raise ValueError(f"scale_weights must be finite, >= 0 and <= {MAX_SCALE_WEIGHT:g}, got {weights}")
    return weights


def check_feature_filter(feature_filter) -> tuple[float, float] | str | None:
    """Return ``feature_filter`` as ``None``, ``"auto"`` or a pair ``(low, high)`` of finite numbers, ``0 <= low``
    and ``low <= high``."""
    if feature_filter is None or feature_filter == "auto":
        return feature_filter
    message = f"feature_filter must be None, 'auto' or a pair (low, high), got {feature_filter!r}"
    if isinstance(feature_filter, (str, bytes)):
        raise TypeError(message)
    try:
        low, high = (float(v) for v in feature_filter)
    except (TypeError, ValueError):
        raise TypeError(message) from None
    if not (np.isfinite(low) and np.isfinite(high)):
        raise ValueError(f"feature_filter thresholds must be finite, got {feature_filter!r}")
    if low < 0:
        # the filtered measure std(eta) |F| is never negative
        raise ValueError(f"feature_filter thresholds must be >= 0, got low={low}")
    if low > high:
        raise ValueError(f"feature_filter must have low <= high, got low={low}, high={high}")
    return (low, high)


def check_light(light) -> tuple[float, float]:
    """Return ``light`` as ``(azimuth, altitude)`` in degrees: a finite azimuth, an altitude in :data:`LIGHT_ALTITUDES`.

    The one check of the VTK pictures' light (:func:`pvrelief.shading.camera.set_light`)
    and of the per-cell shading's (:func:`pvrelief.shading.cells.shade_cells`).

    Examples
    --------
    >>> from pvrelief import params
    >>> params.check_light([315, 45])
    (315.0, 45.0)
    >>> params.check_light((315, -10))
    Traceback (most recent call last):
    ...
    ValueError: light must have a finite azimuth and an altitude in [0, 90] degrees, got (315, -10)
    """
    message = f"light must be a pair (azimuth, altitude) in degrees, got {light!r}"
    if isinstance(light, (str, bytes)):
        raise TypeError(message)
    try:
        azimuth, altitude = (float(v) for v in light)
    except (TypeError, ValueError):
        raise TypeError(message) from None
    low, high = LIGHT_ALTITUDES
    if not (np.isfinite(azimuth) and low <= altitude <= high):
        raise ValueError(f"light must have a finite azimuth and an altitude in [{low:g}, {high:g}] degrees, "
                         f"got {light!r}")
    return azimuth, altitude


def check_non_negative(value, name: str) -> float:
    """Return ``value`` as a finite ``float`` >= 0 (``gamma``, ``beta``, ``lambda_``, ``enhancement``)."""
    return check_positive_float(value, name, allow_zero=True)


def _checked(instance, **values) -> None:
    """Store the checked ``values`` on a frozen dataclass ``instance`` (from its ``__post_init__``)."""
    for name, value in values.items():
        object.__setattr__(instance, name, value)


@dataclass(frozen=True)
class AnalysisParameters:
    """The parameters of the analysis (:func:`pvrelief.analyze`) and of the decomposition before it, checked.

    Built once where a value comes in (a Python call, the CLI, the viewer,
    :class:`pvrelief.ReliefFilter`, the ParaView plugin) and carried whole:
    the layers below never declare these keywords again nor check them again.
    Every field is checked when the object is made (``dataclasses.replace``
    makes a checked copy with other values).

    Attributes
    ----------
    scale_lengths : "auto" or tuple of float
        The scales as lengths in the data's unit, the full length of a fit's
        slice, sorted (:func:`check_scale_lengths`); ``"auto"`` chooses them
        from the data (:mod:`pvrelief.analysis.scales`).
    scales : tuple of int or None
        Sample counts ``N_j`` of the fits, sorted (:func:`check_scales`), for
        whoever wants them fixed whatever the sampling; ``None`` (the default)
        derives them from ``scale_lengths``. Not both.
    directions : int
        Slicing directions ``D``.
    spacing : float or None
        The sample spacing ``dt``; ``None``: the data's own (half the mean
        edge of a mesh, the smaller cell of a grid; with automatic lengths,
        :data:`GRID_SPACING_PER_DETAIL` detail lengths where that is more),
        wider where the largest scale would take more than
        :data:`MAX_AUTO_SAMPLES` samples.
    vertical_scale : "auto" or float
        The factor on the heights for the analysis (docs/math.md 6.1).
    relief_scale : float or None
        The largest feature that counts as relief: ``scale`` of
        :func:`pvrelief.decompose` for a mesh without heights (``None``: 0.75% of
        its bounding-box diagonal); for a height field, the landform smoothed
        over it is taken out before the fits (``None``: :data:`LANDFORM_FACTOR`
        times the largest scale length; 0: the heights are relief as given).

    Examples
    --------
    >>> from pvrelief.params import AnalysisParameters
    >>> AnalysisParameters(scale_lengths=[4.0, 1.5]).n_scales
    2
    >>> AnalysisParameters(scales=[21, 9]).scales
    (9, 21)
    >>> AnalysisParameters(directions=0)
    Traceback (most recent call last):
    ...
    ValueError: directions must be >= 1, got 0
    """

    scale_lengths: tuple | str = SCALE_LENGTHS
    scales: tuple | None = SCALES
    directions: int = DIRECTIONS
    spacing: float | None = None
    vertical_scale: str | float = VERTICAL_SCALE
    relief_scale: float | None = None

    def __post_init__(self):
        _checked(
            self,
            scale_lengths=check_scale_lengths(self.scale_lengths),
            scales=None if self.scales is None else check_scales(self.scales),
            directions=check_directions(self.directions),
            spacing=None if self.spacing is None else check_spacing(self.spacing, "spacing"),
            vertical_scale=check_vertical_scale(self.vertical_scale),
            relief_scale=check_relief_scale(self.relief_scale),
        )
        if self.scales is not None and self.scale_lengths != "auto":
            raise ValueError(f"give scales (sample counts) or scale_lengths (lengths), not both: got scales="
                             f"{self.scales} and scale_lengths={self.scale_lengths}")

    @property
    def n_scales(self) -> int:
        """How many scales the analysis has."""
        if self.scales is not None:
            return len(self.scales)
        if self.scale_lengths != "auto":
            return len(self.scale_lengths)
        return len(GRID_SCALE_MULTIPLES)

    @property
    def scales_given_as(self) -> str:
        """What sets the scales: ``"scales"`` (sample counts), ``"scale_lengths"`` or ``"auto"``."""
        if self.scales is not None:
            return "scales"
        return "auto" if self.scale_lengths == "auto" else "scale_lengths"


@dataclass(frozen=True)
class CombineParameters:
    """The parameters of the combination (:func:`pvrelief.combine`), checked; carried whole as
    :class:`AnalysisParameters` is.

    Attributes
    ----------
    scale_weights : tuple of float or None
        The user's ``alpha_j``; ``None``: 1 for every scale.
        :meth:`for_scales` checks their count against an analysis.
    feature_filter : None, "auto" or (low, high)
    gamma, beta : float

    Examples
    --------
    >>> from pvrelief.params import CombineParameters
    >>> CombineParameters(gamma=2).for_scales(3)
    CombineParameters(scale_weights=(1.0, 1.0, 1.0), feature_filter='auto', gamma=2.0, beta=1.0)
    """

    scale_weights: tuple | None = SCALE_WEIGHTS
    feature_filter: tuple | str | None = FEATURE_FILTER
    gamma: float = GAMMA
    beta: float = BETA

    def __post_init__(self):
        weights = check_scale_weights(self.scale_weights)
        _checked(
            self,
            scale_weights=None if weights is None else tuple(weights.tolist()),
            feature_filter=check_feature_filter(self.feature_filter),
            gamma=check_non_negative(self.gamma, "gamma"),
            beta=check_non_negative(self.beta, "beta"),
        )

    def for_scales(self, n_scales: int) -> CombineParameters:
        """These parameters for an analysis of ``n_scales`` scales: one weight per scale (``ValueError`` if not)."""
        if self.scale_weights is None:
            return replace(self, scale_weights=(1.0,) * n_scales)
        check_scale_weights(self.scale_weights, n_scales)
        return self


#: The fields of the two parameter objects, by object: what :func:`parameters` takes as keywords.
ANALYSIS_FIELDS = tuple(f.name for f in fields(AnalysisParameters))
COMBINE_FIELDS = tuple(f.name for f in fields(CombineParameters))


def parameters(analysis: AnalysisParameters | None = None, combination: CombineParameters | None = None,
               **options) -> tuple[AnalysisParameters, CombineParameters]:
    """The two parameter objects, from objects, keywords (fields of either), or both (keywords win).

    For functions that take ``**parameters`` (:func:`pvrelief.workflow.relief`,
    :func:`pvrelief.tiled.relief_arrays`): one signature, here.

    Examples
    --------
    >>> from pvrelief import params
    >>> analysis, combination = params.parameters(scales=(9, 15), gamma=2.0)
    >>> analysis.scales, combination.gamma
    ((9, 15), 2.0)
    >>> params.parameters(scale=3)
    Traceback (most recent call last):
    ...
    TypeError: unexpected parameter 'scale': expected analysis=, combination= or a field of either: \
scale_lengths, scales, directions, spacing, vertical_scale, relief_scale, scale_weights, feature_filter, gamma, beta
    """
    for name in options:
        if name not in ANALYSIS_FIELDS and name not in COMBINE_FIELDS:
            raise TypeError(f"unexpected parameter {name!r}: expected analysis=, combination= or a field of either: "
                            f"{', '.join(ANALYSIS_FIELDS + COMBINE_FIELDS)}")
    for value, kind, name in ((analysis, AnalysisParameters, "analysis"),
                              (combination, CombineParameters, "combination")):
        if value is not None and not isinstance(value, kind):
            raise TypeError(f"{name} must be a pvrelief.params.{kind.__name__}, got {type(value).__name__}")
    analysis = analysis or AnalysisParameters()
    combination = combination or CombineParameters()
    mine = {k: v for k, v in options.items() if k in ANALYSIS_FIELDS}
    # the scales as counts or as lengths: the one given replaces the other
    if "scales" in mine and mine["scales"] is not None:
        mine.setdefault("scale_lengths", SCALE_LENGTHS)
    if "scale_lengths" in mine and mine["scale_lengths"] != SCALE_LENGTHS:
        mine.setdefault("scales", None)
    theirs = {k: v for k, v in options.items() if k in COMBINE_FIELDS}
    return (replace(analysis, **mine) if mine else analysis, replace(combination, **theirs) if theirs else combination)
