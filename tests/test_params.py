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
    from pvrelief import raster
    from pvrelief.shading import api as shading
    from pvrelief.viewer import app, session

    out = [pvrelief.analyze, pvrelief.combine, pvrelief.workflow.relief, shading.add_relief, shading.screenshot,
           shading.plot, session.ReliefSession.__init__, app.serve, app.show, raster.shade_height_field,
           raster.write_picture]
    try:
        import pvrelief.tiled as tiled
    except ImportError:  # the dask extra
        return out
    return out + [tiled.relief_arrays, tiled.halo, tiled.shade, tiled.shade_cells]


@pytest.mark.parametrize("function", entry_points(), ids=lambda f: f.__qualname__)
def test_signature_defaults_are_the_params(function):
    found = {k: v for k, v in defaults(function).items() if k in EXPECTED}
    assert found == {k: EXPECTED[k] for k in found}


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
        assert tuple(args.scales) == params.SCALES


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
