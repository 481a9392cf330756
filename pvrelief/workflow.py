"""The one workflow: decompose if needed, analyze if needed, combine.

Every entry point runs a dataset through :func:`relief`: the ``pvrelief``
command, the viewer's session, :class:`pvrelief.ReliefFilter`,
:func:`pvrelief.add_relief` / :func:`pvrelief.screenshot` and each tile of
:mod:`pvrelief.tiled`. So a dataset is prepared the same way, with the same
defaults (:mod:`pvrelief.params`) and checks, whichever door it came in by.

Progress is one callback, ``progress(done, total)``, counted in stages:
``total`` is the number of stages that run (:func:`stages`) and ``done``
goes from 0 to ``total`` (``1.5`` of 3: half-way through the second). A tqdm
bar, a web page or a VTK algorithm's ``UpdateProgress(done / total)`` can
each listen.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from pvrelief import params
from pvrelief._memory import release
from pvrelief._opencl import device_variant, opencl_available, resolve_backend, warm_up
from pvrelief._progress import check_progress, staged
from pvrelief.analysis.api import analyze_with, valid_fits
from pvrelief.analysis.inputs import check_dataset_type, relief_per_edge
from pvrelief.blocks import relief_bands, relief_blocks
from pvrelief.combine.api import combine_with, combined, prepare
from pvrelief.combine.inputs import read_analysis
from pvrelief.combine.opencl import build_options as combine_options
from pvrelief.decompose import decompose
from pvrelief.grids import Grid, is_image, is_polydata

#: The stages of :func:`relief`, in order.
STAGES = ("decompose", "analyze", "combine")


def stages(dataset) -> tuple[str, ...]:
    """The stages :func:`relief` runs on ``dataset``: ``decompose`` without heights, ``analyze`` without fits.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> from pvrelief.workflow import stages
    >>> stages(pvrelief.height_field(np.zeros((8, 8))))
    ('analyze', 'combine')
    """
    data = dataset.point_data
    if "relief_fits" in data:
        return ("combine",)
    if "relief_height" in data:
        return ("analyze", "combine")
    return STAGES


def relief(
    dataset,
    *,
    analysis: params.AnalysisParameters | None = None,
    combination: params.CombineParameters | None = None,
    backend=params.BACKEND,
    progress=None,
    progress_bar=False,
    keep_fits=True,
    **parameters,
):
    """Decompose (a mesh without ``relief_height``), analyze (a dataset without fits) and combine.

    A dataset that already carries ``relief_fits`` (a saved analysis, or the
    result of an earlier call) is only combined: its analysis parameters are
    its own, and the analysis parameters given are not used. Combining again
    with other parameters is cheap (the combination caches its preparation).
    A ``relief_scale`` for a mesh that holds ``relief_height`` already (no
    decomposition to make) is refused (``ValueError``); for a height field it is
    the scale of the landform taken out (:func:`pvrelief.analyze`).

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A detailed mesh, a relief dataset (``relief_height``), or an analysis;
        or a list holding it, which is emptied: when the list held the only
        reference, a large scan is freed as soon as it is decomposed.
    analysis : pvrelief.params.AnalysisParameters, optional
        The decomposition's and the analysis's parameters (default: the defaults).
    combination : pvrelief.params.CombineParameters, optional
        The combination's (default: the defaults).
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        The backend of the analysis and of the combination.
    progress : callable, optional
        Called as ``progress(done, total)``, in stages (see the module's docstring).
    progress_bar : bool, default: False
        Show the progress bars of the decomposition and of the analysis.
    keep_fits : bool, default: True
        Keep ``relief_fits`` in the result, to combine it again. ``False``
        drops them once combined, and the combination's cached preparation
        with them: what a single picture needs, in less memory (on a
        1000 x 1000 raster with the defaults, about 900 MB less). A mesh is
        then analysed and combined block by block, a height field band by
        band on OpenCL (:mod:`pvrelief.blocks`): their fits are never whole
        in memory.
    **parameters
        Fields of either object, e.g. ``scales=(9, 15)`` or ``gamma=2``
        (:func:`pvrelief.params.parameters`): they replace the objects' values.

    Returns
    -------
    pyvista.DataSet
        The combined dataset: what :func:`pvrelief.combine` returns, with the
        analysis arrays (so that it can be combined again; without
        ``relief_fits`` when ``keep_fits`` is ``False``).

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> y, x = np.mgrid[0:32, 0:32] * 0.1
    >>> grid = pvrelief.height_field(0.2 * np.sin(x), spacing=0.1)
    >>> seen = []
    >>> out = pvrelief.workflow.relief(grid, scales=(9,), directions=4, backend="numpy",
    ...                                progress=lambda done, total: seen.append((done, total)))
    >>> seen[-1], "relief_membership" in out.point_data
    ((2.0, 2), True)
    """
    if isinstance(dataset, list):
        if len(dataset) != 1:
            raise TypeError(f"dataset must be a dataset or a list holding one, got a list of {len(dataset)}")
        dataset = dataset.pop()
    check_dataset_type(dataset)
    check_progress(progress, progress_bar)
    params.check_backend(backend)
    analysis, combination = params.parameters(analysis, combination, **parameters)
    todo = stages(dataset)
    if "decompose" in todo and is_image(dataset):  # decompose splits surfaces only
        raise ValueError(f"an image ({dataset.dimensions[0]} x {dataset.dimensions[1]} x {dataset.dimensions[2]} "
                         f"points) without a relief_height point array: a height field needs one "
                         f"(pvrelief.height_field(array) makes it)")
    if analysis.relief_scale is not None and todo == ("analyze", "combine") and not is_image(dataset):
        raise ValueError(f"relief_scale {analysis.relief_scale:g}: the dataset is already split into base and relief "
                         f"(it holds relief_height: a decomposed mesh); relief_scale only applies to a mesh that "
                         f"pvrelief.decompose splits and to a height field (its landform)")
    if todo != ("combine",):  # bad combination parameters fail before the long stages
        combination.for_scales(analysis.n_scales)
    else:
        _warn_if_stored_fits_invalid(dataset)
    n = len(todo)
    if "analyze" in todo and backend != "numpy":  # the device and the combination's kernels, found meanwhile
        warm_up(lambda: [("combine.cl", combine_options(analysis.directions, analysis.n_scales,
                                                        device_variant().lanes))])
    banded = is_image(dataset) and "analyze" in todo and not keep_fits \
        and (backend == "opencl" or (backend == "auto" and opencl_available()))
    if isinstance(dataset, Grid) and not banded:  # only the bands run on a grid of NumPy arrays (pvrelief.grids)
        dataset = dataset.to_pyvista()
    if "decompose" in todo:
        dataset = decompose(dataset, scale=analysis.relief_scale, progress_bar=progress_bar,
                            progress=staged(progress, todo.index("decompose"), n))
        release()  # the decomposition's temporaries, before the analysis's
        analysis = _smooth_surface_unmagnified(dataset, analysis)
    if "analyze" in todo and not keep_fits and is_polydata(dataset):  # a block of fits at a time
        result = relief_blocks(dataset, analysis, combination, backend=backend, progress_bar=progress_bar,
                               progress=staged(progress, todo.index("analyze"), n), own="decompose" in todo)
        release()
        if progress is not None:
            progress(float(n), n)
        return result
    if banded:  # a height field on OpenCL: a band of rows at a time, its fits never whole in memory
        result = relief_bands(dataset, analysis, combination, progress_bar=progress_bar,
                              progress=staged(progress, todo.index("analyze"), n))
        if progress is not None:
            progress(float(n), n)
        return result
    if "analyze" in todo:
        dataset = analyze_with(dataset, analysis, backend=backend, progress_bar=progress_bar,
                               progress=staged(progress, todo.index("analyze"), n))
    if keep_fits or "analyze" not in todo:
        result = combine_with(dataset, combination, backend=backend)
        if not keep_fits:  # the last reference to them, unless the caller's: the cache forgets them when deleted
            result.point_data.remove("relief_fits")
    else:
        result = _combine_once(dataset, combination, backend=backend)
    if progress is not None:
        progress(float(n), n)
    return result


def _smooth_surface_unmagnified(relief, analysis: params.AnalysisParameters) -> params.AnalysisParameters:
    """``analysis`` at vertical scale 1 for a decomposed surface without relief at its tessellation
    (:data:`pvrelief.params.SMOOTH_RELIEF_PER_EDGE`), with a warning; else as it is."""
    if analysis.vertical_scale != "auto":
        return analysis
    ratio = relief_per_edge(relief)
    if ratio >= params.SMOOTH_RELIEF_PER_EDGE:
        return analysis
    amount = "no relief" if ratio == 0 else f"next to no relief (its RMS is {ratio:.2g} of an edge length)"
    warnings.warn(f"the surface has {amount} at its tessellation: its facets are analysed as they are, at vertical "
                  f"scale 1, not magnified into features (give vertical_scale= to magnify them)", RuntimeWarning,
                  stacklevel=3)
    return dataclasses.replace(analysis, vertical_scale=1.0)


def _warn_if_stored_fits_invalid(analysis) -> None:
    """Warn, as the analysis does, when fewer than half of a saved analysis's fits are valid (read on at most
    :data:`_FITS_CHECKED` of its points, evenly spread: every combination of the viewer's sliders comes here)."""
    fits = np.asarray(analysis.point_data["relief_fits"])
    if fits.ndim != 2 or fits.shape[1] % 5:  # (read_analysis refuses it, with its reason)
        return
    valid, total = valid_fits(fits[:: max(1, len(fits) // _FITS_CHECKED)].reshape(-1, 5))
    if valid < 0.5 * total:
        warnings.warn(f"only {100 * valid / total:.1f}% of the stored fits (relief_fits) are valid: the picture shows "
                      f"little relief (analyse the relief dataset again, with shorter scale lengths if its slices "
                      f"reach past its borders)", stacklevel=3)


#: The points of a saved analysis whose fits :func:`_warn_if_stored_fits_invalid` reads, at most (about).
_FITS_CHECKED = 1 << 16


def _combine_once(analysis, combination, *, backend):
    """``combine`` an analysis of our own whose fits are not kept: not cached (nothing combines it again)."""
    data = read_analysis(analysis)
    checked = combination.for_scales(len(data.scales))
    analysis.point_data.remove("relief_fits")  # read in place through data, dropped with it
    return combined(analysis, prepare(data, resolve_backend(backend)), checked, data)
