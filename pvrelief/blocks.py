"""A mesh analysed and combined block by block, a height field band by band: their fits never whole in memory.

``pvrelief render`` and ``pvrelief analyze`` without ``--fits`` need the
combined arrays, not the fits (``D * S * 5`` floats a point, 480 bytes with the
defaults: 4 GB for a scan of 8.6 million vertices). :func:`relief_blocks` fits
the vertices a block at a time (:data:`pvrelief.analysis.api.MESH_BLOCK`) and
combines each block before the next, so that the fits held at once are a
block's, whatever the size of the scan.

The combination is the same, point for point, as that of the whole analysis
(:func:`pvrelief.combine`): it is a function of each point's fits, but for the
thresholds of the automatic feature filter, which are quantiles over the
points of :func:`pvrelief.combine.reference.filter_sample` (all of them up to
:data:`pvrelief.params.FEATURE_FILTER_SAMPLE`, else a fixed sample). Those
points are fitted first, their thresholds found, and their fits kept for their
blocks: no vertex is fitted twice.

:func:`relief_bands` does the same for a height field on OpenCL, a band of
rows at a time (:data:`GRID_BAND` cells). Its sample is whole rows
(:func:`pvrelief.combine.reference.filter_strips`): those are fitted first,
for the thresholds, then every band once (the fits of 1000 x 1000 cells are
480 MB whole).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pvrelief import params
from pvrelief._opencl import aligned_empty
from pvrelief._progress import progress as reporter
from pvrelief.analysis import opencl
from pvrelief.analysis.api import MESH_BLOCK, plan_analysis, valid_fits, warn_if_mostly_invalid
from pvrelief.combine.api import prepare, record_combination
from pvrelief.combine.inputs import Analysis, half_supports
from pvrelief.combine.reference import auto_feature_filter, filter_sample, filter_strips, samples_every_point

__all__ = ["relief_bands", "relief_blocks"]

#: Cells per band of a height field analysed and combined band by band (:func:`relief_bands`), about: whole rows
#: (63 MB of fits at the defaults; in process, bands of half the size took TM1 0.06 s more, for twice the launches).
GRID_BAND = 1 << 17


def relief_blocks(dataset, analysis: params.AnalysisParameters, combination: params.CombineParameters, *,
                  backend=params.BACKEND, progress_bar=False, progress=None, own=False, block=MESH_BLOCK):
    """Analyse and combine a relief mesh block by block: the combined dataset, without ``relief_fits``.

    The result is :func:`pvrelief.combine` of :func:`pvrelief.analyze` of
    ``dataset`` (the same arrays, point for point), less the fits.

    Parameters
    ----------
    dataset : pyvista.PolyData
        A relief mesh (``relief_height``; see the README's input contract).
    analysis, combination : pvrelief.params.AnalysisParameters, pvrelief.params.CombineParameters
        The parameters of the analysis and of the combination.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
    progress_bar : bool, default: False
        Show a progress bar over the vertices.
    progress : callable, optional
        Called as ``progress(done, total)`` as the vertices are fitted.
    own : bool, default: False
        ``dataset`` is the caller's own intermediate (a decomposition made for
        this call): the result shares its points and cells instead of copying them.
    block : int
        Vertices per block.

    Returns
    -------
    pyvista.PolyData

    Examples
    --------
    >>> import pyvista as pv
    >>> import pvrelief
    >>> from pvrelief.blocks import relief_blocks
    >>> from pvrelief.params import AnalysisParameters, CombineParameters
    >>> relief = pvrelief.decompose(pv.Sphere(theta_resolution=40, phi_resolution=40), scale=0.1)
    >>> out = relief_blocks(relief, AnalysisParameters(scales=(9, 15), directions=4), CombineParameters(),
    ...                     block=500)
    >>> "relief_membership" in out.point_data, "relief_fits" in out.point_data
    (True, False)
    """
    plan = plan_analysis(dataset, analysis, backend=backend, whole=False)
    if plan.grid:
        raise TypeError("relief_blocks analyses meshes; a height field goes through pvrelief.analyze")
    backend = "opencl" if plan.fits_of is opencl else "numpy"
    checked = combination.for_scales(len(plan.scales))
    n = len(plan.relief.valid)
    # what the combination reads, and the output arrays
    frame = np.asarray(plan.frame, dtype=np.float32)
    base_normal = np.asarray(plan.base_normal, dtype=np.float32)
    relief, frame64 = plan.relief, plan.frame
    light = dataclasses.replace(relief, points=None, topology=None, height=None, base_normal=None, detail_normal=None)
    plan = dataclasses.replace(plan, relief=light, frame=frame, base_normal=base_normal,
                               detail_normal=np.asarray(plan.detail_normal, dtype=np.float32))
    if plan.fits_of is opencl:  # the walks copy what they need, letting the float64 arrays go one after another
        holder = [frame64]
        del frame64
        walks = opencl.MeshWalks(relief, holder, plan.scales, plan.directions, plan.dt, consume=True)
    else:
        walks = plan.fits_of.MeshWalks(relief, frame64, plan.scales, plan.directions, plan.dt)
        del frame64
    del relief, light
    half = half_supports(plan.scales, plan.dt)
    block = max(int(block), 1)

    def analysis_of(fits, rows):
        fits = np.ascontiguousarray(fits.reshape(len(fits), -1), dtype=np.float32)  # as relief_fits holds them
        return Analysis(fits, frame[rows], base_normal[rows], plan.directions, tuple(plan.scales), half, key=None,
                        owners=(), vertical_scale=plan.vertical_scale)

    outputs = {}
    counted = [0, 0]
    order = walks.order  # the walks' own order: near vertices together (OpenCL)
    with reporter(n, "relief analysis", bar=progress_bar, callback=progress) as bar:
        place = np.full(n, -1, dtype=np.int32)  # each vertex's place in the sample, -1 outside it
        sample_fits = None
        if checked.feature_filter == "auto":  # its thresholds first, from the points they are read on
            sample = filter_sample(n)
            if len(sample) == n:  # every point (quantiles care for no order): in the blocks' order, whose fits
                sample = order  # are then runs of the sample's
            place[sample] = np.arange(len(sample), dtype=np.int32)
            sample_fits = walks.fit(sample, progress=bar)
            data = analysis_of(sample_fits, sample)
            checked = dataclasses.replace(checked, feature_filter=prepare(data, backend).auto_feature_filter(data))
            del data, sample
        for start in range(0, n, block):
            vertices = order[start:start + block]
            known = place[vertices]
            fitted = known >= 0
            if len(known) and known[0] >= 0 and np.array_equal(known, np.arange(known[0], known[0] + len(known))):
                fits = sample_fits[known[0]:known[0] + len(known)]  # a run of the sample's fits: no copy
            elif fitted.any():  # the sample's fits in this block are made already
                fits = np.empty((len(vertices), *sample_fits.shape[1:]), dtype=sample_fits.dtype)
                fits[fitted] = sample_fits[known[fitted]]
                if not fitted.all():
                    fits[~fitted] = walks.fit(vertices[~fitted], progress=bar)
            else:
                fits = walks.fit(vertices, progress=bar)
            done, total = valid_fits(fits)
            counted[0] += done
            counted[1] += total
            data = analysis_of(fits, vertices)
            del fits
            combined = prepare(data, backend).combine(checked, data)
            del data
            for name, values in combined.items():
                if name not in outputs:
                    outputs[name] = np.empty((n, *values.shape[1:]), dtype=values.dtype)
                outputs[name][vertices] = values
        del sample_fits, walks
    warn_if_mostly_invalid(None, plan.relief, plan.scales, plan.dt, counted=tuple(counted))
    output = plan.output(dataset, deep=not own)
    plan.record(output)
    record_combination(output, outputs, checked)
    return output


def relief_bands(dataset, analysis: params.AnalysisParameters, combination: params.CombineParameters, *,
                 progress_bar=False, progress=None, band=GRID_BAND):
    """Analyse and combine a height field a band of rows at a time, with OpenCL: the combined dataset, without
    ``relief_fits``.

    The result is :func:`pvrelief.combine` of :func:`pvrelief.analyze` of
    ``dataset`` (the same arrays, cell for cell: every cell is fitted by the
    same kernel whatever its band), less the fits, which are held a band at a
    time (480 bytes a cell with the defaults: 480 MB for 1000 x 1000 cells
    whole). The thresholds of an ``"auto"`` feature filter are quantiles over
    the cells of :func:`pvrelief.combine.reference.filter_sample`, whole rows
    spread over the raster: a first pass fits those rows alone and reads them,
    and the second fits every band once to combine it. A raster of at most
    :data:`pvrelief.params.FEATURE_FILTER_SAMPLE` cells, whose sample is every
    cell, is fitted once, in one band.

    Parameters
    ----------
    dataset : pyvista.ImageData
        A height field (``relief_height``).
    analysis, combination : pvrelief.params.AnalysisParameters, pvrelief.params.CombineParameters
        The parameters of the analysis and of the combination.
    progress_bar : bool, default: False
        Show a progress bar over the cells.
    progress : callable, optional
        Called as ``progress(done, total)`` as the bands are fitted.
    band : int
        Cells per band, about (whole rows, at least one).

    Returns
    -------
    pyvista.ImageData

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> from pvrelief.blocks import relief_bands
    >>> from pvrelief.params import AnalysisParameters, CombineParameters
    >>> y, x = np.mgrid[0:48, 0:48] * 0.1
    >>> grid = pvrelief.height_field(0.2 * np.sin(3 * x) * np.cos(2 * y), spacing=0.1)
    >>> out = relief_bands(grid, AnalysisParameters(scales=(9, 15), directions=4),
    ...                    CombineParameters(feature_filter="auto"), band=500)
    >>> "relief_membership" in out.point_data, "relief_fits" in out.point_data
    (True, False)
    """
    plan = plan_analysis(dataset, analysis, backend="opencl", whole=False)
    if not plan.grid:
        raise TypeError("relief_bands analyses height fields; a mesh goes through relief_blocks")
    checked = combination.for_scales(len(plan.scales))
    ny, nx = plan.relief.shape
    n = ny * nx
    frame = np.asarray(plan.frame, dtype=np.float32)
    base_normal = np.asarray(plan.base_normal, dtype=np.float32)
    fitter = opencl.GridFits(plan.relief, plan.scales, plan.directions, plan.dt)
    half = half_supports(plan.scales, plan.dt)
    auto = checked.feature_filter == "auto"
    sampled = auto and not samples_every_point(n)  # else its sample is every cell: one band, fitted once
    rows_per_band = max(1, int(band) // nx) if sampled or not auto else ny
    bands = [(first, min(first + rows_per_band, ny)) for first in range(0, ny, rows_per_band)]
    per_cell = plan.directions * len(plan.scales) * 5
    buffer = np.empty(min(rows_per_band, ny) * nx * per_cell, dtype=np.float32)
    # the sample's strips of rows, in pieces of at most a band, packed into groups that a band's buffer holds
    pieces = [(first, min(first + rows_per_band, stop)) for start, stop in (filter_strips(ny, nx) if sampled else [])
              for first in range(start, stop, rows_per_band)]
    groups = []
    for first, stop in pieces:
        if not groups or sum(b - a for a, b in groups[-1]) + stop - first > rows_per_band:
            groups.append([])
        groups[-1].append((first, stop))

    def analysis_of(fits, cells):  # the combination's view of fits (as relief_fits holds them) of some cells
        return Analysis(fits, frame[cells], base_normal[cells], plan.directions, tuple(plan.scales), half, key=None,
                        owners=(), vertical_scale=plan.vertical_scale)

    def fitted(rows):  # a band's fits, the combination's view of them, and how many are valid
        cells, window = slice(rows[0] * nx, rows[1] * nx), (slice(*rows), slice(0, nx))
        fits = fitter.fit(window, out=buffer)
        return analysis_of(fits.reshape(len(fits), -1), cells), cells, fitter.count_valid(fits, window)

    def measures(group):  # the filter's measures of a group of strips, fitted one after another into the buffer
        cells = np.concatenate([np.arange(first * nx, stop * nx) for first, stop in group])
        for (first, stop), start in zip(group, np.cumsum([0] + [stop - first for first, stop in group])):
            fitter.fit((slice(first, stop), slice(0, nx)), out=buffer[start * nx * per_cell :])
            bar.update((stop - first) * nx)
        data = analysis_of(buffer[: len(cells) * per_cell].reshape(len(cells), -1), cells)
        return prepare(data, "opencl").filter_measures(data, np.arange(len(cells)))

    outputs = {}
    counted = [0, 0]
    kept = None  # a raster fitted whole for its thresholds: those fits, combined at once
    sample_cells = n if auto and not sampled else nx * sum(stop - first for first, stop in pieces)
    with reporter(n + sample_cells, "relief analysis", bar=progress_bar, callback=progress) as bar:
        if auto:  # its thresholds first, from the rows of its sample (filter_sample) alone
            if sampled:
                measure, weight = (np.concatenate(parts) for parts in zip(*map(measures, groups)))
            else:
                kept = fitted(bands[0])
                measure, weight = prepare(kept[0], "opencl").filter_measures(kept[0], np.arange(n))
                bar.update(n)
            thresholds = auto_feature_filter(measure, weight, plan.directions)
            checked = dataclasses.replace(checked, feature_filter=thresholds)
            del measure, weight
        combined = None  # the combination's output buffer, reused band after band
        for rows in bands:
            data, cells, (done, total) = kept if kept is not None else fitted(rows)
            counted[0] += done
            counted[1] += total
            prepared = prepare(data, "opencl")
            if combined is None:  # the first band is the largest
                combined = aligned_empty(prepared.size)
            for name, values in prepared.combine(checked, data, out=combined).items():
                if name not in outputs:
                    outputs[name] = np.empty((n, *values.shape[1:]), dtype=values.dtype)
                outputs[name][cells] = values
            bar.update(cells.stop - cells.start)
    warn_if_mostly_invalid(None, plan.relief, plan.scales, plan.dt, counted=tuple(counted))
    output = plan.output(dataset)
    plan.record(output)
    record_combination(output, outputs, checked)
    return output
