"""The public ``analyze`` filter."""

from __future__ import annotations

import numpy as np

from pvrelief._validate import BACKENDS, check_choice, check_positive_float, check_positive_int, check_scales
from pvrelief.analysis import opencl as ocl
from pvrelief.analysis.inputs import ReliefGrid, prepare, tangent_frame


def analyze(dataset, *, scales=(35, 55, 75), directions=8, spacing=None, backend="auto", progress_bar=False):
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
    scales : sequence of int, default: (35, 55, 75)
        Sample counts ``N_j`` (odd, >= 5). Scale ``j`` covers an arc length of
        ``(N_j - 1) * spacing`` centred on each point.
    directions : int, default: 8
        Number of slicing directions ``D`` over half a turn.
    spacing : float, optional
        Distance ``dt`` between samples. Default: half the mean edge length of a
        mesh, the (smaller) cell size of a grid.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        ``"auto"`` uses OpenCL when a device is available (``PYOPENCL_CTX`` picks
        it) and falls back to the NumPy reference with a warning.
    progress_bar : bool, default: False
        Show a progress bar.

    Returns
    -------
    pyvista.PolyData or pyvista.ImageData
        A copy of ``dataset`` with the point arrays ``relief_fits``
        ``(n, directions * len(scales) * 5)`` float32, laid out
        ``[direction][scale][u0, u1, u2, u3, eta]`` (invalid fits are five NaN:
        fewer than 4 samples, a singular system, or a slice cut by a border or
        hole so that its nearer side reaches less than half as far as the other),
        ``relief_frame``, ``relief_base_normal``, ``relief_detail_normal`` and the
        field data ``relief_scales``, ``relief_directions``, ``relief_spacing``.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> y, x = np.mgrid[0:64, 0:64] * 0.1
    >>> grid = pvrelief.height_field(0.2 * np.sin(x), spacing=0.1)
    >>> result = pvrelief.analyze(grid, scales=(9, 15), directions=4)
    >>> result.point_data["relief_fits"].shape
    (4096, 40)
    """
    scales = check_scales(scales)
    directions = check_positive_int(directions, "directions")
    check_choice(backend, "backend", BACKENDS)
    if not isinstance(progress_bar, bool):
        raise TypeError(f"progress_bar must be a bool, got {progress_bar!r}")
    relief = prepare(dataset)
    if spacing is None:
        dt = min(relief.dx, relief.dy) if isinstance(relief, ReliefGrid) else relief.mean_edge_length / 2
        if not dt > 0:
            raise ValueError("spacing cannot be derived from a mesh whose edges all have zero length; pass spacing=")
    else:
        dt = check_positive_float(spacing, "spacing")
    backend = ocl.resolve_backend(backend)

    if isinstance(relief, ReliefGrid):
        n = relief.height.size
        base_normal = np.tile([0.0, 0.0, 1.0], (n, 1))
        frame = np.tile([1.0, 0.0, 0.0], (n, 1))
        detail_normal = grid_normals(relief).reshape(-1, 3)
        if backend == "opencl":
            from pvrelief.analysis.fit_opencl import fit_grid
        else:
            from pvrelief.analysis.reference import fit_grid
        fits = fit_grid(relief, scales, directions, dt, progress_bar=progress_bar)
        output = dataset.copy(deep=True)
    else:
        base_normal, detail_normal = relief.base_normal, relief.detail_normal
        frame = tangent_frame(base_normal)
        if backend == "opencl":
            from pvrelief.analysis.fit_opencl import fit_mesh
        else:
            from pvrelief.analysis.reference import fit_mesh
        fits = fit_mesh(relief, frame, scales, directions, dt, progress_bar=progress_bar)
        output = dataset.copy(deep=True)
        if not dataset.is_all_triangles or dataset.n_lines or dataset.n_verts:
            output = relief.surface.copy()
            output.point_data.update(dataset.point_data)
    output.point_data["relief_fits"] = np.ascontiguousarray(fits.reshape(len(fits), -1), dtype=np.float32)
    output.point_data["relief_frame"] = frame.astype(np.float32)
    output.point_data["relief_base_normal"] = base_normal.astype(np.float32)
    output.point_data["relief_detail_normal"] = detail_normal.astype(np.float32)
    output.field_data["relief_scales"] = np.asarray(scales, dtype=np.int32)
    output.field_data["relief_directions"] = np.asarray([directions], dtype=np.int32)
    output.field_data["relief_spacing"] = np.asarray([dt], dtype=np.float64)
    return output


def grid_normals(grid: ReliefGrid) -> np.ndarray:
    """Unit normals ``(ny, nx, 3)`` of the height field.

    Central differences; one-sided ones at the grid's edge and next to a missing
    cell (``grid.valid`` False), whose height is a fill, not data; 0 along an
    axis where neither neighbour is there.
    """
    gx = _slope(grid.height, grid.valid, 1, grid.dx)
    gy = _slope(grid.height, grid.valid, 0, grid.dy)
    normals = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def _slope(height, valid, axis, step):
    """Derivative along ``axis`` from the neighbours that are present (see :func:`grid_normals`)."""
    h, ok = np.moveaxis(height, axis, 0), np.moveaxis(valid, axis, 0)
    forward = np.zeros_like(h)
    forward[:-1] = (h[1:] - h[:-1]) / step
    has_forward = np.zeros_like(ok)
    has_forward[:-1] = ok[1:] & ok[:-1]
    backward = np.zeros_like(h)
    backward[1:] = forward[:-1]
    has_backward = np.zeros_like(ok)
    has_backward[1:] = has_forward[:-1]
    both = has_forward & has_backward
    slope = np.where(both, 0.5 * (forward + backward), np.where(has_forward, forward, np.where(has_backward,
                                                                                                backward, 0.0)))
    return np.moveaxis(slope, 0, axis)


__all__ = ["analyze"]
