"""combine(): known answers on analytic reliefs, fall-backs, parameters, backends, validation."""

import functools
import gc
import importlib
import threading

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import _opencl as opencl
from pvrelief import features as F
from pvrelief import params

# the module (the package attribute pvrelief.combine is the function)
combine_module = importlib.import_module("pvrelief.combine.api")
HAS_OPENCL = opencl.opencl_available()
BACKENDS = ["numpy"] + (["opencl"] if HAS_OPENCL else [])
needs_opencl = pytest.mark.skipif(not HAS_OPENCL, reason="no OpenCL device")

# The paper's combination: its formulas are checked without the feature filter that pvrelief turns on by
# default (feature_filter="auto"; a test that wants a filter gives it).
paper_combine = functools.partial(pvrelief.combine, feature_filter=None)


def fabricated(n=1500, D=8, scales=(9, 13, 17), dt=0.05, seed=0, nan_fraction=0.05):
    """A point cloud carrying random but plausible fits (every kind of cubic), random frames."""
    rng = np.random.default_rng(seed)
    S = len(scales)
    half = np.array([(s - 1) // 2 * dt for s in scales])
    b = rng.normal(size=(n, D, S, 4)) * [0.1, 0.3, 0.2, 0.1]  # normalised coefficients
    b[rng.random((n, D, S)) < 0.05, 3] = 0  # parabolas
    b[rng.random((n, D, S)) < 0.05, 2:] = 0  # lines
    u = b / half[None, None, :, None] ** np.array([-1.0, 0, 1, 2])
    eta = rng.uniform(0, 0.6, size=(n, D, S, 1))
    fits = np.concatenate([u, eta], -1)
    fits[rng.random((n, D, S)) < nan_fraction] = np.nan
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    e1 = np.cross(normal, rng.normal(size=(n, 3)))
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return with_fits(pv.PolyData(rng.normal(size=(n, 3))), fits, e1, normal, scales, dt)


def with_fits(dataset, fits, e1, normal, scales, dt):
    n, D = fits.shape[:2]
    dataset.point_data["relief_fits"] = fits.reshape(n, -1).astype(np.float32)
    dataset.point_data["relief_frame"] = np.asarray(e1, np.float32)
    dataset.point_data["relief_base_normal"] = np.asarray(normal, np.float32)
    dataset.field_data["relief_scales"] = np.array(scales, np.int32)
    dataset.field_data["relief_directions"] = np.array([D], np.int32)
    dataset.field_data["relief_spacing"] = np.array([dt])
    return dataset


def analysed(z, scales=(9, 13), dx=1.0):
    return pvrelief.analyze(pvrelief.height_field(z, spacing=dx), scales=scales, directions=8, vertical_scale=1.0,
                            backend="numpy")


@pytest.fixture(scope="module")
def random_analysis():
    return fabricated()


def grid_row(values, shape):
    return np.asarray(values).reshape(shape[0], shape[1], *np.shape(values)[1:])


# ----------------------------------------------------------------------------- known answers


def test_sine_relief_memberships(backend):
    lam = 24.0  # supports of 12 and 18 samples: between half and one wavelength
    y, x = np.mgrid[0:24, 0:72].astype(float)
    result = paper_combine(analysed(0.5 * np.sin(2 * np.pi * x / lam), scales=(13, 19)), backend=backend)
    membership = grid_row(result["relief_membership"], x.shape)[12]
    crests, troughs, zeros = [30, 54], [18, 42], [24, 36, 48]  # sin(2 pi x / 24): 1, -1, 0
    assert np.all(membership[crests, 0] > 0.98)
    assert np.all(membership[troughs, 2] > 0.98)
    assert np.all(membership[zeros, 1] > 0.98)
    # between a crest and a zero crossing the weight is shared by those two only
    between = membership[27]
    assert 0.05 < between[0] < 0.95 and between[2] < 1e-6
    mean = grid_row(result["relief_mean_curvature"], x.shape)[12]
    assert np.all(mean[crests] < 0) and np.all(mean[troughs] > 0)


def test_sine_mean_curvature_tends_to_half_the_principal_curvature():
    lam, amplitude = 96.0, 0.5  # supports of 8 and 12: small against the wavelength
    y, x = np.mgrid[0:24, 0:150].astype(float)
    result = paper_combine(analysed(amplitude * np.sin(2 * np.pi * x / lam)), backend="numpy")
    crest = grid_row(result["relief_mean_curvature"], x.shape)[12, 120]  # sin(2 pi 120 / 96) = 1
    np.testing.assert_allclose(crest, -(amplitude / 2) * (2 * np.pi / lam) ** 2, rtol=1e-2)


def test_paraboloid_apex_curvature_is_one_over_r(backend):
    R = 40.0
    y, x = (np.mgrid[0:41, 0:41] - 20).astype(float)
    analysis = analysed((x**2 + y**2) / (2 * R))
    apex = 20 * 41 + 20
    # along the grid axes the samples are exact, so is the fit
    fits = analysis["relief_fits"][apex].reshape(8, 2, 5)
    np.testing.assert_allclose(F.cubic_features(fits[[0, 4]], 4.0).kappa0, 1 / R, rtol=1e-5)
    result = paper_combine(analysis, backend=backend)
    # the diagonals see bilinear interpolation of the paraboloid (0.5 % here)
    for name in ("relief_mean_curvature", "relief_feature_curvature", "relief_curvature"):
        np.testing.assert_allclose(result[name][apex], 1 / R, rtol=1e-2)
    np.testing.assert_allclose(result["relief_membership"][apex], [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(result["relief_normal"][apex], [0, 0, 1], atol=1e-6)
    # a parabolic pit of half-width H has horizons at slope H / (2 R): v = 1 / (1 + (H / 2R)^2)
    half = np.array([4.0, 6.0])
    np.testing.assert_allclose(result["relief_visibility"][apex], np.mean(1 / (1 + (half / (2 * R)) ** 2)), rtol=1e-4)


def test_exact_paraboloid_fits_give_one_over_r_in_every_direction():
    R, n = 2.5, 1
    fits = np.tile([0.0, 0.0, 1 / (2 * R), 0.0, 0.0], (n, 8, 2, 1))
    dataset = with_fits(pv.PolyData(np.zeros((n, 3))), fits, [[1.0, 0, 0]], [[0, 0, 1.0]], (9, 13), 0.1)
    for backend in BACKENDS:
        result = paper_combine(dataset, backend=backend)
        np.testing.assert_allclose(result["relief_mean_curvature"], 1 / R, rtol=1e-6)


def test_visibility_is_one_on_flat_ground_and_falls_as_a_pit_deepens(backend):
    y, x = (np.mgrid[0:33, 0:33] - 16).astype(float)
    centre = 16 * 33 + 16
    flat = paper_combine(analysed(np.zeros_like(x)), backend=backend)
    np.testing.assert_array_equal(flat["relief_visibility"], 1)
    np.testing.assert_allclose(flat["relief_normal"], np.tile([0, 0, 1], (x.size, 1)), atol=1e-7)
    np.testing.assert_array_equal(flat["relief_curvature"], 0)
    visibility = []
    for depth in (0.5, 1, 2, 4, 8):
        result = paper_combine(analysed(-depth * np.exp(-(x**2 + y**2) / 16)), backend=backend)
        v = result["relief_visibility"]
        assert np.all((v >= 0) & (v <= 1))
        visibility.append(v[centre])
    assert np.all(np.diff(visibility) < 0), visibility
    assert visibility[0] > 0.99 and visibility[-1] < 0.5


# ----------------------------------------------------------------------------- parameters


def expected_fitted_normal(analysis):
    """Eq. 6 on the local normals, weights 1 - eta, all alpha_j = 1 (computed from scratch)."""
    n = analysis.n_points
    D = int(analysis.field_data["relief_directions"][0])
    fits = np.asarray(analysis["relief_fits"], np.float64).reshape(n, D, -1, 5)
    e1 = np.asarray(analysis["relief_frame"], np.float64)
    nb = np.asarray(analysis["relief_base_normal"], np.float64)
    e2 = np.cross(nb, e1)
    theta = np.pi * np.arange(D) / D
    t_dir = np.cos(theta)[None, :, None] * e1[:, None] + np.sin(theta)[None, :, None] * e2[:, None]
    valid = np.all(np.isfinite(fits), -1)
    slope = np.where(valid, fits[..., 1], 0.0)
    local = nb[:, None, None] - slope[..., None] * t_dir[:, :, None]
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    weight = np.where(valid, 1 - np.nan_to_num(fits[..., 4]), 0.0)
    total = (weight[..., None] * local).sum((1, 2))
    return total / np.linalg.norm(total, axis=1, keepdims=True), nb


def test_beta_zero_gives_the_base_normal_and_one_the_fitted_normal(backend, random_analysis):
    fitted, nb = expected_fitted_normal(random_analysis)
    zero = paper_combine(random_analysis, beta=0.0, backend=backend)["relief_normal"]
    np.testing.assert_allclose(zero, nb, atol=1e-6)
    one = paper_combine(random_analysis, beta=1.0, backend=backend)["relief_normal"]
    np.testing.assert_allclose(one, fitted, atol=2e-6)
    half = paper_combine(random_analysis, beta=0.5, backend=backend)["relief_normal"]
    angle = np.arccos(np.clip((fitted * nb).sum(1), -1, 1))
    np.testing.assert_allclose(np.arccos(np.clip((half * nb).sum(1), -1, 1)), angle / 2, atol=1e-3)
    # beta > 1 exaggerates: further from n_B than the fitted normal
    more = paper_combine(random_analysis, beta=1.5, backend=backend)["relief_normal"]
    np.testing.assert_allclose(np.linalg.norm(more, axis=1), 1, atol=1e-6)
    tilted = angle > 1e-3
    assert np.all((more * nb).sum(1)[tilted] < (fitted * nb).sum(1)[tilted])


def test_zero_scale_weight_removes_the_scale(backend):
    a = fabricated(seed=1)
    b = fabricated(seed=1)
    other = fabricated(seed=2)["relief_fits"].reshape(a.n_points, 8, 3, 5)
    fits = b["relief_fits"].reshape(a.n_points, 8, 3, 5).copy()
    fits[:, :, 1] = other[:, :, 1]  # replace the middle scale by unrelated fits
    b.point_data["relief_fits"] = fits.reshape(a.n_points, -1)
    weights = (1.0, 0.0, 0.7)
    ra = paper_combine(a, scale_weights=weights, gamma=1.5, backend=backend)
    rb = paper_combine(b, scale_weights=weights, gamma=1.5, backend=backend)
    for name in combine_module.OUTPUT_ARRAYS:
        np.testing.assert_array_equal(ra[name], rb[name], err_msg=name)
    np.testing.assert_array_equal(ra["relief_scale_weight"][:, 1], 0)
    # with the scale back in, the results differ
    rc = paper_combine(b, scale_weights=(1.0, 1.0, 0.7), backend=backend)
    assert not np.allclose(rc["relief_mean_curvature"], ra["relief_mean_curvature"])


def assert_fallbacks(result, nb):
    n = result.n_points
    np.testing.assert_array_equal(result["relief_membership"], np.tile([0, 1, 0], (n, 1)))
    for name in ("relief_curvature", "relief_mean_curvature", "relief_feature_curvature", "relief_height_fit",
                 "relief_inflection_distance", "relief_alpha", "relief_scale_weight"):
        np.testing.assert_array_equal(result[name], 0, err_msg=name)
    np.testing.assert_array_equal(result["relief_visibility"], 1)
    np.testing.assert_allclose(result["relief_normal"], nb, atol=1e-6)


def test_all_zero_weights_give_the_fallbacks(backend, random_analysis):
    nb = random_analysis["relief_base_normal"]
    assert_fallbacks(paper_combine(random_analysis, scale_weights=[0, 0, 0], backend=backend), nb)
    invalid = fabricated(n=50, nan_fraction=1.0)
    assert_fallbacks(paper_combine(invalid, backend=backend), invalid["relief_base_normal"])


def test_a_filter_fades_the_drawn_quantities_not_the_combination(backend, random_analysis):
    """A filter that nothing passes: no colour, the tone at its floor, the features as unfiltered."""
    plain = paper_combine(random_analysis, backend=backend)
    dropped = paper_combine(random_analysis, feature_filter=(1e6, 2e6), backend=backend)
    for name in ("relief_membership", "relief_mean_curvature", "relief_feature_curvature", "relief_height_fit",
                 "relief_inflection_distance", "relief_scale_weight"):
        np.testing.assert_allclose(dropped[name], plain[name], atol=1e-6, err_msg=name)
    np.testing.assert_array_equal(dropped["relief_alpha"], 0)
    floor = params.FILTER_TONE_FLOOR
    np.testing.assert_allclose(dropped["relief_curvature"], floor * plain["relief_curvature"], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(dropped["relief_visibility"] - 1, floor * (plain["relief_visibility"] - 1), atol=1e-6)
    nb = np.asarray(random_analysis["relief_base_normal"], np.float64)
    nb /= np.linalg.norm(nb, axis=1, keepdims=True)
    turned = [np.degrees(np.arccos(np.clip((r["relief_normal"] * nb).sum(1), -1, 1))) for r in (plain, dropped)]
    moved = turned[0] > 1.0
    assert moved.mean() > 0.5
    np.testing.assert_allclose(turned[1][moved], floor * turned[0][moved], rtol=0.02, atol=0.02)


def test_feature_filter(backend, random_analysis):
    plain = paper_combine(random_analysis, backend=backend)
    # a step at 0 lets everything through (the measure is >= 0)
    step = paper_combine(random_analysis, feature_filter=(0.0, 0.0), backend=backend)
    for name in combine_module.OUTPUT_ARRAYS:
        np.testing.assert_allclose(step[name], plain[name], atol=1e-6, err_msg=name)
    alphas = [paper_combine(random_analysis, feature_filter=(t, 2 * t + 0.1), backend=backend)["relief_alpha"]
              for t in (0.0, 0.05, 0.2, 1.0)]
    assert np.all(np.diff(np.stack(alphas), axis=0) <= 1e-7)  # higher thresholds filter more
    assert 0 < np.mean(alphas[1]) < np.mean(plain["relief_alpha"])


def test_gamma_attenuates_radiance_curvature_away_from_features(backend):
    y, x = np.mgrid[0:24, 0:72].astype(float)
    # slopes near 1: the cubics' curvature extrema sit inside the supports (see relief-math notes)
    analysis = analysed(4.0 * np.sin(2 * np.pi * x / 24.0), scales=(13, 19))
    row = np.arange(72) + 12 * 72
    curvature = [paper_combine(analysis, gamma=g, backend=backend)["relief_curvature"][row] for g in (0.0, 1.0, 3.0)]
    # gamma = 0: eq. 6 on kappa(0) with the feature weights
    fits = np.asarray(analysis["relief_fits"][row], np.float64).reshape(72, 8, 2, 5)
    w = F.cubic_features(fits, np.array([6.0, 9.0]))
    total = w.w_feature.sum((1, 2))
    # eq. 6 faded by the confidence min(W / (16 fits x c_0), 1): sum / max(W, 16 c_0)
    expected = (w.w_feature * w.kappa0).sum((1, 2)) / np.maximum(total, 16 * params.CONFIDENCE_WEIGHT)
    np.testing.assert_allclose(curvature[0], expected, rtol=1e-4, atol=1e-6)
    # at crests and troughs t_o = 0: no attenuation; between, stronger with gamma
    crests = [18, 30, 42]
    np.testing.assert_allclose(curvature[1][crests], curvature[0][crests], rtol=1e-4)
    between = [20, 22, 27, 33, 40]
    magnitude = np.abs(np.stack(curvature))[:, between]
    assert np.all(magnitude[0] > 0) and np.all(magnitude[1] < magnitude[0]) and np.all(magnitude[2] < magnitude[1])


def test_combination_follows_eqs_5_to_7(backend, random_analysis):
    """Each quantity averaged over directions and scales with its own weight (section 5)."""
    alpha = np.array([1.0, 0.5, 2.0])
    gamma = 1.5
    result = paper_combine(random_analysis, scale_weights=alpha, gamma=gamma, backend=backend)
    n = random_analysis.n_points
    fits = np.asarray(random_analysis["relief_fits"], np.float64).reshape(n, 8, 3, 5)
    f = F.cubic_features(fits, np.array([4, 6, 8]) * 0.05)

    full = 8 * alpha.sum() * params.CONFIDENCE_WEIGHT  # the weight of full confidence

    def confidence(weight):
        return np.minimum((weight * alpha).sum((1, 2)) / full, 1.0)

    def eq6(values, weight, fallback):
        """Eq. 6 faded towards the fall-back with the confidence (docs/math.md 6.3)."""
        weight = weight * alpha
        total = weight.sum((1, 2))
        c = np.minimum(total / full, 1.0)
        if values.ndim == 4:
            combined = (weight[..., None] * values).sum((1, 2)) / np.where(total > 0, total, 1)[:, None]
            return np.asarray(fallback) + c[:, None] * (combined - np.asarray(fallback))
        return fallback + c * ((weight * values).sum((1, 2)) / np.where(total > 0, total, 1) - fallback)

    alpha_bar = alpha.mean() * confidence(f.w_free)
    expected = {
        "relief_membership": eq6(f.membership, f.w_membership, [0.0, 1.0, 0.0]),
        "relief_mean_curvature": eq6(f.kappa0, f.w_free, 0.0),
        "relief_feature_curvature": eq6(f.kappa_feature, f.w_feature, 0.0),
        "relief_curvature": alpha.mean() * eq6(f.radiance_curvature(gamma), f.w_feature, 0.0),
        "relief_height_fit": eq6(np.nan_to_num(fits[..., 0]), f.w_free, 0.0),
        "relief_inflection_distance": eq6(1 - f.d_inflection, f.w_inflection, 0.0),
        "relief_visibility": np.clip(1 + alpha.mean() * (eq6(f.visibility, f.w_free, 1.0) - 1), 0, 1),
        "relief_alpha": alpha_bar,
    }
    for name, values in expected.items():
        scale = max(1.0, float(np.abs(values).max()))
        np.testing.assert_allclose(result[name] / scale, values / scale, atol=2e-5, err_msg=name)
    share = alpha * (f.w_membership).sum(1)
    total = share.sum(1, keepdims=True)
    expected = confidence(f.w_membership)[:, None] * share / np.where(total > 0, total, 1)
    np.testing.assert_allclose(result["relief_scale_weight"], expected, atol=2e-5)


def test_scale_weights_scale_alpha_and_exaggerate_shading(random_analysis):
    one = paper_combine(random_analysis, backend="numpy")
    two = paper_combine(random_analysis, scale_weights=(2, 2, 2), backend="numpy")
    valid = one["relief_alpha"] > 0
    np.testing.assert_allclose(two["relief_alpha"][valid], 2 * one["relief_alpha"][valid], rtol=1e-6)
    # eq. 6 is a normalised average: uniform weights leave the features unchanged
    for name in ("relief_membership", "relief_mean_curvature", "relief_feature_curvature", "relief_scale_weight"):
        np.testing.assert_allclose(two[name], one[name], rtol=1e-5, atol=1e-7, err_msg=name)
    np.testing.assert_allclose(two["relief_curvature"], 2 * one["relief_curvature"], rtol=1e-5, atol=1e-7)


# ----------------------------------------------------------------------------- invariants, backends


def test_partition_of_unity_and_finite_everywhere(backend):
    analysis = fabricated(seed=3)
    fits = analysis["relief_fits"].copy()
    rng = np.random.default_rng(4)
    fits[::5] *= rng.choice([1e-12, 1e6, 1e12], size=fits[::5].shape).astype(np.float32)  # extreme fits
    analysis.point_data["relief_fits"] = fits
    for kwargs in ({}, {"gamma": 0.0, "beta": 4.0, "scale_weights": (0, 1e6, 1)}, {"feature_filter": (0.0, 0.3)}):
        result = paper_combine(analysis, backend=backend, **kwargs)
        for name in combine_module.OUTPUT_ARRAYS:
            assert result[name].dtype == np.float32
            assert np.all(np.isfinite(result[name])), name
        membership = result["relief_membership"]
        np.testing.assert_allclose(membership.sum(1), 1, atol=1e-5)
        assert np.all((membership >= 0) & (membership <= 1 + 1e-6))
        np.testing.assert_allclose(np.linalg.norm(result["relief_normal"], axis=1), 1, atol=1e-5)
        visibility = result["relief_visibility"]
        assert np.all((visibility >= 0) & (visibility <= 1))
        sums = result["relief_scale_weight"].sum(1)  # the membership confidence, in [0, 1]
        assert np.all((sums >= 0) & (sums <= 1 + 1e-5))


@needs_opencl
@pytest.mark.parametrize(
    "kwargs",
    [{}, {"scale_weights": (1.0, 0.3, 2.0), "gamma": 2.5, "beta": 1.7}, {"feature_filter": (0.01, 0.4), "gamma": 0.5}],
)
def test_opencl_equals_numpy(random_analysis, kwargs):
    a = paper_combine(random_analysis, backend="numpy", **kwargs)
    b = paper_combine(random_analysis, backend="opencl", **kwargs)
    for name in combine_module.OUTPUT_ARRAYS:
        scale = max(1.0, float(np.abs(a[name]).max()))
        np.testing.assert_allclose(b[name] / scale, a[name] / scale, atol=1e-4, err_msg=name)
        assert np.mean(np.abs(b[name] - a[name])) / scale < 1e-6, name


@needs_opencl
def test_opencl_equals_numpy_on_a_real_analysis():
    y, x = np.mgrid[0:32, 0:32].astype(float)
    analysis = analysed(np.sin(x / 3) * np.cos(y / 4) + 0.1 * x)
    a = paper_combine(analysis, backend="numpy", gamma=2.0)
    b = paper_combine(analysis, backend="opencl", gamma=2.0)
    for name in combine_module.OUTPUT_ARRAYS:
        scale = max(1.0, float(np.abs(a[name]).max()))
        np.testing.assert_allclose(b[name] / scale, a[name] / scale, atol=1e-4, err_msg=name)


# ----------------------------------------------------------------------------- dataset handling


def snapshot(dataset):
    return ({k: np.array(dataset.point_data[k]) for k in dataset.point_data.keys()},
            {k: np.array(dataset.field_data[k]) for k in dataset.field_data.keys()})


def assert_unchanged(dataset, before):
    points, fields = snapshot(dataset)
    assert points.keys() == before[0].keys() and fields.keys() == before[1].keys()
    for k, v in before[0].items():
        np.testing.assert_array_equal(points[k], v)
    for k, v in before[1].items():
        np.testing.assert_array_equal(fields[k], v)


def test_returns_a_new_dataset_with_parameters_and_keeps_the_input(backend):
    analysis = fabricated(n=300, seed=5)
    before = snapshot(analysis)
    result = paper_combine(analysis, scale_weights=(1, 0.5, 0), feature_filter=(0.1, 0.2), gamma=2,
                           beta=0.5, backend=backend)
    assert result is not analysis and type(result) is type(analysis)
    assert_unchanged(analysis, before)
    assert result["relief_membership"].shape == (300, 3) and result["relief_normal"].shape == (300, 3)
    assert result["relief_scale_weight"].shape == (300, 3) and result["relief_alpha"].shape == (300,)
    np.testing.assert_array_equal(result.field_data["relief_scale_weights"], [1, 0.5, 0])
    np.testing.assert_array_equal(result.field_data["relief_feature_filter"], [0.1, 0.2])
    assert result.field_data["relief_gamma"][0] == 2 and result.field_data["relief_beta"][0] == 0.5
    # combining the result again replaces the arrays (and drops the filter it no longer uses)
    again = paper_combine(result, backend=backend)
    assert "relief_feature_filter" not in again.field_data
    assert "relief_feature_filter" in result.field_data
    assert not np.allclose(again["relief_alpha"], result["relief_alpha"])
    # the accessor is the same function
    via_accessor = analysis.relief.combine(gamma=2, backend=backend)
    np.testing.assert_array_equal(via_accessor["relief_curvature"],
                                  pvrelief.combine(analysis, gamma=2, backend=backend)["relief_curvature"])


def test_image_data_and_saved_files(tmp_path):
    y, x = np.mgrid[0:16, 0:20].astype(float)
    result = paper_combine(analysed(np.sin(x / 2)), backend="numpy")
    assert isinstance(result, pv.ImageData)
    path = tmp_path / "combined.vti"
    result.save(path)
    loaded = pv.read(path)
    for name in combine_module.OUTPUT_ARRAYS:
        np.testing.assert_array_equal(loaded[name], result[name])
    np.testing.assert_array_equal(loaded.field_data["relief_gamma"], [1.0])


def test_cache_reuses_the_preparation_and_sees_new_fits(backend):
    combine_module.clear_cache()
    analysis = fabricated(n=200, seed=6)
    first = paper_combine(analysis, backend=backend)
    prepared = list(combine_module._cache.values())[-1]
    second = paper_combine(analysis, gamma=3.0, backend=backend)
    assert list(combine_module._cache.values())[-1] is prepared and len(combine_module._cache) == 1
    assert not np.array_equal(first["relief_curvature"], second["relief_curvature"])
    # a new fits array is a new analysis
    analysis.point_data["relief_fits"] = fabricated(n=200, seed=7)["relief_fits"]
    third = paper_combine(analysis, backend=backend)
    assert not np.allclose(third["relief_mean_curvature"], first["relief_mean_curvature"])
    expected = paper_combine(fabricated(n=200, seed=7), backend=backend)
    np.testing.assert_array_equal(third["relief_mean_curvature"], expected["relief_mean_curvature"])


def test_cache_forgets_deleted_analyses():
    combine_module.clear_cache()
    analysis = fabricated(n=100, seed=8)
    result = paper_combine(analysis, backend="numpy")
    assert len(combine_module._cache) == 1
    del analysis
    gc.collect()
    assert len(combine_module._cache) == 1  # the result still shares the fits
    again = paper_combine(result, gamma=2.0, backend="numpy")
    assert len(combine_module._cache) == 1
    del result, again
    gc.collect()
    assert len(combine_module._cache) == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_threads_with_different_parameters_get_their_own_results(backend):
    """Each call's result is its single-thread value while another thread combines the same analysis."""
    combine_module.clear_cache()
    analysis = fabricated(n=6000, seed=9)
    params = [dict(gamma=0.5, beta=0.3, scale_weights=(1, 0, 0.5)),
              dict(gamma=3.0, beta=2.0, scale_weights=(0, 1, 1), feature_filter=(0.0, 5.0))]
    barrier = threading.Barrier(2)
    results = [[], []]
    errors = []

    def work(i, calls=60):
        try:
            barrier.wait()  # the first calls prepare the cache at the same time
            for _ in range(calls):
                out = paper_combine(analysis, backend=backend, **params[i])
                results[i].append({name: np.array(out[name]) for name in combine_module.OUTPUT_ARRAYS})
        except Exception as exc:  # reported below, not lost in the thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    assert len(combine_module._cache) == 1  # prepared once
    for i in range(2):
        expected = paper_combine(analysis, backend=backend, **params[i])
        wrong = sum(not all(np.array_equal(r[name], expected[name], equal_nan=True) for name in r)
                    for r in results[i])
        assert wrong == 0, f"{wrong} of {len(results[i])} results of thread {i} differ from its own"


def without(dataset, name):
    copy = dataset.copy()
    if name in copy.point_data:
        copy.point_data.remove(name)
    else:
        copy.field_data.remove(name)
    return copy


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"scale_weights": (1, 1)}, ValueError, "one weight per scale"),
        ({"scale_weights": (1, -1, 1)}, ValueError, ">= 0"),
        ({"scale_weights": (1, np.nan, 1)}, ValueError, "finite"),
        ({"scale_weights": 1.0}, TypeError, "sequence"),
        ({"scale_weights": ("a", 1, 1)}, TypeError, "sequence"),
        ({"feature_filter": (0.5, 0.1)}, ValueError, "low <= high"),
        ({"feature_filter": (0.1,)}, TypeError, "pair"),
        ({"feature_filter": (0.1, np.inf)}, ValueError, "finite"),
        ({"gamma": -1.0}, ValueError, "gamma"),
        ({"beta": -0.1}, ValueError, "beta"),
        ({"gamma": "1"}, TypeError, "gamma"),
        ({"backend": "cuda"}, ValueError, "backend"),
    ],
)
def test_bad_parameters_raise_and_leave_the_input_alone(random_analysis, kwargs, error, match):
    before = snapshot(random_analysis)
    with pytest.raises(error, match=match):
        paper_combine(random_analysis, **kwargs)
    assert_unchanged(random_analysis, before)


@pytest.mark.parametrize("name", ["relief_fits", "relief_frame", "relief_base_normal", "relief_scales",
                                  "relief_directions", "relief_spacing"])
def test_dataset_without_analysis_arrays_is_refused(random_analysis, name):
    broken = without(random_analysis, name)
    with pytest.raises(ValueError, match=name):
        paper_combine(broken, backend="numpy")


def test_wrong_inputs_are_refused(random_analysis):
    with pytest.raises(TypeError, match="pyvista.DataSet"):
        paper_combine(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="relief_fits"):
        paper_combine(pv.Sphere(), backend="numpy")
    bad = random_analysis.copy()
    bad.field_data["relief_directions"] = np.array([4], np.int32)  # fits no longer match D * S * 5
    with pytest.raises(ValueError, match="relief_fits"):
        paper_combine(bad, backend="numpy")
    bad = random_analysis.copy()
    bad.point_data["relief_base_normal"] = np.zeros((bad.n_points, 3), np.float32)
    with pytest.raises(ValueError, match="relief_base_normal"):
        paper_combine(bad, backend="numpy")


@pytest.mark.skipif(not opencl.opencl_available(), reason="needs an OpenCL device")
@pytest.mark.parametrize("kwargs", [{}, dict(gamma=2.5, beta=0.4, scale_weights=(1, 0.2, 0.7)),
                                    dict(feature_filter=(0.05, 0.5))])
def test_the_first_combine_without_the_prepared_buffer_equals_the_prepared_one(kwargs):
    """relief_combine_direct (the first call) gives, bit for bit, what the prepared slots give (the later calls)."""
    combine_module.clear_cache()
    analysis = fabricated(n=1003, seed=11)  # not a multiple of the 8 lanes: a padded last block
    first = paper_combine(analysis, backend="opencl", **kwargs)
    prepared = list(combine_module._cache.values())[-1]
    assert prepared.prep is None  # combined without writing the prepared slots
    second = paper_combine(analysis, backend="opencl", **kwargs)
    assert prepared.prep is not None and list(combine_module._cache.values())[-1] is prepared
    for name in ("relief_membership", "relief_curvature", "relief_mean_curvature", "relief_visibility",
                 "relief_alpha", "relief_normal", "relief_scale_weight", "relief_inflection_distance"):
        np.testing.assert_array_equal(first[name], second[name], err_msg=name)
    # and the auto filter on a fresh analysis writes only the two slots it reads, then combines in one pass
    combine_module.clear_cache()
    auto = paper_combine(analysis, backend="opencl", feature_filter="auto")
    assert list(combine_module._cache.values())[-1].prep is None
    reference = paper_combine(analysis, backend="numpy", feature_filter="auto")
    np.testing.assert_allclose(auto["relief_curvature"], reference["relief_curvature"], rtol=1e-4, atol=1e-5)
    again = paper_combine(analysis, backend="opencl", feature_filter="auto")  # from the prepared slots now
    assert list(combine_module._cache.values())[-1].prep is not None
    np.testing.assert_array_equal(again.field_data["relief_feature_filter"], auto.field_data["relief_feature_filter"])
    for name in ("relief_membership", "relief_curvature", "relief_normal"):
        np.testing.assert_array_equal(again[name], auto[name], err_msg=name)
