"""The trame application: a page of controls around a server-side rendered view.

The picture is rendered by VTK on the server (``VtkRemoteView``) and sent as an
image, because the relief shading is a set of VTK shader replacements that
vtk.js (trame's local rendering) does not run. The analysis runs once, in a
worker thread, while the page shows its progress; afterwards a combine
parameter re-runs :func:`pvrelief.combine` (milliseconds on a cached analysis)
and a shader parameter only changes uniforms.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import socket
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pyvista as pv

from pvrelief import params
from pvrelief._validate import check_choice, check_positive_float
from pvrelief.shading.styles import check_style
from pvrelief.viewer.checks import SLIDER_LABELS, check_bool, check_range, slider_check
from pvrelief.viewer.guard import LOOPBACK_NAMES, STOPPED_MESSAGE, Gate, new_secret
from pvrelief.viewer.layout import STILL_QUALITY, build_ui
from pvrelief.viewer.session import LITSPHERE_SETS, SHADING, ReliefSession, load_input

_SERVER_COUNT = 0
# JPEG quality of the quick pictures sent while a slider moves (the full picture's: layout.STILL_QUALITY).
PREVIEW_QUALITY = 80
# Rest after the last change before the full picture is sent.
REFINE_SECONDS = 0.3
# How long a reply waits for the JPEG encoder before leaving it to trame-vtk's re-check.
ENCODER_WAIT_SECONDS = 2.0
# The loop's turn between two pieces of a full picture: long enough for a slider's message to reach its handler
# (a few turns of the loop), short beside a piece (~0.1 s).
PIECE_PAUSE_SECONDS = 0.005
logger = logging.getLogger(__name__)


def _listening_socket(host: str, port: int = 0) -> socket.socket:
    """A socket bound to ``port`` of ``host`` (0: a free one, in the address family of ``host``) and listening.

    :func:`show` hands it to the server (:func:`_serve_on`): the address accepts connections from the
    moment the cell's output (the iframe) exists, before the server's task has run, and no other program can
    take the port in between. A name is bound at its first address (``localhost``: 127.0.0.1, the one shown).
    """
    host = "127.0.0.1" if host == "localhost" else host
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        sock = socket.socket(family, kind, proto)
        try:
            if port and os.name != "nt":  # a given port, as a restarted server binds it: not held by TIME_WAIT
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen(128)
        except BaseException:
            sock.close()
            raise
    except OSError as error:
        raise ValueError(f"host {host!r}{f', port {port}' if port else ''}: cannot listen there ({error})") from None
    return sock


def _serve_on(wslink_server, sock: socket.socket) -> None:
    """Make wslink's aiohttp server serve on ``sock`` (bound and listening) instead of binding its host and port.

    In a notebook the server starts as a task of the kernel's loop, which runs it only once the cell and the
    kernel's own work after it are done, while the cell's output, the iframe, reaches the browser at once: a
    port bound by that task would refuse the page's first request if the browser were first (under load), and
    a browser does not ask again (the viewer never shows). A socket listening already holds the request in
    its backlog until the server accepts it. A wslink without the attributes used here binds as before.
    """
    from aiohttp import web

    needed = ("app", "handle_signals", "ssl_context", "completion", "shutdown_schedule")
    if not all(hasattr(wslink_server, name) for name in needed):
        logger.warning("pvrelief viewer: this wslink's server cannot take a listening socket; it binds its port")
        sock.close()
        return

    async def start(port_callback=None):
        # as wslink's aiohttp WebAppServer.start, with a SockSite on our socket for its TCPSite
        routes = getattr(wslink_server, "_default_routes", None)
        if routes:  # (wslink adds its static routes last, so that those added before them come first)
            wslink_server.app.add_routes(routes)
            wslink_server._default_routes = []
        runner = web.AppRunner(wslink_server.app, handle_signals=wslink_server.handle_signals)
        wslink_server._runner = runner
        await runner.setup()
        wslink_server._site = web.SockSite(runner, sock, ssl_context=wslink_server.ssl_context)
        await wslink_server._site.start()
        if port_callback is not None:
            port_callback(sock.getsockname()[1])
        wslink_server.shutdown_schedule()
        await wslink_server.completion

    wslink_server.start = start


def _free_port(host: str) -> int:
    """A free port on ``host``, in its address family (an IPv6 address such as ``::1`` too)."""
    with _listening_socket(host) as sock:
        return sock.getsockname()[1]


@contextlib.contextmanager
def _own_argv():
    """Hide our caller's command line from trame, which parses ``sys.argv`` when it starts."""
    saved = sys.argv
    sys.argv = saved[:1] or ["pvrelief"]
    try:
        yield
    finally:
        sys.argv = saved


class ReliefViewer:
    """The relief explorer: a trame server, its page and a :class:`ReliefSession`.

    It serves one page at a time, opened at :attr:`url` (it holds a secret
    made for this launch); a newer page takes over from an older one, which
    says so. See :mod:`pvrelief.viewer.guard`. Every state
    change a browser sends is checked: a key the page does not define is
    ignored, a bad value is refused with a short message and the last good
    value is kept.

    Parameters
    ----------
    dataset : pyvista.DataSet, str, os.PathLike or None
        What to explore (see :func:`serve`); ``None``: the built-in tablet.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        Backend of the analysis and of the combination.
    analysis, combination, **parameters
        The analysis's parameters and the combination's first ones, as
        :func:`pvrelief.workflow.relief` takes them.
    window_size : tuple of int, default: (1000, 700)
        Size of the server's render window; the page scales the picture.
    server : trame server, optional
        Use this server instead of a new one.
    preview_ratio : float, default: 0.5
        Size of the quick pictures sent while parameters change, relative to
        the view (the full picture follows when they rest); 1 sends full
        pictures only.
    """

    def __init__(self, dataset=None, *, backend=params.BACKEND, analysis=None, combination=None,
                 window_size=(1000, 700), server=None, preview_ratio=0.5, **parameters):
        from trame.app import get_server

        global _SERVER_COUNT
        _SERVER_COUNT += 1
        self.server = server or get_server(f"pvrelief_viewer_{_SERVER_COUNT}", client_type="vue3")
        self.state, self.ctrl = self.server.state, self.server.controller
        analysis, combination = params.parameters(analysis, combination, **parameters)
        self.session = ReliefSession(load_input(dataset), analysis=analysis, combination=combination,
                                     backend=backend)
        self.preview_ratio = check_positive_float(preview_ratio, "preview_ratio")
        if self.preview_ratio > 1:
            raise ValueError(f"preview_ratio must be in (0, 1], got {preview_ratio}")
        self._refine = None
        self._refining = None  # the worker's combination of the parameters at rest, while it runs
        self._drawing = None  # the task drawing a full picture in pieces, while it runs
        self.secret = new_secret()
        self.gate = Gate(self.secret, self._check_changes, self._notify_closed, loopback=True)
        self.url = None  # set by start(): the address to open, with the secret
        self._socket = None  # the listening socket start() was given, if any
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pvrelief-analysis")
        self._analysis_task = None

        self.plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
        self.plotter.background_color = "white"
        # Multisampling quadruples the cost of a frame in a software renderer
        # (llvmpipe, the usual case on a headless server) for smoother edges only.
        self.plotter.render_window.SetMultiSamples(0)
        self._interactor = _remote_interactor(self.plotter.render_window)
        self.session.attach(self.plotter)

        self.weight_keys = [f"weight_{j}" for j in range(len(self.session.scale_labels))]
        self._init_state()
        self._view = build_ui(self.server, self.plotter.render_window, scales=self.session.scale_labels,
                              weight_keys=self.weight_keys, on_reset=self._reset_camera)
        self.ctrl.view_update = self._update_view
        self.state.change(*self.weight_keys, "filter_on", "filter_range", "gamma", "beta")(self._on_combine)
        self.state.change("style", "lambda_", "enhancement", "litspheres")(self._on_shader)
        self.state.change("array")(self._on_array)
        self.ctrl.on_server_ready.add(self._start_analysis)
        self.ctrl.on_server_ready.add(self._tune_image_delivery)
        self.server.add_protocol_to_configure(self.gate.configure_protocol)
        self.ctrl.on_server_bind.add(self.gate.bind)
        self.ctrl.trigger("export_png")(self._export_png)
        self.ctrl.trigger("export_vtp")(self._export_vtp)

    # ------------------------------------------------------------------ state

    def _init_state(self):
        p = self.session.params
        s = self.state
        for key, weight in zip(self.weight_keys, p["scale_weights"]):
            s[key] = weight
        s.filter_on = False
        s.filter_range = [0.0, 0.0]
        s.filter_max = 1.0
        s.gamma, s.beta = p["gamma"], p["beta"]
        s.lambda_, s.enhancement = p["lambda_"], p["enhancement"]
        s.style = p["style"]
        s.litspheres = p["litspheres"]
        s.array = SHADING
        s.array_items = [SHADING]
        s.ready = False
        s.progress_text = "starting"
        s.progress_value = None
        s.error = ""
        s.message = ""  # why the last change was refused
        # What a page shows once its connection closes (trame's client draws this template then).
        s.closed_message = STOPPED_MESSAGE
        s.trame__template_error = ('<div id="closed-message" style="padding: 2em; font: 16px sans-serif;">'
                                   '{{ closed_message }}</div>')
        s.combine_ms = 0.0
        s.combine_count = 0

    def _notify_closed(self, message):
        with self.state:
            self.state.closed_message = message

    def _client_checks(self):
        """The state keys a browser may set, each with the check of its value (raises TypeError/ValueError)."""
        checks = {key: slider_check("weight", f"weight of scale {j + 1}")
                  for j, key in enumerate(self.weight_keys)}
        for key in ("gamma", "beta", "lambda_", "enhancement"):
            checks[key] = slider_check(key, SLIDER_LABELS[key])
        checks["filter_on"] = check_bool
        checks["filter_range"] = lambda value: check_range(value, self.state.filter_max)
        checks["style"] = check_style
        checks["litspheres"] = lambda value: check_choice(value, "lit-spheres", tuple(LITSPHERE_SETS))
        checks["array"] = lambda value: check_choice(value, "colour by", tuple(self.state.array_items))
        return checks

    def _check_changes(self, changes):
        """What trame applies of a browser's state changes: known keys with good values (see :class:`Gate`)."""
        checks = self._client_checks()
        accepted, refused = [], []
        for change in changes if isinstance(changes, list) else ():
            key = change.get("key") if isinstance(change, dict) else None
            if key not in checks:
                logger.warning("pvrelief viewer: ignored a change of the state key %r", key)
                continue
            try:
                accepted.append({"key": key, "value": checks[key](change.get("value"))})
            except (TypeError, ValueError) as error:
                refused.append((key, str(error)))
        if refused:
            self.state.message = "; ".join(reason for _, reason in refused) + " (kept the last good value)"
            # the browser shows the refused value: send it the one the server kept
            self.server.protocol.force_push_state(*(key for key, _ in refused))
        elif accepted:
            self.state.message = ""
        return accepted

    def _combine_params(self):
        s = self.state
        feature_filter = tuple(float(v) for v in s.filter_range) if s.filter_on else None
        return {
            "scale_weights": tuple(float(s[key]) for key in self.weight_keys),
            "feature_filter": feature_filter,
            "gamma": float(s.gamma),
            "beta": float(s.beta),
        }

    def _on_combine(self, **_):
        if self._set_params(self._combine_params()):
            self.state.combine_ms = round(1000 * self.session.combine_seconds, 1)
            self.state.combine_count = self.session.combine_count
            self.ctrl.view_update()

    def _on_shader(self, style, lambda_, enhancement, litspheres, **_):
        if self._set_params({"style": style, "lambda_": float(lambda_), "enhancement": float(enhancement),
                             "litspheres": litspheres}):
            self.ctrl.view_update()

    def _set_params(self, changes):
        """Apply checked parameters; should the session still refuse them, say so and show its values again."""
        # with quick pictures, a large surface is combined once the parameters rest (_refine_view)
        quick = {"quick": True} if self._quick_pictures() else {}
        try:
            return self.session.set_params(**quick, **changes)
        except (TypeError, ValueError) as error:
            self.state.message = f"{error} (kept the last good value)"
            self._show_params()
            return set()

    def _show_params(self):
        """Put the session's parameters (the last good ones) back into the state."""
        p = self.session.params
        with self.state:
            for key, weight in zip(self.weight_keys, p["scale_weights"]):
                self.state[key] = weight
            self.state.filter_on = p["feature_filter"] is not None
            if p["feature_filter"] is not None:
                self.state.filter_range = list(p["feature_filter"])
            for key in ("gamma", "beta", "lambda_", "enhancement", "style", "litspheres"):
                self.state[key] = p[key]

    def _on_array(self, array, **_):
        if not self.session.ready:
            return
        self.session.set_array(array)
        self.ctrl.view_update()

    def _tune_image_delivery(self, **_):
        """Send each picture as soon as it is encoded, never the picture of the frame before.

        The remote view's JPEG encoder runs in a thread. A picture not encoded
        by the end of its render is left to a re-check that trame-vtk schedules
        0.5 s later, which would add half a second to every change: wait for
        the encoder here instead (a few milliseconds; no new render).
        """
        from trame_vtk.modules.vtk.protocols import vtkWebPublishImageDelivery

        for protocol in self.server.protocol.getLinkProtocols():
            if isinstance(protocol, vtkWebPublishImageDelivery):
                protocol.still_render = _encoded_before_reply(protocol.still_render)

    # ------------------------------------------------------------------ background analysis

    def _start_analysis(self, **_):
        if self._analysis_task is None:
            self._analysis_task = asyncio.ensure_future(self._run_analysis())

    async def _run_analysis(self):
        loop = asyncio.get_running_loop()
        future = loop.run_in_executor(self._executor, self.session.prepare)
        while not future.done():
            self._show_progress()
            await asyncio.wait([future], timeout=0.25)
        try:
            future.result()
        except Exception:  # the message is in the progress; keep serving the page
            self._show_progress()
            return
        combined = self.session.combined
        with self.state:
            self._show_progress()
            self.state.array_items = [SHADING, *self.session.arrays()]
            # The filter's quantity is std(eta) |F(kappa)| H (docs/math.md 6.4): at most about half the
            # feature curvature times the largest half support.
            curvature = np.abs(np.asarray(combined.point_data["relief_feature_curvature"], dtype=np.float64))
            curvature = curvature[np.isfinite(curvature)]
            scales = np.asarray(combined.field_data["relief_scales"], dtype=np.float64)
            half = float(np.max((scales - 1) // 2)) * float(np.asarray(combined.field_data["relief_spacing"])[0])
            top = float(np.percentile(curvature, 99)) * 0.5 * half if curvature.size else 1.0
            self.state.filter_max = float(f"{top if top > 0 else 1.0:.3g}")
            self.state.combine_ms = round(1000 * self.session.combine_seconds, 1)
            self.state.combine_count = self.session.combine_count
            self.state.ready = True
        self.session.show_relief()
        self.ctrl.view_update()

    def _show_progress(self):
        snap = self.session.progress.snapshot()
        with self.state:
            if snap["error"]:
                self.state.error = snap["error"]
            fraction = snap["fraction"]
            self.state.progress_value = None if fraction is None else round(100 * fraction, 1)
            percent = "" if fraction is None or snap["done"] else f" {100 * fraction:.0f} %"
            self.state.progress_text = f"{snap['stage']}{percent} ({snap['elapsed']:.0f} s)"

    # ------------------------------------------------------------------ export

    def _export_png(self):
        return self.server.protocol.addAttachment(self.session.export_png())

    def _export_vtp(self):
        return self.server.protocol.addAttachment(self.session.export_vtp())

    # ------------------------------------------------------------------ page (pvrelief.viewer.layout)

    def _update_view(self):
        """Send a quick picture of a change now and the full picture once the parameters rest.

        A frame in a software renderer costs its pixels and its triangles:
        while a slider moves, the view gets pictures of ``preview_ratio`` times
        the size (the page scales them up) of the session's coarse copy of a
        large surface, and the full picture follows :data:`REFINE_SECONDS`
        after the last change.
        """
        if self._drawing is not None:
            self._drawing.cancel()  # a full picture being drawn (_draw_in_pieces) is of older parameters: dropped
            self._drawing = None
        if not self._quick_pictures():
            self._view.update()
            return
        self.session.set_coarse(True)  # first: anything drawn from now on is the coarse copy
        self._set_image_quality(PREVIEW_QUALITY, self.preview_ratio)
        self._view.update()
        if self._refine is not None:
            self._refine.cancel()
        self._refining = None  # a combination under way in the worker has older parameters
        self._refine = asyncio.get_running_loop().call_later(REFINE_SECONDS, self._refine_view)

    def _quick_pictures(self) -> bool:
        """Whether a change gets a quick picture first (a page is connected, and ``preview_ratio`` asks for them)."""
        return self.preview_ratio < 1 and self.server.protocol is not None

    def _refine_view(self):
        self._refine = None
        if self.session.stale:  # a large surface, combined in the worker: the next slider move gets its quick picture
            future = asyncio.get_running_loop().run_in_executor(self._executor, self.session.combine_at_rest)
            self._refining = future
            future.add_done_callback(self._refined)
            return
        self._show_full()

    def _refined(self, future):
        if future is not self._refining or future.cancelled():
            return  # the parameters moved on: their own refinement follows
        self._refining = None
        try:
            made = future.result()
        except (TypeError, ValueError) as error:
            with self.state:
                self.state.message = str(error)
            return
        if self.session.take_combination(made):
            self._show_full()

    def _show_full(self):
        self.session.set_coarse(False)  # (the surface with the parameters at rest)
        self._set_image_quality(STILL_QUALITY, 1)
        if self.session.piecewise:
            self._drawing = asyncio.ensure_future(self._draw_in_pieces())
        else:
            self._view.update()

    async def _draw_in_pieces(self):
        """Draw the full picture a piece of the surface at a time, the loop serving the page between pieces.

        A render of millions of triangles would hold the loop for seconds, and
        a slider moved meanwhile would get its quick picture only after it:
        :meth:`_update_view` cancels this task instead (the picture is redone
        once the parameters rest again). Only the finished picture is sent.
        """
        while not await self._pieces_but_last():
            pass  # the camera moved or the window was resized meanwhile: the pieces so far do not fit, start over
        self._drawing = None
        with self.session.piece_alone(len(self.session.pieces) - 1):
            self._view.update()  # trame-vtk's render draws the last piece, then the picture is encoded and sent

    async def _pieces_but_last(self) -> bool:
        """Draw every piece but the last, pausing after each; return whether the camera and the window's size held.

        Anything else that renders meanwhile (an export, trame-vtk's re-check)
        draws the whole surface with them: the pieces drawn over it still give
        its picture.
        """
        window, camera = self.plotter.render_window, self.plotter.renderer.GetActiveCamera()
        held = (camera.GetMTime(), tuple(window.GetSize()))
        for k in range(len(self.session.pieces) - 1):
            with self.session.piece_alone(k):
                window.Render()
            await asyncio.sleep(PIECE_PAUSE_SECONDS)  # a slider's move may come now (and cancel this task)
        self._set_image_quality(STILL_QUALITY, 1)  # the size the browser asks for now (a new one: start over)
        return (camera.GetMTime(), tuple(window.GetSize())) == held

    def _set_image_quality(self, quality, ratio):
        self.server.protocol_call("viewport.image.push.quality", self.state["viewId"], quality, ratio)

    def _reset_camera(self):
        self.session.fit_view()
        self.ctrl.view_update()

    # ------------------------------------------------------------------ running

    def start(self, *, host="127.0.0.1", port=0, open_browser=False, exec_mode="main", sock=None, **kwargs):
        """Start the server (blocking with ``exec_mode="main"``); return what trame's ``start`` returns.

        :attr:`url`, the address to open (with the launch's secret), is set once the server is ready, or at
        once with a ``port`` or a ``sock``: a socket bound to ``host`` and listening (see
        :func:`_listening_socket`), which the server then serves on (its port is the server's).
        """
        if sock is not None:
            port = sock.getsockname()[1]
            self._socket = sock
            self.ctrl.on_server_bind.add(lambda wslink_server: _serve_on(wslink_server, sock))
        self.gate.loopback = host in (*LOOPBACK_NAMES, "::1")
        shown = "127.0.0.1" if host == "localhost" else f"[{host}]" if ":" in host else host

        def set_url(port):
            self.url = f"http://{shown}:{port}/?secret={self.secret}"

        if port:
            set_url(port)
        else:
            self.ctrl.on_server_ready.add(lambda **_: set_url(self.server.port))
        if open_browser:  # trame's own would open the address without the secret
            import webbrowser

            self.ctrl.on_server_ready.add(lambda **_: webbrowser.open(self.url))
        with _own_argv():
            return self.server.start(host=host, port=port, open_browser=False, exec_mode=exec_mode,
                                     timeout=0, show_connection_info=False, **kwargs)

    def close(self):
        """Release the render window and the worker."""
        if self._drawing is not None:
            self._drawing.cancel()
        self._executor.shutdown(wait=False, cancel_futures=True)
        if self._socket is not None:  # (closed already by a server that served on it)
            self._socket.close()
        self.plotter.close()


def _encoded_before_reply(still_render):
    """Wrap trame-vtk's ``still_render`` so that its reply carries the picture it rendered."""

    def wrapper(options):
        reply = still_render(options)
        deadline = time.perf_counter() + ENCODER_WAIT_SECONDS
        while reply["stale"] and time.perf_counter() < deadline:
            time.sleep(0.001)
            # The same modification time: fetch the encoded picture, do not render again.
            reply = still_render({**options, "mtime": reply["mtime"]})
        return reply

    return wrapper


def _remote_interactor(render_window):
    """An interactor for the offscreen window: the remote view sends the mouse events to it."""
    from vtkmodules.vtkInteractionStyle import vtkInteractorStyleTrackballCamera
    from vtkmodules.vtkRenderingCore import vtkRenderWindowInteractor

    interactor = vtkRenderWindowInteractor()
    interactor.SetRenderWindow(render_window)
    interactor.SetInteractorStyle(vtkInteractorStyleTrackballCamera())
    return interactor


def serve(dataset=None, *, host="127.0.0.1", port=0, open_browser=False, backend=params.BACKEND,
          preview_ratio=0.5, **parameters):
    """Explore a relief dataset in the browser; blocks until interrupted (Ctrl-C).

    The viewer serves **one user, one page at a time**: it prints an address
    holding a secret made for this launch
    (``http://127.0.0.1:PORT/?secret=...``), which is needed to connect;
    opening it in a second tab or window takes the viewer over (the first
    page says so and stops steering it), and requests from pages of other
    sites are refused (see :mod:`pvrelief.viewer.guard`).

    The page shows the shaded surface, rendered on the server so that the
    relief shaders run, with controls for the style, the lit-spheres, the
    shader parameters, the per-scale weights and the feature filter, a
    colour map of any ``relief_*`` array, and PNG / VTP export. The analysis
    runs once, in the background, with its progress shown in the page.

    Parameters
    ----------
    dataset : pyvista.DataSet, str, os.PathLike or None, optional
        A relief dataset or height field (``relief_height``), an analysis
        (``relief_fits``), a detailed mesh (split by :func:`pvrelief.decompose`
        first), or a path that :func:`pvrelief.read` opens. ``None``: the
        built-in tablet (:func:`pvrelief.datasets.load_tablet`).
    host : str, default: "127.0.0.1"
        Interface to listen on; the default serves this machine only.
    port : int, default: 0
        Port; 0 picks a free one. The URL is printed either way.
    open_browser : bool, default: False
        Open the page in the default browser.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        Backend of the analysis and of the combination.
    preview_ratio : float, default: 0.5
        Size of the quick pictures sent while a slider moves (see
        :class:`ReliefViewer`); 1 sends full pictures only.
    **parameters
        ``analysis=`` / ``combination=`` parameter objects or their fields
        (``scales=(9, 15)``, ``vertical_scale=1.0``, ``gamma=2``: the
        sliders' first values), as :func:`pvrelief.workflow.relief` takes them.

    Examples
    --------
    >>> import pvrelief.viewer
    >>> pvrelief.viewer.serve()  # doctest: +SKIP
    pvrelief viewer: http://127.0.0.1:40213/?secret=...
    """
    port = int(port) if port else _free_port(host)
    viewer = ReliefViewer(dataset, backend=backend, preview_ratio=preview_ratio, **parameters)
    viewer.ctrl.on_server_ready.add(lambda **_: print(f"pvrelief viewer: {viewer.url}", flush=True))
    try:
        # thread=True: the web server leaves SIGINT and SIGTERM alone (the pvrelief program's handlers exit
        # with their own line and code; a library user keeps Python's KeyboardInterrupt)
        viewer.start(host=host, port=port, open_browser=open_browser, thread=True)
    finally:
        viewer.close()


class ViewerWidget:
    """What :func:`show` returns: displays the viewer's page in a notebook cell (an iframe).

    Attributes
    ----------
    viewer : ReliefViewer
        The application (its ``session`` holds the dataset and parameters).
    url : str
        The page's address.
    """

    def __init__(self, viewer, url, height):
        self.viewer, self.url, self.height = viewer, url, height

    def _repr_html_(self):
        return (f'<iframe src="{self.url}" style="border: none; width: 100%; height: {self.height}px;" '
                f'class="trame-iframe"></iframe>')

    def __repr__(self):
        return f"<pvrelief viewer at {self.url}>"

    async def stop(self):
        """Stop the server and release the render window."""
        await self.viewer.server.stop()
        self.viewer.close()


def show(dataset=None, *, height=700, host="127.0.0.1", port=0, backend=params.BACKEND, **parameters):
    """Explore a relief dataset in a Jupyter notebook; returns a widget that displays the page.

    The server runs as a task of the notebook's event loop (trame's Jupyter
    mode), so the cell returns at once and the page fills in as the
    analysis runs; its address listens from the moment this returns (the
    page's first request waits for the task). See :func:`serve` for the
    page and the parameters.

    Parameters
    ----------
    dataset : pyvista.DataSet, str, os.PathLike or None, optional
        What to explore (see :func:`serve`).
    height : int, default: 700
        Height of the cell's view in pixels.
    host, port, backend, **parameters
        As in :func:`serve`.

    Returns
    -------
    ViewerWidget
        Displays itself as the page; ``await widget.stop()`` ends the server.

    Examples
    --------
    >>> import pvrelief
    >>> widget = pvrelief.show(pvrelief.datasets.load_tablet())  # doctest: +SKIP
    >>> widget  # doctest: +SKIP
    """
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        raise RuntimeError(
            "pvrelief.show needs a running event loop (a Jupyter notebook); use pvrelief.viewer.serve in a script"
        ) from None
    # Listening before the cell's output (the iframe) exists: the server's task runs only after the cell.
    sock = _listening_socket(host, int(port) if port else 0)
    try:
        viewer = ReliefViewer(dataset, backend=backend, **parameters)
    except BaseException:
        sock.close()
        raise
    viewer.start(host=host, open_browser=False, exec_mode="task", sock=sock)
    return ViewerWidget(viewer, viewer.url, int(height))
