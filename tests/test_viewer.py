"""The viewer's logic: which parameter re-runs combine, which only touches the shader, colour maps, export.

The trame page itself is driven in a real browser by ``test_viewer_browser.py``;
here the session and the application's state wiring are tested without a
browser, on a small analysed height field.
"""

from __future__ import annotations

import asyncio
import dataclasses
import io
import json
import socket
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import params
from pvrelief.shading.surface import relief_surface

pytest.importorskip("trame")
pytest.importorskip("trame_vtk")
pytest.importorskip("trame_vuetify")

from pvrelief.viewer import COMBINE_PARAMS, SHADER_PARAMS, ReliefSession, ReliefViewer  # noqa: E402
from pvrelief.viewer import session as session_module  # noqa: E402

SCALES = (5, 9)
SIZE = (160, 120)


def bumpy_grid():
    """Crests and troughs along x plus a pit: every style has something to show."""
    n = 40
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    z = 0.03 * np.sin(2 * np.pi * 3 * x) - 0.05 * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / 0.02)
    return pvrelief.height_field(z, spacing=1 / (n - 1))


@pytest.fixture(scope="module")
def analysis():
    return pvrelief.analyze(bumpy_grid(), scales=SCALES, directions=4)


@pytest.fixture
def session(analysis):
    session = ReliefSession(analysis)
    session.prepare()
    plotter = pv.Plotter(off_screen=True, window_size=list(SIZE))
    session.attach(plotter)
    yield session
    plotter.close()


class Spy:
    """Wraps a function and counts its calls: their keywords, and the fields of a parameter object passed."""

    def __init__(self, function):
        self.function, self.calls = function, []

    def __call__(self, *args, **kwargs):
        checked = [a for a in args if dataclasses.is_dataclass(a)]
        self.calls.append({**(dataclasses.asdict(checked[0]) if checked else {}), **kwargs})
        return self.function(*args, **kwargs)


@pytest.fixture
def spies(monkeypatch):
    combine = Spy(pvrelief.workflow.combine_with)
    set_params = Spy(session_module.set_relief_params)
    monkeypatch.setattr(pvrelief.workflow, "combine_with", combine)
    monkeypatch.setattr(session_module, "set_relief_params", set_params)
    return combine, set_params


def image(session):
    session.plotter.render()  # the screenshot alone may return the previous frame
    return session.plotter.screenshot(return_img=True).astype(np.int16)


def test_scales_come_from_the_analysis(analysis):
    # the analysis's lengths, not those asked for (an analysed dataset is not analysed again)
    lengths = [(n - 1) * float(analysis.field_data["relief_spacing"][0]) for n in SCALES]
    labels = ReliefSession(analysis, analysis=params.AnalysisParameters(scales=(35, 55, 75))).scale_labels
    assert labels == [f"{length:.3g} long" for length in lengths]
    assert ReliefSession(bumpy_grid(), analysis=params.AnalysisParameters(scales=(7, 11))).scale_labels == [
        "7 samples", "11 samples"]
    assert ReliefSession(bumpy_grid()).scale_labels == ["", "", ""]  # lengths chosen by the analysis, later


@pytest.mark.parametrize(
    "change",
    [{"scale_weights": (0.2, 1.0)}, {"feature_filter": (0.5, 3.0)}, {"gamma": 2.5}, {"beta": 0.0}],
    ids=lambda c: next(iter(c)),
)
def test_combine_parameter_reruns_combine_only(session, spies, change):
    combine, set_params = spies
    before = {name: np.array(session.actor.relief_surface.point_data[name]) for name in
              ("relief_membership", "relief_alpha", "relief_curvature", "relief_normal")}
    assert session.set_params(**change) == {"combine"}
    assert len(combine.calls) == 1 and not set_params.calls
    (name, value), = change.items()
    assert combine.calls[0][name] == value
    # the drawn surface now holds the new combination, as relief_surface draws it (the enhanced style's normal)
    drawn = session.actor.relief_surface.point_data
    assert any(not np.allclose(before[k], drawn[k]) for k in before)
    redrawn = relief_surface(session.combined).point_data
    for k in before:
        np.testing.assert_allclose(drawn[k], redrawn[k], rtol=1e-6, atol=1e-7)
    for k in ("relief_membership", "relief_alpha", "relief_curvature"):  # (drawn as combined)
        np.testing.assert_allclose(drawn[k], session.combined.point_data[k], rtol=1e-6)


@pytest.mark.parametrize(
    "change",
    [{"style": "accessibility"}, {"lambda_": 3.0}, {"enhancement": 0.0}, {"litspheres": "grey"}],
    ids=lambda c: next(iter(c)),
)
def test_shader_parameter_only_sets_shader_params(session, spies, change):
    combine, set_params = spies
    assert session.set_params(**change) == {"shader"}
    assert not combine.calls and len(set_params.calls) == 1
    (name, value), = change.items()
    if name == "litspheres":
        assert set(set_params.calls[0]["litspheres"]) == {"convex", "inflection", "concave", "base"}
    else:
        assert set_params.calls[0] == {name: value}
        assert session.actor.relief_params[name] == value


def test_mixed_change_does_both_and_unchanged_does_nothing(session, spies):
    combine, set_params = spies
    assert session.set_params(gamma=1.0, style="combined") == set()  # the current values (the defaults)
    assert session.set_params(gamma=2.0, style="features") == {"combine", "shader"}
    assert len(combine.calls) == 1 and len(set_params.calls) == 1


def test_parameter_groups_are_disjoint_and_complete(session):
    assert not set(COMBINE_PARAMS) & set(SHADER_PARAMS)
    assert set(session.params) == set(COMBINE_PARAMS) | set(SHADER_PARAMS)


def test_changes_change_the_picture(session):
    first = image(session)
    session.set_params(scale_weights=(0.0, 0.3))
    second = image(session)
    session.set_params(style="radiance_scaling")
    third = image(session)
    assert np.abs(second - first).mean() > 0.5
    assert np.abs(third - second).mean() > 0.5


def test_bad_parameters_are_refused(session):
    with pytest.raises(TypeError, match="unknown viewer parameter"):
        session.set_params(weights=(1, 1))
    with pytest.raises(ValueError, match=r"one weight per scale \(2\)"):
        session.set_params(scale_weights=(1, 1, 1))
    with pytest.raises(ValueError, match="style"):
        session.set_params(style="cartoon")
    with pytest.raises(ValueError, match="gamma"):
        session.set_params(gamma=-1)


def test_colour_map_of_an_array_with_scalar_bar(session):
    arrays = session.arrays()
    assert "relief_curvature" in arrays and "relief_membership [concavity]" in arrays
    assert not any(a.startswith("relief_fits") for a in arrays)
    shaded = image(session)
    session.set_array("relief_membership [concavity]")
    mapped = image(session)
    assert not session.actor.visibility and len(session.plotter.scalar_bars) == 1
    np.testing.assert_allclose(session._colour_mesh["value"], session.combined["relief_membership"][:, 2])
    assert np.abs(mapped - shaded).mean() > 1.0
    # a re-combination updates the mapped values
    session.set_params(scale_weights=(1.0, 0.0))
    np.testing.assert_allclose(session._colour_mesh["value"], session.combined["relief_membership"][:, 2])
    session.set_array("shading")
    assert session.actor.visibility and len(session.plotter.scalar_bars) == 0
    with pytest.raises(ValueError, match="array must be"):
        session.set_array("relief_fits")


def test_export_vtp_and_png(session, tmp_path):
    session.set_params(beta=0.5)
    path = tmp_path / "out.vtp"
    path.write_bytes(session.export_vtp())
    back = pv.read(path)
    assert back.n_points == session.dataset.n_points and "relief_fits" not in back.point_data
    np.testing.assert_allclose(back["relief_normal"], session.combined["relief_normal"])
    assert float(back.field_data["relief_beta"][0]) == 0.5
    png = session.export_png()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_background_progress_and_plain_preview():
    """Before the analysis the plain surface is drawn; afterwards the progress says ready."""
    session = ReliefSession(bumpy_grid(), analysis=params.AnalysisParameters(scales=SCALES, directions=4))
    plotter = pv.Plotter(off_screen=True, window_size=list(SIZE))
    try:
        session.attach(plotter)
        assert session.actor is not None and session.actor.relief_params["style"] == "plain"
        assert not session.ready and session.set_params(gamma=2.0) == set()  # remembered, applied by prepare
        session.prepare()
        session.show_relief()
        snap = session.progress.snapshot()
        assert snap["done"] and snap["stage"] == "ready" and snap["error"] is None
        assert float(session.combined.field_data["relief_gamma"][0]) == 2.0
        assert session.actor.relief_params["style"] == "combined"  # pvrelief.params.STYLE
    finally:
        plotter.close()


def test_app_state_changes_dispatch(analysis, monkeypatch):
    """A trame state change of a slider reaches the session: combine for a weight, shader for lambda."""
    viewer = ReliefViewer(analysis, window_size=SIZE)
    try:
        viewer.session.prepare()
        viewer.session.show_relief()
        calls = []
        monkeypatch.setattr(viewer.session, "set_params", lambda **kw: calls.append(kw) or {"x"})
        pushed = []
        viewer.ctrl.view_update = lambda: pushed.append(1)
        viewer.state.ready()  # as when the server starts: from now on changes call the handlers
        calls.clear(), pushed.clear()
        with viewer.state:
            viewer.state.weight_1 = 0.25
        assert calls == [{"scale_weights": (1.0, 0.25), "feature_filter": None, "gamma": 1.0, "beta": 1.0}]
        calls.clear()
        with viewer.state:
            viewer.state.lambda_ = 2.0
        assert calls == [{"style": "combined", "lambda_": 2.0, "enhancement": params.ENHANCEMENT,
                          "litspheres": "warm and cool"}]
        calls.clear()
        with viewer.state:
            viewer.state.filter_on, viewer.state.filter_range = True, [0.1, 0.4]
        assert calls[-1]["feature_filter"] == (0.1, 0.4)
        assert len(pushed) == 3
    finally:
        viewer.close()


SERVE = """
import pvrelief, pvrelief.viewer
grid = pvrelief.height_field(__import__("numpy").zeros((24, 24)), spacing=0.1)
pvrelief.viewer.serve(grid, scales=(5, 9), directions=4)
"""


def test_serve_prints_a_local_url_and_serves_the_page():
    env_path = str(Path(pvrelief.__file__).parent.parent)
    process = subprocess.Popen([sys.executable, "-c", SERVE], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True, env={**__import__("os").environ, "PYTHONPATH": env_path})
    try:
        line = ""
        while "pvrelief viewer:" not in line:
            line = process.stdout.readline()
            assert line, "the server exited before printing its URL"
        url = line.split()[-1]
        parts = urllib.parse.urlsplit(url)
        assert url.startswith("http://127.0.0.1:") and parts.query.startswith("secret=")
        secret = urllib.parse.parse_qs(parts.query)["secret"][0]
        assert len(secret) >= 24
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        # the client's launcher probe is answered (no 405 in the browser console), with the secret only
        probe = f"http://{parts.netloc}/paraview/"
        request = urllib.request.Request(probe, data=json.dumps({"secret": secret}).encode(), method="POST")
        with urllib.request.urlopen(request, timeout=10) as response:
            answer = json.loads(response.read())
        assert answer["sessionURL"].endswith("/ws") and answer["secret"] == secret
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(urllib.request.Request(probe, data=b"{}", method="POST"), timeout=10)
        assert refused.value.code == 403 and "secret" in json.loads(refused.value.read())["error"]
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_show_needs_an_event_loop():
    with pytest.raises(RuntimeError, match="event loop"):
        pvrelief.show(bumpy_grid())


def test_show_in_a_running_loop_serves_the_page(analysis):
    async def run():
        widget = pvrelief.show(analysis, height=300)
        try:
            await widget.viewer.server.ready
            html = await asyncio.to_thread(lambda: urllib.request.urlopen(widget.url, timeout=10).read())
            assert b"<html" in html.lower()
            assert widget.url in widget._repr_html_() and "height: 300px" in widget._repr_html_()
        finally:
            await widget.stop()

    asyncio.run(run())


def test_show_returns_with_its_port_listening(analysis):
    """A notebook loads the page as soon as the cell's output arrives, before the kernel's loop has run the
    server's task (it may be busy with the rest of the cell, its history, another task): the port listens
    from the moment show() returns, and a request sent then is answered once the loop runs the server."""

    async def run():
        widget = pvrelief.show(analysis, height=300)
        try:
            parts = urllib.parse.urlsplit(widget.url)
            # before the loop's next turn (nothing of the server's task has run): connected, not refused
            browser = socket.create_connection((parts.hostname, parts.port), timeout=5)
            with browser:
                browser.sendall(f"GET /?{parts.query} HTTP/1.1\r\nHost: {parts.netloc}\r\n"
                                "Connection: close\r\n\r\n".encode())

                def answer():
                    chunks = []
                    while chunk := browser.recv(65536):
                        chunks.append(chunk)
                    return b"".join(chunks)

                reply = await asyncio.wait_for(asyncio.to_thread(answer), 30)
            assert reply.startswith(b"HTTP/1.1 200") and b"<html" in reply.lower()
            await widget.viewer.server.ready
            html = await asyncio.to_thread(lambda: urllib.request.urlopen(widget.url, timeout=10).read())
            assert b"<html" in html.lower()
        finally:
            await widget.stop()

    asyncio.run(run())


def test_accessor_explore_is_show(analysis, monkeypatch):
    import pvrelief.viewer.app as app

    seen = []
    monkeypatch.setattr(app, "show", lambda dataset, **kw: seen.append((dataset, kw)) or "widget")
    assert analysis.relief.explore(height=400) == "widget"
    assert seen[0][0] is analysis and seen[0][1] == {"height": 400}


def test_coarse_copy_for_quick_pictures_follows_every_parameter(analysis, monkeypatch):
    """A large surface gets a coarse copy: fewer triangles, same parameters, shown only on request."""
    from pvrelief.viewer import session as session_module

    monkeypatch.setattr(session_module, "COARSE_MIN_POINTS", 100)  # the 40 x 40 grid counts as large
    session = ReliefSession(analysis)
    session.prepare()
    plotter = pv.Plotter(off_screen=True, window_size=list(SIZE))
    try:
        session.attach(plotter)
        full, coarse = session.actor, session.coarse_actor
        assert coarse is not None and not coarse.visibility and full.visibility
        assert coarse.relief_surface.n_cells < 0.5 * full.relief_surface.n_cells
        # its arrays are the surface's, at the nearest points
        tree_index = session._coarse[1]
        np.testing.assert_array_equal(coarse.relief_surface.point_data["relief_curvature"],
                                      full.relief_surface.point_data["relief_curvature"][tree_index])

        assert session.set_coarse(True) and coarse.visibility and not full.visibility
        session.set_params(style="radiance_scaling", enhancement=2.5)
        assert coarse.relief_params["style"] == "radiance_scaling" and coarse.relief_params["enhancement"] == 2.5
        before = np.array(coarse.relief_surface.point_data["relief_curvature"])
        session.set_params(gamma=3.0)  # combine: the coarse copy gets the new arrays too
        after = np.asarray(coarse.relief_surface.point_data["relief_curvature"])
        assert not np.allclose(after, before)
        np.testing.assert_array_equal(after, full.relief_surface.point_data["relief_curvature"][tree_index])

        # a quick picture: the coarse copy alone is combined now, the surface once the parameters rest
        count, surface_before = session.combine_count, np.array(full.relief_surface.point_data["relief_curvature"])
        session.set_params(quick=True, gamma=0.5)
        quick = np.array(coarse.relief_surface.point_data["relief_curvature"])
        assert session.combine_count == count + 1 and not np.allclose(quick, after)
        np.testing.assert_array_equal(full.relief_surface.point_data["relief_curvature"], surface_before)
        assert session.refresh() and session.combine_count == count + 2 and not session.refresh()
        # the copy's quick values were the surface's own at its points
        np.testing.assert_allclose(full.relief_surface.point_data["relief_curvature"][tree_index], quick, rtol=1e-6,
                                   atol=1e-6 * np.abs(quick).max())
        session.set_params(quick=True, beta=0.2)
        assert not session.set_coarse(False) and session.combine_count == count + 4  # the full picture: combined
        np.testing.assert_allclose(full.relief_surface.point_data["relief_normal"][tree_index],
                                   coarse.relief_surface.point_data["relief_normal"], atol=1e-6)
        # the surface draws what relief_surface draws of the new combination (the enhanced style's normal)
        redrawn = relief_surface(session.combined)
        for name in ("relief_normal", "relief_membership", "relief_curvature"):
            np.testing.assert_allclose(full.relief_surface.point_data[name], redrawn.point_data[name], atol=1e-6)

        session.export_png()  # exports the surface, never the coarse copy
        assert full.visibility and not coarse.visibility
        session.set_array("relief_curvature")  # a colour map always draws the surface
        assert not session.set_coarse(True) and not coarse.visibility
    finally:
        plotter.close()


def test_a_combination_made_at_rest_in_a_worker_is_drawn_only_if_the_parameters_held(analysis, monkeypatch):
    """The full combination of a large surface runs in the viewer's worker; a slider moved meanwhile drops it."""
    from concurrent.futures import ThreadPoolExecutor

    from pvrelief.viewer import session as session_module

    monkeypatch.setattr(session_module, "COARSE_MIN_POINTS", 100)
    session = ReliefSession(analysis)
    session.prepare()
    plotter = pv.Plotter(off_screen=True, window_size=list(SIZE))
    try:
        session.attach(plotter)
        full = session.actor.relief_surface
        before = np.array(full.point_data["relief_curvature"])
        session.set_params(quick=True, gamma=0.5)
        assert session.stale
        with ThreadPoolExecutor(1) as worker:
            made = worker.submit(session.combine_at_rest).result()
        np.testing.assert_array_equal(full.point_data["relief_curvature"], before)  # the worker draws nothing
        session.set_params(quick=True, gamma=0.7)  # the slider moved on
        assert not session.take_combination(made) and session.stale
        np.testing.assert_array_equal(full.point_data["relief_curvature"], before)
        with ThreadPoolExecutor(1) as worker:
            made = worker.submit(session.combine_at_rest).result()
        assert session.take_combination(made) and not session.stale and not session.refresh()
        redrawn = relief_surface(session.combined)
        assert not np.allclose(full.point_data["relief_curvature"], before)
        for name in ("relief_normal", "relief_membership", "relief_curvature"):
            np.testing.assert_allclose(full.point_data[name], redrawn.point_data[name], atol=1e-6)
    finally:
        plotter.close()


def test_small_surfaces_have_no_coarse_copy(session):
    assert session.coarse_actor is None and not session.set_coarse(True) and session.actor.visibility


def test_a_resized_window_is_framed_again_unless_the_camera_was_moved():
    """The browser sizes the render window to its view after the first fit: the whole surface stays in frame."""
    wide = pvrelief.height_field(np.zeros((20, 60)))  # three times wider than tall: its width sets the frame
    session = ReliefSession(wide, analysis=params.AnalysisParameters(scales=SCALES, directions=4))
    plotter = pv.Plotter(off_screen=True, window_size=[300, 200])
    try:
        session.attach(plotter)
        before = plotter.camera.parallel_scale
        plotter.render_window.SetSize(200, 200)  # narrower: the same scale would cut off both ends
        # parallel scale = half the view's height: half the width (59, times the margin) at this aspect
        assert plotter.camera.parallel_scale == pytest.approx(0.5 * 59 * 1.04, rel=1e-6)
        assert plotter.camera.parallel_scale > 1.4 * before
        plotter.camera.zoom(2.0)  # the user's own view is kept
        moved = plotter.camera.parallel_scale
        plotter.render_window.SetSize(300, 150)
        assert plotter.camera.parallel_scale == moved
        session.fit_view()  # "Reset view" frames again, and follows resizes again
        plotter.render_window.SetSize(200, 200)
        assert plotter.camera.parallel_scale == pytest.approx(0.5 * 59 * 1.04, rel=1e-6)
    finally:
        plotter.close()


@pytest.fixture(scope="module")
def lumpy_analysis():
    """A closed lumpy sphere, decomposed and analysed: about 10,000 vertices, each side hiding the other."""
    sphere = pv.Sphere(theta_resolution=50, phi_resolution=50).subdivide(1)
    x, y, z = sphere.points.T
    sphere.points = sphere.points * (1 + 0.03 * np.sin(12 * x) * np.cos(9 * y))[:, None]
    return pvrelief.analyze(pvrelief.decompose(sphere, scale=0.08), scales=SCALES, directions=4)


def window_picture(window):
    """What trame-vtk sends of a window: its back buffer as rendered last (no new render)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter

    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.ReadFrontBufferOff()
    grab.ShouldRerenderOff()
    grab.FixBoundaryOn()
    grab.Update()
    image = grab.GetOutput()
    width, height, _ = image.GetDimensions()
    return vtk_to_numpy(image.GetPointData().GetScalars()).reshape(height, width, -1).copy()


def whole_picture(session):
    """The picture of the surface drawn whole by its one actor (as before it was drawn in pieces)."""
    for piece in session.pieces:
        piece.visibility = False
    session.actor.visibility = True
    try:
        session.plotter.render_window.Render()
        return window_picture(session.plotter.render_window)
    finally:
        session.actor.visibility = False
        for piece in session.pieces:
            piece.visibility = True


def test_a_large_surface_drawn_piece_by_piece_gives_its_whole_picture_pixel_for_pixel(lumpy_analysis, monkeypatch):
    monkeypatch.setattr(session_module, "PIECE_TRIANGLES", 4000)
    session = ReliefSession(lumpy_analysis)
    session.prepare()
    plotter = pv.Plotter(off_screen=True, window_size=[240, 200])
    plotter.render_window.SetMultiSamples(0)  # as the viewer's
    try:
        session.attach(plotter)
        surface, window = session.actor.relief_surface, plotter.render_window
        assert len(session.pieces) == -(-surface.n_cells // 4000) >= 4 and session.piecewise
        assert not session.actor.visibility and all(piece.visibility for piece in session.pieces)
        # the pieces share the surface's arrays, which a combination writes (in place)
        before = np.array(surface.point_data["relief_curvature"])
        session.set_params(gamma=2.5)
        assert not np.array_equal(surface.point_data["relief_curvature"], before)
        for piece in session.pieces:
            for name in ("relief_curvature", "Normals"):
                assert piece.relief_surface.GetPointData().GetArray(name) is surface.GetPointData().GetArray(name)
        for azimuth in (0, 150):  # two sides of the sphere: pieces of its far side are drawn over the near one
            plotter.camera.azimuth = azimuth
            plotter.renderer.ResetCameraClippingRange()
            whole = whole_picture(session)
            window.Render()  # the pieces all at once: the same triangles in the same order
            np.testing.assert_array_equal(window_picture(window), whole)
            pictures = []
            for k in range(len(session.pieces)):
                with session.piece_alone(k):
                    window.Render()
                pictures.append(window_picture(window))
            assert (pictures[0] != whole).any() and (pictures[0] != 255).any()  # a part, then the whole
            np.testing.assert_array_equal(pictures[-1], whole)
            assert session.plotter.renderer.GetErase() and all(piece.visibility for piece in session.pieces)
    finally:
        plotter.close()


class FakeView:
    """The remote view: each update renders the window and keeps what trame-vtk would send (and what was drawn)."""

    def __init__(self, viewer):
        self.viewer, self.sent = viewer, []

    def update(self):
        window = self.viewer.plotter.render_window
        window.Render()
        self.sent.append({"quick": self.viewer.session.coarse_actor.visibility, "picture": window_picture(window),
                          "gamma": self.viewer.session.params["gamma"]})


@pytest.fixture
def piecewise_viewer(lumpy_analysis, monkeypatch):
    """A viewer of a surface drawn in pieces, with a coarse copy, as if a page were connected (a fake remote view).

    ``viewer.renders``: how many times its window was rendered so far.
    """
    monkeypatch.setattr(session_module, "PIECE_TRIANGLES", 4000)
    monkeypatch.setattr(session_module, "COARSE_MIN_POINTS", 100)
    viewer = ReliefViewer(lumpy_analysis, window_size=[240, 200])
    viewer.session.prepare()
    viewer.session.show_relief()
    viewer.state.ready()
    monkeypatch.setattr(viewer, "_view", FakeView(viewer))
    monkeypatch.setattr(viewer, "_quick_pictures", lambda: True)
    monkeypatch.setattr(viewer, "_set_image_quality", lambda quality, ratio: None)
    viewer.renders = 0

    def count(*_):
        viewer.renders += 1

    viewer.plotter.render_window.AddObserver("StartEvent", count)
    yield viewer
    viewer.close()


async def _until(condition, what, seconds=60):
    """Wait (turning the loop) until ``condition()``; fail after ``seconds`` (a generous bound, not a timing)."""
    for _ in range(int(seconds * 100)):
        if condition():
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"waited {seconds} s for {what}")


def test_a_slider_moved_while_the_full_picture_is_drawn_gets_its_quick_picture_and_drops_it(piecewise_viewer):
    viewer, view = piecewise_viewer, piecewise_viewer._view
    session = viewer.session
    pieces = len(session.pieces)
    assert pieces >= 4 and session.coarse_actor is not None

    async def run():
        viewer.state.gamma = 0.5
        viewer._on_combine()  # a slider moved: its quick picture now, the full one once it rests
        assert [sent["quick"] for sent in view.sent] == [True]
        start = viewer.renders
        await _until(lambda: viewer._drawing is not None and viewer.renders > start, "the full picture to begin")
        drawing, drawn = viewer._drawing, viewer.renders - start
        assert not drawing.done() and drawn < pieces - 1  # the full picture is under way
        viewer.state.gamma = 0.7
        viewer._on_combine()  # the slider moved again, mid-way
        assert [sent["quick"] for sent in view.sent] == [True, True]  # its quick picture at once
        assert view.sent[-1]["gamma"] == 0.7
        with pytest.raises(asyncio.CancelledError):
            await drawing  # the full picture of gamma 0.5 is dropped, never sent
        await _until(lambda: len(view.sent) == 3, "the full picture once the slider rests")
        await asyncio.sleep(0.1)

    asyncio.run(run())
    full = view.sent[-1]
    assert not full["quick"] and full["gamma"] == 0.7 and viewer._drawing is None
    assert not session.stale and float(session.combined.field_data["relief_gamma"][0]) == 0.7
    np.testing.assert_array_equal(full["picture"], whole_picture(session))  # the whole surface, pixel for pixel
    assert len(view.sent) == 3  # nothing else was sent


def camera_moved(viewer):
    viewer.plotter.camera.azimuth += 120  # (the view's own interaction renders too: exported covers that)


def exported(viewer):
    """Something else renders the window (with the same camera): the whole surface, and the export is of it."""
    from PIL import Image

    with Image.open(io.BytesIO(viewer.session.export_png())) as png:
        viewer.exported = np.asarray(png)[::-1, :, :3]


def resized(viewer):
    viewer.plotter.render_window.SetSize(300, 220)  # (the browser's view asks it; trame-vtk renders at it next)


@pytest.mark.parametrize("disturb", [camera_moved, exported, resized])
def test_a_full_picture_drawn_while_the_camera_moves_or_the_window_is_drawn_or_resized(piecewise_viewer, disturb):
    """Between two pieces, anything may move the camera, render or resize the window: the picture sent is still the
    whole surface's (drawn again from its first piece when what was drawn before does not fit)."""
    viewer, view = piecewise_viewer, piecewise_viewer._view

    async def run():
        viewer._show_full()
        await _until(lambda: viewer.renders > 0, "a piece")
        assert viewer._drawing is not None
        disturb(viewer)
        await _until(lambda: viewer._drawing is None and view.sent, "the full picture")

    asyncio.run(run())
    assert [sent["quick"] for sent in view.sent] == [False]
    whole = whole_picture(viewer.session)
    assert whole.shape[:2] == tuple(viewer.plotter.render_window.GetSize())[::-1]
    np.testing.assert_array_equal(view.sent[-1]["picture"], whole)
    if disturb is exported:
        np.testing.assert_array_equal(viewer.exported, whole)
