"""Relief analysis and combination of a height field held as a dask array, tile by tile.

Every tile is extended by a halo of ``support_margin + 1`` cells per axis
(``dask.array.map_overlap`` with ``boundary="none"``) and its core analysed
with the single-piece code: the fits of :func:`pvrelief.analyze` (``fit_grid``
over the core's cells, the halo's cells being samples only) and the
preparation and combination of :func:`pvrelief.combine`. Why this is exact:

- a core cell's slices reach at most ``support_margin`` cells away, so every
  sample it uses lies in the extended tile;
- the detailed normals (central differences) of the cells that samples touch
  need one cell more: hence the ``+ 1``;
- the combination is per point: only the core is combined;
- at the raster's edge nothing is added (``boundary="none"``), so the tile ends
  where the raster ends: samples beyond are missing and the normals are
  one-sided, exactly as in the single-piece analysis. (A reflected or constant
  pad would put samples where there are none.)
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

import numpy as np

from pvrelief import _validate, arrays, params
from pvrelief._opencl import resolve_backend
from pvrelief.analysis import opencl as analysis_opencl
from pvrelief.analysis import reference as analysis_reference
from pvrelief.analysis.api import grid_analysis_bytes, grid_extent, grid_side, landform_scale_of
from pvrelief.analysis.inputs import ReliefGrid, grid_normals
from pvrelief.analysis.landform import fitted_heights
from pvrelief.analysis.landform import reach as landform_reach
from pvrelief.analysis.scales import detail_length
from pvrelief.analysis.scales import resolve as resolve_scales
from pvrelief.combine.api import prepare
from pvrelief.combine.inputs import Analysis, half_supports, support_length
from pvrelief.height_fields import check_spacing_pair, fill_nearest

#: The channels (:data:`pvrelief.arrays.TILED`: the combined point arrays and the detailed normal), with
#: their component counts; ``relief_scale_weight`` (``None``) has one component per scale.
PRODUCTS = tuple((a.name, None if a.components == arrays.PER_SCALE else a.components) for a in arrays.TILED)


class ReliefArrays(dict):
    """The ``relief_*`` arrays of :func:`relief_arrays` (dask) or :meth:`ReliefJob.run` (NumPy), with the parameters.

    Attributes
    ----------
    scales : tuple of int
        The sample counts ``N_j``, increasing.
    directions : int
        ``D``.
    sample_spacing : float
        ``dt``.
    support_length : float
        The mean support ``mean((N_j - 1) dt)``: the length radiance scaling uses.
    vertical_scale : float
        The factor ``s`` on the heights of the analysis (one for the whole raster).
    landform_scale : float
        The relief scale of the landform taken out before the fits (0: none).
    detail_length : float
        The raster's detail length (0: not measured, the lengths given).
    """

    def __init__(self, arrays, *, scales, directions, sample_spacing, vertical_scale=1.0, channels=None,
                 channel_slices=None, landform_scale=0.0, detail=0.0):
        super().__init__(arrays)
        # every product of a tile side by side, as the tiles make them: the arrays are its slices
        self._channels, self._made, self._slices = channels, dict(arrays), dict(channel_slices or {})
        self.vertical_scale = float(vertical_scale)
        self.landform_scale = float(landform_scale)
        self.detail_length = float(detail)
        self.scales = tuple(scales)
        self.directions = int(directions)
        self.sample_spacing = float(sample_spacing)
        self.support_length = support_length(scales, sample_spacing)

    def channels_of(self, names):
        """``(channels, {name: slice})``: the tiles' channel array and where ``names`` lie in it, or ``None``.

        ``None`` when one of ``names`` is not the array :func:`relief_arrays` made
        (replaced since), so that readers never see stale values.
        """
        if self._channels is None or any(self.get(name) is not self._made.get(name) for name in names):
            return None
        return self._channels, {name: self._slices[name] for name in names}


@dataclass(frozen=True)
class ReliefJob:
    """The checked parameters of the analysis of a raster, tile by tile or whole (:func:`relief_job`).

    Small and picklable: dask sends it to the workers with every tile.
    """

    dx: float
    dy: float
    dt: float
    scales: tuple
    directions: int
    backend: str
    depth: tuple  # (rows, cols) of halo
    nodata: float | None
    vertical_scale: float
    combine: params.CombineParameters
    landform_scale: float = 0.0  # the relief scale of the landform taken out (0: none)
    detail: float = 0.0  # the raster's detail length (0: not measured, the lengths given)

    @property
    def support_length(self) -> float:
        """The length radiance scaling uses (:func:`pvrelief.combine.inputs.support_length`)."""
        return support_length(self.scales, self.dt)

    def run(self, height, valid=None) -> ReliefArrays:
        """The products of a NumPy height field analysed whole, now (no Dask): NumPy arrays, as :func:`relief_arrays`.

        ``height`` and ``valid`` as in :func:`relief_job` (the field the job was made for).
        """
        height = np.asarray(height)
        valid = np.ones(height.shape, np.uint8) if valid is None else np.asarray(valid)
        products = _relief_core(height, valid, self, 0, height.shape[0], 0, height.shape[1])
        return ReliefArrays(products, scales=self.scales, directions=self.directions, sample_spacing=self.dt,
                            vertical_scale=self.vertical_scale, landform_scale=self.landform_scale,
                            detail=self.detail)


def halo(*, scales, directions=params.DIRECTIONS, spacing=1.0, sample_spacing=None,
         landform_scale=0.0) -> tuple[int, int]:
    """Halo ``(rows, cols)`` of cells a tile needs around it: the largest tap offset plus one, plus the reach
    of the landform's filter (:func:`pvrelief.analysis.landform.reach`) when one is taken out.

    Examples
    --------
    >>> from pvrelief.tiled import halo
    >>> halo(scales=(9, 17), directions=4)
    (9, 9)
    """
    from pvrelief.analysis.grid_taps import support_margin

    scales = params.check_scales(scales)
    directions = params.check_directions(directions)
    dx, dy = check_spacing_pair(spacing)
    dt = min(dx, dy) if sample_spacing is None else _validate.check_positive_float(sample_spacing, "sample_spacing")
    mx, my = support_margin(directions, (scales[-1] - 1) // 2, dt, dx, dy)
    ry, rx = landform_reach(landform_scale, dx, dy) if landform_scale > 0 else (0, 0)
    return my + 1 + ry, mx + 1 + rx


def relief_arrays(
    height,
    *,
    spacing=1.0,
    valid=None,
    nodata=None,
    chunks=None,
    backend=params.BACKEND,
    analysis: params.AnalysisParameters | None = None,
    combination: params.CombineParameters | None = None,
    **parameters,
):
    """Analyse and combine a height field held as a dask array, tile by tile, lazily.

    The result equals ``pvrelief.combine(pvrelief.analyze(pvrelief.height_field(height, ...)))``
    to float32 precision, whatever the tiles: every tile is analysed with a halo
    of :func:`halo` cells (``dask.array.map_overlap``), and at the raster's edge
    samples beyond it are missing as in the single-piece analysis. Nothing is
    computed until the arrays are (``.compute()``, ``dask.array.store``,
    :func:`pvrelief.tiled.write_zarr` ...), on any dask scheduler: threads, or a
    ``dask.distributed`` cluster.

    Parameters
    ----------
    height : dask.array.Array, numpy.ndarray or xarray.DataArray
        2D heights, ``height[row, col]`` at ``x = col * dx``, ``y = row * dy``
        (row 0 at the smallest ``y``, as :func:`pvrelief.height_field`; flip a
        north-up raster with ``height[::-1]``). Heights and cell sizes in one unit.
    spacing : float or tuple of float, default: 1.0
        The cell size, or ``(dx, dy)``.
    valid : array_like, optional
        2D mask of the same shape (and chunks), 0 on missing cells. Their
        heights never enter a fit but must be finite (they enter the detailed
        normals of their neighbours, as in ``analyze``).
    nodata : float, optional
        Cells equal to it (and non-finite cells) are missing too; their heights
        are filled, per tile, with the nearest valid height.
    chunks : int or tuple, optional
        Rechunk ``height`` to these tiles first (a NumPy input defaults to 512).
        Tiles smaller than the halo are grown to it.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        As in :func:`pvrelief.analyze`; it runs on each worker (``"opencl"``:
        one context per worker process).
    analysis : pvrelief.params.AnalysisParameters, optional
        The analysis's parameters (``spacing`` there is the sample spacing
        ``dt``; default the smaller cell size; ``relief_scale`` is not used).
        The vertical scale is one value for the whole raster: ``"auto"`` reads
        the same lattice of sample cells as the single-piece analysis (one
        pass over the rows it touches), so tiles agree with it.
    combination : pvrelief.params.CombineParameters, optional
        The combination's; its feature filter cannot be ``"auto"`` (each tile
        would find thresholds of its own).
    **parameters
        Fields of either object (``scales=(9, 17)``, ``gamma=2``), replacing
        their values (:func:`pvrelief.params.parameters`).

    Returns
    -------
    ReliefArrays
        A dict of float32 dask arrays ``(rows, cols)`` or ``(rows, cols, c)``:
        ``relief_membership`` (3), ``relief_normal`` (3),
        ``relief_detail_normal`` (3), ``relief_curvature``,
        ``relief_mean_curvature``, ``relief_feature_curvature``,
        ``relief_visibility``, ``relief_height_fit``,
        ``relief_inflection_distance``, ``relief_alpha`` and
        ``relief_scale_weight`` (S), with attributes ``scales``,
        ``directions``, ``sample_spacing``, ``support_length`` and ``vertical_scale``. For an
        ``xarray.DataArray`` input, an ``xarray.Dataset`` with its coordinates
        (and those attributes in ``attrs``).

    Examples
    --------
    >>> import dask.array as da
    >>> import pvrelief.tiled
    >>> y, x = da.meshgrid(da.arange(96.0), da.arange(96.0), indexing="ij")
    >>> height = (0.5 * da.sin(x / 4)).rechunk(32)
    >>> out = pvrelief.tiled.relief_arrays(height, scales=(9, 17), directions=4, backend="numpy")
    >>> out["relief_membership"].shape, out["relief_membership"].chunksize
    ((96, 96, 3), (32, 32, 3))
    >>> bool((out["relief_visibility"].compute() <= 1).all())
    True
    """
    import dask.array as da

    xr_input = _xarray_input(height)
    if xr_input is not None:
        height = xr_input.data
    height = _as_dask(height, "height", chunks)
    if valid is None:
        valid = da.ones(height.shape, dtype=np.uint8, chunks=height.chunks)
    else:
        # chunks=None: from_array with height's chunks would fail on a wrong shape before the check
        valid = _as_dask(valid, "valid", None)
    job = relief_job(height, valid=valid, spacing=spacing, nodata=nodata, backend=backend, analysis=analysis,
                     combination=combination, **parameters)
    valid = valid.rechunk(height.chunks)
    depth = job.depth
    # tiles at least as large as the halo, so that one neighbour on each side is enough
    from dask.array.overlap import ensure_minimum_chunksize

    grown = tuple(ensure_minimum_chunksize(d, c) for d, c in zip(depth, height.chunks))
    if grown != height.chunks:
        height, valid = height.rechunk(grown), valid.rechunk(grown)

    n_channels = _n_channels(len(job.scales))
    stacked = da.map_overlap(
        _relief_tile,
        height,
        valid,
        depth={0: depth[0], 1: depth[1]},
        boundary="none",
        trim=False,  # _relief_tile returns the core of its tile itself
        new_axis=2,
        chunks=(height.chunks[0], height.chunks[1], (n_channels,)),
        dtype=np.float32,
        meta=np.empty((0, 0, 0), dtype=np.float32),
        job=job,
    )
    products, where, start = {}, {}, 0
    for array in arrays.TILED:
        c = array.n_components(len(job.scales))
        products[array.name] = stacked[:, :, start] if array.components == 1 else stacked[:, :, start : start + c]
        where[array.name], start = slice(start, start + c), start + c
    result = ReliefArrays(products, scales=job.scales, directions=job.directions, sample_spacing=job.dt,
                          vertical_scale=job.vertical_scale, channels=stacked, channel_slices=where,
                          landform_scale=job.landform_scale, detail=job.detail)
    if xr_input is not None:
        return _to_dataset(result, xr_input)
    return result


def tiled_combination(combination: params.CombineParameters, n_scales: int) -> params.CombineParameters:
    """``combination`` for ``n_scales`` scales, checked (``"auto"`` feature filters are resolved by
    :func:`relief_job`, once for the whole raster)."""
    return combination.for_scales(n_scales)


def relief_job(
    height,
    *,
    valid=None,
    spacing=1.0,
    nodata=None,
    backend=params.BACKEND,
    analysis: params.AnalysisParameters | None = None,
    combination: params.CombineParameters | None = None,
    **parameters,
) -> ReliefJob:
    """Check the parameters of :func:`relief_arrays` for a height field, and fix its vertical scale.

    ``height`` (and ``valid``) as a NumPy or dask array: ``"auto"`` reads their
    lattice of sample cells (:func:`pvrelief.analysis.vertical.grid_vertical_scale`).
    :meth:`ReliefJob.run` then analyses a NumPy field whole, without Dask.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.tiled.analysis import relief_job
    >>> height = np.add.outer(np.sin(np.arange(40) / 3), np.cos(np.arange(50) / 4))
    >>> job = relief_job(height, scales=(5, 9), directions=4, backend="numpy")
    >>> job.run(height)["relief_membership"].shape
    (40, 50, 3)
    """
    analysis, combination = params.parameters(analysis, combination, **parameters)
    directions, vertical_scale = analysis.directions, analysis.vertical_scale
    params.check_backend(backend)
    dx, dy = check_spacing_pair(spacing)
    if nodata is not None and (isinstance(nodata, bool) or not isinstance(nodata, (int, float, np.number))):
        raise TypeError(f"nodata must be a real number (NaN allowed) or None, got {nodata!r}")
    # the combination's own checks, run once here rather than on every worker
    checked = tiled_combination(combination, analysis.n_scales)
    height, valid = (a if a is None or hasattr(a, "dask") else np.asarray(a) for a in (height, valid))
    if height.ndim != 2 or min(height.shape) < 2:
        raise ValueError(f"height must be a 2D array of at least 2 x 2, got shape {height.shape}")
    if not np.issubdtype(height.dtype, np.number) or np.issubdtype(height.dtype, np.complexfloating):
        raise TypeError(f"height must hold real numbers, got dtype {height.dtype}")
    if valid is not None and valid.shape != height.shape:
        raise ValueError(f"valid must have the shape of height {height.shape}, got {valid.shape}")
    # analyze's bounds, before any work: float32 cell sizes, scales within the data, a tile's memory
    for cell in (dx, dy):
        params.check_spacing(cell, "spacing: the cell size")
    present = np.isfinite(height)  # the cells analyze would read (lazy on a dask array)
    if valid is not None:
        present &= valid != 0
    if nodata is not None:
        present &= height != nodata
    # one setting for the whole raster: its detail length and its landform's scale, as analyze chooses them
    detail = 0.0  # as analyze: measured for automatic lengths
    if analysis.scales is None and analysis.scale_lengths == "auto":
        detail = detail_length(height, present, dx, dy)
    side, extent = grid_side(height.shape, dx, dy), grid_extent(height.shape, dx, dy)
    scales, dt, lengths = resolve_scales(analysis, data_spacing=min(dx, dy), detail=detail, side=side)
    landform_scale = landform_scale_of(analysis, lengths)
    params.check_scales_extent(scales, dt, extent, given=analysis.scales_given_as)
    backend = resolve_backend(backend)
    depth = halo(scales=scales, directions=directions, spacing=(dx, dy), sample_spacing=dt,
                 landform_scale=landform_scale)
    # no halo beyond the raster: a raster narrower than its halo is one tile across
    depth = tuple(min(d, n - 1) for d, n in zip(depth, height.shape))
    tile = tuple(height.shape) if not hasattr(height, "dask") else tuple(
        min(n, max(max(chunks), d) + 2 * d) for n, chunks, d in zip(height.shape, height.chunks, depth))
    _validate.check_allocation(
        grid_analysis_bytes(tile, dx, dy, scales, directions, dt, float32=backend == "opencl"),
        f"the analysis of a tile of {tile[1]:,} x {tile[0]:,} cells at scales {', '.join(map(str, scales))} "
        f"in {directions} directions")

    if vertical_scale == "auto":  # one value for the whole raster, from the cells analyze would read
        from pvrelief.analysis.vertical import grid_vertical_scale

        if landform_scale > 0:  # of the heights the tiles fit: the raster's less its landform
            relief = _raster_relief(height, present, dx, dy, landform_scale, depth)
        else:
            relief = height
        vertical_scale = grid_vertical_scale(relief, present, dx, dy, scales, dt)
    job = ReliefJob(
        dx=dx, dy=dy, dt=dt, scales=scales, directions=directions, backend=backend, depth=depth,
        nodata=None if nodata is None else float(nodata), vertical_scale=vertical_scale, combine=checked,
        landform_scale=landform_scale, detail=detail,
    )  # fmt: skip
    if checked.feature_filter == "auto":  # one pair of thresholds for every tile: those of a sample of the raster
        job = replace(job, combine=replace(checked, feature_filter=_sampled_feature_filter(job, height, valid)))
    return job


#: The side of the window, in cells, whose analysis gives the thresholds of an "auto" feature filter in tiles.
_FILTER_SAMPLE = 512


def _sampled_feature_filter(job: ReliefJob, height, valid) -> tuple[float, float]:
    """The thresholds ``feature_filter="auto"`` gives the raster's central window (at most 512 x 512 cells
    and its halo): :func:`pvrelief.combine`'s quantiles, read on a sample so that all tiles share them."""
    bounds = []
    for n, depth in zip(height.shape, job.depth):
        side = min(n, _FILTER_SAMPLE)
        start = (n - side) // 2
        bounds.append((max(start - depth, 0), start, start + side, min(start + side + depth, n)))
    (r0, top, bottom, r1), (c0, left, right, c1) = bounds
    window = [np.asarray(a[r0:r1, c0:c1]) if a is not None else None for a in (height, valid)]
    if any(hasattr(a, "dask") for a in window if a is not None):
        import dask

        window = list(dask.compute(*window))
    h, v = window
    v = np.ones(h.shape, np.uint8) if v is None else v
    data = _core_analysis(h, v, job, top - r0, bottom - r0, left - c0, right - c0)[0]
    return prepare(data, job.backend).auto_feature_filter(data)


def _raster_relief(height, present, dx, dy, landform_scale, depth):
    """The heights the fits see (:func:`pvrelief.analysis.landform.fitted_heights`), for the whole raster:
    NumPy now, or dask (lazy, tile by tile)."""
    def relief(h, p):
        h = np.asarray(h, dtype=np.float64)
        p = np.asarray(p, dtype=bool)
        filled = fill_nearest(h, ~p) if p.any() and not p.all() else np.where(p, h, 0.0)
        return fitted_heights(filled, p, dx, dy, landform_scale=landform_scale)

    if not hasattr(height, "dask"):
        return relief(np.asarray(height), np.asarray(present))
    import dask.array as da
    from dask.array.overlap import ensure_minimum_chunksize

    grown = tuple(ensure_minimum_chunksize(d, c) for d, c in zip(depth, height.chunks))
    height, present = height.rechunk(grown), present.rechunk(grown)
    return da.map_overlap(relief, height, present, depth=depth, boundary="none", dtype=np.float64)


def _n_channels(n_scales):
    return sum(array.n_components(n_scales) for array in arrays.TILED)


def _relief_tile(height, valid, *, job: ReliefJob, block_info=None):
    """Relief products ``(rows, cols, channels)`` of the core of one extended tile."""
    (row, col), (n_rows, n_cols) = block_info[0]["chunk-location"], block_info[0]["num-chunks"]
    # boundary="none": the tile was extended only towards its neighbours
    top, left = (job.depth[0] if row > 0 else 0), (job.depth[1] if col > 0 else 0)
    bottom = height.shape[0] - (job.depth[0] if row < n_rows - 1 else 0)
    right = height.shape[1] - (job.depth[1] if col < n_cols - 1 else 0)
    products = _relief_core(height, valid, job, top, bottom, left, right)
    out = np.empty((bottom - top, right - left, _n_channels(len(job.scales))), dtype=np.float32)
    start = 0
    for name, values in products.items():  # in the order of arrays.TILED
        c = 1 if values.ndim == 2 else values.shape[2]
        out[:, :, start : start + c] = values.reshape(*out.shape[:2], c)
        start += c
    return out


def _relief_core(height, valid, job: ReliefJob, top, bottom, left, right) -> dict:
    """Relief products (float32 ``(rows, cols[, c])``, :data:`arrays.TILED`) of the core ``[top, bottom) x
    [left, right)`` of a field.

    The cells around the core are samples only: the fits, the normals and the
    combination are made for the core's cells alone, straight from arrays (no
    dataset, nothing cached between tiles).
    """
    data, relief, present = _core_analysis(height, valid, job, top, bottom, left, right)
    S, shape = len(job.scales), (bottom - top, right - left)
    combined = prepare(data, job.backend).combine(job.combine, data)
    del data

    products = {}
    for array in arrays.TILED:
        if array.name == "relief_detail_normal":
            values = _core_normals(relief, present, job, top, bottom, left, right)
        else:
            values = combined[array.name]
        c = array.n_components(S)
        products[array.name] = np.asarray(values, dtype=np.float32).reshape(shape if c == 1 else (*shape, c))
    return products


def _core_analysis(height, valid, job: ReliefJob, top, bottom, left, right):
    """The fits of the core of a field as an :class:`~pvrelief.combine.inputs.Analysis`, with the heights they
    fit (the field's, filled, less their landform: the detailed normals are theirs) and its cells with data."""
    h = np.asarray(height, dtype=np.float64)
    present = np.isfinite(h)
    if job.nodata is not None:
        present &= h != job.nodata
    if not present.all():  # heights of masked cells are kept: they enter the normals, as in analyze
        h = fill_nearest(h, ~present) if present.any() else np.zeros_like(h)
    present &= np.asarray(valid) != 0
    # the halo holds the filters' reach: the values of the whole raster
    relief = fitted_heights(h, present, job.dx, job.dy, landform_scale=job.landform_scale)
    n = (bottom - top) * (right - left)
    fit_grid = (analysis_opencl if job.backend == "opencl" else analysis_reference).fit_grid
    fits = fit_grid(ReliefGrid(relief * job.vertical_scale, present, job.dx, job.dy), job.scales, job.directions,
                    job.dt, window=(slice(top, bottom), slice(left, right)))
    frame, base = np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32)
    frame[:, 0] = base[:, 2] = 1.0  # a height field's frame and base normal, as analyze gives them
    fits = np.asarray(fits.reshape(n, -1), dtype=np.float32)  # as analyze stores them (a no-op on OpenCL)
    data = Analysis(fits, frame, base, job.directions, job.scales, half_supports(job.scales, job.dt),
                    key=None, owners=(), vertical_scale=job.vertical_scale)
    return data, relief, present


def _core_normals(relief, present, job, top, bottom, left, right):
    """The detailed normals of the core ``[top, bottom) x [left, right)`` of the relief (the heights less their
    landform), from it and one cell more where there is."""
    r0, c0 = max(top - 1, 0), max(left - 1, 0)
    rows, cols = slice(r0, bottom + 1), slice(c0, right + 1)
    normals = grid_normals(relief[rows, cols], job.dx, job.dy, present[rows, cols])
    return normals[top - r0 : top - r0 + bottom - top, left - c0 : left - c0 + right - left]


def _as_dask(array, name, chunks):
    import dask.array as da

    if isinstance(array, da.Array):
        out = array if chunks is None else array.rechunk(chunks)
    else:
        values = np.asarray(array)
        out = da.from_array(values, chunks=512 if chunks is None else chunks)
    if out.ndim != 2 or min(out.shape) < 2:
        raise ValueError(f"{name} must be a 2D array of at least 2 x 2, got shape {out.shape}")
    return out


def _xarray_input(height):
    xr = sys.modules.get("xarray")  # a DataArray implies xarray is imported: no import (it is slow) otherwise
    if xr is not None and isinstance(height, xr.DataArray):
        if height.ndim != 2:
            raise ValueError(f"height must be a 2D DataArray, got dims {height.dims}")
        return height
    return None


def _to_dataset(result: ReliefArrays, template):
    import xarray as xr

    y, x = template.dims
    variables = {}
    for name, values in result.items():
        dims = (y, x) if values.ndim == 2 else (y, x, f"{name}_component")
        variables[name] = (dims, values)
    attrs = {
        "relief_scale_lengths": [(n - 1) * result.sample_spacing for n in result.scales],
        "relief_scales": list(result.scales),
        "relief_landform_scale": result.landform_scale,
        "relief_detail_length": result.detail_length,
        "relief_directions": result.directions,
        "relief_spacing": result.sample_spacing,
        "relief_support_length": result.support_length,
        "relief_vertical_scale": result.vertical_scale,
    }
    return xr.Dataset(variables, coords=template.coords, attrs=attrs)
