"""The ``pvrelief`` command: every subcommand on small inputs, and one-line errors with exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys
import types

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import cli
from pvrelief._opencl import opencl_available
from pvrelief.shading.camera import auto_view, frame

# Small and quick: few scales and directions (the defaults are for real scans).
FAST = ["--scales", "7", "11", "--directions", "4", "-q"]


def run(capsys, *argv):
    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def read_png(path):
    import skimage.io

    return skimage.io.imread(path)[..., :3].astype(float).mean(axis=-1)


@pytest.fixture(scope="module")
def groove_npy(tmp_path_factory):
    """A 40 x 40 raster (unit cells) with a V groove along y at column 20."""
    path = tmp_path_factory.mktemp("raster") / "groove.npy"
    col = np.arange(40.0)
    row = np.maximum(0.0, 3.0 - np.abs(col - 20.0)) * -1.0
    np.save(path, np.tile(row, (40, 1)))
    return path


@pytest.fixture(scope="module")
def bumpy_ply(tmp_path_factory):
    """A detailed mesh (a sphere with bumps, no relief_height): render must decompose it."""
    path = tmp_path_factory.mktemp("mesh") / "bumpy.ply"
    sphere = pv.Sphere(radius=1.0, theta_resolution=40, phi_resolution=40)
    sphere.points = sphere.points * (1 + 0.03 * np.sin(12 * sphere.points[:, 0]))[:, None]
    sphere.save(path)
    return path


def test_demo_writes_a_picture_where_the_inscription_reads(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "demo", "--resolution", 128, "--size", 400, 200)
    assert code == 0, err
    picture = tmp_path / "pvrelief-demo.png"
    assert out.strip() == f"wrote {picture.name}"
    assert "analyze" in err and "combine" in err  # progress of the steps
    image = read_png(picture)
    assert image.shape == (200, 400)

    # Project the tablet's vertices with the camera the command used and compare the
    # picture inside the letters' cuts with the stone of the panel around them.
    tablet = pvrelief.datasets.load_tablet(resolution=128)
    points = np.asarray(tablet.points) + tablet["relief_height"][:, None] * tablet["relief_base_normal"]
    side, up = auto_view(pv.PolyData(points, faces=tablet.faces), grid=False)
    np.testing.assert_allclose(side, [0, 0, 1])  # face on, from the front
    camera, _ = frame(points, side, up, (400, 200))
    scale, centre = camera["parallel_scale"], camera["focal_point"]
    col = np.round(200 + (points[:, 0] - centre[0]) / scale * 100).astype(int)
    row = np.round(100 - (points[:, 1] - centre[1]) / scale * 100).astype(int)
    assert col.min() >= 0 and col.max() < 400 and row.min() >= 0 and row.max() < 200
    assert col.max() - col.min() > 0.9 * 400  # framed tightly
    shade = image[row, col]
    letters = tablet["inscription"] == 1
    panel = (np.abs(points[:, 0]) < 25) & (np.abs(points[:, 1]) < 11) & ~letters
    assert shade[letters].mean() < 0.8 * shade[panel].mean()  # the cuts read darker than the stone


def test_render_raster_with_size_and_style(capsys, tmp_path, groove_npy):
    out_png = tmp_path / "groove.png"
    code, out, err = run(capsys, "render", groove_npy, "-o", out_png, "--size", 120, 100, "--style", "accessibility",
                         "--backend", "numpy", *FAST)
    assert code == 0, err
    assert err == ""  # -q
    image = read_png(out_png)
    assert image.shape == (100, 120)
    # Seen from above, the groove (the middle columns) is darker than the flat ground.
    assert image[20:80, 57:63].mean() < image[20:80, 10:40].mean() - 10


def test_render_default_output_name(capsys, tmp_path, monkeypatch, groove_npy):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "render", groove_npy, "--size", 64, 64, *FAST)
    assert code == 0
    assert (tmp_path / "groove-relief.png").is_file() and "groove-relief.png" in out


def test_render_into_an_existing_folder(capsys, tmp_path, groove_npy):
    """``-o FOLDER`` with one input writes the default name into it, as ``cp FILE FOLDER`` does."""
    folder = tmp_path / "pictures"
    folder.mkdir()
    code, out, err = run(capsys, "render", groove_npy, "-o", folder, "--size", 64, 64, *FAST)
    assert code == 0, err
    assert read_png(folder / "groove-relief.png").shape[:2] == (64, 64)
    assert str(folder / "groove-relief.png") in out


def test_render_decomposes_a_mesh_without_heights(capsys, tmp_path, bumpy_ply):
    out_png = tmp_path / "bumpy.png"
    code, _, err = run(capsys, "render", bumpy_ply, "-o", out_png, "--size", 100, 100, "--relief-scale", 0.1,
                       "--scales", 7, 11, "--directions", 4)
    assert code == 0, err
    assert "decompose" in err and "relief scale 0.1" in err
    image = read_png(out_png)
    assert (image < 250).mean() > 0.3  # the sphere fills the picture


def test_analyze_then_render_reuses_the_saved_fits(capsys, tmp_path, groove_npy):
    saved = tmp_path / "groove.vti"
    code, out, err = run(capsys, "analyze", groove_npy, "-o", saved, "--fits", "--backend", "numpy", *FAST)
    assert code == 0, err
    grid = pv.read(saved)
    assert isinstance(grid, pv.ImageData) and grid.dimensions == (40, 40, 1)
    assert grid["relief_fits"].shape == (1600, 4 * 2 * 5)
    assert list(grid.field_data["relief_scales"]) == [7, 11]
    membership = grid["relief_membership"].reshape(40, 40, 3)
    # Concave in the groove's bottom, as combine says, saved for ParaView.
    assert membership[20, 20, 2] > 0.5 and membership[20, 20, 2] > membership[20, 5, 2]

    code, _, err = run(capsys, "render", saved, "-o", tmp_path / "again.png", "--size", 50, 50)
    assert code == 0
    assert "analyze:" not in err and "combine" in err


def test_the_log_names_the_scale_lengths_analysed_and_where_automatic_ones_came_from(capsys, tmp_path, groove_npy):
    saved = tmp_path / "auto.vti"
    code, _, err = run(capsys, "analyze", groove_npy, "-o", saved, "--directions", "4", "--backend", "numpy")
    assert code == 0, err
    field = pv.read(saved).field_data
    lengths = " ".join(f"{length:.3g}" for length in field["relief_scale_lengths"])
    detail = f"{field['relief_detail_length'][0]:.3g}"
    assert f"scales: lengths {lengths} in the data's unit" in err and f"detail length {detail}" in err
    code, _, err = run(capsys, "analyze", groove_npy, "-o", saved, "--directions", "4", "--backend", "numpy",
                       "--scale-lengths", "6", "10")
    assert code == 0, err
    assert "scales: lengths 6 10 in the data's unit (7, 11 samples)" in err and "automatic" not in err


def test_analyze_mesh_to_vtp(capsys, tmp_path):
    tablet = pvrelief.datasets.load_tablet(resolution=32)
    tablet.save(tmp_path / "tablet.vtp")
    code, _, err = run(capsys, "analyze", tmp_path / "tablet.vtp", "-o", tmp_path / "out.vtp", "--backend", "numpy",
                       "--geometry", "base", "--fits", *FAST)
    assert code == 0, err
    mesh = pv.read(tmp_path / "out.vtp")
    assert mesh.n_points == tablet.n_points
    for name in ("relief_fits", "relief_membership", "relief_visibility", "relief_normal"):
        assert name in mesh.point_data
    np.testing.assert_array_equal(mesh["relief_height"], tablet["relief_height"])
    np.testing.assert_array_equal(mesh.points, tablet.points)


def test_analyze_saves_the_scan_itself_compressed_and_the_fits_when_asked(capsys, tmp_path):
    # A bumpy sphere: decomposed into a smooth base and heights, then saved as the scan it was.
    scan = pv.Sphere(radius=1.0, theta_resolution=40, phi_resolution=40)
    scan.points = scan.points + (0.02 * np.sin(15 * scan.points[:, [0]])) * scan.point_normals
    scan.save(tmp_path / "scan.ply")
    sizes = {}
    for name, options in {"lean": [], "fits": ["--fits"]}.items():
        out = tmp_path / f"{name}.vtp"
        code, _, err = run(capsys, "analyze", tmp_path / "scan.ply", "-o", out, *options, "--backend", "numpy", *FAST)
        assert code == 0, err
        sizes[name] = out.stat().st_size
        saved = pv.read(out)
        # The scan's own points, not the smoothed base.
        np.testing.assert_array_equal(saved.points, scan.points)
        assert "relief_height" not in saved.point_data and "relief_membership" in saved.point_data
        assert ("relief_fits" in saved.point_data) == (name == "fits")
        assert 'compressor="vtkZLibDataCompressor"' in out.read_bytes()[:400].decode("latin-1")
    assert sizes["lean"] < 0.5 * sizes["fits"]
    # Saved with its fits, the scan renders as the original does (no second decomposition).
    pictures = []
    for source in (tmp_path / "scan.ply", tmp_path / "fits.vtp"):
        path = tmp_path / f"{source.stem}.png"
        code, _, err = run(capsys, "render", source, "-o", path, "--size", 120, 120, "--view=-y", "--backend", "numpy",
                           *FAST)
        assert code == 0, err
        pictures.append(read_png(path).astype(float))
    assert "decompose" not in err
    assert np.abs(pictures[0] - pictures[1]).mean() < 0.5


def test_combine_and_shading_options_take_effect(capsys, tmp_path, groove_npy):
    saved = tmp_path / "flat-normals.vti"
    code, _, err = run(capsys, "analyze", groove_npy, "-o", saved, "--beta", 0, "--scale-weights", 1, 0.5, *FAST)
    assert code == 0, err
    grid = pv.read(saved)
    np.testing.assert_allclose(grid["relief_normal"], np.tile([0.0, 0.0, 1.0], (grid.n_points, 1)), atol=1e-6)
    # the mean of the scale weights inside, fading to 0 towards the borders (docs/math.md 6.3)
    np.testing.assert_allclose(grid["relief_alpha"].max(), 0.75, rtol=1e-6)
    assert np.all(grid["relief_alpha"] <= 0.75 + 1e-6)

    pictures = {}
    for name, options in {"plain": ["--style", "plain"], "lambda0": ["--style", "accessibility", "--lambda", 0],
                          "lambda8": ["--style", "accessibility", "--lambda", 8]}.items():
        path = tmp_path / f"{name}.png"
        code, _, err = run(capsys, "render", groove_npy, "-o", path, "--size", 80, 80, *options, *FAST)
        assert code == 0, err
        pictures[name] = read_png(path)
    assert np.abs(pictures["lambda0"] - pictures["plain"]).max() <= 2  # visibility ** 0 = 1
    assert pictures["lambda8"][20:60, 38:42].mean() < pictures["lambda0"][20:60, 38:42].mean() - 5


def _one_line_error(code, out, err):
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pvrelief: error: ") and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["render", "{tmp}/missing.ply"], "no such file"),
        (["render", "{tmp}/garbage.xyz"], "garbage.xyz"),
        (["render", "{tmp}/corrupt.npy"], "corrupt.npy"),
        (["render", "{raster}", "-o", "{tmp}/out.gif"], ".png"),
        (["render", "{raster}", "-o", "{tmp}/no/such/dir/out.png"], "does not exist"),
        (["render", "{raster}", "--scales", "4"], "odd"),
        (["render", "{raster}", "--size", "0", "10"], "positive integer"),
        (["render", "{raster}", "--style", "sketchy"], "invalid choice"),
        (["render", "{raster}", "--relief-scale", "-1"], "number >= 0"),
        (["render", "{raster}", "--beta", "-1"], "number >= 0"),
        (["render", "{raster}", "--scale-weights", "1"], "--scale-weights"),
        (["render", "{raster}", "--feature-filter", "0.5"], "--feature-filter"),
        (["render"], "INPUT"),
        (["analyze", "{raster}", "-o", "{tmp}/out.vtp"], ".vti"),
        (["analyze", "{raster}", "-o", "{tmp}/out.stl"], ".vtp"),
        (["analyze", "{raster}"], "--output"),
        (["demo", "--resolution", "8"], "at least 32"),
        (["view", "{tmp}/missing.vtp"], "no such file"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(capsys, tmp_path, groove_npy, argv, needle):
    (tmp_path / "garbage.xyz").write_text("not a mesh\n")
    (tmp_path / "corrupt.npy").write_bytes(b"\x93NUMPY garbage")
    argv = [a.format(tmp=tmp_path, raster=groove_npy) for a in argv]
    line = _one_line_error(*run(capsys, *argv))
    assert needle in line


def test_a_bad_light_is_refused_before_the_analysis(capsys, monkeypatch, groove_npy):
    def analyze(*args, **kwargs):
        raise AssertionError("analysed before the light was checked")

    monkeypatch.setattr(pvrelief.workflow, "analyze_with", analyze)
    line = _one_line_error(*run(capsys, "render", groove_npy, "--light", "315", "95"))
    assert "--light" in line and "altitude" in line


def test_view_without_the_viewer_is_a_one_line_error(capsys, monkeypatch, groove_npy):
    monkeypatch.setitem(sys.modules, "pvrelief.viewer", None)  # import fails
    monkeypatch.delattr(pvrelief, "viewer", raising=False)  # even when an earlier test imported it
    line = _one_line_error(*run(capsys, "view", groove_npy))
    assert "viewer is not available" in line


def test_view_calls_the_viewer(capsys, monkeypatch, groove_npy):
    calls = []
    fake = types.ModuleType("pvrelief.viewer")
    fake.serve = lambda path, **kw: calls.append((path, kw))
    monkeypatch.setitem(sys.modules, "pvrelief.viewer", fake)
    monkeypatch.setattr(pvrelief, "viewer", fake, raising=False)
    code, _, _ = run(capsys, "view", groove_npy, "--host", "0.0.0.0", "--port", 8123, "--vertical-scale", 2)
    assert code == 130  # serve returns when a signal stops the server: an interrupted program
    assert calls == [(str(groove_npy), {"host": "0.0.0.0", "port": 8123, "vertical_scale": 2.0})]


def test_auto_view_of_a_bust_looks_at_the_face():
    # A tall box (up: z), deeper along y than wide along x, with a lump (a face) on its -y
    # side: the camera looks along y from that side, up +z.
    bust = pv.Box(bounds=(-1, 1, -1.5, 1.5, -3, 3), level=40).triangulate()
    x, y, z = bust.points.T
    front = y < -1.499
    # Features carved into the front face (inward: the bounds stay the same) add surface there.
    y[front] += 0.1 * (1 + np.sin(12 * x[front]) * np.sin(12 * z[front]))
    bust.points = np.c_[x, y, z]
    side, up = auto_view(bust, grid=False)
    np.testing.assert_allclose(side, [0, -1, 0])
    np.testing.assert_allclose(up, [0, 0, 1])
    # A slab facing -z is seen from -z.
    slab = pv.Plane(i_size=4, j_size=2, direction=(0, 0, -1)).triangulate()
    side, up = auto_view(slab, grid=False)
    np.testing.assert_allclose(side, [0, 0, -1])
    np.testing.assert_allclose(up, [0, 1, 0])


def test_styles_are_those_of_the_shading():
    from pvrelief.shading.styles import STYLES

    parser = cli.build_parser()
    for command in ("demo", "render", "render-raster"):
        (style,) = [a for a in parser._subparsers._group_actions[0].choices[command]._actions if a.dest == "style"]
        assert tuple(style.choices) == tuple(STYLES) and style.default == pvrelief.params.STYLE


@pytest.mark.parametrize("command", [None, "demo", "render", "analyze", "view"])
def test_help_has_examples(capsys, command):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([command, "--help"] if command else ["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "pvrelief" in text


def test_python_m_pvrelief():
    done = subprocess.run([sys.executable, "-m", "pvrelief", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "render" in done.stdout and "examples:" in done.stdout
    done = subprocess.run([sys.executable, "-m", "pvrelief", "render", "no-such-file.ply"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["pvrelief: error: no-such-file.ply: no such file"]


def test_a_command_that_fails_while_the_kernels_build_exits_with_its_error(tmp_path):
    # the kernels are built on a thread while the raster is read and planned; a raster too small for the scales
    # fails then: the exit waits for the build (a daemon thread inside PoCL's compiler aborted it, half the time)
    tiny = tmp_path / "tiny.npy"
    np.save(tiny, np.random.default_rng(0).random((3, 3)))
    for _ in range(4):
        done = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(tiny), "-q"], capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines() == [
            "pvrelief: error: dataset: the height field is too small for the automatic scales, whose longest slice "
            "(9 samples of 1 reach 4 on each side) goes beyond the data's extent (2.82843 across): give --scales of "
            "at most 5 samples"]


def test_render_of_a_raster_seen_from_above_needs_no_vtk_rendering(tmp_path, groove_npy):
    # drawn per pixel (pvrelief.shading.topdown): neither VTK's rendering nor PyVista's plotting (matplotlib) load
    script = ("import sys; from pvrelief import cli; code = cli.main(sys.argv[1:]); "
              "print(sorted(m for m in ('pyvista.plotting', 'matplotlib', 'vtkmodules.vtkRenderingOpenGL2') "
              "if m in sys.modules)); sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", script, "render", str(groove_npy), "-o", str(tmp_path / "g.png"),
                           *map(str, FAST)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "g.png").is_file()


@pytest.mark.skipif(not opencl_available(), reason="the bands of a raster are fitted on OpenCL")
@pytest.mark.parametrize("suffix", [".npy", ".tif"])
def test_the_commands_picture_of_a_raster_loads_neither_pyvista_nor_vtk_and_is_the_librarys(tmp_path, suffix):
    # pvrelief.grids: the raster is held in NumPy; more cells than the filter's sample (its strips, then the
    # bands) and a void (a transparent hole), at the default, automatic lengths
    import rasterio
    import skimage.io

    y, x = np.mgrid[0:520, 0:530] * 1.0
    height = 4 * np.sin(x / 47) * np.cos(y / 61) + 0.3 * np.sin(x / 3.1 + y / 4.3) + 0.2 * np.cos(x / 2.3 - y / 5.9)
    height[200:230, 300:340] = np.nan
    path = tmp_path / f"dem{suffix}"
    if suffix == ".npy":
        np.save(path, height)
    else:
        from affine import Affine

        with rasterio.open(path, "w", driver="GTiff", width=530, height=520, count=1, dtype="float64",
                           crs="EPSG:32633", transform=Affine(1.0, 0.0, 5e5, 0.0, -1.0, 4.1e6),
                           nodata=np.nan) as raster:
            raster.write(height[::-1], 1)
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "pvrelief", "render", str(path), "-o",
                           str(tmp_path / "dem.png"), "-q"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    imported = [line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")]
    assert "pyopencl" in imported and not [m for m in imported if m.split(".")[0] in ("pyvista", "vtkmodules")]
    from pvrelief.shading.picture import picture

    expected = picture(pvrelief.workflow.relief(pvrelief.read(path), keep_fits=False))
    drawn = skimage.io.imread(tmp_path / "dem.png")
    assert expected.shape == (1177, 1200, 4) and drawn.shape == expected.shape  # RGBA: the void is transparent
    assert np.array_equal(drawn, expected)
    assert (drawn[..., 3] == 0).mean() > 0.002 and drawn[..., :3].std() > 10


def test_the_commands_messages_name_its_options_not_the_librarys_arguments(capsys, tmp_path):
    # a raster too small for the scales asked: the library's "scales:" and "give scales=" are the command's --scales
    path = tmp_path / "small.npy"
    np.save(path, np.random.default_rng(0).normal(size=(5, 6)))
    code, _, err = run(capsys, "render", path, "-o", tmp_path / "s.png", "-q", "--scales", 31)
    assert code == 2 and err.startswith("pvrelief: error: --scales: 31 samples"), err
    code, _, err = run(capsys, "render", path, "-o", tmp_path / "s.png", "-q", "--scale-lengths", 40)
    assert code == 2 and err.startswith("pvrelief: error: --scale-lengths:") and "or --scales of at most" in err, err
    code, _, err = run(capsys, "render", path, "-o", tmp_path / "s.png", "-q")  # automatic lengths: most fits invalid
    assert code == 0 and "(give shorter --scale-lengths)" in err and "scale_lengths" not in err, err


def test_the_commands_picture_of_a_raster_without_an_opencl_device_is_the_numpy_backends(tmp_path, groove_npy):
    # the raster is read as a pvrelief.grids.Grid before the device is known; without one (an OpenCL loader that
    # finds no platform), the workflow takes its pyvista.ImageData and the picture is --backend numpy's (to a level of
    # rounding on a few pixels)
    import skimage.io

    no_device = {**os.environ, "OCL_ICD_VENDORS": str(tmp_path), "OPENCL_VENDOR_PATH": str(tmp_path)}
    errors = []
    for name, options, env in (("none.png", [], no_device), ("numpy.png", ["--backend", "numpy"], None)):
        done = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(groove_npy), "-o", str(tmp_path / name),
                               *FAST, *options], capture_output=True, text=True, timeout=300, env=env)
        assert done.returncode == 0, done.stderr
        errors.append(done.stderr)
    assert "OpenCL is unavailable" in errors[0] and "OpenCL" not in errors[1]
    none, numpy = (skimage.io.imread(tmp_path / name).astype(int) for name in ("none.png", "numpy.png"))
    assert none.shape == numpy.shape and np.abs(none - numpy).max() <= 1 and (none != numpy).mean() < 1e-3


def test_render_of_a_mesh_draws_with_vtk_without_pyvista_plotting(tmp_path, bumpy_ply):
    # pvrelief.shading.offscreen: PyVista's plotting (and matplotlib with it) is not imported for one picture
    script = ("import sys; from pvrelief import cli; code = cli.main(sys.argv[1:]); "
              "print(sorted(m for m in ('pyvista.plotting', 'matplotlib', 'vtkmodules.vtkRenderingOpenGL2') "
              "if m in sys.modules)); sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", script, "render", str(bumpy_ply), "-o", str(tmp_path / "b.png"),
                           *map(str, FAST)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "['vtkmodules.vtkRenderingOpenGL2']"
    assert read_png(tmp_path / "b.png").std() > 10


def test_the_program_flushes_its_output_and_exit_code_when_it_skips_the_teardown(tmp_path, bumpy_ply):
    # python -m pvrelief ends a one-shot command with os._exit: what it printed must still arrive, through a pipe
    out = tmp_path / "b.png"
    done = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(bumpy_ply), "-o", str(out),
                           *FAST[:-1]], capture_output=True, text=True, timeout=300)  # not quiet: stderr too
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == f"wrote {out}"
    assert "render: combined style" in done.stderr and read_png(out).std() > 10
    failed = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(bumpy_ply), "-o", str(tmp_path / "x.xyz")],
                            capture_output=True, text=True, timeout=300)
    assert failed.returncode == 2 and failed.stderr.startswith("pvrelief: error:")


def test_render_light_background_and_color_by(capsys, tmp_path, groove_npy):
    import skimage.io

    pictures = {}
    for name, options in {"east": ["--light", 90, 30], "west": ["--light", 270, 30],
                          "black": ["--background", "black"],
                          "curvature": ["--color-by", "relief_curvature"]}.items():
        path = tmp_path / f"{name}.png"
        code, _, err = run(capsys, "render", groove_npy, "-o", path, "--style", "plain", "--size", 120, 120, *options,
                           *FAST)
        assert code == 0, err
        pictures[name] = skimage.io.imread(path)[..., :3].astype(float)
    # A real directional light: the groove's two flanks (columns 17-19 face west, 21-23 east) swap
    # brightness when the light moves from east to west; the plain flat floor is lit alike.
    cols = lambda image, a, b: image[20:100, a:b].mean()  # noqa: E731
    scale = 120 / 40
    west_flank, east_flank = (int(17.5 * scale), int(19.5 * scale)), (int(20.5 * scale), int(22.5 * scale))
    assert cols(pictures["east"], *west_flank) > cols(pictures["east"], *east_flank) + 5
    assert cols(pictures["west"], *east_flank) > cols(pictures["west"], *west_flank) + 5
    # A black background only where there is no object: the groove raster fills the picture's middle.
    assert pictures["black"][0, 0].max() < 5 or pictures["black"][-1, -1].max() < 5
    # Colour by a signed array: a diverging map (blue and red), not the grey shading, with a scalar bar.
    image = pictures["curvature"]
    saturation = image.max(axis=-1) - image.min(axis=-1)
    assert saturation.max() > 100
    code, _, err = run(capsys, "render", groove_npy, "-o", tmp_path / "x.png", "--color-by", "relief_nothing", *FAST)
    assert code == 2 and "relief_nothing" in err
    code, _, err = run(capsys, "render", groove_npy, "-o", tmp_path / "x.png", "--background", "notacolour", *FAST)
    assert code == 2 and "--background" in err


def test_render_several_inputs_one_picture_each_never_the_same_file(capsys, tmp_path, groove_npy):
    folder = tmp_path / "in"
    folder.mkdir()
    heights = np.load(groove_npy)
    np.save(folder / "scan.npy", heights)
    np.savez(folder / "scan.npz", heights=heights)  # a twin: same name, another format
    np.save(folder / "other.npy", heights[:, ::-1])
    out = tmp_path / "out"
    out.mkdir()
    code, stdout, err = run(capsys, "render", folder, "-o", out, "--size", 40, 40, *FAST[:-1])
    assert code == 0, err
    written = sorted(p.name for p in out.iterdir())
    assert written == ["other-relief.png", "scan-npy-relief.png", "scan-npz-relief.png"]
    assert stdout.count("wrote") == 3 and err.count("[") == 3 and "\r" not in err  # one line per file
    # Two inputs that would write the same picture are refused before any work.
    (tmp_path / "b").mkdir()
    np.save(tmp_path / "b" / "other.npy", heights)
    code, _, err = run(capsys, "render", folder / "other.npy", tmp_path / "b" / "other.npy", "-o", out, *FAST)
    assert code == 2 and "would both write" in err


def test_auto_view_looks_at_the_detail_not_at_the_widest_side():
    """A gargoyle's wings: a smooth bulge on the back adds more surface than the carved face on the front."""
    statue = pv.Box(bounds=(-1, 1, -1.5, 1.5, -3, 3), level=40).triangulate()
    x, y, z = statue.points.T
    front, back = y < -1.499, y > 1.499
    y[front] += 0.05 * (1 + np.sin(15 * x[front]) * np.sin(15 * z[front]))  # carved: fine relief, little area
    y[back] += 1.2 * (1 - (x[back] / 1.0) ** 2) * (1 - (z[back] / 3.0) ** 2)  # a wide smooth wing
    statue.points = np.c_[x, y, z]
    side, up = auto_view(statue, grid=False)
    np.testing.assert_allclose(side, [0, -1, 0])
    np.testing.assert_allclose(up, [0, 0, 1])


def test_options_that_change_nothing_in_the_picture_are_warned_about(capsys, tmp_path):
    np.save(tmp_path / "dem.npy", np.random.default_rng(0).normal(size=(48, 48)).cumsum(0))
    dem, out = tmp_path / "dem.npy", tmp_path / "out.png"
    code, _, err = run(capsys, "render", dem, "-o", out, "--light", 0, 90, "--beta", 3, "--scale-weights", 0, 0, 0,
                       "--directions", 4)
    assert code == 0
    assert "warning: --light changes nothing in the combined style" in err
    assert "warning: --beta changes nothing in the combined style" in err
    assert "warning: --scale-weights are all 0" in err
    code, _, err = run(capsys, "render", dem, "-o", out, "--light", 0, 90, "--beta", 3, "--style", "enhanced_normals",
                       "--directions", 4)
    assert code == 0 and "warning" not in err
    code, _, err = run(capsys, "render", dem, "-o", tmp_path / "out.tif", "--directions", 4)  # no georeference
    assert code == 0 and "warning: " in err and "the raster has no CRS, nor the GeoTIFF" in err


def test_out_of_range_counts_are_refused_as_the_options_they_are(capsys, tmp_path):
    np.save(tmp_path / "dem.npy", np.zeros((16, 16)))
    for option, value, needle in (("--directions", 1000, "argument --directions: directions must be at most 360"),
                                  ("--scales", 99999, "argument --scales: scales are at most 10001 samples")):
        code, _, err = run(capsys, "render", tmp_path / "dem.npy", "-o", tmp_path / "x.png", option, value)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
