"""The per-cell shading of :func:`pvrelief.tiled.relief_arrays`' products, block by block on Dask.

The shading itself is :class:`pvrelief.shading.cells.CellShader`'s: this
module maps it over the tiles.
"""

from __future__ import annotations

import numpy as np

from pvrelief import _validate, arrays, params
from pvrelief.shading.cells import SHADING_INPUTS, CellShader
from pvrelief.shading.styles import check_style
from pvrelief.tiled.analysis import ReliefArrays


def shade(products, *, style=params.STYLE, support_length=None, backend=params.BACKEND, **shader_params):
    """Shade the ``relief_*`` dask arrays of :func:`pvrelief.tiled.relief_arrays`: a lazy RGB uint8 raster.

    NumPy products (:meth:`pvrelief.tiled.ReliefJob.run`) are shaded at once, into a NumPy picture.

    Parameters
    ----------
    products : ReliefArrays or dict of dask.array.Array
        The result of :func:`pvrelief.tiled.relief_arrays` (or of :meth:`~pvrelief.tiled.ReliefJob.run`).
    style : str, default: "combined"
        See :func:`shade_cells`.
    support_length : float, optional
        Default: ``products.support_length``.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        Where the lit-sphere styles are shaded (see :meth:`pvrelief.shading.cells.CellShader.picture`): on
        OpenCL the same picture to one level, in float32.
    **shader_params
        ``lambda_``, ``enhancement``, ``base_color``, ``litspheres``, ``light`` (see :func:`shade_cells`).

    Returns
    -------
    dask.array.Array
        ``(rows, cols, 3)`` uint8, chunked as the products, in the products' row order
        (a NumPy array for NumPy products).

    Examples
    --------
    >>> import dask.array as da
    >>> import pvrelief.tiled
    >>> height = 0.5 * da.sin(da.arange(64.0) / 3)[None, :] * da.ones((48, 1), chunks=16)
    >>> relief = pvrelief.tiled.relief_arrays(height.rechunk(16), scales=(9,), directions=4, backend="numpy")
    >>> image = pvrelief.tiled.shade(relief, style="features")
    >>> image.shape, image.dtype.name
    ((48, 64, 3), 'uint8')
    """
    check_style(style)
    _validate.check_choice(backend, "backend", params.BACKENDS)
    if support_length is None:
        support_length = getattr(products, "support_length", None)
        if support_length is None:
            raise ValueError("support_length is needed when products is not the result of relief_arrays")
    support_length = _validate.check_positive_float(support_length, "support_length")
    missing = [name for name in SHADING_INPUTS if name not in products]
    if missing:
        raise ValueError(f"products lacks {', '.join(missing)}: pass the result of pvrelief.tiled.relief_arrays")
    if shader_params.get("litspheres"):
        from pvrelief.shading.litspheres import load_litsphere

        shader_params["litspheres"] = {k: load_litsphere(v, f"litspheres[{k!r}]")
                                       for k, v in shader_params["litspheres"].items()}
    # every parameter checked here, once, rather than on the workers
    shader = CellShader(style=style, support_length=support_length, **shader_params)
    if not any(hasattr(products[name], "dask") for name in SHADING_INPUTS):  # in memory: shaded now
        return shader.picture({name: np.asarray(products[name]) for name in SHADING_INPUTS}, backend=backend)
    import dask.array as da

    found = products.channels_of(SHADING_INPUTS) if isinstance(products, ReliefArrays) else None
    if found is not None:  # the products of relief_arrays: shaded from its tiles' channels, no copy, no rechunk
        stacked, where = found
    else:
        inputs = [products[name] if products[name].ndim == 3 else products[name][..., None] for name in SHADING_INPUTS]
        stacked = da.concatenate(inputs, axis=2).rechunk({2: -1})
        where, start = {}, 0
        for name in SHADING_INPUTS:  # the channels as stacked here
            c = arrays.ARRAYS[name].components
            where[name], start = slice(start, start + c), start + c
    channels = {name: (where[name].start if arrays.ARRAYS[name].components == 1 else where[name])
                for name in SHADING_INPUTS}
    return stacked.map_blocks(
        _shade_block, dtype=np.uint8, chunks=stacked.chunks[:2] + ((3,),),
        meta=np.empty((0, 0, 0), np.uint8), shader=shader, channels=channels, backend=backend,
    )  # fmt: skip


def _shade_block(block, *, shader, channels, backend):
    return shader.picture({name: block[..., channel] for name, channel in channels.items()}, backend=backend)
