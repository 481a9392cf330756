"""Height-unit invariance and continuity of the features and of the combination (docs/math.md section 6)."""

import numpy as np
import pytest

import pvrelief
from pvrelief import features as F
from pvrelief._opencl import opencl_available

BACKENDS = ["numpy"] + (["opencl"] if opencl_available() else [])
FIELDS = ("d_convex", "d_concave", "d_inflection", "d_feature", "membership", "spread", "kappa0", "kappa_feature",
          "visibility", "w_free", "w_membership", "w_feature", "w_inflection")


def features_along(b1, b2, b3, H=1.0):
    """Features of the normalised cubics ``b1 x + b2 x^2 + b3 x^3`` (arrays of one shape)."""
    b1, b2, b3 = np.broadcast_arrays(b1, b2, b3)
    u = np.stack([np.zeros_like(b1), b1, b2 / H, b3 / H**2, np.full_like(b1, 0.2)], -1)
    return F.cubic_features(u, H)


def assert_continuous_at(path_features, step_bound):
    """Neighbouring cubics of a fine path differ by at most ``step_bound`` in every feature."""
    for name in FIELDS:
        values = np.asarray(getattr(path_features, name))
        steps = np.abs(np.diff(values, axis=0))
        assert np.all(steps <= step_bound), (name, steps.max())


@pytest.mark.parametrize("b1", [0.0, 0.3, -1.5])
@pytest.mark.parametrize("b2", [0.4, -0.05])
def test_no_switch_where_a_cubic_becomes_a_parabola(b1, b2):
    b3 = np.linspace(-1e-3, 1e-3, 2001)  # through b3 = 0, the former parabola branch
    f = features_along(b1, b2, b3)
    assert F.PARABOLA in f.kind and F.CUBIC in f.kind
    assert_continuous_at(f, 0.02)


@pytest.mark.parametrize("b1", [0.0, 0.3])
@pytest.mark.parametrize("b2", [0.2, -1e-3])
def test_cubics_tend_to_their_parabola(b1, b2):
    """Even where the features move fast (|b3| ~ b2^2 for a faint bend), they converge to the parabola's."""
    b3 = np.concatenate([-np.geomspace(1e-2, 1e-14, 13), np.geomspace(1e-2, 1e-14, 13)])
    f, limit = features_along(b1, b2, b3), features_along(b1, b2, 0.0)
    for name in FIELDS:
        error = np.abs(np.asarray(getattr(f, name)) - np.asarray(getattr(limit, name))).reshape(26, -1).max(1)
        assert error[12] < 1e-5 and error[25] < 1e-5, name  # at |b3| = 1e-14, from both sides


@pytest.mark.parametrize("b1", [0.0, 0.5, -2.0])
@pytest.mark.parametrize("b3", [0.3, -0.1])
def test_no_switch_where_the_nearest_feature_passes_from_convexity_to_concavity(b1, b3):
    b2 = np.linspace(-1e-3, 1e-3, 2001)  # the inflection crosses t = 0: t_o swaps convexity and concavity
    f = features_along(b1, b2, b3)
    assert np.any(f.t_feature == f.t_convex) and np.any(f.t_feature == f.t_concave)
    assert_continuous_at(f, 0.02)


@pytest.mark.parametrize("b1", [0.0, 0.7])
def test_feature_weights_vanish_continuously_towards_a_line(b1):
    r = np.geomspace(1.0, 1e-7, 400)
    for angle in (0.3, 1.2, 2.5, 4.0):
        f = features_along(b1, r * np.cos(angle), r * np.sin(angle))
        for w in (f.w_membership, f.w_feature, f.w_inflection):
            assert w[-1] < 1e-9 and np.all(np.abs(np.diff(w)) < 0.05)
    line = features_along(b1, 0.0, 0.0)
    assert line.kind == F.LINE and line.w_membership == 0 and line.w_feature == 0


def test_outputs_fade_to_the_fallback_as_the_weights_vanish():
    """eta -> 1 takes every weight to 0: the combined arrays move there continuously (no switch at W = 0)."""
    import pyvista as pv

    rng = np.random.default_rng(0)
    D, scales, dt = 8, (9, 13), 0.1
    fits = rng.normal(scale=[0.05, 0.3, 2.0, 5.0, 0.0], size=(1, D, 2, 5))
    steps = np.linspace(0.9, 1.0, 101)
    stack = np.repeat(fits, len(steps), axis=0)
    stack[..., 4] = steps[:, None, None]
    mesh = pv.PolyData(np.zeros((len(steps), 3)))
    mesh.point_data["relief_fits"] = stack.reshape(len(steps), -1).astype(np.float32)
    mesh.point_data["relief_frame"] = np.tile([1.0, 0, 0], (len(steps), 1)).astype(np.float32)
    mesh.point_data["relief_base_normal"] = np.tile([0, 0, 1.0], (len(steps), 1)).astype(np.float32)
    mesh.field_data["relief_scales"] = np.array(scales, np.int32)
    mesh.field_data["relief_directions"] = np.array([D], np.int32)
    mesh.field_data["relief_spacing"] = np.array([dt])
    for backend in BACKENDS:
        out = pvrelief.combine(mesh, backend=backend)
        np.testing.assert_allclose(out["relief_membership"][-1], [0, 1, 0], atol=1e-6)
        assert out["relief_alpha"][-1] == 0 and out["relief_curvature"][-1] == 0
        for name in ("relief_membership", "relief_curvature", "relief_mean_curvature", "relief_feature_curvature",
                     "relief_visibility", "relief_normal", "relief_alpha", "relief_inflection_distance"):
            values = np.asarray(out[name], np.float64).reshape(len(steps), -1)
            scale = max(np.abs(values).max(), 1e-12)
            assert np.all(np.abs(np.diff(values, axis=0)) <= 0.05 * scale), name


def sine_bumps(n=72, seed=1):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n].astype(float)
    z = sum(a * np.sin(2 * np.pi * (kx * x + ky * y) / n + p)
            for a, kx, ky, p in zip(rng.uniform(0.5, 1, 4), (2, 3, 1, 4), (1, 2, 3, 1), rng.uniform(0, 6, 4)))
    return z


@pytest.mark.parametrize("backend", BACKENDS)
def test_memberships_do_not_depend_on_the_unit_of_height(backend):
    z = sine_bumps()
    results = []
    for k in (1.0, 0.01, 30.0):
        analysis = pvrelief.analyze(pvrelief.height_field(z * k, spacing=1.0), scales=(9, 15), directions=4,
                                    backend=backend)
        results.append((float(analysis.field_data["relief_vertical_scale"][0]), pvrelief.combine(analysis)))
    (s1, a), (s2, b), (s3, c) = results
    np.testing.assert_allclose([s2 * 0.01, s3 * 30.0], [s1, s1], rtol=1e-9)
    for k, other in ((0.01, b), (30.0, c)):
        for name in ("relief_membership", "relief_alpha", "relief_scale_weight"):
            np.testing.assert_allclose(other[name], a[name], atol=2e-4, err_msg=name)
        # curvatures and the fitted height are in the unit of the relief as given: they follow k
        for name in ("relief_curvature", "relief_mean_curvature", "relief_height_fit"):
            scale = np.abs(a[name]).max()
            np.testing.assert_allclose(other[name] / k / scale, a[name] / scale, atol=2e-4, err_msg=name)


def test_vertical_scale_of_a_mesh_is_invariant_and_recorded(tmp_path):
    import pyvista as pv

    z = sine_bumps(40)
    grid = pvrelief.height_field(z, spacing=1.0)
    mesh = grid.extract_surface().triangulate()
    scales = []
    for k in (1.0, 0.1):
        m = mesh.copy()
        m.point_data["relief_height"] = np.asarray(mesh.point_data["relief_height"]) * k
        analysis = pvrelief.analyze(m, scales=(7, 11), directions=4, backend="numpy")
        scales.append(float(analysis.field_data["relief_vertical_scale"][0]))
    np.testing.assert_allclose(scales[1] * 0.1, scales[0], rtol=1e-9)
    analysis.save(tmp_path / "a.vtp")
    back = pv.read(tmp_path / "a.vtp")
    assert float(back.field_data["relief_vertical_scale"][0]) == scales[1]
    fixed = pvrelief.analyze(m, scales=(7, 11), directions=4, vertical_scale=2.5, backend="numpy")
    assert float(fixed.field_data["relief_vertical_scale"][0]) == 2.5


def test_vertical_scale_fits_the_rescaled_relief_and_keeps_the_shading_normal():
    z = sine_bumps(48)
    plain = pvrelief.analyze(pvrelief.height_field(z, spacing=1.0), scales=(9,), directions=4, vertical_scale=1.0,
                             backend="numpy")
    scaled = pvrelief.analyze(pvrelief.height_field(z, spacing=1.0), scales=(9,), directions=4, vertical_scale=3.0,
                              backend="numpy")
    triple = pvrelief.analyze(pvrelief.height_field(3 * z, spacing=1.0), scales=(9,), directions=4,
                              vertical_scale=1.0, backend="numpy")
    np.testing.assert_allclose(scaled["relief_fits"], triple["relief_fits"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(scaled["relief_detail_normal"], plain["relief_detail_normal"])
    a, b, c = (pvrelief.combine(x, feature_filter=None, backend="numpy")["relief_normal"]
               for x in (plain, scaled, triple))

    def angles(p, q):
        return np.degrees(np.arccos(np.clip(np.sum(p * q, axis=1), -1, 1)))

    # the fitted normal is that of the relief as given (slopes u1 / s); only the directions' weights
    # 1 - eta come from the rescaled relief: a degree or two, against 18 for the exaggerated relief
    assert np.median(angles(a, b)) < 3 and np.median(angles(a, c)) > 10


@pytest.mark.parametrize("value, error", [("big", ValueError), (0.0, ValueError), (-1.0, ValueError),
                                          (float("nan"), ValueError), (True, TypeError), ([1.0], TypeError)])
def test_bad_vertical_scale_is_refused(value, error):
    grid = pvrelief.height_field(np.zeros((8, 8)), spacing=1.0)
    with pytest.raises(error, match="vertical_scale"):
        pvrelief.analyze(grid, scales=(5,), directions=2, vertical_scale=value, backend="numpy")


def test_relief_filter_passes_the_vertical_scale_on():
    from pvrelief.pipeline import ReliefFilter

    grid = pvrelief.height_field(sine_bumps(32), spacing=1.0)
    relief = ReliefFilter(scales=(5, 9), directions=2, backend="numpy", vertical_scale=2.0)
    relief.SetInputData(grid)
    assert relief.Update()
    assert float(relief.GetOutput().GetFieldData().GetArray("relief_vertical_scale").GetValue(0)) == 2.0
    assert relief.GetVerticalScale() == 2.0
    relief.vertical_scale = "auto"
    assert relief.Update() and relief.GetOutput().GetFieldData().GetArray("relief_vertical_scale").GetValue(0) != 2.0
    with pytest.raises(ValueError, match="vertical_scale"):
        relief.SetVerticalScale(-1.0)
