"""A base that moves: pvrelief.deform and ReliefActor.deform against fresh analyses, rigid motions and pixels."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief.deform import Deformation
from pvrelief.shading.surface import relief_surface

LENGTH = np.pi * 10.0  # bent onto a half cylinder of radius 10
ANALYSIS = {"relief_scale": 0.5, "scales": (9, 15, 21), "directions": 8}


def slab(nx=180, ny=60):
    """A detailed open slab over [0, LENGTH] x [0, WIDTH]: a bump, a ring groove and a cross-hatched texture."""
    width = LENGTH * ny / nx
    x, y = np.meshgrid(np.linspace(0, LENGTH, nx), np.linspace(0, width, ny))
    h = 0.12 * np.sin(2 * np.pi * x / 2.2) * np.sin(2 * np.pi * y / 1.7)
    h += 0.25 * np.exp(-((x - LENGTH / 3) ** 2 + (y - width / 2) ** 2) / 0.8)
    h -= 0.2 * np.exp(-((np.hypot(x - 2 * LENGTH / 3, y - width / 2) - 1.5) ** 2) / 0.05)
    return pv.StructuredGrid(x, y, h).extract_surface(algorithm="dataset_surface").triangulate(), width


def bend(points, radius=LENGTH / np.pi):
    """(x, y, z) onto the cylinder of ``radius`` about the y axis, z along its radius (x in 0..LENGTH: half a turn)."""
    x, y, z = np.asarray(points, dtype=np.float64).T
    theta = (x - LENGTH / 2) / radius
    return np.c_[(radius + z) * np.sin(theta), y, (radius + z) * np.cos(theta)]


def angles(a, b):
    a = np.asarray(a, np.float64) / np.linalg.norm(a, axis=1, keepdims=True)
    b = np.asarray(b, np.float64) / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1)))


@pytest.fixture(scope="module")
def flat():
    detailed, width = slab()
    return detailed, width, pvrelief.workflow.relief(detailed, **ANALYSIS)


def test_bent_slab_matches_a_fresh_analysis_of_the_bent_scan(flat):
    detailed, width, relief = flat
    moved = pvrelief.deform(relief, bend(relief.points))
    bent = detailed.copy()
    bent.points = bend(detailed.points)
    fresh = pvrelief.workflow.relief(bent, **ANALYSIS)

    x, y = detailed.points[:, 0], detailed.points[:, 1]
    margin = (ANALYSIS["scales"][-1] - 1) * float(fresh.field_data["relief_spacing"][0])  # a whole support
    inner = (x > margin) & (x < LENGTH - margin) & (y > margin) & (y < width - margin)
    assert inner.mean() > 0.4
    drawn, redrawn = relief_surface(moved), relief_surface(fresh)
    for name in ("Normals", "relief_normal"):  # the shading normals: plain, and the enhanced style's
        turned = angles(drawn[name], redrawn[name])
        assert np.median(turned[inner]) < 3.0, name
    # the same normals without carrying them would be off by the bend itself (up to 90 degrees)
    assert np.median(angles(relief_surface(relief)["Normals"], redrawn["Normals"])[inner]) > 20
    # the memberships are the relief's own: the fresh analysis finds them again
    assert np.abs(moved["relief_membership"] - fresh["relief_membership"])[inner].mean() < 0.05
    # the detailed surface drawn is the bent scan, as far as the decomposition reproduces it
    drift = np.linalg.norm(drawn.points - bent.points, axis=1)
    assert np.median(drift) < 0.1 * float(fresh.field_data["relief_spacing"][0])


def test_the_same_points_give_back_the_same_dataset(flat):
    relief = flat[2]
    again = pvrelief.deform(relief, relief.points)
    for name in ("relief_base_normal", "relief_frame", "relief_detail_normal", "relief_normal"):
        np.testing.assert_allclose(again[name], relief[name], atol=2e-6, err_msg=name)
    np.testing.assert_array_equal(again["relief_membership"], relief["relief_membership"])


def test_a_rigid_motion_turns_every_vector_with_it(flat):
    relief = flat[2]
    rotation = pv.transformations.axis_angle_rotation((1, 2, 3), 70)[:3, :3]
    moved = pvrelief.deform(relief, relief.points @ rotation.T + (5.0, -2.0, 1.0))
    for name in ("relief_base_normal", "relief_frame", "relief_detail_normal", "relief_normal"):
        np.testing.assert_allclose(moved[name], relief[name] @ rotation.T, atol=2e-5, err_msg=name)
    before, after = relief_surface(relief), relief_surface(moved)
    np.testing.assert_allclose(after.points, before.points @ rotation.T + (5.0, -2.0, 1.0), atol=1e-4)
    for name in ("relief_membership", "relief_visibility", "relief_curvature", "relief_height", "relief_fits"):
        np.testing.assert_array_equal(moved[name], relief[name])


def test_combining_the_deformed_fits_gives_the_carried_normals(flat):
    relief = flat[2]
    moved = pvrelief.deform(relief, bend(relief.points))
    again = pvrelief.combine(moved)
    assert np.percentile(angles(again["relief_normal"], moved["relief_normal"]), 99) < 0.05
    np.testing.assert_allclose(again["relief_membership"], relief["relief_membership"], atol=1e-5)


def test_base_normals_are_those_of_the_new_base(flat):
    relief = flat[2]
    moved = pvrelief.deform(relief, bend(relief.points))
    computed = moved.compute_normals(point_normals=True, cell_normals=False, split_vertices=False,
                                     consistent_normals=False, auto_orient_normals=False)["Normals"]
    assert np.percentile(angles(moved["relief_base_normal"], computed), 99) < 1.0
    # the half cylinder's radial direction, on the side the flat base's normals were (+z or -z)
    theta = (relief.points[:, 0] - LENGTH / 2) / (LENGTH / np.pi)
    side = np.sign(np.median(relief["relief_base_normal"][:, 2]))
    radial = side * np.c_[np.sin(theta), np.zeros_like(theta), np.cos(theta)]
    assert np.median(angles(moved["relief_base_normal"], radial)) < 1.0


def test_the_callers_dataset_is_not_modified(flat):
    relief = flat[2]
    points = relief.points.copy()
    normals = relief["relief_normal"].copy()
    moved = relief.relief.deform(bend(points))  # the accessor
    np.testing.assert_array_equal(relief.points, points)
    np.testing.assert_array_equal(relief["relief_normal"], normals)
    assert not np.allclose(moved["relief_normal"], normals)


def test_a_decomposed_mesh_without_normals_gets_base_normals():
    detailed, _ = slab(40, 20)
    base = pvrelief.decompose(detailed, scale=0.5)
    bare = pv.PolyData(base.points.copy(), faces=base.faces)
    bare.point_data["relief_height"] = base["relief_height"]
    moved = pvrelief.deform(bare, bend(bare.points))
    np.testing.assert_allclose(moved["relief_base_normal"], pvrelief.deform(base, bend(base.points))
                               ["relief_base_normal"], atol=1e-5)


@pytest.mark.parametrize(
    ("dataset", "points", "error", "message"),
    [
        (lambda r: pvrelief.height_field(np.zeros((8, 8))), lambda r: np.zeros((64, 3)), TypeError, "height field"),
        (lambda r: r.cast_to_unstructured_grid(), lambda r: r.points, TypeError, "PolyData"),
        (lambda r: pv.PolyData(r.points), lambda r: r.points, ValueError, "no polygons"),
        (lambda r: pv.PolyData(r.points, faces=r.faces), lambda r: r.points, ValueError, "relief_height"),
        (lambda r: r, lambda r: r.points[:-1], ValueError, r"points must have shape \(10800, 3\)"),
        (lambda r: r, lambda r: np.where(np.arange(r.n_points)[:, None] == 5, np.nan, r.points), ValueError,
         "NaN"),
        (lambda r: r, lambda r: np.full((r.n_points, 3), "a"), TypeError, "real numbers"),
    ],
)
def test_bad_input(flat, dataset, points, error, message):
    relief = flat[2]
    with pytest.raises(error, match=message):
        pvrelief.deform(dataset(relief), points(relief))


def _picture(plotter):
    plotter.render()
    return plotter.screenshot(return_img=True).astype(np.int16)


def test_the_plotted_relief_moves_in_place_as_a_deformed_one_drawn_afresh(flat):
    relief = flat[2]
    bent = bend(relief.points)
    camera = [(0.0, -40.0, 25.0), (0.0, 5.0, 5.0), (0.0, 0.0, 1.0)]
    animated = pv.Plotter(off_screen=True, window_size=(240, 180))
    actor = pvrelief.add_relief(animated, relief)
    animated.camera_position = camera
    drawn = actor.relief_surface
    program = actor.GetShaderProperty().GetMTime()
    before = _picture(animated)
    actor.deform(bend(relief.points, radius=30.0))  # any pose first: the last one is what is drawn
    actor.deform(bent)
    after = _picture(animated)
    assert actor.relief_surface is drawn and actor.GetShaderProperty().GetMTime() == program
    fresh = pv.Plotter(off_screen=True, window_size=(240, 180))
    pvrelief.add_relief(fresh, pvrelief.deform(relief, bent))
    fresh.camera_position = camera
    reference = _picture(fresh)
    animated.close()
    fresh.close()
    assert np.abs(after - before).max(axis=2).mean() > 20  # it moved
    assert np.abs(after - reference).max(axis=2).mean() < 0.5  # to where the deformed dataset is drawn


def test_the_enhanced_normals_left_out_by_a_style_follow_the_pose_when_needed(flat):
    relief = flat[2]
    bent = bend(relief.points)
    camera = [(0.0, -40.0, 25.0), (0.0, 5.0, 5.0), (0.0, 0.0, 1.0)]
    animated = pv.Plotter(off_screen=True, window_size=(240, 180))
    actor = pvrelief.add_relief(animated, relief)  # combined: shaded with the detailed normals
    animated.camera_position = camera
    actor.deform(bent)
    drawn = actor.relief_surface.point_data["relief_normal"]  # reading the surface brings them to the pose
    np.testing.assert_allclose(drawn, relief_surface(pvrelief.deform(relief, bent))["relief_normal"], atol=1e-6)
    actor.deform(bend(relief.points, radius=30.0))
    actor.set_relief_params(style="enhanced_normals")  # a style that shades with them carries them
    after = _picture(animated)
    fresh = pv.Plotter(off_screen=True, window_size=(240, 180))
    pvrelief.add_relief(fresh, pvrelief.deform(relief, bend(relief.points, radius=30.0)), style="enhanced_normals")
    fresh.camera_position = camera
    reference = _picture(fresh)
    animated.close()
    fresh.close()
    assert np.abs(after - reference).max(axis=2).mean() < 0.5


def test_a_plotted_height_field_cannot_be_deformed():
    plotter = pv.Plotter(off_screen=True)
    actor = pvrelief.add_relief(plotter, pvrelief.height_field(np.zeros((8, 8))), style="plain")
    with pytest.raises(TypeError, match="height field"):
        actor.deform(np.zeros((64, 3)))
    plotter.close()


def test_a_deformation_made_once_serves_many_poses(flat):
    relief = flat[2]
    motion = Deformation(relief)
    for radius in (60.0, 30.0, LENGTH / np.pi):
        frames = motion.frames(bend(relief.points, radius))
        carried = motion.carry(frames)
        direct = pvrelief.deform(relief, bend(relief.points, radius))
        for name, values in carried.items():
            np.testing.assert_allclose(values, direct[name], atol=1e-6, err_msg=name)


def test_the_vtk_filter_deforms_as_the_function_and_keeps_its_set_up(flat):
    from vtkmodules.vtkCommonDataModel import vtkPolyData
    from vtkmodules.vtkCommonExecutionModel import vtkTrivialProducer

    relief = flat[2]
    pose = vtkTrivialProducer()
    deform = pvrelief.ReliefDeformFilter()
    deform.SetInputDataObject(0, relief)
    deform.SetInputConnection(1, pose.GetOutputPort())
    made = None
    for radius in (60.0, LENGTH / np.pi):
        moved = vtkPolyData()
        moved.ShallowCopy(pv.PolyData(bend(relief.points, radius)))
        pose.SetOutput(moved)
        deform.Update()
        out = pv.wrap(deform.GetOutput())
        expected = pvrelief.deform(relief, bend(relief.points, radius))
        for name in ("relief_base_normal", "relief_frame", "relief_detail_normal", "relief_normal"):
            np.testing.assert_allclose(out[name], expected[name], atol=1e-6, err_msg=name)
        np.testing.assert_allclose(out.points, expected.points)
        made = made or deform.deformation
        assert deform.deformation is made  # a new pose: no new set-up
    pose.SetOutput(pv.PolyData(relief.points[:10]))
    deform.Update()
    assert "points must have shape" in deform.GetLastError()
