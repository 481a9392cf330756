"""The example web page (examples/web/index.html) shows a glTF export in three.js, in headless Chromium.

The page and the .glb are served from a temporary folder on 127.0.0.1 (three.js
from ``examples/web/node_modules``, installed by ``npm install`` there, as
``.ci/run`` does; nothing is fetched from outside). The canvas must show the
surface as pvrelief draws it: the same object in the same frame, in the same
colours (the style's, through glTF's linear ``COLOR_0`` and three.js's sRGB
output), and a colour map of a ``_RELIEF_*`` attribute when one is chosen.
Needs Debian's ``chromium`` and Playwright, as tests/test_viewer_browser.py.
"""

from __future__ import annotations

import base64
import functools
import io
import os
import shutil
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from pvrelief.export import exported_surface
from pvrelief.gltf import save_glb
from pvrelief.shading.camera import apply_camera, frame, view_vectors

CHROMIUM = os.environ.get("PVRELIEF_CHROMIUM", "/usr/bin/chromium")
WEB = Path(__file__).resolve().parent.parent / "examples" / "web"
NODE_MODULES = Path(os.environ.get("PVRELIEF_NODE_MODULES", WEB / "node_modules"))
# WebGL in headless Chromium without a GPU: SwiftShader
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
SIZE = (600, 400)

pytestmark = [
    pytest.mark.skipif(not (os.path.exists(CHROMIUM) or shutil.which(CHROMIUM)), reason=f"no {CHROMIUM}"),
    pytest.mark.skipif(not (NODE_MODULES / "three" / "build").is_dir(),
                       reason="no three.js (cd examples/web && npm install)"),
]
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
Image = pytest.importorskip("PIL.Image")


class QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def site(tmp_path_factory, bust_relief):
    """A folder with the page, three.js (a link to node_modules) and the bust's .glb, served on 127.0.0.1."""
    root = tmp_path_factory.mktemp("site")
    shutil.copy(WEB / "index.html", root / "index.html")
    (root / "node_modules").symlink_to(NODE_MODULES, target_is_directory=True)
    save_glb(bust_relief, root / "bust.glb", style="combined")
    try:
        save_glb(bust_relief, root / "bust-draco.glb", style="combined", encoding="draco")
    except ImportError:  # no DracoPy: its test skips
        pass
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(QuietHandler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", root
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture(scope="module")
def page(site):
    url, _ = site
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=60_000)
        try:
            page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
            page.set_default_timeout(60_000)
            page.errors = []
            page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: page.errors.append(str(e)))
            page.goto(url + "?model=bust.glb")
            page.wait_for_function("() => window.pvrelief && (window.pvrelief.ready || window.pvrelief.error)")
            yield page
        finally:
            browser.close()


def canvas_picture(page) -> np.ndarray:
    """The canvas's own pixels (the page's panel lies over it, not in it)."""
    data = page.evaluate("() => document.querySelector('canvas').toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data.split(",")[1]))).convert("RGB"), np.int16)


def mask(picture, background=255, tolerance=24):
    return np.any(np.abs(picture - background) > tolerance, axis=-1)


def vertex_colour_picture(relief, size):
    """The export's surface in its vertex colours, unlit, drawn by VTK with the camera of ``pvrelief render``."""
    import pyvista as pv

    surface, colors, _ = exported_surface(relief, style="combined", view="auto")
    side, up = view_vectors("auto", surface, False)
    plotter = pv.Plotter(off_screen=True, window_size=size)
    plotter.background_color = "white"
    plotter.add_mesh(surface, scalars=colors, rgb=True, lighting=False)
    apply_camera(plotter, frame(surface.points, side, up, size)[0])
    picture = plotter.screenshot(return_img=True)
    plotter.close()
    return np.asarray(picture[..., :3], np.int16)


def test_the_page_shows_the_surface_in_its_colours_from_its_view(page, site, bust_relief):
    assert page.evaluate("() => window.pvrelief.error") is None and page.errors == []
    attributes = page.evaluate("() => window.pvrelief.attributes")
    assert {"position", "normal", "color", "_relief_curvature"} <= set(attributes)
    shown = canvas_picture(page)
    Image.fromarray(shown.astype(np.uint8)).save(site[1] / "page.png")
    assert shown.shape[:2] == (SIZE[1], SIZE[0])
    drawn = vertex_colour_picture(bust_relief, SIZE)
    Image.fromarray(drawn.astype(np.uint8)).save(site[1] / "vtk.png")
    on_page, in_vtk = mask(shown), mask(drawn)
    # the same object in the same frame: the file's camera is pvrelief's
    overlap = (on_page & in_vtk).sum() / (on_page | in_vtk).sum()
    assert on_page.mean() > 0.2 and overlap > 0.95, (on_page.mean(), overlap)
    # the same picture: VTK blends the sRGB colours across a triangle, three.js the linear ones (as glTF says),
    # so pixels between vertices differ a little, and the whole not at all
    both = on_page & in_vtk
    assert np.abs(shown[both] - drawn[both]).mean() < 14 and abs(shown[both].mean() - drawn[both].mean()) < 12
    # at the vertices, the style's colours (stored sRGB taken for linear would be 30 to 50 levels lighter there)
    surface, colors, _ = exported_surface(bust_relief, style="combined", view="auto")
    side, up = view_vectors("auto", surface, False)
    camera = frame(surface.points, side, up, SIZE)[0]
    right = np.cross(camera["up"], side)
    offset, half = surface.points - camera["focal_point"], SIZE[1] / 2
    column = SIZE[0] / 2 + offset @ right / camera["parallel_scale"] * half
    row = half - offset @ camera["up"] / camera["parallel_scale"] * half
    facing = np.asarray(surface.point_data["Normals"]) @ side > 0.8  # the bust's front: none hidden
    error = np.abs(shown[row[facing].astype(int), column[facing].astype(int)] - colors[facing]).max(axis=1)
    assert facing.sum() > 500 and np.median(error) <= 4 and error.mean() < 8, (np.median(error), error.mean())


def test_a_relief_attribute_as_colours_changes_the_picture(page, site):
    before = canvas_picture(page)
    page.select_option("#colours", "_relief_curvature")
    after = canvas_picture(page)
    Image.fromarray(after.astype(np.uint8)).save(site[1] / "page-curvature.png")
    changed = np.abs(after - before).max(axis=-1) > 24
    assert changed.mean() > 0.1
    # a diverging map: red (one sign) and blue (the other) pixels on the surface
    red = (after[..., 0] > after[..., 2] + 60)
    blue = (after[..., 2] > after[..., 0] + 60)
    assert red.mean() > 0.002 and blue.mean() > 0.002, (red.mean(), blue.mean())
    page.select_option("#colours", "")
    np.testing.assert_array_equal(canvas_picture(page), before)
    assert page.errors == []


def test_a_draco_file_shows_the_same_picture(page, site):
    """three.js decodes the Draco file with the decoder it ships (from the same local folder)."""
    url, root = site
    if not (root / "bust-draco.glb").exists():
        pytest.skip("DracoPy is not installed")
    quantized = canvas_picture(page)
    other = page.context.browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
    try:
        errors = []
        other.on("pageerror", lambda e: errors.append(str(e)))
        other.goto(url + "?model=bust-draco.glb")
        other.wait_for_function("() => window.pvrelief && (window.pvrelief.ready || window.pvrelief.error)")
        assert other.evaluate("() => window.pvrelief.error") is None and errors == []
        draco = canvas_picture(other)
        Image.fromarray(draco.astype(np.uint8)).save(root / "page-draco.png")
    finally:
        other.close()
    # the same surface and colours; only the normals' bits and the order of the vertices differ
    assert (mask(draco) == mask(quantized)).mean() > 0.995
    assert np.abs(draco - quantized).mean() < 1.0, np.abs(draco - quantized).mean()
