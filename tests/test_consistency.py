"""One tool: the same defaults and camera in every entry point, exports other programs open, quiet output."""

from __future__ import annotations

import inspect
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import cli
from pvrelief.export import save_ply
from pvrelief.pipeline import ReliefFilter
from pvrelief.shading import api
from pvrelief.shading._actor import ReliefActor
from pvrelief.shading.camera import set_camera
from pvrelief.shading.colormap import color_map
from pvrelief.shading.picture import picture, save_picture

ROOT = Path(__file__).resolve().parent.parent


def _default(function, name):
    return inspect.signature(function).parameters[name].default


def bust():
    """A tall lumpy box (a bust): up z, its face (more surface) on -y."""
    box = pv.Box(bounds=(-1, 1, -1.5, 1.5, -3, 3), level=30).triangulate()
    x, y, z = box.points.T
    front = y < -1.499
    y[front] += 0.15 * (1 + np.sin(10 * x[front]) * np.sin(10 * z[front]))
    box.points = np.c_[x, y, z]
    return box


@pytest.fixture(scope="module")
def relief():
    mesh = pvrelief.decompose(bust(), scale=0.3)
    return pvrelief.combine(pvrelief.analyze(mesh, scales=(7, 11), directions=4, backend="numpy"))


def test_style_and_shader_defaults_are_one_set():
    from pvrelief.viewer.session import ReliefSession

    styles = {
        "add_relief": _default(api.add_relief, "style"),
        "screenshot": _default(api.screenshot, "style"),
        "plot": _default(api.plot, "style"),
        "ReliefActor": _default(ReliefActor.__init__, "style"),
        "picture": _default(picture, "style"),
        "pvrelief render": cli.build_parser().parse_args(["render", "x.ply"]).style,
        "pvrelief demo": cli.build_parser().parse_args(["demo"]).style,
        "pvrelief analyze (.ply colours)": cli.build_parser().parse_args(["analyze", "x", "-o", "y.ply"]).style,
        "pvrelief render-raster": cli.build_parser().parse_args(["render-raster", "x.tif", "-o", "y.tif"]).style,
        "save_ply": _default(save_ply, "style"),
    }
    assert set(styles.values()) == {"combined"}, styles
    session = ReliefSession(pv.Sphere())
    assert session.params["style"] == "combined"
    args = cli.build_parser().parse_args(["render", "x.ply"])
    actor_defaults = ReliefActor(pvrelief.height_field(np.zeros((4, 4))), style="plain").relief_params
    for name, value in (("lambda_", pvrelief.params.LAMBDA), ("enhancement", pvrelief.params.ENHANCEMENT)):
        assert session.params[name] == getattr(args, name) == actor_defaults[name] == value
    # The combination's defaults: the CLI's and the filter's are combine's own.
    combine = inspect.signature(pvrelief.combine).parameters
    args = cli.build_parser().parse_args(["render", "x.ply"])
    relief_filter = ReliefFilter()
    for name in ("gamma", "beta"):
        assert getattr(args, name) == combine[name].default == getattr(relief_filter, name)
    assert tuple(args.scales) == tuple(relief_filter.scales) == tuple(session.scales)
    # The camera: every picture-making entry point starts from the same named view.
    assert _default(api.screenshot, "camera") == _default(api.plot, "cpos") == "auto"
    assert cli.build_parser().parse_args(["render", "x.ply"]).view == "auto"


def _object_share(image, background=255):
    """The object's bounding box as a share of the picture's width and height."""
    mask = np.any(np.abs(image.astype(int) - background) > 8, axis=-1)
    rows, cols = np.nonzero(mask)
    return (np.ptp(cols) + 1) / image.shape[1], (np.ptp(rows) + 1) / image.shape[0]


def test_screenshot_uses_the_render_camera_and_frames_the_object(relief, tmp_path):
    size = (240, 320)
    shot = pvrelief.screenshot(relief, window_size=size)
    # The command's picture of the same dataset at the same size: the same pixels.
    save_picture(picture(relief, size=size), tmp_path / "render.png")
    import skimage.io

    rendered = skimage.io.imread(tmp_path / "render.png")[..., :3]
    assert np.abs(shot.astype(int) - rendered.astype(int)).max() <= 1
    # The bust fills the picture along its tall side (the margin is 4 %) and is seen from its face
    # (-y): its height (6) across the picture's height, its width (2) across the width.
    width, height = _object_share(shot)
    assert height > 0.9 and 0.4 < width < 0.75
    # PyVista's own camera (looking down an iso diagonal, bounding sphere) leaves it much smaller.
    pyvista_view = pvrelief.screenshot(relief, window_size=size, camera=None)
    assert max(_object_share(pyvista_view)) < 0.8 * height


def test_set_camera_frames_each_subplot():
    plane = pv.Plane(i_size=4, j_size=1, direction=(0, 0, 1)).triangulate()
    plotter = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(400, 100))
    for k in range(2):
        plotter.subplot(0, k)
        plotter.add_mesh(plane, color="black")
        set_camera(plotter, plane)
    image = plotter.screenshot(return_img=True)
    plotter.close()
    for half in (image[:, :200], image[:, 200:]):
        width, height = _object_share(half)
        assert width > 0.9  # the long side across each subplot (not the whole window)


def test_ply_export_round_trip_and_header(relief, tmp_path):
    path = tmp_path / "relief.ply"
    save_ply(relief, path, style="combined", view="auto")
    read = pv.read(path)
    assert read.n_points == relief.n_points and read.n_cells == relief.triangulate().n_cells
    # The scan's own surface b + h n, and the colours as VTK's reader names them.
    detail = np.asarray(relief.points) + relief["relief_height"][:, None] * relief["relief_base_normal"]
    np.testing.assert_allclose(read.points, detail, atol=1e-5)
    colors = read["RGB"]
    assert colors.shape == (relief.n_points, 3) and colors.dtype == np.uint8
    # Seen from the face (-y): the face's vertices are lit, the back's face away and are darker.
    face, back = detail[:, 1] < -1.4, detail[:, 1] > 1.4
    assert colors[face].mean() > colors[back].mean() + 20
    # The header names every scalar field as a float vertex property, scalar_ before the array's name
    # (what CloudCompare loads as scalar fields), and the curvature once more as MeshLab's quality;
    # the binary block holds the arrays' values.
    raw = path.read_bytes()
    header, body = raw.split(b"end_header\n", 1)
    lines = header.decode("ascii").splitlines()
    assert lines[:2] == ["ply", "format binary_little_endian 1.0"]
    properties = [line.split()[-1] for line in lines if line.startswith("property float")]
    for name in ("relief_curvature", "relief_visibility", "relief_alpha", "relief_height",
                 "relief_membership_convexity", "relief_membership_concavity", "relief_normal_x", "relief_normal_z"):
        assert f"scalar_{name}" in properties
    assert "quality" in properties and not any(name.startswith("relief_") for name in properties)
    assert "property uchar red" in lines and "property list uchar int vertex_indices" in lines
    kinds = [(line.split()[-1], "<f4" if line.split()[1] == "float" else "u1")
             for line in lines if line.startswith("property ") and "list" not in line]
    vertices = np.frombuffer(body, dtype=kinds, count=relief.n_points)
    np.testing.assert_allclose(vertices["scalar_relief_curvature"], relief["relief_curvature"], rtol=1e-6)
    np.testing.assert_allclose(vertices["quality"], relief["relief_curvature"], rtol=1e-6)
    np.testing.assert_allclose(vertices["scalar_relief_membership_concavity"], relief["relief_membership"][:, 2],
                               rtol=1e-6)
    np.testing.assert_array_equal(np.c_[vertices["red"], vertices["green"], vertices["blue"]], colors)


def test_ply_export_opens_in_meshlab(relief, tmp_path):
    """MeshLab's own reader (PyMeshLab): the geometry, normals, colours and the curvature as its quality."""
    pymeshlab = pytest.importorskip("pymeshlab")
    path = tmp_path / "relief.ply"
    save_ply(relief, path)
    meshes = pymeshlab.MeshSet()
    meshes.load_new_mesh(str(path))
    mesh = meshes.current_mesh()
    assert mesh.vertex_number() == relief.n_points and mesh.face_number() == relief.triangulate().n_cells
    detail = np.asarray(relief.points) + relief["relief_height"][:, None] * relief["relief_base_normal"]
    np.testing.assert_allclose(mesh.vertex_matrix(), detail, atol=1e-5)
    colors = pvrelief.export.vertex_colors(relief)
    assert mesh.has_vertex_color() and np.ptp(colors) > 50
    np.testing.assert_array_equal(np.round(mesh.vertex_color_matrix()[:, :3] * 255), colors)
    assert mesh.has_vertex_scalar()
    np.testing.assert_allclose(mesh.vertex_scalar_array(), relief["relief_curvature"], rtol=1e-6, atol=1e-12)


@pytest.mark.skipif(shutil.which("CloudCompare") is None, reason="CloudCompare is not installed")
def test_ply_export_opens_in_cloudcompare(relief, tmp_path):
    """CloudCompare's command line loads the PLY and lists every relief array as a scalar field."""
    path = tmp_path / "relief.ply"
    save_ply(relief, path)
    env = {**_headless(), "QT_QPA_PLATFORM": "offscreen"}
    run = subprocess.run(["CloudCompare", "-SILENT", "-NO_TIMESTAMP", "-O", str(path), "-EXTRACT_VERTICES",
                          "-C_EXPORT_FMT", "ASC", "-ADD_HEADER", "-SEP", "SEMICOLON", "-SAVE_CLOUDS"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    (table,) = tmp_path.glob("*.asc")
    header = table.read_text().splitlines()[0].lstrip("/").split(";")
    values = np.loadtxt(table, delimiter=";", skiprows=1)
    assert values.shape[0] == relief.n_points
    # its names: the prefix dropped, underscores as spaces; colours and the arrays' values as written
    column = {name: values[:, k] for k, name in enumerate(header)}
    for name in ("relief curvature", "relief visibility", "relief membership concavity", "relief normal x"):
        assert name in column, header
    detail = np.asarray(relief.points) + relief["relief_height"][:, None] * relief["relief_base_normal"]
    np.testing.assert_allclose(np.c_[column["X"], column["Y"], column["Z"]], detail, atol=1e-5)  # the same order
    np.testing.assert_allclose(column["relief curvature"], relief["relief_curvature"], atol=1e-9)
    np.testing.assert_allclose(column["relief membership concavity"], relief["relief_membership"][:, 2], atol=1e-9)
    np.testing.assert_array_equal(np.c_[column["R"], column["G"], column["B"]], pvrelief.export.vertex_colors(relief))


def test_signed_arrays_get_a_centred_diverging_map():
    cmap, (low, high) = color_map(np.r_[np.linspace(-0.2, 0, 50), np.linspace(0, 1.0, 50)])
    assert cmap == "RdBu_r" and low == -high and high >= 0.95
    cmap, (low, high) = color_map(np.linspace(0.2, 1.0, 100))
    assert cmap == "viridis" and 0.2 <= low < high <= 1.0


def _headless(env=None):
    env = {**os.environ, **(env or {})}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    env.pop("VTK_DEFAULT_OPENGL_WINDOW", None)
    return env


def test_no_display_warnings_from_the_python_api():
    # A plain pyvista.Plotter after `import pvrelief`, as the examples and the README do.
    code = (
        "import numpy as np, pyvista as pv, pvrelief\n"
        "grid = pvrelief.height_field(np.random.default_rng(0).normal(size=(24, 24)))\n"
        "plotter = pv.Plotter(window_size=(64, 64))\n"
        "pvrelief.add_relief(plotter, grid, style='plain')\n"
        "plotter.screenshot('a.png')\n"
        "pvrelief.screenshot(grid, style='plain', window_size=(64, 64))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_headless(), timeout=300,
                         cwd=os.environ.get("TMPDIR", "/tmp"))
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr  # no "bad X server connection", nothing else


@pytest.mark.parametrize("script", ["dem.py", "filter_chain.py"])
def test_examples_print_no_warnings(script, tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "examples" / script)], capture_output=True, text=True,
                         env=_headless({"PVRELIEF_EXAMPLE_SMALL": "1"}), cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr


def test_cli_progress_is_clean_lines(tmp_path):
    run = subprocess.run([sys.executable, "-m", "pvrelief", "demo", "--resolution", "48", "-o", "demo.png",
                          "--backend", "numpy"], capture_output=True, text=True, env=_headless(), cwd=tmp_path,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    # Steps only, one per line: no progress bar's carriage returns, no VTK warning.
    assert "\r" not in run.stderr and "it/s" not in run.stderr and "WARN" not in run.stderr
    for line in run.stderr.splitlines():  # a step, or pvrelief's own one-line warning
        assert line.endswith(("...", "s)")) or line.startswith("pvrelief: warning: "), line


def _bench_style_detail():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_style_detail", ROOT / "benchmarks" / "bench_style_detail.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def engraved():
    """A height field with strokes (grooves), pits and ridges at the analysis' scales, and fine texture."""
    n = 160
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.6, round(0.6 * n)))
    rng = np.random.default_rng(3)
    height = 0.02 * np.sin(3 * x)  # a gentle base
    for _ in range(14):
        cx, cy, r = rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.5), rng.uniform(0.02, 0.05)
        height += rng.choice([-1, 1]) * 0.01 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / r**2)
    height -= 0.008 * np.exp(-(((y - 0.3) - 0.2 * np.sin(8 * x)) / 0.012) ** 2)  # a winding groove
    height += 0.0005 * rng.normal(size=height.shape)
    grid = pvrelief.height_field(height, spacing=1 / (n - 1))
    return pvrelief.combine(pvrelief.analyze(grid, scales=(9, 15, 21), directions=8, backend="numpy"))


@pytest.fixture(scope="module")
def valleys():
    """A DEM-like height field: broad ridges and valleys, the fine detail (ditches, field edges) in the valleys.

    Accessibility darkens the valleys, where the detail is: as a factor on the
    whole shading (the former formula) it showed 0.77 times plain's detail here.
    """
    n = 160
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.6, round(0.6 * n)))
    rng = np.random.default_rng(4)
    base = 0.04 * np.cos(2 * np.pi * 3 * x + 0.5 * np.sin(5 * y))
    floor = np.clip(-base / 0.04, 0, 1) ** 2  # 1 on the valley floors, 0 on the ridges
    fine = 0.3 * rng.normal(size=x.shape)
    for _ in range(40):
        angle, offset = rng.uniform(0, np.pi), rng.uniform(0, 1)
        fine -= np.exp(-((np.cos(angle) * x + np.sin(angle) * y - offset) / 0.006) ** 2)
    grid = pvrelief.height_field(base + 0.006 * floor * fine, spacing=1 / (n - 1))
    return pvrelief.combine(pvrelief.analyze(grid, scales=(9, 15, 21), directions=8, backend="numpy"))


@pytest.mark.parametrize("surface", ["engraved", "valleys"])
def test_every_style_at_its_defaults_shows_at_least_the_detail_of_plain(surface, request):
    bench = _bench_style_detail()
    energies = bench.style_energies(request.getfixturevalue(surface), size=(400, 240))
    for style, value in energies.items():
        assert value >= 1.02 * energies["plain"] or style == "plain", (style, energies)


def test_the_fitted_normal_alone_is_softer_than_plain(engraved):
    """The measure tells soft from detailed: the fitted normal alone (the former enhanced style) is softer."""
    bench = _bench_style_detail()
    plain = bench.style_energies(engraved, size=(400, 240))["plain"]
    smooth = engraved.copy()
    smooth["relief_detail_normal"] = engraved["relief_normal"]
    soft = bench.style_energies(smooth, size=(400, 240))["plain"]
    assert soft < 0.8 * plain


def test_enhanced_normals_at_beta_0_is_plain(engraved, tmp_path):
    import skimage.io

    flat = pvrelief.combine(engraved, beta=0.0)
    for style in ("plain", "enhanced_normals"):
        save_picture(picture(flat, style=style, size=(200, 120)), tmp_path / f"{style}.png")
    plain, enhanced = (skimage.io.imread(tmp_path / f"{s}.png").astype(int) for s in ("plain", "enhanced_normals"))
    assert np.abs(plain - enhanced).max() <= 2
