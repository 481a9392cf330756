"""pvrelief.workflow.relief: the one path from a dataset to the combined arrays, with one progress callback."""

from __future__ import annotations

import numpy as np
import pytest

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
