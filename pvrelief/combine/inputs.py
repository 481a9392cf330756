"""The analysis that :func:`pvrelief.combine` reads, checked and gathered from a dataset."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvrelief import params
from pvrelief.grids import is_dataset, is_image


@dataclass
class Analysis:
    """The arrays of an analysis and what the cache knows it by."""

    fits: np.ndarray  # (n, D * S * 5)
    frame: np.ndarray  # (n, 3)
    base_normal: np.ndarray  # (n, 3)
    n_directions: int
    scales: tuple[int, ...]
    half_support: np.ndarray  # (S,) float64
    key: tuple
    owners: tuple  # the VTK arrays behind the key
    vertical_scale: float = 1.0  # s: the fits are those of s * relief_height (docs/math.md 6.1)
    row_length: int | None = None  # a height field's columns (its filter sample is whole rows); None: a mesh


def _field_value(dataset, name):
    if name not in dataset.field_data:
        raise ValueError(f"analysis has no field array {name!r}: pass the result of pvrelief.analyze()")
    return np.asarray(dataset.field_data[name]).ravel()


def _point_array(dataset, name, components):
    if name not in dataset.point_data:
        raise ValueError(f"analysis has no point array {name!r}: pass the result of pvrelief.analyze()")
    values = dataset.point_data[name]
    expected = (dataset.n_points, components)
    if values.shape != expected:
        raise ValueError(f"point array {name!r} must have shape {expected}, got {values.shape}")
    if not np.issubdtype(values.dtype, np.floating):
        raise TypeError(f"point array {name!r} must be floating point, got dtype {values.dtype}")
    return values


def half_supports(scales, spacing) -> np.ndarray:
    """``K_j dt`` per scale, ``K_j = (N_j - 1) // 2``: the fit of scale ``j`` uses ``t`` in ``[-K_j dt, K_j dt]``."""
    return np.array([(s - 1) // 2 for s in scales], dtype=np.float64) * float(spacing)


def support_length(scales, spacing) -> float:
    """The mean support ``mean((N_j - 1) dt)`` of the scales: the length of radiance scaling (docs/math.md 5)."""
    return float(np.mean((np.asarray(scales, dtype=np.float64) - 1.0) * float(spacing)))


def read_analysis(analysis) -> Analysis:
    """Check ``analysis`` (the result of :func:`pvrelief.analyze`) and gather its arrays."""
    if not is_dataset(analysis):
        raise TypeError(f"analysis must be a pyvista.DataSet returned by pvrelief.analyze(), got {type(analysis)}")
    if "relief_fits" not in analysis.point_data:
        raise ValueError("analysis has no point array 'relief_fits': pass the result of pvrelief.analyze()")
    scales = _field_value(analysis, "relief_scales")
    directions = _field_value(analysis, "relief_directions")
    spacing = _field_value(analysis, "relief_spacing")
    # the checks of pvrelief.analyze's own arguments: a tampered file fails as a bad argument would
    if scales.size == 0 or not np.all(np.isfinite(scales)) or np.any(scales != np.round(scales)) \
            or np.any(np.diff(scales) <= 0):
        raise ValueError(f"field array 'relief_scales' must hold increasing sample counts, got {scales}")
    try:
        params.check_scales([int(s) for s in scales])
    except ValueError as error:
        raise ValueError(f"field array 'relief_scales': {error}") from None
    if directions.size != 1 or not np.isfinite(directions[0]) or directions[0] != np.round(directions[0]) \
            or directions[0] < 1:
        raise ValueError(f"field array 'relief_directions' must hold one whole count >= 1, got {directions}")
    if spacing.size != 1 or not np.isfinite(spacing[0]) or spacing[0] <= 0:
        raise ValueError(f"field array 'relief_spacing' must hold one positive length, got {spacing}")
    params.check_spacing(float(spacing[0]), "field array 'relief_spacing'")
    if "relief_vertical_scale" in analysis.field_data:  # analyses saved before it existed: 1
        vertical_scale = _field_value(analysis, "relief_vertical_scale")
        if vertical_scale.size != 1 or not np.isfinite(vertical_scale[0]) or vertical_scale[0] <= 0:
            raise ValueError(f"field array 'relief_vertical_scale' must hold one positive number, got {vertical_scale}")
        vertical_scale = float(vertical_scale[0])
    else:
        vertical_scale = 1.0
    scales = tuple(int(s) for s in scales)
    n_directions = int(directions[0])
    fits = _point_array(analysis, "relief_fits", n_directions * len(scales) * 5)
    frame = _point_array(analysis, "relief_frame", 3)
    base_normal = _point_array(analysis, "relief_base_normal", 3)
    half_support = half_supports(scales, float(spacing[0]))

    point_data = analysis.GetPointData()
    owners = tuple(point_data.GetArray(name) for name in ("relief_fits", "relief_frame", "relief_base_normal"))
    key = (
        tuple((a.__array_interface__["data"][0], a.shape, a.dtype.str) for a in (fits, frame, base_normal)),
        tuple(owner.GetMTime() for owner in owners),
        scales,
        n_directions,
        float(spacing[0]),
        vertical_scale,
    )
    row_length = int(analysis.dimensions[0]) if is_image(analysis) else None
    return Analysis(fits, frame, base_normal, n_directions, scales, half_support, key, owners, vertical_scale,
                    row_length)
