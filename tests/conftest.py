"""Shared fixtures: backends, small analytic surfaces."""

from __future__ import annotations

import os

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief._opencl import opencl_available

pv.OFF_SCREEN = True

BACKENDS = ["numpy", pytest.param("opencl", marks=pytest.mark.skipif(not opencl_available(), reason="no OpenCL"))]


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param


def planar_mesh(n_side=30, *, jitter=0.3, holes=(), seed=0):
    """An irregular triangulation of [0, 1]^2 (jittered grid, Delaunay), optionally with round holes."""
    rng = np.random.default_rng(seed)
    step = 1.0 / (n_side - 1)
    y, x = np.mgrid[0:n_side, 0:n_side] * step
    xy = np.c_[x.ravel(), y.ravel()]
    inner = (xy > step / 2).all(axis=1) & (xy < 1 - step / 2).all(axis=1)
    xy[inner] += rng.uniform(-jitter, jitter, size=(inner.sum(), 2)) * step
    points = np.c_[xy, np.zeros(len(xy))]
    mesh = pv.PolyData(points).delaunay_2d()
    for cx, cy, r in holes:
        centres = mesh.cell_centers().points
        keep = np.hypot(centres[:, 0] - cx, centres[:, 1] - cy) > r
        mesh = mesh.extract_cells(np.flatnonzero(keep)).extract_surface(algorithm="dataset_surface")
    return mesh.clean()


def normalised(fits, scales, dt):
    """Fits ``(n, D, S, 5)`` with u_p scaled by (s_j / 2)^p: comparable across scales, in height units."""
    half = (np.asarray(scales) - 1) / 2 * dt
    factors = np.stack([half**p for p in range(4)] + [np.ones_like(half)], axis=-1)
    return fits * factors


def fits_of(result):
    """The ``relief_fits`` array of an analysis, reshaped to ``(n, D, S, 5)``."""
    D = int(result.field_data["relief_directions"][0])
    S = len(result.field_data["relief_scales"])
    return np.asarray(result.point_data["relief_fits"]).reshape(result.n_points, D, S, 5)


def bust():
    """A tall lumpy box (a bust): up z, its face (more surface) on -y."""
    box = pv.Box(bounds=(-1, 1, -1.5, 1.5, -3, 3), level=30).triangulate()
    x, y, z = box.points.T
    front = y < -1.499
    y[front] += 0.15 * (1 + np.sin(10 * x[front]) * np.sin(10 * z[front]))
    box.points = np.c_[x, y, z]
    return box


@pytest.fixture(scope="module")
def bust_relief():
    mesh = pvrelief.decompose(bust(), scale=0.3)
    # without the feature filter: every bump's curvature is there to be shown (the exports' and pages' checks)
    return pvrelief.combine(pvrelief.analyze(mesh, scales=(7, 11), directions=4, backend="numpy"), feature_filter=None)


def headless_env(env=None):
    """The environment of a subprocess without a display (and with ``env`` added)."""
    env = {**os.environ, **(env or {})}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    env.pop("VTK_DEFAULT_OPENGL_WINDOW", None)
    return env
