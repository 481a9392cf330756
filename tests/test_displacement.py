"""Displacement maps analysed per texel (pvrelief.displacement): against the height-field path and a dense mesh,
across the atlas' seams, shaded per pixel without tessellation, written as images, glTF and OBJ, bad inputs."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from PIL import Image
from scipy.spatial import cKDTree

import pvrelief
from pvrelief import cli
from pvrelief.displacement import analyze_texels, displaced_surface, read_displacement, texel_maps
from pvrelief.displacement.atlas import atlas_of, sample_bilinear, texel_map
from pvrelief.displacement.export import (
    read_texture_maps,
    save_texture_maps,
    save_textured_glb,
    save_textured_obj,
    texel_colors,
)
from pvrelief.displacement.samples import load_displaced_sphere, load_textured_plane, sphere_relief
from pvrelief.shading.camera import frame, view_vectors
from pvrelief.shading.picture import picture

WEB = Path(__file__).resolve().parent.parent / "examples" / "web"
NODE_MODULES = Path(os.environ.get("PVRELIEF_NODE_MODULES", WEB / "node_modules"))
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def plane_heights(rows, cols, size=1.0):
    """Heights at the texel centres of a plane ``[0, size]^2`` (row 0 at the top, ``y = size``)."""
    r, c = np.mgrid[0:rows, 0:cols]
    x, y = (c + 0.5) * size / cols, (rows - r - 0.5) * size / rows
    return (0.03 * np.sin(2 * np.pi * x / 0.21) * np.cos(2 * np.pi * y / 0.17)
            + 0.02 * np.exp(-((x - 0.5) ** 2 + (y - 0.4) ** 2) / 0.005))


@pytest.fixture(scope="module")
def sphere():
    """The cube-mapped sphere (six charts, every cube edge a seam) analysed per texel."""
    base, values = load_displaced_sphere(quads=6, chart=48)
    return base, values, analyze_texels(base, values, strength=0.04)


@pytest.mark.parametrize("aspect", [1.0, 2.0])
def test_plane_gives_the_height_field_arrays(aspect):
    """A plane with a displacement map: the arrays of the height-field path on the same heights, at each texel.

    With ``aspect`` 2 the plane is twice as long as the picture is wide: its texels are twice as long as they are
    tall on the surface, and the slices, measured on the surface, still give the height field's arrays (which
    has cells of that shape)."""
    n, spacing = 64, 1.0 / 64
    heights = plane_heights(n, n, size=1.0)
    scales = (9, 17, 25)
    common = {"directions": 8, "vertical_scale": 1.0, "feature_filter": None}
    plane = load_textured_plane(quads=3).scale((aspect, 1.0, 1.0))
    textured = analyze_texels(plane, heights / 0.1 + 0.5, strength=0.1, midlevel=0.5,
                              scale_lengths=tuple((s - 1) * spacing for s in scales), **common)
    grid = pvrelief.workflow.relief(pvrelief.height_field(heights[::-1], spacing=(aspect * spacing, spacing)),
                                    scales=scales, **common)
    maps = texel_maps(textured)
    inner = (slice(13, n - 13), slice(13, n - 13))  # a support away from the borders
    for name, tolerance in (("membership", 0.03), ("visibility", 0.01), ("detail_normal", 0.02), ("normal", 0.01)):
        expected = np.asarray(grid.point_data["relief_" + name]).reshape(n, n, -1)[::-1]
        difference = np.abs(maps[name].reshape(n, n, -1) - expected)[inner].mean()
        assert difference < tolerance, (name, difference)
    curvature = np.asarray(grid.point_data["relief_curvature"]).reshape(n, n)[::-1][inner]
    assert np.abs(maps["curvature"][inner] - curvature).mean() < 0.02 * np.ptp(curvature)
    assert (maps["mask"] == 2).all()


def texel_points(atlas, tmap):
    inside = tmap.inside
    bary, tri = tmap.bary[inside], tmap.triangle[inside]
    return inside, np.einsum("tc,tcd->td", bary, atlas.points[atlas.triangles[tri]])


def test_sphere_per_texel_agrees_with_a_dense_mesh(sphere):
    """The displaced sphere per texel against the same relief on a dense sphere: memberships within 0.06.

    At the same lengths and vertical scale (the dense sphere's own is 30 against the charts' 43: their bases
    differ). The memberships are those of every feature, not only those the filter keeps (docs/math.md 6.4);
    with the filter's fall-back on half the points they agreed within 0.047."""
    base, values, textured = sphere
    dense = pv.Icosphere(radius=1.0, nsub=5)
    dense["relief_height"] = 0.5 * 0.04 * sphere_relief(dense.points)  # (value - 0.5) * strength
    reference = pvrelief.workflow.relief(
        dense, scale_lengths=tuple(textured.field_data["relief_scale_lengths"]),
        vertical_scale=float(np.ravel(textured.field_data["relief_vertical_scale"])[0]))
    atlas = atlas_of(base)
    inside, points = texel_points(atlas, texel_map(atlas, values.shape))
    _, nearest = cKDTree(np.asarray(reference.points)).query(points / np.linalg.norm(points, axis=1, keepdims=True))
    maps = texel_maps(textured)
    membership = np.abs(maps["membership"][inside] - reference["relief_membership"][nearest]).mean(axis=1)
    assert membership.mean() < 0.06
    # across the seams as well as elsewhere: texels within a texel's width (on the surface) of a cube edge
    on_sphere = points / np.linalg.norm(points, axis=1, keepdims=True)
    sorted_abs = np.sort(np.abs(on_sphere), axis=1)
    near_seam = sorted_abs[:, 2] - sorted_abs[:, 1] < 0.05
    assert near_seam.sum() > 500
    assert membership[near_seam].mean() < 0.07
    alpha = np.abs(maps["alpha"][inside] - reference["relief_alpha"][nearest])
    assert alpha[near_seam].mean() < 0.05  # fits cut by a seam would lose their weight there


def test_the_dense_mesh_is_one_surface_across_the_seams(sphere):
    """Seams are crossed: the dense mesh closes them (no boundary edge) and its heights agree on both sides."""
    base, values, _ = sphere
    mesh, atlas, lattice, _ = displaced_surface(base, values, strength=0.04)
    assert len(atlas.points) > len(atlas.surface_points)  # the drawn base is split along the seams
    edges = mesh.extract_feature_edges(boundary_edges=True, feature_edges=False, manifold_edges=False,
                                       non_manifold_edges=False)
    assert edges.n_cells == 0
    expected = 0.02 * sphere_relief(mesh.points)
    assert np.abs(mesh["relief_height"] - expected).max() < 0.002


def luminance(image):
    return np.asarray(image[..., :3], np.float64) @ LUMINANCE


def camera_of(surface, size, side, up):
    """The parallel camera pvrelief frames ``surface`` with, seen from ``side``."""
    return frame(np.asarray(surface.points), np.asarray(side, float), np.asarray(up, float), size)[0]


def screen_points(camera, points, size):
    """Pixel (col, row) of world points in the picture of a parallel ``camera`` (:func:`camera_of`)."""
    side = camera["position"] - camera["focal_point"]
    side = side / np.linalg.norm(side)
    right = np.cross(camera["up"], side)
    right /= np.linalg.norm(right)
    relative = np.asarray(points) - camera["focal_point"]
    scale = size[1] / (2 * camera["parallel_scale"])
    return np.stack([size[0] / 2 + relative @ right * scale, size[1] / 2 - relative @ camera["up"] * scale], axis=-1)


def band(lines):
    """Pixels within 1 px of ``lines`` (a boolean picture), and pixels 4 to 8 px from them."""
    from scipy.ndimage import distance_transform_edt

    distance = distance_transform_edt(~lines)
    return distance <= 1, (distance >= 4) & (distance <= 8)


def draw_segments(lines, ends, segments):
    height, width = lines.shape
    t = np.linspace(0, 1, 2000)[:, None]
    for a, b in segments:
        col, row = np.round(ends[a] + t * (ends[b] - ends[a])).astype(int).T
        keep = (col >= 0) & (col < width) & (row >= 0) & (row < height)
        lines[row[keep], col[keep]] = True


def crease_ratio(image, on, off):
    """The mean |Laplacian| of the luminance (of a Gaussian of a pixel: not the 8 bits' steps) on the edges over its
    mean away from them: 1 where no edge is seen, more where the picture bends along them."""
    from scipy.ndimage import gaussian_laplace

    lap = np.abs(gaussian_laplace(luminance(image), 1.0))
    inner = np.zeros_like(on)
    inner[10:-10, 10:-10] = True
    return lap[on & inner].mean() / lap[off & inner].mean()


def test_close_up_shows_no_triangle_edges():
    """A close-up of a coarse base: no crease of the picture along its edges, and the same picture over another
    triangulation; the per-vertex shading of the same base shows its edges by the same measure."""
    n = 128
    values = plane_heights(n, n) / 0.1 + 0.5
    options = {"strength": 0.1, "scale_lengths": (0.08, 0.16), "directions": 8}
    size = (400, 400)
    coarse = load_textured_plane(quads=2)
    textured = analyze_texels(coarse, values, **options)
    image = picture(textured, style="combined", size=size, view="+z")
    on, off = band(edge_lines(coarse, size))
    assert crease_ratio(image, on, off) < 1.3
    # another tessellation of the same base, the same picture
    other = analyze_texels(load_textured_plane(quads=3), values, **options)
    assert np.abs(luminance(picture(other, style="combined", size=size, view="+z")) - luminance(image)).mean() < 2.0
    # the control: the same relief at the vertices of a coarse base, interpolated over its triangles
    per_vertex = load_textured_plane(quads=4)
    maps = texel_maps(textured)
    uv = np.asarray(per_vertex.point_data["TCoords"])
    for name in ("membership", "alpha", "visibility", "curvature", "normal", "detail_normal", "base_normal"):
        per_vertex.point_data["relief_" + name] = sample_bilinear(maps[name], uv)
    control = picture(per_vertex, style="combined", size=size, view="+z")
    on, off = band(edge_lines(per_vertex, size))
    assert crease_ratio(control, on, off) > 2.5


def edge_lines(surface, size):
    """The edges of ``surface`` drawn in a picture of ``size`` seen from +z, framed as pvrelief frames it."""
    camera = camera_of(surface, size, *view_vectors("+z", surface))
    lines = np.zeros(size[::-1], bool)
    draw_segments(lines, screen_points(camera, surface.points, size),
                  surface.extract_all_edges().lines.reshape(-1, 3)[:, 1:])
    return lines


def gradient_ratio(image, on, off, mask):
    """The mean luminance gradient on the seams over its mean beside them."""
    gy, gx = np.gradient(luminance(image))
    magnitude = np.hypot(gx, gy)
    return magnitude[on & mask].mean() / magnitude[off & mask].mean()


def test_seams_leave_no_line(sphere):
    """Seen close, the atlas' seams leave no line in the picture; without the gutter the same measure sees them."""
    base, values, textured = sphere
    size = (500, 500)
    side = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)  # a corner of the cube: three seams meet
    up = np.array([0.0, 0.0, 1.0]) - side[2] * side
    camera = camera_of(base, size, side, up / np.linalg.norm(up))
    camera["parallel_scale"] *= 0.5  # a close-up of the corner

    def drawn(relief):
        plotter = pv.Plotter(off_screen=True, window_size=list(size))
        try:
            actor = pvrelief.add_relief(plotter, relief, style="combined")
            assert type(actor).__name__ == "TexturedReliefActor"
            plotter.camera.SetParallelProjection(True)
            plotter.camera.position = camera["position"]
            plotter.camera.focal_point = camera["focal_point"]
            plotter.camera.up = camera["up"]
            plotter.camera.parallel_scale = camera["parallel_scale"]
            plotter.renderer.ResetCameraClippingRange()
            return plotter.screenshot(return_img=True)
        finally:
            plotter.close()

    image = drawn(textured)
    lines = np.zeros(size[::-1], bool)
    t = np.linspace(-1, 1, 400)
    for axis in range(3):  # the cube's edges through the corner (1, 1, 1), on the sphere
        p = np.ones((len(t), 3))
        p[:, axis] = t
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        draw_segments(lines, screen_points(camera, p, size), zip(range(len(t) - 1), range(1, len(t))))
    on, off = band(lines)
    covered = luminance(image) < 250
    assert on[covered].sum() > 300
    assert gradient_ratio(image, on, off, covered) < 1.3
    bare = analyze_texels(base, values, strength=0.04, padding=0)  # no gutter: the filter reads the background
    assert gradient_ratio(drawn(bare), on, off, covered) > 1.5


def test_styles_change_without_rebuild(sphere):
    """The textured actor takes the styles and parameters of the per-vertex one; a style changes the picture."""
    _, _, textured = sphere
    plain = picture(textured, style="plain", size=(160, 160))
    features = picture(textured, style="features", size=(160, 160))
    assert np.abs(plain.astype(int) - features.astype(int)).mean() > 5
    plotter = pv.Plotter(off_screen=True, window_size=(160, 160))
    try:
        actor = pvrelief.add_relief(plotter, textured, style="plain")
        first = plotter.screenshot(return_img=True)
        pvrelief.set_relief_params(actor, style="features")
        plotter.render()
        second = plotter.screenshot(return_img=True)
        assert np.abs(first.astype(int) - second.astype(int)).mean() > 5
        assert actor.shader_replacement_count == 5
        with pytest.raises(TypeError, match="analyse the moved base again"):
            actor.deform(np.asarray(textured.points) * 2)
    finally:
        plotter.close()


def test_texture_maps_round_trip(sphere, tmp_path):
    """The PNG maps and their manifest read back as the maps (within their 8 or 16 bits)."""
    _, values, textured = sphere
    paths = save_texture_maps(textured, tmp_path, prefix="sphere", style="features")
    manifest = json.loads(Path(paths["manifest"]).read_text())
    assert manifest["size"] == [values.shape[1], values.shape[0]]
    back = read_texture_maps(paths["manifest"])
    maps = texel_maps(textured)
    covered = maps["mask"] > 0
    assert np.abs(back["membership"] - maps["membership"])[covered].max() <= 0.5 / 255 + 1e-6
    assert np.abs(back["visibility"] - maps["visibility"])[covered].max() <= 0.5 / 65535 + 1e-6
    scale = np.abs(maps["curvature"]).max()
    assert np.abs(back["curvature"] - maps["curvature"])[covered].max() <= scale / 32767
    assert np.abs(back["normal"] - maps["detail_normal"])[covered].max() <= 1.0 / 255 + 1e-6
    assert (back["color"] == texel_colors(textured, style="features")).all()
    with Image.open(paths["curvature"]) as image:
        assert image.mode.startswith("I") and float(image.text["pvrelief:scale"]) == pytest.approx(scale)


def test_gltf_round_trip_into_trimesh(sphere, tmp_path):
    """The textured .glb in trimesh: the base's points, texture coordinates and colour texture as written."""
    trimesh = pytest.importorskip("trimesh")
    _, _, textured = sphere
    path = tmp_path / "sphere.glb"
    save_textured_glb(textured, path, style="features")
    mesh = trimesh.load(path, force="mesh")
    colours = texel_colors(textured, style="features")
    texture = np.asarray(mesh.visual.material.baseColorTexture.convert("RGBA"))
    assert (texture == colours).all()
    uv = np.asarray(textured.point_data["TCoords"], np.float64)
    _, nearest = cKDTree(np.hstack([textured.points, uv])).query(np.hstack([mesh.vertices, mesh.visual.uv]))
    assert np.allclose(mesh.vertices, textured.points[nearest], atol=1e-6)
    assert np.allclose(mesh.visual.uv, uv[nearest], atol=1e-6)  # the same image at the same coordinates
    gltf = pytest.importorskip("pygltflib").GLTF2().load(str(path))
    extras = gltf.materials[0].extras["pvrelief"]
    assert {gltf.textures[extras[name]].name for name in ("membership", "normal", "visibility")} == \
        {"membership", "normal", "visibility"}
    if shutil.which("node") and (NODE_MODULES / "gltf-validator").is_dir():
        script = ("const fs=require('fs');require('gltf-validator').validateBytes(new Uint8Array(fs.readFileSync("
                  "process.argv[1]))).then(r=>console.log(JSON.stringify(r)))")
        run = subprocess.run(["node", "-e", script, str(path)], capture_output=True, text=True, timeout=120,
                             env={**os.environ, "NODE_PATH": str(NODE_MODULES)})
        report = json.loads(run.stdout)
        assert report["issues"]["numErrors"] == 0, report["issues"]["messages"]


def test_obj_round_trip_into_trimesh(sphere, tmp_path):
    """The textured .obj, its .mtl and colour image in trimesh: the same points, coordinates and colours."""
    trimesh = pytest.importorskip("trimesh")
    _, _, textured = sphere
    paths = save_textured_obj(textured, tmp_path / "sphere.obj", style="features")
    assert "map_Kd sphere-color.png" in Path(paths["mtl"]).read_text()
    mesh = trimesh.load(paths["obj"], force="mesh")
    image = np.asarray(mesh.visual.material.image.convert("RGBA"))
    colours = texel_colors(textured, style="features")
    assert (image == colours).all()
    uv = np.asarray(textured.point_data["TCoords"], np.float64)
    _, nearest = cKDTree(np.hstack([textured.points, uv])).query(np.hstack([mesh.vertices, mesh.visual.uv]))
    assert np.allclose(mesh.vertices, textured.points[nearest], atol=1e-6)
    assert np.allclose(mesh.visual.uv, uv[nearest], atol=1e-6)  # the same image at the same coordinates


@pytest.mark.parametrize("kind", ["png8", "png16", "tif16", "tif32", "exr"])
def test_displacement_images(kind, tmp_path):
    """8- and 16-bit PNG, TIFF and OpenEXR give the texel values Blender's Displace reads (0 to 1, floats as
    stored), row 0 at the top."""
    ramp = np.linspace(0, 1, 12).reshape(3, 4)
    if kind == "png8":
        data, expected = np.round(ramp * 255).astype(np.uint8), np.round(ramp * 255) / 255
    elif kind in ("png16", "tif16"):
        data, expected = np.round(ramp * 65535).astype(np.uint16), np.round(ramp * 65535) / 65535
    else:
        data = expected = (ramp * 3 - 1).astype(np.float32)
    path = tmp_path / f"d.{kind[:3]}"
    if kind.startswith("png"):
        Image.fromarray(data).save(path)
    elif kind.startswith("tif"):
        import tifffile

        tifffile.imwrite(path, data)
    else:
        OpenEXR = pytest.importorskip("OpenEXR")
        with OpenEXR.File({"type": OpenEXR.scanlineimage}, {"Y": data}) as exr:
            exr.write(str(path))
    values, normalized = read_displacement(path)
    assert normalized == (kind in ("png8", "png16", "tif16"))
    assert np.allclose(values, expected, atol=1e-7)


def test_grey_saved_as_rgb_is_grey(tmp_path):
    grey = np.tile(np.arange(16, dtype=np.uint8)[:, None] * 16, (1, 5))
    Image.fromarray(np.dstack([grey] * 3)).save(tmp_path / "rgb.png")
    assert np.allclose(read_displacement(tmp_path / "rgb.png")[0], grey / 255)


def test_bad_inputs_are_refused_clearly(tmp_path):
    plane = load_textured_plane()
    good = np.full((8, 8), 0.5)
    no_uv = pv.Plane().triangulate()
    no_uv.point_data.clear()
    with pytest.raises(ValueError, match="no texture coordinates"):
        analyze_texels(no_uv, good)
    outside = plane.copy()
    outside.point_data["TCoords"] = outside.point_data["TCoords"] * 2
    with pytest.raises(ValueError, match=r"must lie in \[0, 1\]"):
        analyze_texels(outside, good)
    stacked = pv.merge([load_textured_plane(), load_textured_plane().translate((2, 0, 0))], merge_points=False)
    with pytest.raises(ValueError, match="charts overlap"):
        analyze_texels(stacked, np.full((32, 32), 0.5))
    with pytest.raises(TypeError, match="pyvista.PolyData"):
        analyze_texels(pv.ImageData(dimensions=(4, 4, 1)), good)
    # wrong images
    normal_map = np.zeros((8, 8, 3), np.uint8)
    normal_map[...] = (128, 128, 255)
    normal_map[2:4, 2:4] = (200, 90, 220)
    with pytest.raises(ValueError, match="normal map"):
        analyze_texels(plane, normal_map)
    Image.fromarray(normal_map).save(tmp_path / "normals.png")
    with pytest.raises(ValueError, match=r"normals\.png.*channels differ"):
        analyze_texels(plane, tmp_path / "normals.png")
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    with pytest.raises(ValueError, match="broken.png"):
        read_displacement(tmp_path / "broken.png")
    (tmp_path / "disp.jpg").write_bytes(b"\xff\xd8\xff")
    with pytest.raises(ValueError, match="unknown image format"):
        read_displacement(tmp_path / "disp.jpg")
    with pytest.raises(ValueError, match="no such file"):
        read_displacement(tmp_path / "missing.png")
    with pytest.raises(ValueError, match="at least 2 x 2"):
        analyze_texels(plane, np.zeros((1, 8)))
    with pytest.raises(ValueError, match="NaN or infinite"):
        analyze_texels(plane, np.full((4, 4), np.nan))
    # bad midlevel and strength
    with pytest.raises(ValueError, match=r"midlevel must be in \[0, 1\].*128 of 255 is 0.502"):
        analyze_texels(plane, np.full((4, 4), 128, np.uint8), midlevel=128)
    with pytest.raises(ValueError, match="midlevel must be finite"):
        analyze_texels(plane, good, midlevel=float("nan"))
    with pytest.raises(TypeError, match="midlevel must be a real number"):
        analyze_texels(plane, good, midlevel="half")
    with pytest.raises(ValueError, match="strength must be finite"):
        analyze_texels(plane, good, strength=float("inf"))
    with pytest.raises(ValueError, match="relief_scale"):
        analyze_texels(plane, good, relief_scale=0.1)
    assert analyze_texels(plane, good.astype(np.float32), midlevel=3.0, directions=2, backend="numpy").n_points


def write_obj(base, path):
    atlas = atlas_of(base)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in atlas.surface_points]
    lines += [f"vt {u:.17g} {v:.17g}" for u, v in atlas.uv]
    lines += ["f " + " ".join(f"{atlas.surface_id[i] + 1}/{i + 1}" for i in tri) for tri in atlas.triangles]
    path.write_text("\n".join(lines) + "\n")


def test_command_line(tmp_path, capsys):
    """``render base.obj --displacement disp.png`` draws per pixel; ``analyze`` writes maps, .glb, .obj; bad
    options end with one line and code 2."""
    base, values = load_displaced_sphere(quads=4, chart=32)
    write_obj(base, tmp_path / "base.obj")
    Image.fromarray(np.round(values * 65535).astype(np.uint16)).save(tmp_path / "disp.png")
    os.chdir(tmp_path)
    assert cli.main(["render", "base.obj", "--displacement", "disp.png", "--strength", "0.08", "--size", "120",
                     "120", "-q"]) == 0
    drawn = np.asarray(Image.open("base-relief.png"))
    assert drawn.shape == (120, 120, 3) and (drawn < 250).any()
    textured = analyze_texels(base, values, strength=0.08)
    assert np.abs(drawn.astype(int) - picture(textured, size=(120, 120)).astype(int)).mean() < 1.0
    for output in ("maps", "base.glb", "out.obj"):
        assert cli.main(["analyze", "base.obj", "--displacement", "disp.png", "--strength", "0.08", "-o", output,
                         "-q"]) == 0
    assert (tmp_path / "maps" / "base-membership.png").is_file()
    assert (tmp_path / "out-color.png").is_file() and (tmp_path / "base.glb").is_file()
    capsys.readouterr()
    for arguments, message in (
        (["--midlevel", "128"], "midlevel must be in [0, 1]"),
        (["--relief-scale", "0.1"], "--relief-scale"),
        (["--products", "p.tif"], "--products"),
    ):
        assert cli.main(["render", "base.obj", "--displacement", "disp.png", *arguments, "-q"]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert cli.main(["render", "base.obj", "--displacement", "base.obj", "-q"]) == 2
    assert "unknown image format" in capsys.readouterr().err
    Path("flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert cli.main(["render", "flat.obj", "--displacement", "disp.png", "-q"]) == 2
    assert "no texture coordinates" in capsys.readouterr().err
