"""The public ``analyze`` filter."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from pvrelief import params
from pvrelief._opencl import resolve_backend, warm_up
from pvrelief._progress import check_progress
from pvrelief._validate import check_allocation
from pvrelief.analysis import landform, opencl, reference, vertical
from pvrelief.analysis import scales as scales_of
from pvrelief.analysis.inputs import ReliefGrid, ReliefMesh, grid_normals_by_rows, prepare, tangent_frame


def analyze(dataset, *, scale_lengths=params.SCALE_LENGTHS, scales=params.SCALES, directions=params.DIRECTIONS,
            spacing=None, vertical_scale=params.VERTICAL_SCALE, relief_scale=None, backend=params.BACKEND,
            progress_bar=False, progress=None):
    """Fit cubics to the relief along slices in several directions and at several scales.

    Around every point, the relief is sliced by ``directions`` planes through the
    base normal, at angles ``theta_i = i * pi / directions`` from the tangent ``e1``.
    Along each slice the height is sampled every ``spacing`` of arc length and a
    cubic is fitted by least squares to the ``N_j`` samples centred on the point,
    for every scale ``N_j`` (Ammann et al. 2012, section 4.1). All scales of a
    slice are filled from the centre outwards, so the cost follows the largest
    scale only.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A triangle mesh (the base surface) or a flat height field carrying the
        point array ``relief_height``; see the README's input contract.
    scale_lengths : "auto" or sequence of float, default: "auto"
        The scales as lengths, in the data's unit: scale ``j`` fits the relief
        along slices of length ``L_j`` centred on each point, with
        ``N_j = L_j / spacing + 1`` samples (rounded to odd), so that the same
        surface sampled more densely is analysed at the same lengths.
        ``"auto"``: for a height field, 7.5, 12.5 and 20 times its detail length
        (the narrowest relief it carries, measured from its content:
        :func:`pvrelief.analysis.scales.detail_length`), sampled every 1.25
        detail lengths (at least a cell); for a mesh, 1.2%,
        2.1% and 3% of its bounding-box diagonal (docs/math.md 6.6).
    scales : sequence of int, optional
        Sample counts ``N_j`` (odd, >= 5) instead of lengths: scale ``j``
        covers ``(N_j - 1) * spacing``, which changes with the sampling, and a
        height field's heights are fitted as they are (the paper). Not with
        ``scale_lengths``.
    directions : int, default: 8
        Number of slicing directions ``D`` over half a turn.
    spacing : float, optional
        Distance ``dt`` between samples. Default: half the mean edge length of a
        mesh, the (smaller) cell size of a grid (with automatic lengths, 1.25
        detail lengths where that is more), wider where the largest scale
        length would take more than 81 samples.
    vertical_scale : "auto" or float, default: "auto"
        The factor ``s`` applied to ``relief_height`` (and to the slopes of the
        detailed normals that ``eta`` measures) before fitting, so that the
        features do not depend on the unit of height (docs/math.md 6.1).
        ``"auto"`` chooses it from the relief: the median bend
        ``|h(p + H e) - 2 h(p) + h(p - H e)| / (2H)`` at the half supports
        ``H`` becomes ``0.3``. ``1.0`` fits the heights as they are (the paper).
        The geometry and the shading normals are never rescaled.
    relief_scale : float, optional
        A height field only: its landform, the heights smoothed over this
        length (:mod:`pvrelief.analysis.landform`), is taken out before the
        fits, so that the features are those of the relief, not of the hills.
        Default: half the largest scale length when the scales are lengths,
        none with ``scales`` (sample counts: the paper); 0 fits the heights
        as they are (relief over a flat base).
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        ``"auto"`` uses OpenCL when a device is available (``PYOPENCL_CTX`` picks
        it) and falls back to the NumPy reference with a warning.
    progress_bar : bool, default: False
        Show a progress bar.
    progress : callable, optional
        Called as ``progress(done, total)`` while the fits are computed.

    Returns
    -------
    pyvista.PolyData or pyvista.ImageData
        A copy of ``dataset`` with the point arrays ``relief_fits``
        ``(n, directions * len(scales) * 5)`` float32, laid out
        ``[direction][scale][u0, u1, u2, u3, eta]`` (invalid fits are five NaN:
        fewer than 4 samples, a singular system, or a slice cut by a border or
        hole so that its nearer side reaches less than half as far as the other),
        ``relief_frame``, ``relief_base_normal``, ``relief_detail_normal`` (of the
        relief as given; a height field's, less its landform) and the field data ``relief_scale_lengths`` (the
        lengths ``(N_j - 1) dt``), ``relief_scales`` (the sample counts),
        ``relief_directions``, ``relief_spacing``, ``relief_vertical_scale``
        (``s``: the fits are those of ``s`` times the relief) and, for a height
        field, ``relief_landform_scale`` (0: none taken out) and
        ``relief_detail_length`` (measured for automatic lengths; 0: not).

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> y, x = np.mgrid[0:64, 0:64] * 0.1
    >>> grid = pvrelief.height_field(0.2 * np.sin(x), spacing=0.1)
    >>> result = pvrelief.analyze(grid, scale_lengths=(0.8, 1.4), directions=4)
    >>> result.point_data["relief_fits"].shape
    (4096, 40)
    >>> result.field_data["relief_scales"]
    pyvista_ndarray([ 9, 15], dtype=int32)
    """
    checked = params.AnalysisParameters(scale_lengths=scale_lengths, scales=scales, directions=directions,
                                        spacing=spacing, vertical_scale=vertical_scale, relief_scale=relief_scale)
    return analyze_with(dataset, checked, backend=backend, progress_bar=progress_bar, progress=progress)


def analyze_with(dataset, parameters: params.AnalysisParameters, *, backend=params.BACKEND, progress_bar=False,
                 progress=None):
    """:func:`analyze` with its parameters as one checked object (a mesh's ``relief_scale`` is decompose's)."""
    params.check_backend(backend)
    check_progress(progress, progress_bar)
    plan = plan_analysis(dataset, parameters, backend=backend)
    report = {"progress_bar": progress_bar, "progress": progress}
    if plan.grid:
        fits = plan.fits_of.fit_grid(plan.relief, plan.scales, plan.directions, plan.dt, **report)
    else:
        fits = plan.fits_of.fit_mesh(plan.relief, plan.frame, plan.scales, plan.directions, plan.dt, **report)
    warn_if_mostly_invalid(fits, plan.relief, plan.scales, plan.dt)
    output = plan.output(dataset)
    output.point_data["relief_fits"] = np.ascontiguousarray(fits.reshape(len(fits), -1), dtype=np.float32)
    del fits
    plan.record(output)
    return output


@dataclasses.dataclass
class AnalysisPlan:
    """All that :func:`analyze` settles before the fits: the relief to fit (its heights times the vertical
    scale), its frame and normals, the scales and the sample spacing.

    :func:`analyze_with` fits it whole; :mod:`pvrelief.blocks` fits a large mesh block by block
    (``fits_of.MeshWalks``) and combines each block before the next.
    """

    relief: ReliefMesh | ReliefGrid  # to fit: s * relief_height (and, on a mesh, the normals of s h)
    frame: np.ndarray  # (n, 3) e1
    base_normal: np.ndarray  # (n, 3)
    detail_normal: np.ndarray  # (n, 3), of the relief as given (a height field's: less its landform)
    scales: tuple
    directions: int
    dt: float
    vertical_scale: float
    fits_of: object  # the module of the backend: opencl or reference
    landform_scale: float = 0.0  # height fields
    detail: float = 0.0  # height fields

    @property
    def grid(self) -> bool:
        return isinstance(self.relief, ReliefGrid)

    def output(self, dataset, *, deep=True):
        """The dataset the arrays go into: a copy of ``dataset`` (triangulated if it had other cells).

        ``deep=False`` shares the points and cells of ``dataset`` (one the caller made and never changes).
        """
        if not self.grid and (not dataset.is_all_triangles or dataset.n_lines or dataset.n_verts):
            output = self.relief.surface.copy(deep=deep)
            output.point_data.update(dataset.point_data)
            return output
        return dataset.copy(deep=deep)

    def record(self, output) -> None:
        """Put the analysis's point arrays (all but the fits) and its field arrays into ``output``."""
        scales, dt = self.scales, self.dt
        output.point_data["relief_frame"] = np.asarray(self.frame, dtype=np.float32)
        output.point_data["relief_base_normal"] = np.asarray(self.base_normal, dtype=np.float32)
        output.point_data["relief_detail_normal"] = np.asarray(self.detail_normal, dtype=np.float32)
        output.field_data["relief_scale_lengths"] = np.asarray([(n - 1) * dt for n in scales], dtype=np.float64)
        output.field_data["relief_scales"] = np.asarray(scales, dtype=np.int32)
        output.field_data["relief_directions"] = np.asarray([self.directions], dtype=np.int32)
        output.field_data["relief_spacing"] = np.asarray([dt], dtype=np.float64)
        output.field_data["relief_vertical_scale"] = np.asarray([self.vertical_scale], dtype=np.float64)
        if self.grid:
            output.field_data["relief_landform_scale"] = np.asarray([self.landform_scale], dtype=np.float64)
            output.field_data["relief_detail_length"] = np.asarray([self.detail], dtype=np.float64)


def plan_analysis(dataset, parameters: params.AnalysisParameters, *, backend=params.BACKEND,
                  whole=True) -> AnalysisPlan:
    """Check ``dataset`` and settle its analysis (:class:`AnalysisPlan`); ``backend`` resolved here.

    ``whole``: the fits will be held whole (the memory check counts them); ``False``: block by block.
    """
    directions, vertical_scale = parameters.directions, parameters.vertical_scale
    relief = prepare(dataset)
    detail = 0.0  # a height field's detail length, when its scale lengths are automatic
    if isinstance(relief, ReliefGrid):  # float32 holds the analysis of cells within a range of sizes
        for cell in (relief.dx, relief.dy):
            params.check_spacing(cell, "dataset: the cell size")
        own_spacing = min(relief.dx, relief.dy)
        if parameters.scales is None and parameters.scale_lengths == "auto":
            detail = scales_of.detail_length(relief.height, relief.valid, relief.dx, relief.dy)
        measured = {"detail": detail, "side": grid_side(relief.shape, relief.dx, relief.dy)}
    else:
        own_spacing = relief.mean_edge_length / 2
        if not own_spacing > 0 and parameters.spacing is None:
            raise ValueError("spacing cannot be derived from a mesh whose edges all have zero length; pass spacing=")
        measured = {"diagonal": scales_of.mesh_reference(relief.points)}
    scales, dt, lengths = scales_of.resolve(parameters, data_spacing=own_spacing, **measured)
    if isinstance(relief, ReliefMesh) and parameters.spacing is None:
        dt = params.check_spacing(dt, "spacing (half the mean edge length)")
    if isinstance(relief, ReliefGrid):  # a mesh's slices follow its surface, which may be longer than its box
        params.check_scales_extent(scales, dt, grid_extent(relief.shape, relief.dx, relief.dy),
                                   given=parameters.scales_given_as)
    fits_of = opencl if resolve_backend(backend) == "opencl" else reference
    check_allocation(_analysis_bytes(relief, scales, directions, dt, float32=fits_of is opencl, whole=whole),
                     f"the analysis of {relief.valid.size:,} points at scales {', '.join(map(str, scales))} "
                     f"in {directions} directions")
    if fits_of is opencl:  # the kernels built while the host prepares their inputs
        program = opencl.fits_program(isinstance(relief, ReliefGrid), scales, directions)
        warm_up(lambda: [program])

    if isinstance(relief, ReliefGrid):
        n = relief.height.size
        base_normal, frame = np.zeros((n, 3), dtype=np.float32), np.zeros((n, 3), dtype=np.float32)
        base_normal[:, 2] = frame[:, 0] = 1.0  # +z and +x, exact in float32: what the kernels read
        landform_scale = landform_scale_of(parameters, lengths)
        relief = dataclasses.replace(relief, height=landform.fitted_heights(
            relief.height, relief.valid, relief.dx, relief.dy, landform_scale=landform_scale))
        # the relief's normals, the landform taken out (docs/math.md 6.6): the hills no longer shade whole slopes
        # in float32, as the output holds it, a block of rows at a time: no arrays of the grid's size in float64
        detail_normal = np.empty((*relief.shape, 3), dtype=np.float32)
        for rows, normals in grid_normals_by_rows(relief.height, relief.dx, relief.dy, relief.valid):
            detail_normal[rows] = normals
        detail_normal = detail_normal.reshape(-1, 3)
        if vertical_scale == "auto":
            vertical_scale = vertical.grid_vertical_scale(relief.height, relief.valid, relief.dx, relief.dy, scales, dt)
        rescaled = dataclasses.replace(relief, height=relief.height * vertical_scale)
        return AnalysisPlan(rescaled, frame, base_normal, detail_normal, scales, directions, dt, vertical_scale,
                            fits_of, landform_scale=landform_scale, detail=detail)
    base_normal, detail_normal = relief.base_normal, relief.detail_normal
    frame = tangent_frame(base_normal)
    if vertical_scale == "auto":
        vertical_scale = vertical.mesh_vertical_scale(
            relief.points, base_normal, frame, relief.height, detail_normal, relief.valid, scales, dt
        )
    # the normals of s h: their tangential part times s (exact for the vertex normals of a flat base)
    rescaled_normals = vertical.rescaled_normals(detail_normal, base_normal, vertical_scale)
    rescaled = dataclasses.replace(relief, height=relief.height * vertical_scale, detail_normal=rescaled_normals)
    return AnalysisPlan(rescaled, frame, base_normal, detail_normal, scales, directions, dt, vertical_scale, fits_of)


def landform_scale_of(parameters: params.AnalysisParameters, lengths) -> float:
    """The relief scale of a height field's landform: given, or :data:`pvrelief.params.LANDFORM_FACTOR` times
    the largest scale length when the scales are lengths (as sample counts, the heights are fitted as they
    are: the paper)."""
    if parameters.relief_scale is not None:
        return parameters.relief_scale
    return params.LANDFORM_FACTOR * max(lengths) if parameters.scales is None else 0.0


def grid_extent(shape, dx, dy) -> float:
    """The diagonal of a height field of ``shape`` (rows, cols): no slice is longer."""
    ny, nx = shape
    return float(np.hypot((nx - 1) * dx, (ny - 1) * dy))


def grid_side(shape, dx, dy) -> float:
    """The shorter side of a height field of ``shape`` (rows, cols), which bounds its automatic lengths."""
    ny, nx = shape
    return float(min((nx - 1) * dx, (ny - 1) * dy))


def _analysis_bytes(relief, scales, directions, dt, *, float32, whole=True) -> float:
    """About the memory the analysis holds at once: its fits (whole, or else a block's) and, on a grid, the
    padded copies (:mod:`.opencl`)."""
    if isinstance(relief, ReliefGrid):
        return grid_analysis_bytes(relief.shape, relief.dx, relief.dy, scales, directions, dt, float32=float32)
    n = relief.valid.size
    fitted = n if whole else min(n, MESH_BLOCK)
    return _fits_bytes(fitted, scales, directions, float32) + n * 256.0  # the mesh's arrays and walks


#: Vertices per block of a mesh analysed and combined block by block (:mod:`pvrelief.blocks`).
MESH_BLOCK = 1 << 18


def _fits_bytes(n, scales, directions, float32) -> float:
    return n * directions * len(scales) * 5 * (4 if float32 else 8 + 4)  # and the float32 output


def grid_analysis_bytes(shape, dx, dy, scales, directions, dt, *, float32) -> float:
    """About the memory the analysis of a height field of ``shape`` (rows, cols) holds at once (see above)."""
    ny, nx = shape
    fits = _fits_bytes(ny * nx, scales, directions, float32)
    margin = (scales[-1] - 1) // 2 * dt + 2 * max(dx, dy)
    padded = (ny + 2 * margin / dy) * (nx + 2 * margin / dx + 8)
    # height, valid, |n . e| per direction; normals
    return fits + padded * 4.0 * (directions + 2) * 2 + ny * nx * 128.0


def valid_fits(fits) -> tuple[int, int]:
    """How many of ``fits`` (``(..., 5)``) are valid, and how many there are."""
    valid = np.isfinite(fits[..., 4])
    return int(np.count_nonzero(valid)), int(valid.size)


def warn_if_mostly_invalid(fits, relief, scales, dt, *, counted=None) -> None:
    """Warn, with the likely reason, when fewer than half of the fits are valid (the picture shows little relief).

    ``counted``: the :func:`valid_fits` of fits made block by block, instead of ``fits``.
    """
    valid, total = valid_fits(fits) if counted is None else counted
    share = valid / total if total else 0.0
    if share >= 0.5:
        return
    n, holding = relief.valid.size, int(np.count_nonzero(relief.valid))
    if holding < 0.5 * n:
        reason = f"only {holding:,} of {n:,} points hold data (the rest is nodata or marked invalid)"
    elif isinstance(relief, ReliefGrid):
        reason = (f"the height field is {relief.shape[0]} x {relief.shape[1]} cells of {relief.dx:g}: its slices, "
                  f"{(scales[0] - 1) * dt:.3g} to {(scales[-1] - 1) * dt:.3g} long, reach past its borders from "
                  f"most points (give shorter scale_lengths)")
    else:
        reason = (f"the surface may be split into islands (coincident points not merged: "
                  f"pvrelief.io.merge_coincident_points) or be narrower than the slices "
                  f"({(scales[0] - 1) * dt:.3g} long at the smallest scale)")
    warnings.warn(f"only {100 * share:.1f}% of the fits are valid: {reason}", stacklevel=3)


__all__ = ["AnalysisPlan", "analyze", "analyze_with", "plan_analysis"]
