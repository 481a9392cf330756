"""pvrelief.params: one default and one check per parameter, whatever the entry point."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import pvrelief
from pvrelief import params


def defaults(function):
    return {name: p.default for name, p in inspect.signature(function).parameters.items()
            if p.default is not inspect.Parameter.empty}


EXPECTED = {
    "scales": params.SCALES, "directions": params.DIRECTIONS, "backend": params.BACKEND,
    "scale_weights": params.SCALE_WEIGHTS, "feature_filter": params.FEATURE_FILTER, "gamma": params.GAMMA,
    "beta": params.BETA, "style": params.STYLE, "lambda_": params.LAMBDA, "enhancement": params.ENHANCEMENT,
    "base_color": params.BASE_COLOR, "light": params.LIGHT,
}


def entry_points():
    from pvrelief.shading import api as shading
    from pvrelief.shading import georeferenced
    from pvrelief.viewer import app, session

    out = [pvrelief.analyze, pvrelief.combine, pvrelief.workflow.relief, shading.add_relief, shading.screenshot,
           shading.plot, session.ReliefSession.__init__, app.serve, app.show, georeferenced.shade_height_field,
           georeferenced.write_picture]
    try:
        import pvrelief.tiled as tiled
    except ImportError:  # the dask extra
        return out
    return out + [tiled.relief_arrays, tiled.halo, tiled.shade, tiled.shade_cells]


@pytest.mark.parametrize("function", entry_points(), ids=lambda f: f.__qualname__)
def test_signature_defaults_are_the_params(function):
    from pvrelief.shading import api as shading

    expected = EXPECTED
    if function in (shading.screenshot, shading.plot):
        # VTK pictures keep VTK's light kit unless a light is given (as `pvrelief render --light`);
        # the per-cell shading of rasters has no lights but its one, params.LIGHT.
        expected = dict(EXPECTED, light=None)
    found = {k: v for k, v in defaults(function).items() if k in expected}
    assert found == {k: expected[k] for k in found}


def test_filter_and_viewer_start_from_the_same_defaults():
    from pvrelief.viewer.session import ReliefSession

    relief = pvrelief.ReliefFilter()
    assert (relief.scales, relief.directions, relief.backend, relief.gamma, relief.beta) == (
        params.SCALES, params.DIRECTIONS, params.BACKEND, params.GAMMA, params.BETA)
    session = ReliefSession(pvrelief.height_field(np.zeros((8, 8))))
    for name in ("style", "lambda_", "enhancement", "gamma", "beta", "feature_filter"):
        assert session.params[name] == EXPECTED[name], name


def test_cli_defaults_are_the_params():
    from pvrelief import cli

    parser = cli.build_parser()
    for argv in (["render", "x.ply"], ["render-raster", "x.tif", "-o", "y.tif"]):
        args = parser.parse_args(argv)
        for name in ("directions", "backend", "gamma", "beta", "style", "lambda_", "enhancement",
                     "scale_weights", "feature_filter"):
            assert getattr(args, name) == EXPECTED[name], (argv[0], name)
        assert args.scales is params.SCALES is None and args.scale_lengths == params.SCALE_LENGTHS


@pytest.mark.parametrize(
    "value, error, match",
    [((1, 1), ValueError, "one weight per scale"), ((1, -1, 1), ValueError, ">= 0"), (1.0, TypeError, "sequence"),
     ((1, np.inf, 1), ValueError, "finite"), ((1, 1e7, 1), ValueError, "<= 1e")],
)
def test_scale_weights_check(value, error, match):
    with pytest.raises(error, match=match):
        params.check_scale_weights(value, 3)


@pytest.mark.parametrize(
    "value, error, match",
    [((0.5, 0.1), ValueError, "low <= high"), ((-0.1, 0.2), ValueError, ">= 0"), ("ab", TypeError, "pair"),
     ((0.1, np.nan), ValueError, "finite")],
)
def test_feature_filter_check_is_the_same_everywhere(value, error, match):
    from pvrelief.viewer.session import ReliefSession

    with pytest.raises(error, match=match):
        params.check_feature_filter(value)
    with pytest.raises(error, match=match):
        pvrelief.ReliefFilter().SetFeatureFilter(value)
    analysis = pvrelief.analyze(pvrelief.height_field(np.zeros((8, 8))), scales=(5,), directions=2, backend="numpy")
    with pytest.raises(error, match=match):
        pvrelief.combine(analysis, feature_filter=value, backend="numpy")
    with pytest.raises(error, match=match):
        ReliefSession(analysis).set_params(feature_filter=value)


@pytest.mark.parametrize(
    "light, error",
    [((315, -10), ValueError), ((315, 91), ValueError), ((np.nan, 45), ValueError), ((315, np.inf), ValueError),
     ("45", TypeError), ((315, 45, 0), TypeError), (45, TypeError), ((315, "high"), TypeError)],
)
def test_light_check_is_the_same_for_vtk_pictures_and_per_cell_shading(light, error):
    tiled = pytest.importorskip("pvrelief.tiled")
    grid = pvrelief.height_field(np.zeros((8, 8)))
    cell = {"relief_membership": np.array([[0.0, 1.0, 0.0]]), "relief_alpha": np.zeros(1),
            "relief_visibility": np.ones(1), "relief_curvature": np.zeros(1),
            "relief_normal": np.array([[0.0, 0.0, 1.0]]), "relief_detail_normal": np.array([[0.0, 0.0, 1.0]])}
    with pytest.raises(error, match="light") as expected:
        params.check_light(light)
    with pytest.raises(error) as vtk_picture:  # pvrelief.shading.camera.set_light
        pvrelief.screenshot(grid, style="plain", window_size=(32, 24), light=light)
    with pytest.raises(error) as per_cell:
        tiled.shade_cells(cell, style="plain", support_length=1.0, light=light)
    assert str(vtk_picture.value) == str(per_cell.value) == str(expected.value)


def test_light_range_ends_are_taken_by_both():
    tiled = pytest.importorskip("pvrelief.tiled")
    grid = pvrelief.height_field(np.zeros((8, 8)))
    up = np.array([[0.0, 0.0, 1.0]])
    cell = {"relief_membership": np.array([[0.0, 1.0, 0.0]]), "relief_alpha": np.zeros(1),
            "relief_visibility": np.ones(1), "relief_curvature": np.zeros(1), "relief_normal": up,
            "relief_detail_normal": up}
    low, high = params.LIGHT_ALTITUDES
    for altitude, flat in ((low, 0.0), (high, 1.0)):  # raking light leaves flat ground dark; overhead lights it whole
        assert params.check_light((315, altitude)) == (315.0, altitude)
        shot = pvrelief.screenshot(grid, style="plain", window_size=(32, 24), light=(315, altitude))
        assert shot.shape == (24, 32, 3)
        np.testing.assert_allclose(tiled.shade_cells(cell, style="plain", support_length=1.0, base_color=(1, 1, 1),
                                                     light=(315, altitude)), flat, atol=1e-12)
