"""Scales as lengths: chosen from the data, realised by sample counts, the same relief at any sampling."""

import warnings

import numpy as np
import pytest
import pyvista as pv
from scipy import ndimage

import pvrelief
from pvrelief import params
from pvrelief.analysis.scales import detail_length, resolve, sample_counts


def rough_terrain(n, seed=0):
    """Hills with detail down to the cells (as a LiDAR DEM has): 1 m cells."""
    rng = np.random.default_rng(seed)
    return (ndimage.gaussian_filter(rng.normal(size=(n, n)), 20.0) * 400.0
            + ndimage.gaussian_filter(rng.normal(size=(n, n)), 1.0) * 0.5)


def denser(z, k=2):
    """``z`` resampled by a cubic spline to ``k`` times the density, corner to corner: every ``k``-th sample is
    an original one."""
    n = z.shape[0]
    return ndimage.zoom(z, (k * (n - 1) + 1) / n, order=3, grid_mode=False)


def test_lengths_become_odd_increasing_sample_counts():
    assert sample_counts((2.0, 4.0, 8.0), 0.25) == (9, 17, 33)
    assert sample_counts((0.1, 0.11), 1.0) == (5, 7)  # never fewer than 5 samples, two scales stay two
    lengths = params.AnalysisParameters(scale_lengths=(10.0, 20.0))
    assert resolve(lengths, data_spacing=0.5) == ((21, 41), 0.5, (10.0, 20.0))
    assert resolve(lengths, data_spacing=0.3)[2] == pytest.approx((10.2, 19.8))  # the lengths realised
    # very dense data: the largest scale takes at most MAX_AUTO_SAMPLES, the spacing widens
    scales, dt, _ = resolve(lengths, data_spacing=0.01)
    assert scales[-1] == params.MAX_AUTO_SAMPLES and dt == pytest.approx(20.0 / (params.MAX_AUTO_SAMPLES - 1))
    counts = params.AnalysisParameters(scales=(9, 15))
    assert resolve(counts, data_spacing=2.0) == ((9, 15), 2.0, (16.0, 28.0))


def test_automatic_lengths_sample_a_share_of_the_detail_length_never_closer_than_the_cells():
    auto = params.AnalysisParameters()
    per_detail = params.GRID_SPACING_PER_DETAIL
    scales, dt, lengths = resolve(auto, data_spacing=0.5, detail=2.0)  # detail wider than the cells
    assert dt == pytest.approx(per_detail * 2.0)
    assert resolve(auto, data_spacing=0.25, detail=2.0)[:2] == (scales, dt)  # resampled finer: the same samples
    assert lengths == pytest.approx(tuple((n - 1) * dt for n in scales))
    # a raster narrower than three times the lengths: lengths and spacing shrunk alike, the same samples
    small_scales, small_dt, small_lengths = resolve(auto, data_spacing=0.05, detail=2.0, side=30.0)
    assert small_scales == scales and small_lengths[-1] == pytest.approx(10.0) and small_dt < dt
    # detail finer than the cells allow: the cells' spacing
    assert resolve(auto, data_spacing=1.0, detail=0.5 / per_detail)[1] == 1.0
    # given lengths, counts or a spacing keep the data's spacing or the one given
    assert resolve(params.AnalysisParameters(scale_lengths=(8.0, 16.0)), data_spacing=0.5, detail=2.0)[1] == 0.5
    assert resolve(params.AnalysisParameters(spacing=0.3), data_spacing=0.5, detail=2.0)[1] == 0.3


def test_lengths_shorter_than_five_samples_are_warned_about_with_what_was_analysed():
    parameters = params.AnalysisParameters(scale_lengths=(0.01, 0.02, 4.0))
    with pytest.warns(RuntimeWarning, match=r"scale_lengths \(0.01, 0.02, 4\) are analysed at \(2, 3, 4\)"):
        assert resolve(parameters, data_spacing=0.5) == ((5, 7, 9), 0.5, (2.0, 3.0, 4.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resolve(params.AnalysisParameters(scale_lengths=(2.0, 3.0, 4.0)), data_spacing=0.5)  # as given: silent


def test_counts_and_lengths_are_exclusive_and_checked():
    with pytest.raises(ValueError, match="not both"):
        params.AnalysisParameters(scales=(9,), scale_lengths=(3.0,))
    with pytest.raises(ValueError, match="scale_lengths"):
        params.AnalysisParameters(scale_lengths=(-1.0,))
    with pytest.raises(TypeError, match="scale_lengths"):
        params.AnalysisParameters(scale_lengths=b"auto")
    # a keyword replaces the other form
    analysis, _ = params.parameters(params.AnalysisParameters(scales=(9,)), scale_lengths=(2.0, 3.0))
    assert analysis.scales is None and analysis.scale_lengths == (2.0, 3.0)


def test_a_raster_too_small_for_its_scales_is_refused_naming_what_set_them():
    heights = np.random.default_rng(0).random((3, 3))  # 2.83 cells across: slices of 5 samples reach 2
    grid = pvrelief.height_field(heights, spacing=1.0)
    for options, match in [
        ({}, r"^dataset: the height field is too small for the automatic scales.*scales= of at most 5 samples"),
        ({"scales": (5, 9)}, r"^scales: 9 samples of 1 reach 4 .*at most 5 samples"),
        ({"scale_lengths": (4.0, 8.0)}, r"^scale_lengths: the longest, 8 .*shorter lengths, or scales= of at most 5"),
    ]:
        with pytest.raises(ValueError, match=match):
            pvrelief.analyze(grid, backend="numpy", **options)
    with pytest.raises(ValueError, match=r"^dataset: the height field is 1.41421 across .*too small to analyse"):
        pvrelief.analyze(pvrelief.height_field(heights[:2, :2], spacing=1.0), backend="numpy")
    assert np.array_equal(grid.point_data["relief_height"], heights.ravel())  # the caller's grid untouched


def test_a_raster_whose_slices_reach_past_its_borders_is_warned_about_with_their_lengths():
    x = np.linspace(0.0, 2.0, 41)
    smooth = pvrelief.height_field(np.tile(0.05 * np.sin(6 * x), (41, 1)), spacing=0.05)
    with pytest.warns(UserWarning, match=r"fits are valid: the height field is 41 x 41 cells of 0\.05: its slices, "
                                         r"1\.5 to 2\.8 long, reach past its borders"):
        pvrelief.analyze(smooth, backend="numpy", scale_lengths=(1.5, 2.8))
    # automatic lengths on so small a raster: shrunk to a third of its side, most fits valid
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = pvrelief.analyze(smooth, backend="numpy")
    assert np.max(out.field_data["relief_scale_lengths"]) == pytest.approx(2.0 / params.SIDES_PER_AUTO_LENGTH, abs=0.05)


def test_the_detail_length_does_not_change_with_the_sampling():
    z = rough_terrain(300)
    native = detail_length(z, None, 1.0, 1.0)
    assert 0.6 < native < 1.5  # detail at the cells: about a cell
    for k in (2, 4):
        dense = denser(z[: 300 // k + 1, : 300 // k + 1] if k == 4 else z, k)
        spacing = 1.0 / k
        assert detail_length(dense, None, spacing, spacing) == pytest.approx(native, rel=0.12)
    # a smooth surface carries no detail at its cells: its detail length is longer
    assert detail_length(ndimage.gaussian_filter(z, 4.0), None, 1.0, 1.0) > 3 * native


def test_a_dem_at_twice_the_density_gives_the_same_memberships():
    """At the defaults (the filter fades the picture's colours, not the memberships)."""
    z = rough_terrain(161)
    options = {"directions": 8}
    coarse = pvrelief.workflow.relief(pvrelief.height_field(z, spacing=1.0), **options)
    fine = pvrelief.workflow.relief(pvrelief.height_field(denser(z), spacing=0.5), **options)
    lengths = np.asarray(coarse.field_data["relief_scale_lengths"])
    np.testing.assert_allclose(np.asarray(fine.field_data["relief_scale_lengths"]), lengths, rtol=0.02)
    # the same samples: a spacing of GRID_SPACING_PER_DETAIL detail lengths, wider than either grid's cell
    assert tuple(fine.field_data["relief_scales"]) == tuple(coarse.field_data["relief_scales"])
    detail = float(coarse.field_data["relief_detail_length"][0])
    assert float(coarse.field_data["relief_spacing"][0]) == pytest.approx(params.GRID_SPACING_PER_DETAIL * detail)
    n, m = z.shape[0], 2 * z.shape[0] - 1
    a = np.asarray(coarse.point_data["relief_membership"]).reshape(n, n, 3)
    b = np.asarray(fine.point_data["relief_membership"]).reshape(m, m, 3)[::2, ::2]
    assert np.abs(a - b).mean() < 0.02
    # as sample counts, the same surface is analysed at half the lengths: another relief
    counts = pvrelief.workflow.relief(pvrelief.height_field(denser(z), spacing=0.5),
                                      scales=tuple(coarse.field_data["relief_scales"]), **options)
    c = np.asarray(counts.point_data["relief_membership"]).reshape(m, m, 3)[::2, ::2]
    assert np.abs(a - c).mean() > 2 * np.abs(a - b).mean()


def bumpy_panel(n, seed=1):
    """A relief panel: 40 bumps on a gentle swell, ``n`` x ``n`` squares of two triangles."""
    panel = pv.Plane(i_size=1, j_size=1, i_resolution=n, j_resolution=n).triangulate()
    points = np.asarray(panel.points, dtype=np.float64)
    centres = np.random.default_rng(seed).uniform(-0.45, 0.45, size=(40, 2))
    points[:, 2] = 0.05 * np.sin(3 * points[:, 0]) + sum(
        0.01 * np.exp(-np.sum((points[:, :2] - c) ** 2, axis=1) / (2 * 0.02**2)) for c in centres)
    panel.points = points
    return panel


def test_a_mesh_loop_subdivided_gives_the_same_memberships():
    """At the defaults (the automatic feature filter too), away from the panel's border."""
    from scipy.spatial import cKDTree

    mesh = bumpy_panel(200)
    coarse = pvrelief.workflow.relief(mesh)
    fine = pvrelief.workflow.relief(mesh.subdivide(1, subfilter="loop"))
    np.testing.assert_allclose(np.asarray(fine.field_data["relief_scale_lengths"]),
                               np.asarray(coarse.field_data["relief_scale_lengths"]), rtol=0.1)
    _, nearest = cKDTree(fine.points).query(coarse.points)
    inside = np.all(np.abs(np.asarray(coarse.points)[:, :2]) < 0.4, axis=1)
    a = np.asarray(coarse.point_data["relief_membership"])[inside]
    b = np.asarray(fine.point_data["relief_membership"])[nearest][inside]
    assert np.abs(a - b).mean() < 0.02


def test_the_choice_is_recorded_and_survives_a_file(tmp_path):
    z = rough_terrain(64)
    result = pvrelief.analyze(pvrelief.height_field(z, spacing=2.0), directions=2, backend="numpy")
    path = tmp_path / "analysis.vti"
    result.save(path)
    back = pv.read(path)
    for name in ("relief_scale_lengths", "relief_scales", "relief_spacing", "relief_landform_scale"):
        np.testing.assert_array_equal(np.asarray(back.field_data[name]), np.asarray(result.field_data[name]))
    lengths = np.asarray(back.field_data["relief_scale_lengths"])
    counts = np.asarray(back.field_data["relief_scales"])
    np.testing.assert_allclose(lengths, (counts - 1) * float(back.field_data["relief_spacing"][0]))
    assert float(back.field_data["relief_landform_scale"][0]) == pytest.approx(params.LANDFORM_FACTOR * lengths[-1])


def test_a_height_fields_detail_normal_is_that_of_its_relief_less_the_landform():
    """The shading normal of a height field is the relief's: a slope carrying ripples shades as the ripples alone
    (the landform of a plane is the plane), and with no landform taken out (``relief_scale=0``) as the heights."""
    from pvrelief.analysis.inputs import grid_normals
    from pvrelief.analysis.landform import landform

    y, x = np.mgrid[0:64, 0:80] * 1.0
    ripples = 0.3 * np.sin(2 * np.pi * x / 6.0)
    z = 0.25 * x + ripples
    chosen = {"scale_lengths": (4.0, 8.0), "directions": 4, "backend": "numpy"}
    analysed = pvrelief.analyze(pvrelief.height_field(z), **chosen)
    normal = np.asarray(analysed.point_data["relief_detail_normal"])
    scale = float(analysed.field_data["relief_landform_scale"][0])
    assert scale == pytest.approx(params.LANDFORM_FACTOR * 8.0)
    expected = grid_normals(z - landform(z, np.ones(z.shape, bool), 1.0, 1.0, scale), 1.0, 1.0)
    np.testing.assert_allclose(normal, expected.reshape(-1, 3), atol=1e-6)
    tilt = normal.reshape(64, 80, 3)[8:-8, 8:-8, 0].mean()
    assert abs(tilt) < 0.02  # the slope's tilt (-0.24) is gone; the ripples' slopes average out
    as_given = pvrelief.analyze(pvrelief.height_field(z), relief_scale=0.0, **chosen)
    own = np.asarray(as_given.point_data["relief_detail_normal"]).reshape(64, 80, 3)[8:-8, 8:-8, 0].mean()
    assert own == pytest.approx(-0.25 / np.sqrt(1 + 0.25**2), abs=0.02)


def test_the_landform_of_a_slope_leaves_no_rim_at_borders_and_holes():
    """A first-order regression follows a slope up to a border or a hole, where a Gaussian mean would bend
    towards the side with data (a rim of false relief as wide as the filter)."""
    from pvrelief.analysis.landform import landform

    y, x = np.mgrid[0:120, 0:150] * 1.0
    slope = 0.3 * x - 0.2 * y + 7.0
    valid = np.ones(slope.shape, bool)
    valid[40:70, 60:100] = False
    relief = (slope - landform(slope, valid, 1.0, 1.0, 8.0))[valid]
    assert np.abs(relief).max() < 1e-6
    # and a bump narrower than the scale stays relief; a hill much wider goes into the landform (all but its
    # bend times sigma^2 / 2, a gentle offset: 2% of its height)
    bump = np.exp(-((x - 30) ** 2 + (y - 30) ** 2) / (2 * 3.0**2))
    hill = 20 * np.exp(-((x - 75) ** 2 + (y - 60) ** 2) / (2 * 60.0**2))
    out = (bump + hill) - landform(bump + hill, np.ones(slope.shape, bool), 1.0, 1.0, 8.0)
    assert out[30, 30] > 0.8 and np.abs(out - bump)[60:, 100:].max() < 0.025 * 20


def test_a_landform_wider_than_the_raster_reads_no_further_than_the_raster():
    """A relief scale of 1e9 on 64 x 64 cells: the landform is the heights' weighted plane, in the time of a small
    one (its kernel once reached 4e9 cells: 70 GiB). An empty array (Dask's trial call) gives an empty landform."""
    from pvrelief.analysis.landform import landform

    y, x = np.mgrid[0:64, 0:64].astype(float)
    heights = 0.3 * x - 0.2 * y + np.random.default_rng(0).normal(size=x.shape)
    valid = np.ones(heights.shape, bool)
    plane = np.linalg.lstsq(np.c_[np.ones(x.size), x.ravel(), y.ravel()], heights.ravel(), rcond=None)[0]
    np.testing.assert_allclose(landform(heights, valid, 1.0, 1.0, 1e9), plane[0] + plane[1] * x + plane[2] * y,
                               atol=1e-6)
    assert landform(np.zeros((0, 0)), np.zeros((0, 0), bool), 1.0, 1.0, 10.0).shape == (0, 0)


def test_heights_in_any_unit_within_the_vertical_range_give_the_same_memberships():
    heights = rough_terrain(64)
    memberships = [pvrelief.combine(pvrelief.analyze(pvrelief.height_field(heights * k), backend="numpy",
                                                     directions=4))["relief_membership"] for k in (1e-6, 1.0, 1e8)]
    for other in memberships[1:]:
        np.testing.assert_allclose(other, memberships[0], atol=1e-4)
    with pytest.warns(RuntimeWarning, match="beyond the automatic range"):
        pvrelief.analyze(pvrelief.height_field(heights * 1e-14), backend="numpy", directions=4)


def test_a_flat_or_tilted_raster_has_no_feature_and_no_frame():
    """Their landform leaves round-off (1e-15), which the filter once ranked and kept: relief_alpha 1 inside,
    falling at the borders with the fits' confidence, a lighter frame in the picture."""
    y, x = np.mgrid[0:40, 0:40].astype(float)
    for heights in (np.full((40, 40), 7.0), 0.3 * x - 0.1 * y + 100.0):
        out = pvrelief.workflow.relief(pvrelief.height_field(heights), backend="numpy", directions=4)
        assert np.all(out["relief_alpha"] == 0.0) and np.all(out["relief_membership"][:, 1] == 1.0)
