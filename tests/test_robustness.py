"""Random small meshes with holes, degenerate, duplicate-point and non-manifold triangles."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
from conftest import BACKENDS, fits_of
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pvrelief


@st.composite
def awkward_meshes(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n_points = draw(st.integers(4, 40))
    points = rng.uniform(-1, 1, size=(n_points, 3)) * [1, 1, draw(st.sampled_from([0.0, 0.1, 1.0]))]
    if draw(st.booleans()):  # duplicate points
        points[rng.integers(0, n_points, 3)] = points[0]
    mesh = pv.PolyData(points).delaunay_2d() if draw(st.booleans()) else pv.PolyData(points)
    triangles = (np.asarray(mesh.regular_faces).reshape(-1, 3) if mesh.n_cells and mesh.is_all_triangles
                 else np.empty((0, 3), int))
    extra = rng.integers(0, n_points, size=(draw(st.integers(1, 12)), 3))  # random, often non-manifold
    if draw(st.booleans()):
        extra[0] = [0, 0, 1]  # a degenerate triangle
    triangles = np.r_[triangles, extra]
    if len(triangles) > 3 and draw(st.booleans()):  # a hole
        triangles = np.delete(triangles, rng.integers(0, len(triangles), 2), axis=0)
    mesh = pv.PolyData.from_regular_faces(points, triangles)
    mesh.point_data["relief_height"] = rng.normal(scale=0.05, size=n_points)
    return mesh


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.filterwarnings("ignore:only .* of the fits are valid")  # tiny random meshes: expected
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mesh=awkward_meshes(), directions=st.integers(1, 5))
def test_awkward_meshes_never_crash_and_give_finite_fits_or_invalid_marks(backend, mesh, directions):
    edges = mesh.extract_all_edges()
    if not (edges.compute_cell_sizes(length=True, area=False, volume=False)["Length"] > 0).any():
        with pytest.raises(ValueError, match="spacing"):  # nothing to derive a sample spacing from
            pvrelief.analyze(mesh, scales=(5, 9), directions=directions, backend=backend)
        return
    result = pvrelief.analyze(mesh, scales=(5, 9), directions=directions, backend=backend)
    fits = fits_of(result)
    invalid = np.isnan(fits)
    # a fit is either wholly valid and finite, or wholly marked invalid
    assert (invalid.all(axis=-1) == invalid.any(axis=-1)).all()
    assert np.isfinite(fits[~invalid]).all()
    eta = fits[..., 4][~invalid[..., 4]]
    assert ((eta >= 0) & (eta <= 1 + 1e-5)).all()
