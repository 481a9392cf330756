"""pvrelief.workflow.relief: the one path from a dataset to the combined arrays, with one progress callback."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import workflow


def grid():
    y, x = np.mgrid[0:24, 0:24] * 0.1
    return pvrelief.height_field(0.2 * np.sin(2 * x) * np.cos(y), spacing=0.1)


def test_relief_is_analyze_then_combine(backend):
    out = workflow.relief(grid(), scales=(5, 9), directions=4, backend=backend, gamma=2.0, beta=0.5)
    expected = pvrelief.combine(pvrelief.analyze(grid(), scales=(5, 9), directions=4, backend=backend), gamma=2.0,
                                beta=0.5, backend=backend)
    for array in pvrelief.arrays.COMBINED:
        np.testing.assert_array_equal(out[array.name], expected[array.name])


def test_without_fits_the_same_combination_and_no_cached_preparation(backend):
    from pvrelief.combine import api

    api.clear_cache()
    kept = workflow.relief(grid(), scales=(5, 9), directions=4, backend=backend)
    assert "relief_fits" in kept.point_data and len(api._cache) == 1
    api.clear_cache()
    dropped = workflow.relief(grid(), scales=(5, 9), directions=4, backend=backend, keep_fits=False)
    assert "relief_fits" not in dropped.point_data
    assert len(api._cache) == 0  # the preparation went with the fits
    for array in pvrelief.arrays.COMBINED:
        np.testing.assert_array_equal(dropped[array.name], kept[array.name])
    # a saved analysis passed in keeps its own fits
    again = workflow.relief(kept, keep_fits=False, backend=backend)
    assert "relief_fits" not in again.point_data and "relief_fits" in kept.point_data


def test_stages_and_progress():
    data = grid()
    assert workflow.stages(data) == ("analyze", "combine")
    seen = []
    out = workflow.relief(data, scales=(5,), directions=2, backend="numpy",
                          progress=lambda done, total: seen.append((done, total)))
    assert {total for _, total in seen} == {2}
    done = [d for d, _ in seen]
    assert done == sorted(done) and done[0] <= 1 and done[-1] == 2
    # an analysis is only combined again, with its own scales
    assert workflow.stages(out) == ("combine",)
    seen.clear()
    again = workflow.relief(out, scales=(35, 55, 75), gamma=3.0, backend="numpy",
                            progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1.0, 1)]
    np.testing.assert_array_equal(again["relief_fits"], out["relief_fits"])
    assert float(again.field_data["relief_gamma"][0]) == 3.0


def test_a_mesh_without_heights_is_decomposed():
    mesh = pvrelief.datasets.load_tablet(resolution=(48, 24), detailed=True)
    assert workflow.stages(mesh) == workflow.STAGES
    seen = []
    out = workflow.relief(mesh, relief_scale=5.0, scales=(5,), directions=2, backend="numpy",
                          progress=lambda done, total: seen.append(done))
    assert {"relief_height", "relief_fits", "relief_membership"} <= set(out.point_data.keys())
    assert seen[-1] == 3 and any(0 < d < 1 for d in seen) and any(1 < d < 2 for d in seen)
    assert "relief_height" not in mesh.point_data  # the caller's mesh is untouched


def test_bad_combination_parameters_fail_before_the_analysis(monkeypatch):
    monkeypatch.setattr(workflow, "analyze_with", lambda *a, **k: pytest.fail("analysed before checking"))
    with pytest.raises(ValueError, match="one weight per scale"):
        workflow.relief(grid(), scales=(5, 9), scale_weights=(1, 1, 1))
    with pytest.raises(TypeError, match="progress"):
        workflow.relief(grid(), progress="yes")


def test_a_surface_without_relief_at_its_tessellation_is_not_magnified_into_features():
    """A tessellated sphere's "relief" is its facets (1e-4 of an edge): the automatic vertical scale would
    magnify it 1e5 times into convexities and concavities. It is analysed at vertical scale 1 instead, with a
    warning; a sphere with real bumps is still magnified and shows them."""
    smooth = pv.Sphere(theta_resolution=60, phi_resolution=60)
    with pytest.warns(RuntimeWarning, match=r"next to no relief \(its RMS is [0-9.]+e-0[5-9] of an edge length\) at "
                                            r"its tessellation"):
        out = workflow.relief(smooth, directions=4, backend="numpy")
    assert float(out.field_data["relief_vertical_scale"][0]) == 1.0
    assert np.abs(out["relief_membership"][:, 1] - 1.0).max() < 0.05  # inflection everywhere: no colour
    bumpy = smooth.copy()
    bumpy.points *= (1 + 0.04 * np.prod(np.sin(30 * smooth.points), axis=1))[:, None]  # bumps 4 edges across
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out = workflow.relief(bumpy, directions=4, backend="numpy")
    assert float(out.field_data["relief_vertical_scale"][0]) > 1.0
    assert (out["relief_membership"][:, [0, 2]] > 0.5).any(axis=1).mean() > 0.05
    # a vertical scale given is the caller's
    out = workflow.relief(smooth, directions=4, backend="numpy", vertical_scale=50.0)
    assert float(out.field_data["relief_vertical_scale"][0]) == 50.0


@pytest.mark.parametrize("dataset", [None, np.zeros((8, 8)), pv.MultiBlock([pv.Sphere()])])
def test_anything_but_a_surface_or_a_height_field_is_a_type_error(dataset):
    with pytest.raises(TypeError, match="dataset must be a pyvista.PolyData or pyvista.ImageData"):
        workflow.relief(dataset)


def test_a_grid_of_numpy_arrays_takes_every_path_of_the_workflow(tmp_path):
    """The command's pvrelief.grids.Grid (a raster read without VTK) runs the bands; the other paths (fits kept, the
    NumPy backend) take its pyvista.ImageData, with the same arrays as the raster read as one."""
    from pvrelief.grids import Grid
    from pvrelief.io import read, read_grid

    path = tmp_path / "dem.npy"
    y, x = np.mgrid[0:40, 0:50] * 0.5
    np.save(path, np.sin(x) * np.cos(0.7 * y))
    options = {"scales": (5, 9), "directions": 4}
    for keep_fits, backend in ((True, "auto"), (False, "numpy"), (True, "numpy")):
        expected = pvrelief.workflow.relief(read(path), keep_fits=keep_fits, backend=backend, **options)
        result = pvrelief.workflow.relief(read_grid(path), keep_fits=keep_fits, backend=backend, **options)
        assert isinstance(result, pv.ImageData) and not isinstance(result, Grid)
        np.testing.assert_array_equal(result["relief_membership"], expected["relief_membership"])
        assert ("relief_fits" in result.point_data) == keep_fits
