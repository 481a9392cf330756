"""Scales as lengths: the lengths of the fits chosen from the data, and the sample counts that realise them.

A scale is a length along the surface, the full length ``L`` of a slice: the
fits at that scale take ``N = L / dt + 1`` samples, ``dt`` apart. Given as
lengths, the scales mean the same relief whatever the sampling: the same
surface at twice the density is fitted over the same lengths with twice the
samples; with the automatic lengths of a height field, with the same samples,
as its spacing is a share of the detail length too (docs/math.md 6.6).

The automatic lengths (``scale_lengths="auto"``) come from something the
sampling does not change:

- a height field: its *detail length* (:func:`detail_length`), the width of
  the narrowest relief the raster carries, measured from its content, so that
  a DEM resampled to finer cells keeps its lengths;
- a mesh: its bounding-box diagonal (as the decomposition's relief scale).

Examples
--------
>>> from pvrelief.analysis.scales import sample_counts
>>> sample_counts((2.0, 4.0, 8.0), 0.25)
(9, 17, 33)
"""

from __future__ import annotations

import warnings

import numpy as np

from pvrelief import params
from pvrelief._sparse import pool

#: The side of the windows :func:`detail_length` reads, in cells, and the most windows it reads.
_WINDOW = 256
_WINDOWS = 3  # per axis: 9 windows at most, spread over the raster
#: The share of the relief's curvature energy that lies in features wider than the detail length.
_DETAIL_QUANTILE = 0.9


def sample_counts(lengths, dt) -> tuple[int, ...]:
    """Odd sample counts ``N >= 5``, increasing, whose slices ``(N - 1) dt`` are nearest ``lengths``."""
    counts = []
    for length in lengths:
        n = max(5, 2 * int(round(length / (2 * dt))) + 1)
        if counts and n <= counts[-1]:  # two lengths within a sample of each other stay two scales
            n = counts[-1] + 2
        counts.append(n)
    return tuple(counts)


def detail_length(height, valid, dx: float, dy: float) -> float:
    """The width of the narrowest relief a height field carries, in its length unit.

    Measured from the power spectrum of the heights, on up to nine windows of
    256 x 256 cells spread over the raster (the same windows whether
    ``height`` is a NumPy or a dask array, so the tiles of a raster share one
    value): the half wavelength below which lie only 10% of the relief's
    curvature energy (``|f|^4`` times the power). On a raster with detail at
    its cells (a LiDAR DEM, a scan) it is about a cell; on the same raster
    resampled to finer cells (a smooth interpolation), about the same length,
    as no detail was added. Windows with less than 90% of data are skipped;
    with none left, the cell size.
    """
    ny, nx = height.shape
    w = min(_WINDOW, ny, nx)
    if w < 16:
        return float(min(dx, dy))
    rows = np.unique(np.linspace(0, ny - w, _WINDOWS).round().astype(int))
    cols = np.unique(np.linspace(0, nx - w, _WINDOWS).round().astype(int))
    windows = [(r, c) for r in rows for c in cols]
    parts = [height[r:r + w, c:c + w] for r, c in windows]
    masks = [None if valid is None else valid[r:r + w, c:c + w] for r, c in windows]
    if any(hasattr(part, "dask") for part in parts + masks):
        import dask

        parts, masks = dask.compute(parts, masks)
    fy, fx = np.meshgrid(np.fft.fftfreq(w, dy), np.fft.fftfreq(w, dx), indexing="ij")
    frequency = np.hypot(fx, fy)  # cycles per length unit
    taper = np.outer(np.hanning(w), np.hanning(w))
    yy, xx = (axis.ravel() / w for axis in np.mgrid[0:w, 0:w])
    plane = np.column_stack([np.ones(w * w), yy, xx])

    def power(window):  # the window's power spectrum, None where it has too little data
        part, mask = window
        z = np.asarray(part, dtype=np.float64)
        present = np.isfinite(z) if mask is None else np.isfinite(z) & (np.asarray(mask) != 0)
        if present.mean() < 0.9:
            return None
        z = np.where(present, z, np.nanmean(np.where(present, z, np.nan)))
        coefficients, *_ = np.linalg.lstsq(plane, z.ravel(), rcond=None)
        z = z - (plane @ coefficients).reshape(w, w)  # the window's tilt is no relief
        return np.abs(np.fft.fft2(z * taper)) ** 2

    energy = np.zeros((w, w))
    for spectrum in pool().map(power, zip(parts, masks)):  # on every core; summed in the windows' order
        if spectrum is not None:
            energy += spectrum
    curvature = (energy * frequency**4).ravel()
    if not curvature.sum() > 0:
        return float(min(dx, dy))
    order = np.argsort(frequency.ravel())
    cumulative = np.cumsum(curvature[order])
    f = frequency.ravel()[order][np.searchsorted(cumulative, _DETAIL_QUANTILE * cumulative[-1])]
    return float(0.5 / f) if f > 0 else float(min(dx, dy))


def mesh_reference(points) -> float:
    """A mesh's reference length: its bounding-box diagonal."""
    return float(np.linalg.norm(np.ptp(np.asarray(points, dtype=np.float64), axis=0)))


def auto_lengths(*, detail=None, diagonal=None) -> tuple[float, ...]:
    """The automatic scale lengths: multiples of a height field's ``detail`` length or fractions of a mesh's
    bounding-box ``diagonal``."""
    if detail is not None:
        return tuple(float(k * detail) for k in params.GRID_SCALE_MULTIPLES)
    return tuple(float(k * diagonal) for k in params.MESH_SCALE_FRACTIONS)


def resolve(parameters: params.AnalysisParameters, *, data_spacing: float, detail=None, diagonal=None,
            side=None):
    """The sample counts, the sample spacing and the lengths they realise: ``(scales, dt, lengths)``.

    ``data_spacing`` is the data's own spacing (a grid's smaller cell, half a
    mesh's mean edge): the sample spacing unless ``parameters.spacing`` is
    given, or unless the lengths are automatic from a height field's
    ``detail``: its samples are then
    :data:`pvrelief.params.GRID_SPACING_PER_DETAIL` detail lengths apart
    where that is wider than a cell, so that the raster resampled finer is
    fitted with the same samples, not only over the same lengths (a raster
    whose shorter ``side`` is less than
    :data:`pvrelief.params.SIDES_PER_AUTO_LENGTH` times the longest gets both
    shrunk alike, never below a cell: else most fits would be lopsided).
    Sample counts given as ``parameters.scales`` are kept (their lengths
    follow); lengths (given, or automatic) get the counts that realise them,
    the spacing widened where the largest would need more than
    :data:`pvrelief.params.MAX_AUTO_SAMPLES` samples (finer samples than that
    only cost time: a fit of so many samples is smooth).
    """
    dt = data_spacing if parameters.spacing is None else parameters.spacing
    if parameters.scales is not None:
        scales = parameters.scales
        return scales, dt, tuple((n - 1) * dt for n in scales)
    lengths = parameters.scale_lengths
    if lengths == "auto":
        lengths = auto_lengths(detail=detail, diagonal=diagonal)
        # a height field's samples a share of its detail length apart: the same counts at any sampling
        per_detail = params.GRID_SPACING_PER_DETAIL * detail if detail and parameters.spacing is None else 0.0
        longest = None if side is None else side / params.SIDES_PER_AUTO_LENGTH
        if longest is not None and lengths[-1] > longest:  # a small or smooth raster: slices well within it
            per_detail *= longest / lengths[-1]
            lengths = tuple(length * longest / lengths[-1] for length in lengths)
        dt = max(dt, per_detail)
    if parameters.spacing is None:
        dt = max(dt, lengths[-1] / (params.MAX_AUTO_SAMPLES - 1))
    scales = params.check_scales(sample_counts(lengths, dt))
    realised = tuple((n - 1) * dt for n in scales)
    if parameters.scale_lengths != "auto" and any(r > 1.5 * length for r, length in zip(realised, lengths)):
        warnings.warn(f"scale_lengths ({', '.join(f'{v:.4g}' for v in lengths)}) are analysed at "
                      f"({', '.join(f'{v:.4g}' for v in realised)}): a slice holds at least 5 samples, "
                      f"{dt:.4g} apart here; give longer lengths, or a smaller spacing", RuntimeWarning, stacklevel=5)
    return scales, dt, realised
