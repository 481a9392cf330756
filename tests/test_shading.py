"""Illustrative shading: pixels rendered offscreen, shader rebuilds counted.

The relief arrays are synthesised from closed forms (a sine relief, a Gaussian
pit) so that each test knows where convexities, concavities and dark pits are.
"""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
import vtk

import pvrelief
from pvrelief import params
from pvrelief.shading import ReliefActor, add_relief, default_litspheres, litsphere, load_litsphere

SIZE = (200, 200)
WAVELENGTH = 1.0
AMPLITUDE = 0.04
K = 2 * np.pi / WAVELENGTH


def sine_relief(n=81, extent=2.0, alpha=1.0):
    """Height field z = A sin(k x) with the arrays that combine would give it."""
    x = np.linspace(0.0, extent, n)
    xx, _ = np.meshgrid(x, x)
    grid = pvrelief.height_field(AMPLITUDE * np.sin(K * xx), spacing=extent / (n - 1))
    s = np.sin(K * xx).ravel()
    grid.point_data["relief_membership"] = np.stack([np.clip(s, 0, 1), 1 - np.abs(s), np.clip(-s, 0, 1)], 1)
    grid.point_data["relief_alpha"] = np.full(n * n, alpha)
    grid.point_data["relief_visibility"] = np.ones(n * n)
    grid.point_data["relief_curvature"] = -AMPLITUDE * K**2 * s  # h'' < 0 on crests
    slope = AMPLITUDE * K * np.cos(K * xx).ravel()
    normal = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], 1)
    grid.point_data["relief_normal"] = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    grid.point_data["relief_detail_normal"] = grid.point_data["relief_normal"]
    grid.field_data["relief_scales"] = np.array([11], np.int32)
    grid.field_data["relief_spacing"] = np.array([extent / (n - 1)])
    return grid


def pit_relief(n=81, extent=2.0, depth=0.15, width=0.25, floor_visibility=0.3):
    """A Gaussian pit in flat ground; visibility falls from 1 to ``floor_visibility`` inside."""
    x = np.linspace(-extent / 2, extent / 2, n)
    xx, yy = np.meshgrid(x, x)
    bump = np.exp(-(xx**2 + yy**2) / width**2)
    grid = pvrelief.height_field(-depth * bump, spacing=extent / (n - 1))
    grid.origin = (-extent / 2, -extent / 2, 0.0)
    grid.point_data["relief_membership"] = np.tile([0.0, 1.0, 0.0], (n * n, 1))
    grid.point_data["relief_alpha"] = bump.ravel()
    grid.point_data["relief_visibility"] = 1.0 - (1.0 - floor_visibility) * bump.ravel()
    grid.point_data["relief_curvature"] = np.zeros(n * n)
    grid.point_data["relief_normal"] = np.tile([0.0, 0.0, 1.0], (n * n, 1))
    return grid


def solid(color):
    return np.broadcast_to(np.asarray(color, np.float32), (16, 16, 3)).copy()


def render(dataset, *, style, lights=None, plotter=None, **params):
    """Render from above (+z, x to the right); return the image, the plotter and the actor."""
    lighting = "light kit" if lights is None else "none"
    plotter = plotter or pv.Plotter(off_screen=True, window_size=SIZE, lighting=lighting)
    for light in lights or ():
        plotter.add_light(light)
    actor = add_relief(plotter, dataset, style=style, **params)
    plotter.camera_position = "xy"
    plotter.camera.parallel_projection = True
    plotter.render()
    return plotter.screenshot(return_img=True).astype(float), plotter, actor


def pixel(plotter, point):
    """Image (row, column) of a world point."""
    renderer = plotter.renderer
    renderer.SetWorldPoint(*point, 1.0)
    renderer.WorldToDisplay()
    x, y, _ = renderer.GetDisplayPoint()
    return int(round(SIZE[1] - 1 - y)), int(round(x))


def side_light():
    # A directional light from the upper +x side, so the two flanks of a ridge differ.
    return [pv.Light(position=(1.0, 0.0, 0.6), focal_point=(0, 0, 0), light_type="scene light")]


class ProgramWatch:
    """Record the shader program each render uses (a new handle means a new compile)."""

    def __init__(self, actor):
        self.handles = []
        self.actor = actor

        @vtk.calldata_type(vtk.VTK_OBJECT)
        def record(caller, event, program):
            self.handles.append(program.GetHandle())

        actor.GetMapper().AddObserver(vtk.vtkCommand.UpdateShaderEvent, record)

    def rebuild_times(self):
        # VTK rebuilds the shader source when one of these is newer than the last build.
        actor = self.actor
        return (actor.GetMapper().GetMTime(), actor.GetProperty().GetMTime(),
                actor.GetShaderProperty().GetShaderMTime())


# ------------------------------------------------------------------ features


def test_features_show_convex_litsphere_on_crests_and_concave_in_troughs():
    red, green, blue, grey = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0.5, 0.5, 0.5)
    grid = sine_relief()
    litspheres = {"convex": solid(red), "inflection": solid(green), "concave": solid(blue), "base": solid(grey)}
    image, plotter, _ = render(grid, style="features", litspheres=litspheres)
    for crest in (0.25, 1.25):  # sin = 1
        r, c = pixel(plotter, (crest, 1.0, AMPLITUDE))
        assert image[r, c, 0] > 230 and image[r, c, 1:].max() < 25, image[r, c]
    for trough in (0.75, 1.75):  # sin = -1
        r, c = pixel(plotter, (trough, 1.0, -AMPLITUDE))
        assert image[r, c, 2] > 230 and image[r, c, :2].max() < 25, image[r, c]
    r, c = pixel(plotter, (1.0, 1.0, 0.0))  # zero crossing: inflection
    assert image[r, c, 1] > 230 and image[r, c, [0, 2]].max() < 25, image[r, c]
    plotter.close()


def test_features_fall_back_to_base_litsphere_where_alpha_is_zero():
    grid = sine_relief(alpha=0.0)
    litspheres = {"convex": solid((1, 0, 0)), "concave": solid((0, 0, 1)), "base": solid((0.2, 0.8, 0.8))}
    image, plotter, _ = render(grid, style="features", litspheres=litspheres)
    r, c = pixel(plotter, (0.25, 1.0, AMPLITUDE))
    np.testing.assert_allclose(image[r, c], [51, 204, 204], atol=3)
    plotter.close()


def test_litsphere_lookup_follows_the_view_space_normal():
    # Quadrants of the picture (row 0 = top): red top-left, green top-right,
    # blue bottom-left, yellow bottom-right; a sphere seen from +z must show them in place.
    picture = np.zeros((64, 64, 3), np.float32)
    picture[:32, :32] = (1, 0, 0)
    picture[:32, 32:] = (0, 1, 0)
    picture[32:, :32] = (0, 0, 1)
    picture[32:, 32:] = (1, 1, 0)
    sphere = pv.Sphere(radius=1.0, theta_resolution=60, phi_resolution=60)
    n = sphere.n_points
    sphere.point_data["relief_membership"] = np.tile([1.0, 0.0, 0.0], (n, 1))
    sphere.point_data["relief_alpha"] = np.ones(n)
    sphere.point_data["relief_visibility"] = np.ones(n)
    sphere.point_data["relief_curvature"] = np.zeros(n)
    sphere.point_data["relief_normal"] = sphere.point_normals
    image, plotter, _ = render(sphere, style="features", litspheres={"convex": picture})
    expected = {(-0.5, 0.5): (255, 0, 0), (0.5, 0.5): (0, 255, 0), (-0.5, -0.5): (0, 0, 255),
                (0.5, -0.5): (255, 255, 0)}
    for (x, y), color in expected.items():
        r, c = pixel(plotter, (x, y, 0.7))
        np.testing.assert_allclose(image[r, c], color, atol=20)
    plotter.close()


# ------------------------------------------------------------------ accessibility


def test_accessibility_darkens_a_pit_and_leaves_flat_ground_unchanged():
    grid = pit_relief()
    # a light from the side: the floor is lit at half strength, so that a difference and a product differ
    plain, plotter, _ = render(grid, style="plain", lights=side_light())
    r0, c0 = pixel(plotter, (0.0, 0.0, -0.15))
    corner = pixel(plotter, (-0.85, -0.85, 0.0))
    plotter.close()
    base = 255.0 * np.asarray(params.BASE_COLOR)
    assert plain[r0, c0, :3].max() < 0.7 * base.min()
    for lambda_ in (0.1, 0.25):
        shaded, plotter, _ = render(grid, style="accessibility", lambda_=lambda_, lights=side_light())
        plotter.close()
        # flat ground: visibility 1, the very pixels of plain shading
        assert np.abs(shaded[corner] - plain[corner]).max() <= 1
        # pit floor: less the occluded share 1 - 0.3 ** lambda of an ambient light of the base colour
        expected = plain[r0, c0, :3] - (1.0 - 0.3**lambda_) * base
        assert expected.min() > 20  # (not clipped at 0: the test can tell a difference from a product)
        np.testing.assert_allclose(shaded[r0, c0, :3], expected, atol=3)


# ------------------------------------------------------------------ radiance scaling


def _crest_contrast(image, plotter, crest=1.25):
    # Brightness difference between the lit (+x) and the unlit flank, inside the convexity.
    lit = image[pixel(plotter, (crest + 0.12, 1.0, 0.0))].mean()
    unlit = image[pixel(plotter, (crest - 0.12, 1.0, 0.0))].mean()
    return lit - unlit


def test_radiance_scaling_with_zero_enhancement_equals_plain_shading():
    grid = sine_relief()
    plain, plotter, _ = render(grid, style="plain", lights=side_light())
    plotter.close()
    zero, plotter, _ = render(grid, style="radiance_scaling", enhancement=0.0, lights=side_light())
    plotter.close()
    assert np.array_equal(zero, plain)
    # the scale factor is continuous at 0: a tiny enhancement changes almost nothing
    tiny, plotter, _ = render(grid, style="radiance_scaling", enhancement=1e-3, lights=side_light())
    plotter.close()
    assert np.abs(tiny - plain).max() <= 2


def test_radiance_scaling_raises_the_contrast_across_a_ridge():
    grid = sine_relief()
    plain, plotter, _ = render(grid, style="plain", lights=side_light())
    base = _crest_contrast(plain, plotter)
    plotter.close()
    assert base > 10  # the side light does tell the flanks apart
    contrasts = []
    for enhancement in (0.5, 2.0):
        image, plotter, _ = render(grid, style="radiance_scaling", enhancement=enhancement, lights=side_light())
        contrasts.append(_crest_contrast(image, plotter))
        plotter.close()
    assert base < contrasts[0] < contrasts[1]


# ------------------------------------------------------------------ enhanced normals


def test_enhanced_normals_add_the_relief_tilt_to_the_detail():
    # beta = 0 (relief_normal is the base normal, +z): the enhanced style is plain.
    grid = sine_relief()
    plain, plotter, _ = render(grid, style="plain", lights=side_light())
    plotter.close()
    grid.point_data["relief_normal"] = np.tile([0.0, 0.0, 1.0], (grid.n_points, 1))
    flat, plotter, _ = render(grid, style="enhanced_normals", lights=side_light())
    plotter.close()
    assert np.abs(flat - plain).max() <= 1
    # The fitted normal (beta = 1 on an exact fit) doubles the tilt: the same surface in starker light.
    grid = sine_relief()
    enhanced, plotter, actor = render(grid, style="enhanced_normals", lights=side_light())
    (r0, c0), (r1, c1) = pixel(plotter, (0.2, 1.8, 0.0)), pixel(plotter, (1.8, 0.2, 0.0))
    plotter.close()
    detail = grid["relief_detail_normal"] if "relief_detail_normal" in grid.point_data else None
    drawn = actor.relief_surface.point_data["relief_normal"]
    tilt = np.arctan2(drawn[:, 0], drawn[:, 2])
    expected = np.arctan2(2 * grid["relief_normal"][:, 0], 2 * grid["relief_normal"][:, 2] - 1)
    np.testing.assert_allclose(tilt, expected, atol=2e-3)
    assert detail is None or np.abs(detail - drawn).max() > 0.01
    assert enhanced[r0:r1, c0:c1].std() > 1.2 * plain[r0:r1, c0:c1].std()


def test_plain_style_gives_the_pixels_of_vtk_own_shading():
    grid = sine_relief()
    mine, plotter, actor = render(grid, style="plain", base_color=(0.7, 0.6, 0.5))
    surface = actor.relief_surface
    plotter.close()
    plotter = pv.Plotter(off_screen=True, window_size=SIZE)
    mapper = vtk.vtkOpenGLPolyDataMapper()
    mapper.SetInputData(surface)
    mapper.ScalarVisibilityOff()
    vanilla = pv.Actor(mapper=mapper)
    vanilla.prop.interpolation = "phong"
    vanilla.prop.color = (0.7, 0.6, 0.5)
    plotter.add_actor(vanilla)
    plotter.camera_position = "xy"
    plotter.camera.parallel_projection = True
    plotter.render()
    reference = plotter.screenshot(return_img=True).astype(float)
    plotter.close()
    assert np.array_equal(mine, reference)


def test_null_specular_terms_are_left_out_and_come_back_with_specular():
    grid = sine_relief()
    programs = []

    def vanilla_picture(specular):
        plotter = pv.Plotter(off_screen=True, window_size=SIZE)
        mapper = vtk.vtkOpenGLPolyDataMapper()
        mapper.SetInputData(surface)
        mapper.ScalarVisibilityOff()
        vanilla = pv.Actor(mapper=mapper)
        vanilla.prop.interpolation = "phong"
        vanilla.prop.color = (0.7, 0.6, 0.5)
        vanilla.GetProperty().SetSpecularColor(actor.GetProperty().GetSpecularColor())  # its colour is a uniform
        vanilla.prop.specular = specular
        plotter.add_actor(vanilla)
        plotter.camera_position = "xy"
        plotter.camera.parallel_projection = True
        plotter.render()
        image = plotter.screenshot(return_img=True).astype(float)
        plotter.close()
        return image

    mine, plotter, actor = render(grid, style="plain", base_color=(0.7, 0.6, 0.5))
    actor.GetMapper().AddObserver(
        vtk.vtkCommand.UpdateShaderEvent,
        vtk.calldata_type(vtk.VTK_OBJECT)(lambda caller, event, program: programs.append(program)),
    )
    surface = actor.relief_surface
    plotter.render()
    assert "specularPower)" not in programs[-1].GetFragmentShader().GetSource()  # the light kit's pow terms
    actor.prop.specular = 0.6
    plotter.render()
    shiny = plotter.screenshot(return_img=True).astype(float)
    assert "specularPower)" in programs[-1].GetFragmentShader().GetSource()
    plotter.close()
    assert np.array_equal(mine, vanilla_picture(0.0))
    assert np.array_equal(shiny, vanilla_picture(0.6))
    assert np.abs(shiny - mine).max() > 10  # the specular highlights are drawn


# ------------------------------------------------------------------ parameters are uniforms


def test_parameter_changes_change_pixels_without_a_shader_rebuild():
    grid = sine_relief()
    grid.point_data["relief_visibility"] = 0.5 + 0.5 * grid.point_data["relief_membership"][:, 0]
    # tilted away from the base (+z): the enhanced normals differ from the detailed ones
    grid.point_data["relief_normal"] = np.tile([0.4, 0.0, np.sqrt(0.84)], (grid.n_points, 1))
    image, plotter, actor = render(grid, style="combined", lights=side_light())
    watch = ProgramWatch(actor)
    times = watch.rebuild_times()
    plotter.render()
    changes = [
        {"lambda_": 3.0},
        {"enhancement": 3.0},
        {"litspheres": {"convex": solid((0, 1, 1))}},
        {"style": "accessibility"},
        {"base_color": "tan"},
        {"style": "enhanced_normals", "normals": "detail"},
        {"normals": "enhanced"},
        {"reflectance": "litsphere"},
    ]
    for change in changes:
        pvrelief.set_relief_params(actor, **change)
        plotter.render()
        new = plotter.screenshot(return_img=True).astype(float)
        assert np.abs(new - image).max() > 10, f"{params} did not change the picture"
        image = new
    assert watch.rebuild_times() == times  # nothing VTK watches for a source rebuild changed
    plotter.close()
    assert len(watch.handles) == len(changes) + 1
    assert len(set(watch.handles)) == 1  # one program, never recompiled


def test_a_real_rebuild_is_detected():
    # The watch above can fail: a new replacement makes VTK compile a new program.
    image, plotter, actor = render(sine_relief(), style="features")
    watch = ProgramWatch(actor)
    plotter.render()
    times = watch.rebuild_times()
    actor.GetShaderProperty().AddFragmentShaderReplacement("//VTK::Light::Impl", False, "//VTK::Light::Impl\n", False)
    plotter.render()
    assert watch.rebuild_times() != times
    plotter.render()
    plotter.close()
    assert len(watch.handles) == 3 and len(set(watch.handles)) == 2


def test_shader_replacements_are_in_the_program():
    image, plotter, actor = render(sine_relief(), style="features")
    watch = ProgramWatch(actor)
    programs = []
    actor.GetMapper().AddObserver(
        vtk.vtkCommand.UpdateShaderEvent,
        vtk.calldata_type(vtk.VTK_OBJECT)(lambda caller, event, program: programs.append(program)),
    )
    plotter.render()
    plotter.close()
    fragment = programs[-1].GetFragmentShader().GetSource()
    vertex = programs[-1].GetVertexShader().GetSource()
    assert actor.shader_replacement_count == 6
    assert "vec3 reliefShade(" in fragment and "uniform sampler2D reliefLitSpheresA;" in fragment
    assert "in vec3 reliefMembership;" in vertex
    assert "//VTK::Light::Impl" in fragment  # the tag kept for VTK and later passes
    assert watch.handles


# ------------------------------------------------------------------ geometry and inputs


def test_mesh_is_drawn_as_its_detailed_surface_with_or_without_tcoords():
    plane = pv.Plane(i_resolution=40, j_resolution=40)  # has texture coordinates
    assert plane.active_texture_coordinates is not None
    plane.point_data["relief_height"] = 0.05 * np.sin(K * plane.points[:, 0])
    plane.point_data["relief_base_normal"] = np.tile([0.0, 0.0, 1.0], (plane.n_points, 1))
    with_tcoords, plotter, actor = render(plane, style="plain")
    plotter.close()
    expected = plane.points + plane.point_data["relief_height"][:, None] * [0, 0, 1]
    np.testing.assert_allclose(actor.relief_surface.points, expected, atol=1e-6)
    bare = plane.copy()
    bare.point_data.active_texture_coordinates_name = None
    for name in list(bare.point_data):
        if name not in ("relief_height", "relief_base_normal"):
            del bare.point_data[name]
    without, plotter, _ = render(bare, style="plain")
    plotter.close()
    assert np.array_equal(with_tcoords, without)
    assert with_tcoords[50:150, 50:150].std() > 5  # the relief is visible


def test_height_field_adds_base_height_and_heights():
    grid = pvrelief.height_field(np.full((5, 6), 0.5), spacing=0.1)
    grid.point_data["relief_base_height"] = np.full(grid.n_points, 2.0)
    plotter = pv.Plotter(off_screen=True)
    actor = add_relief(plotter, grid, style="plain")
    plotter.close()
    np.testing.assert_allclose(actor.relief_surface.points[:, 2], 2.5)
    assert actor.relief_surface.n_cells == 2 * 4 * 5


def test_missing_combined_arrays_are_computed(monkeypatch):
    calls = []

    def fake_analyze(dataset, parameters, **options):
        calls.append("analyze")
        out = dataset.copy()
        out.point_data["relief_fits"] = np.zeros((dataset.n_points, 5))
        return out

    def fake_combine(analysis, checked, **options):
        calls.append("combine")
        assert "relief_fits" in analysis.point_data
        return sine_relief(n=analysis.dimensions[0])

    monkeypatch.setattr(pvrelief.workflow, "analyze_with", fake_analyze)
    monkeypatch.setattr(pvrelief.workflow, "combine_with", fake_combine)
    bare = pvrelief.height_field(np.zeros((9, 9)))
    plotter = pv.Plotter(off_screen=True)
    add_relief(plotter, bare, style="features")
    assert calls == ["analyze", "combine"]
    assert "relief_membership" not in bare.point_data  # the caller's dataset is untouched
    fitted = fake_analyze(bare, None)
    calls.clear()
    add_relief(plotter, fitted, style="combined")
    assert calls == ["analyze", "combine"][1:]
    calls.clear()
    add_relief(plotter, sine_relief(n=9), style="combined")
    add_relief(plotter, bare, style="plain")
    assert calls == []
    plotter.close()


def test_bad_arguments_raise_clear_errors():
    grid = sine_relief(n=9)
    plotter = pv.Plotter(off_screen=True)
    with pytest.raises(ValueError, match="style"):
        add_relief(plotter, grid, style="cartoon")
    with pytest.raises(TypeError, match="unknown relief parameter"):
        add_relief(plotter, grid, gamma=2)
    with pytest.raises(ValueError, match="litspheres keys"):
        add_relief(plotter, grid, litspheres={"ridge": solid((1, 0, 0))})
    with pytest.raises(ValueError, match=r"litspheres\['convex'\]"):
        add_relief(plotter, grid, litspheres={"convex": np.zeros((4, 4))})
    with pytest.raises(ValueError, match="lambda_"):
        add_relief(plotter, grid, lambda_=-1)
    with pytest.raises(ValueError, match="base_color"):
        add_relief(plotter, grid, base_color="not-a-colour")
    with pytest.raises(TypeError, match="plotter"):
        add_relief(grid, grid)
    with pytest.raises(TypeError, match="PolyData"):
        add_relief(plotter, pv.UnstructuredGrid(), style="plain")
    with pytest.raises(ValueError, match="height field"):
        add_relief(plotter, pv.ImageData(dimensions=(4, 4, 4)), style="plain")
    bad = grid.copy()
    bad.point_data["relief_membership"] = np.zeros((grid.n_points, 2))
    with pytest.raises(ValueError, match="relief_membership"):
        add_relief(plotter, bad)
    with pytest.raises(TypeError, match="add_relief"):
        pvrelief.set_relief_params(pv.Actor(), lambda_=1)
    actor = add_relief(plotter, grid, lambda_=2.0)
    with pytest.raises(ValueError, match="enhancement"):
        actor.set_relief_params(enhancement=float("nan"), lambda_=5.0)
    assert actor.relief_params["lambda_"] == 2.0  # a rejected update changes nothing
    plotter.close()


# ------------------------------------------------------------------ lit-spheres, files


def test_default_litspheres_read_as_warm_convex_and_dark_cool_concave():
    spheres = default_litspheres()
    assert set(spheres) == {"convex", "inflection", "concave", "base"}
    for image in spheres.values():
        assert image.shape == (256, 256, 3) and image.dtype == np.float32
        assert 0.0 <= image.min() and image.max() <= 1.0
    convex, concave, inflection = (spheres[k].mean(axis=(0, 1)) for k in ("convex", "concave", "inflection"))
    assert convex[0] > convex[2] and concave[2] > concave[0]  # warm vs cool
    assert np.ptp(inflection) < 0.03  # neutral
    luminance = {k: spheres[k][128, 128] @ [0.2126, 0.7152, 0.0722] for k in spheres}  # facing the viewer
    assert luminance["convex"] > luminance["inflection"] > luminance["concave"] + 0.2  # bright to dark
    # Lit from the viewer: a slope is darker than the centre whichever way it faces, by the same amount.
    for image in spheres.values():
        grey = image @ np.float32([0.2126, 0.7152, 0.0722])
        slopes = grey[128, [88, 168]].tolist() + grey[[88, 168], 128].tolist()  # 18 degrees left, right, up, down
        assert max(slopes) < grey[128, 128] - 0.03 and np.ptp(slopes) < 0.01
    spheres["convex"][:] = 0  # a copy: the defaults stay intact
    assert default_litspheres()["convex"].max() > 0.5


def test_litsphere_is_lit_from_the_light_direction():
    image = litsphere((1, 1, 1), (0, 0, 0), light_direction=(-1, 1, 1), size=64)
    top_left, bottom_right = image[16, 16].mean(), image[48, 48].mean()
    assert top_left > bottom_right + 0.3
    with pytest.raises(ValueError, match="light"):
        litsphere((2, 0, 0), (0, 0, 0))


def test_litsphere_lookup_of_a_normal_facing_away_is_the_rim():
    from pvrelief.shading.cells import litsphere_lookup

    picture = litsphere((1, 1, 1), (0, 0, 0), light_direction=(-1, 1, 1), size=64)
    away = np.array([[0.6, 0.0, -0.8], [0.0, -0.3, -0.95], [0.0, 0.0, -1.0]])
    rim = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]])  # straight back: the bottom of the rim
    np.testing.assert_allclose(litsphere_lookup(picture, away), litsphere_lookup(picture, rim))
    front = litsphere_lookup(picture, np.array([[0.0, 0.0, 1.0]]))
    assert not np.allclose(front, litsphere_lookup(picture, away[2:]))  # the centre is not the back's texel


def test_litsphere_files_load_in_picture_order(tmp_path):
    picture = np.zeros((8, 10, 3), np.uint8)
    picture[:4] = (255, 0, 0)  # top half red
    path = tmp_path / "sphere.png"
    image = pv.ImageData(dimensions=(10, 8, 1))
    image.point_data["rgb"] = picture[::-1].reshape(-1, 3)  # VTK rows go up
    image.point_data.active_scalars_name = "rgb"
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    writer.Write()
    loaded = load_litsphere(path)
    np.testing.assert_allclose(loaded, picture / 255.0)
    with pytest.raises(ValueError, match="no such image"):
        load_litsphere(tmp_path / "missing.png")


def test_screenshot_and_accessor_write_pictures(tmp_path):
    grid = sine_relief(n=21)
    path = tmp_path / "relief.png"
    image = pvrelief.screenshot(grid, path, style="combined", window_size=(120, 90), camera="xy")
    assert image.shape == (90, 120, 3) and path.is_file()
    shown = tmp_path / "shown.png"
    grid.relief.plot(style="features", off_screen=True, window_size=(80, 60), screenshot=str(shown))
    assert shown.is_file()


def test_screenshot_refuses_a_bad_dataset_camera_or_picture_file_before_drawing(tmp_path, monkeypatch):
    import pvrelief.shading.api as api

    monkeypatch.setattr(api, "picture", lambda *a, **k: pytest.fail("drawn before the checks"))
    grid = sine_relief(n=21)
    for dataset in (None, pv.MultiBlock([pv.Sphere()])):
        with pytest.raises(TypeError, match="dataset must be a pyvista.PolyData"):
            pvrelief.screenshot(dataset, tmp_path / "x.png")
    with pytest.raises(ValueError, match="camera must be one of auto.*got 'top'"):
        pvrelief.screenshot(grid, camera="top")
    with pytest.raises(ValueError, match="path: the picture must be a .png.*x.xyz"):
        pvrelief.screenshot(grid, tmp_path / "x.xyz")
    with pytest.raises(ValueError, match="cpos must be one of"):
        grid.relief.plot(cpos="front", off_screen=True)
    assert list(tmp_path.iterdir()) == []


def test_actor_is_a_pyvista_actor_usable_in_any_plotter():
    plotter = pv.Plotter(off_screen=True, window_size=SIZE)
    plotter.add_mesh(pv.Sphere(center=(3, 0, 0), radius=0.3))
    actor = add_relief(plotter, sine_relief(n=21), style="combined", name="relief")
    assert isinstance(actor, ReliefActor) and isinstance(actor, pv.Actor)
    assert plotter.actors["relief"] is actor
    plotter.render()
    assert plotter.screenshot(return_img=True).std() > 5
    plotter.close()


def test_update_relief_draws_new_arrays_with_the_same_program():
    grid = sine_relief()
    image, plotter, actor = render(grid, style="features")
    watch = ProgramWatch(actor)
    plotter.render()
    times = watch.rebuild_times()
    flipped = grid.copy()
    flipped.point_data["relief_membership"] = grid.point_data["relief_membership"][:, ::-1]  # convex <-> concave
    actor.update_relief(flipped)
    plotter.render()
    new = plotter.screenshot(return_img=True).astype(float)
    assert watch.rebuild_times() == times
    r, c = pixel(plotter, (0.25, 1.0, AMPLITUDE))  # a crest now shows the concave lit-sphere
    plotter.close()
    assert new[r, c, 2] > new[r, c, 0] and image[r, c, 0] > image[r, c, 2]
    assert len(set(watch.handles)) == 1
    with pytest.raises(ValueError, match="points"):
        actor.update_relief(sine_relief(n=11))


def test_a_bare_relief_is_analysed_and_combined_with_defaults():
    x = np.linspace(0.0, 2.0, 41)
    xx, _ = np.meshgrid(x, x)
    bare = pvrelief.height_field(AMPLITUDE * np.sin(K * xx), spacing=0.05)
    plotter = pv.Plotter(off_screen=True)
    actor = add_relief(plotter, bare, style="combined")
    plotter.close()
    assert list(bare.point_data) == ["relief_height"]  # untouched
    expected = pvrelief.combine(pvrelief.analyze(bare))
    drawn = actor.relief_surface.point_data
    for name in ("relief_membership", "relief_alpha", "relief_visibility", "relief_curvature"):
        np.testing.assert_allclose(drawn[name], expected.point_data[name], atol=1e-5, err_msg=name)
    from pvrelief.shading.normals import enhanced_shading_normal

    shading = enhanced_shading_normal(expected["relief_detail_normal"], expected["relief_normal"], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(drawn["relief_normal"], shading, atol=1e-5)
    scales, dt = expected.field_data["relief_scales"], expected.field_data["relief_spacing"][0]
    assert actor.relief_surface.field_data["relief_support_length"][0] == pytest.approx(np.mean((scales - 1) * dt))


def test_radiance_scaling_does_not_depend_on_the_model_size():
    grid = sine_relief()
    big = grid.copy()
    big.spacing = tuple(10 * s for s in grid.spacing)
    big.point_data["relief_height"] = 10 * grid.point_data["relief_height"]
    big.point_data["relief_curvature"] = grid.point_data["relief_curvature"] / 10
    big.field_data["relief_spacing"] = 10 * grid.field_data["relief_spacing"]
    small_image, plotter, _ = render(grid, style="radiance_scaling", enhancement=2.0, lights=side_light())
    plotter.close()
    big_image, plotter, _ = render(big, style="radiance_scaling", enhancement=2.0, lights=side_light())
    plotter.close()
    plain, plotter, _ = render(grid, style="plain", lights=side_light())
    plotter.close()
    assert np.abs(small_image - plain).max() > 20
    assert np.abs(big_image - small_image).max() <= 2


@pytest.fixture(scope="module")
def bumpy_relief():
    """A combined relief mesh: a sphere with bumps, decomposed, analysed and combined."""
    sphere = pv.Sphere(radius=1.0, theta_resolution=48, phi_resolution=48)
    sphere.points = sphere.points * (1 + 0.03 * np.sin(12 * sphere.points[:, 0]))[:, None]
    return pvrelief.workflow.relief(sphere, scales=(5, 9), directions=4)


@pytest.mark.parametrize("style, light, view", [
    ("combined", None, "auto"),
    ("features", None, "iso"),
    ("accessibility", None, "+x"),  # PyVista's light kit
    ("plain", (315, 45), "auto"),
    ("radiance_scaling", (120, 30), "-y"),
])
def test_offscreen_picture_has_the_pixels_of_a_pyvista_plotter(bumpy_relief, style, light, view):
    """pvrelief.shading.offscreen (the picture of ``pvrelief render``) draws what add_relief draws in a Plotter."""
    from pvrelief.shading.camera import set_camera, set_light
    from pvrelief.shading.offscreen import relief_picture

    size = (160, 120)
    plotter = pv.Plotter(off_screen=True, window_size=size)
    actor = add_relief(plotter, bumpy_relief, style=style, reset_camera=False)
    set_camera(plotter, actor.relief_surface, view)
    set_light(plotter, light)
    expected = plotter.screenshot(return_img=True)
    plotter.close()
    picture = relief_picture(bumpy_relief, size=size, style=style, view=view, light=light)
    assert picture.shape == expected.shape == (120, 160, 3)
    assert expected.std() > 10
    np.testing.assert_array_equal(picture, expected)


def test_offscreen_picture_of_a_raster_with_holes_is_transparent_there():
    from pvrelief.shading.offscreen import relief_picture

    grid = sine_relief(n=41)
    valid = np.ones((41, 41), dtype=np.uint8)
    valid[15:25, 15:25] = 0
    grid.point_data["relief_valid"] = valid.ravel()
    picture = relief_picture(grid, size=(120, 120), view="iso", transparent=True, grid=True)
    assert picture.shape == (120, 120, 4)
    alpha = picture[..., 3]
    assert alpha[60, 60] == 0 and (alpha == 255).mean() > 0.3  # the hole in the middle, the rest drawn
