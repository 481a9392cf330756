"""The feature filter (eq. 8, dimensionless, docs/math.md 6.4): it keeps elongated grooves and drops isotropic pits."""

import numpy as np
import pytest

import pvrelief
from pvrelief._opencl import opencl_available

BACKENDS = ["numpy"] + (["opencl"] if opencl_available() else [])


def grooves_and_pits(n=120, depth=1.0, width=2.5):
    """Three straight grooves and six round pits of the same depth and width on flat ground, and their centres."""
    y, x = np.mgrid[0:n, 0:n].astype(float)
    z = np.zeros((n, n))
    groove_centres, pit_centres = np.zeros((n, n), bool), np.zeros((n, n), bool)
    for row in (25, 60, 95):
        z -= depth * np.exp(-(((y - row) / width) ** 2)) * np.clip(np.minimum(x - 15, 55 - x) / 4, 0, 1)
        groove_centres[row, 25:46] = True
        for col in (75, 95):
            z -= depth * np.exp(-((x - col) ** 2 + (y - row) ** 2) / width**2)
            pit_centres[row, col] = True
    return z, groove_centres.ravel(), pit_centres.ravel()


@pytest.fixture(scope="module")
def analysis():
    z, grooves, pits = grooves_and_pits()
    result = pvrelief.analyze(pvrelief.height_field(z, spacing=1.0), scales=(9, 15, 21), directions=8,
                              vertical_scale=3.0, backend="numpy")
    return result, grooves, pits


@pytest.mark.parametrize("backend", BACKENDS)
def test_auto_filter_keeps_grooves_and_drops_pits(analysis, backend):
    data, grooves, pits = analysis
    plain = pvrelief.combine(data, feature_filter=None, backend=backend)
    filtered = pvrelief.combine(data, feature_filter="auto", backend=backend)
    low, high = filtered.field_data["relief_feature_filter"]
    assert 0 < low < high
    alpha, before = filtered["relief_alpha"], plain["relief_alpha"]
    assert before[grooves].mean() > 0.99 and before[pits].mean() > 0.99  # unfiltered, both are there
    assert alpha[grooves].mean() > 0.8 and alpha[pits].mean() < 0.2
    assert alpha.mean() < 0.1  # flat ground goes too


def test_auto_thresholds_agree_between_backends(analysis):
    if not opencl_available():
        pytest.skip("no OpenCL")
    data, _, _ = analysis
    thresholds = [pvrelief.combine(data, feature_filter="auto", backend=b).field_data["relief_feature_filter"]
                  for b in ("numpy", "opencl")]
    np.testing.assert_allclose(thresholds[0], thresholds[1], rtol=1e-4)


def test_the_filter_quantity_does_not_depend_on_the_unit_of_height_or_length():
    z, _, _ = grooves_and_pits()
    alphas = []
    for k_h, k_l in ((1.0, 1.0), (0.01, 1.0), (5.0, 3.0)):  # heights and cell size scaled
        data = pvrelief.analyze(pvrelief.height_field(z * k_h, spacing=k_l), scales=(9, 15), directions=8,
                                backend="numpy")
        alphas.append(pvrelief.combine(data, feature_filter="auto", backend="numpy")["relief_alpha"])
    np.testing.assert_allclose(alphas[1], alphas[0], atol=1e-4)
    np.testing.assert_allclose(alphas[2], alphas[0], atol=1e-4)


def test_tiles_share_the_automatic_filter_of_a_sample():
    """Every tile gets the thresholds of the raster's central window: on a raster no larger than the window,
    those of the whole raster, as combine gives them."""
    da = pytest.importorskip("dask.array")
    from pvrelief.tiled import relief_arrays

    rng = np.random.default_rng(2)
    z = np.cumsum(rng.normal(size=(96, 96)), axis=0) * 0.05
    single = pvrelief.combine(pvrelief.analyze(pvrelief.height_field(z), scales=(9,), directions=4, backend="numpy"),
                              feature_filter="auto", backend="numpy")
    tiled = relief_arrays(da.from_array(z, chunks=48), scales=(9,), directions=4, feature_filter="auto",
                          backend="numpy")
    assert tiled["relief_alpha"].numblocks == (2, 2)
    np.testing.assert_allclose(tiled["relief_alpha"].compute(), np.asarray(single["relief_alpha"]).reshape(z.shape),
                               atol=1e-9)


@pytest.mark.parametrize("value, error", [("big", TypeError), ((1.0,), TypeError), ((2.0, 1.0), ValueError),
                                          ((-1.0, 1.0), ValueError)])
def test_bad_feature_filter_is_refused(analysis, value, error):
    with pytest.raises(error, match="feature_filter"):
        pvrelief.combine(analysis[0], feature_filter=value, backend="numpy")


def test_command_line_takes_auto_or_two_thresholds(tmp_path, capsys):
    import pyvista as pv

    from pvrelief.cli import main

    z, _, _ = grooves_and_pits(96)
    np.save(tmp_path / "dem.npy", z)
    common = [str(tmp_path / "dem.npy"), "--scales", "9", "15", "--directions", "4", "--backend", "numpy", "-q"]
    assert main(["analyze", *common, "-o", str(tmp_path / "a.vti"), "--feature-filter", "auto"]) == 0
    low, high = pv.read(tmp_path / "a.vti").field_data["relief_feature_filter"]
    assert 0 < low < high
    assert main(["analyze", *common, "-o", str(tmp_path / "b.vti"), "--feature-filter", "0.1", "0.5"]) == 0
    np.testing.assert_allclose(pv.read(tmp_path / "b.vti").field_data["relief_feature_filter"], [0.1, 0.5])
    for bad in (["0.1"], ["auto", "1"], ["x", "1"]):
        assert main(["analyze", *common, "-o", str(tmp_path / "c.vti"), "--feature-filter", *bad]) == 2
        assert "--feature-filter" in capsys.readouterr().err
