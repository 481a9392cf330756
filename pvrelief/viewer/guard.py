"""The viewer as a server: one user at a time, a per-launch secret, same-origin connections only.

trame serves one shared state to every connected browser, so a second browser
would see and steer the first one's view. :class:`Gate` therefore admits one
page at a time and keeps everybody else out:

- a **secret**, random per launch, travels in the printed address
  (``http://127.0.0.1:PORT/?secret=...``, as Jupyter's token does); trame's
  client reads it from there and sends it when it connects. The page itself
  (``/`` and ``/index.html``, however the path is spelt) is served only to a
  request holding the secret. No cookie holds it (cookies ignore ports, so a
  browser would hand it to every other server of the host): the page keeps it
  in the tab's ``sessionStorage``, which is this origin's only (port
  included), and a reload, whose address trame's client has cleared, gets a
  refusal page that comes back with it;
- the trame client's **launcher** request (:data:`LAUNCHER_PATH`) is answered
  with the websocket's address only when it carries the secret;
- the **Origin** of every request that carries one must be the served
  address, and the **websocket** opens only for a browser page of this
  address (an upgrade request whose Origin is ``http://host:port`` of the
  request itself); a plain request for it gets a short 4xx. On a loopback
  address the ``Host`` must be a loopback name too (DNS rebinding);
- the **newest page** of the user (who holds the secret) takes over: the older
  one is disconnected and says so ("open in another tab or window; reload to
  use it here"). Taking over rather than refusing the newcomer lets a reload
  in, whose new connection can arrive before the old one has closed, and a
  user whose old tab is stale (a sleeping laptop); a refused newcomer's page
  could not be told why, as trame's client shows a fixed text then. From the
  moment a page takes over, the calls of the older one are not run;
- every **state change** a client sends passes through the application's
  check before trame applies it (unknown keys and bad values never reach the
  state), the **view size** a page asks for is bounded
  (:data:`MAX_VIEW_SIDE`, :data:`MAX_VIEW_PIXELS`), and **RPC errors** reach
  the client without the server's traceback.
"""

from __future__ import annotations

import asyncio
import hmac
import html
import json
import logging
import math
import numbers
import posixpath
import secrets
from pathlib import Path
from urllib.parse import urlsplit

#: How long the older page has to receive the take-over message before it is disconnected.
NOTICE_SECONDS = 0.3
#: Where the trame client asks for its websocket address (answered here, so no launcher is needed).
LAUNCHER_PATH = "/paraview/"
#: The page itself (normalised paths): served with the secret only; the rest is static.
PAGE_PATHS = ("/", "/index.html")
#: The websocket's path, where it is not found among the server's routes.
WS_PATH = "/ws"
#: Largest side, and number of pixels, of the view a page may ask for (larger sizes are scaled down).
MAX_VIEW_SIDE = 4096
MAX_VIEW_PIXELS = 4096 * 2304
#: trame-vtk's calls that set the view's size: ``(view, width, height)`` and ``(view, quality, ratio)``.
VIEW_SIZE_METHOD = "viewport.image.push.original.size"
VIEW_QUALITY_METHOD = "viewport.image.push.quality"
#: Where the page keeps the secret for a reload (the tab's sessionStorage: this origin only).
STORAGE_KEY = "pvrelief-secret"
TAKEN_OVER_MESSAGE = (
    "This pvrelief viewer is now open in another browser tab or window: it serves one page at a time. "
    "Reload this page to use it here."
)
STOPPED_MESSAGE = "The connection to the pvrelief viewer is closed: the viewer has stopped."
SECRET_MESSAGE = "This page needs the address that pvrelief printed when it started (it holds a secret)."
FOREIGN_MESSAGE = "pvrelief viewer: requests from other sites are refused"
WEBSOCKET_MESSAGE = "pvrelief viewer: the websocket is for the viewer's own page"
# Put first in the page's <head>, before trame's client (a module script, run later) clears the address.
_KEEP_SECRET = ("<script>(() => { const secret = new URLSearchParams(location.search).get('secret');"
                f" if (secret) sessionStorage.setItem('{STORAGE_KEY}', secret); }})();</script>")
# The refusal page: a reload of this tab comes back with the secret it kept (once: a stale one is dropped).
_REFUSAL_PAGE = (
    '<!doctype html><html><head><meta charset="utf-8"><title>pvrelief viewer</title>'
    f"<script>(() => {{ const secret = sessionStorage.getItem('{STORAGE_KEY}');"
    f" if (secret) {{ sessionStorage.removeItem('{STORAGE_KEY}');"
    " location.replace('index.html?secret=' + encodeURIComponent(secret)); } })();</script></head>"
    '<body style="font: 16px sans-serif; padding: 2em;"><p>{message}</p></body></html>'
)
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")

logger = logging.getLogger(__name__)


def new_secret() -> str:
    """A random secret for one launch of the viewer."""
    return secrets.token_urlsafe(24)


def _origin_netloc(origin: str) -> str | None:
    parts = urlsplit(origin)
    return parts.netloc.lower() if parts.scheme in ("http", "https") and parts.netloc else None


def normal_path(path: str) -> str:
    """``path`` (decoded) as the static files resolve it: no ``.``, ``..``, repeated or trailing slashes."""
    path = posixpath.normpath("/" + path.replace("\\", "/")).lstrip("/")
    return "/" + path if path != "." else "/"


def bounded_view_size(width, height) -> tuple[int, int]:
    """A view size a page asks for, scaled down (shape kept) to :data:`MAX_VIEW_SIDE` and :data:`MAX_VIEW_PIXELS`.

    Raises
    ------
    TypeError, ValueError
        If ``width`` or ``height`` is not a finite positive number.
    """
    for value, name in ((width, "width"), (height, "height")):
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            raise TypeError(f"the view {name} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"the view {name} must be a finite positive number, got {value!r}")
    scale = min(1.0, MAX_VIEW_SIDE / width, MAX_VIEW_SIDE / height, math.sqrt(MAX_VIEW_PIXELS / (width * height)))
    return max(1, int(width * scale)), max(1, int(height * scale))


class Gate:
    """Admit one user, who knows the secret, from the served origin; check what clients send.

    Parameters
    ----------
    secret : str
        The launch's secret (see :func:`new_secret`).
    check_changes : callable
        ``check_changes(changes) -> changes``: given trame's list of
        ``{"key": ..., "value": ...}`` state changes from the client, returns
        the ones to apply (the application keeps the last good value of the
        others and tells the user).
    notify : callable
        ``notify(message)``: show ``message`` in the connected pages should
        their connection close (the application puts it in the state).
    loopback : bool
        Whether the server listens on a loopback address only: then the
        ``Host`` of a request must be a loopback name.
    """

    def __init__(self, secret: str, check_changes, notify, *, loopback: bool):
        self.secret = secret
        self.check_changes = check_changes
        self.notify = notify
        self.loopback = loopback
        self.user = None  # the wslink client id of the connected page
        self._handlers = []
        self._ws_paths = {WS_PATH}
        self._page = None  # trame's index.html, with the script that keeps the secret (read at bind)

    # ------------------------------------------------------------------ checks

    def is_secret(self, value) -> bool:
        """Whether ``value`` is the secret (in constant time)."""
        return isinstance(value, str) and hmac.compare_digest(value.encode(), self.secret.encode())

    def refusal(self, request) -> str | None:
        """Why an HTTP request is refused (``None``: it is not): a foreign Origin or a foreign Host."""
        host = request.host.lower()
        if self.loopback and host.rsplit(":", 1)[0] not in LOOPBACK_NAMES:
            return f"pvrelief viewer: unknown host {host!r}"
        origin = request.headers.get("Origin")
        if origin is not None and _origin_netloc(origin) != host:
            return FOREIGN_MESSAGE
        if normal_path(request.path) in self._ws_paths:
            # a browser page of this address (its scheme too), asking for the upgrade; nothing else
            scheme = "https" if request.secure else "http"
            if origin is None or origin.rstrip("/").lower() != f"{scheme}://{host}":
                return WEBSOCKET_MESSAGE
            from aiohttp import web

            if not web.WebSocketResponse().can_prepare(request).ok:  # a handshake that would fail (a traceback)
                return WEBSOCKET_MESSAGE
        return None

    # ------------------------------------------------------------------ wslink side

    async def validate_token(self, token, client_id) -> bool:
        """wslink's check of a connecting client: the secret; the page connected before is let go."""
        if not self.is_secret(token):
            logger.warning("pvrelief viewer: a client without the secret was refused")
            return False
        previous, self.user = self.user, client_id
        if previous is not None and previous != client_id:
            await self._let_go(previous)
        return True

    async def _let_go(self, client_id) -> None:
        """Tell the older page why it is disconnected, then disconnect it."""
        self.notify(TAKEN_OVER_MESSAGE)
        await asyncio.sleep(NOTICE_SECONDS)  # the state reaches the page before its connection closes
        for handler in self._handlers:
            connection = handler.connections.get(client_id)
            if connection is not None:
                await connection.close()
        self.notify(STOPPED_MESSAGE)
        logger.warning("pvrelief viewer: a newer page took over; the older one was disconnected")

    def on_close(self, client_id) -> None:
        if client_id == self.user:
            self.user = None

    def configure_protocol(self, protocol) -> None:
        """Register with trame's wslink protocol (``server.add_protocol_to_configure``)."""
        from wslink.websocket import LinkProtocol

        gate = self

        class _GateProtocol(LinkProtocol):
            # wslink asks every link protocol that has validateToken, instead of comparing its default secret
            async def validateToken(self, token, client_id):  # noqa: N802 - wslink's name
                return await gate.validate_token(token, client_id)

            def onClose(self, client_id):  # noqa: N802 - wslink's name
                gate.on_close(client_id)

        protocol.registerLinkProtocol(_GateProtocol())

    # ------------------------------------------------------------------ HTTP side

    def bind(self, wslink_server) -> None:
        """Install the checks on wslink's aiohttp server (trame's ``on_server_bind``), before it starts."""
        from aiohttp import web
        from wslink.protocol import WslinkHandler

        @web.middleware
        async def check_request(request, handler):
            return await self._check_request(request, handler)

        app = wslink_server.app
        # trame's cookie (a MAC of the secret) would reach every server of the host too; the secret is enough
        app.middlewares[:] = [m for m in app.middlewares if getattr(m, "__name__", "") != "trame_auth_cookie"]
        app.middlewares.append(check_request)
        app.router.add_post(LAUNCHER_PATH, self._launcher)
        www = (getattr(wslink_server, "config", None) or {}).get("static", {}).get("/")
        if www is None:  # no page to serve
            raise RuntimeError("pvrelief viewer: trame's page is not served")
        page = (Path(www) / "index.html").read_text(encoding="utf-8")
        self._page = page.replace("<head>", "<head>" + _KEEP_SECRET, 1) if "<head>" in page else _KEEP_SECRET + page

        async def guard_handlers(app):
            # at start-up, not now: trame 3 takes wslink's routes out of the router during on_server_bind
            handlers = {getattr(route.handler, "__self__", None) for route in app.router.routes()}
            self._handlers = [handler for handler in handlers if isinstance(handler, WslinkHandler)]
            if not self._handlers:  # no checks, no server
                raise RuntimeError("pvrelief viewer: no wslink websocket handler to guard")
            self._ws_paths = {normal_path(route.resource.canonical) for route in app.router.routes()
                              if getattr(route.handler, "__self__", None) in self._handlers} or {WS_PATH}
            for handler in self._handlers:
                self._guard_handler(handler)

        wslink_server.app.on_startup.append(guard_handlers)

    def _guard_handler(self, handler) -> None:
        # trame 4 checks its own secret (and cookie) before the link protocols' check: make it the launch's
        handler.getServerProtocol().updateSecret(self.secret)
        # Client state changes go through check_changes before trame's own update.
        entry = handler.functionMap.get("trame.state.update")
        if entry is not None:
            protocol, update = entry
            check = self.check_changes

            def checked_update(obj, changes):
                return update(obj, check(changes))

            handler.functionMap["trame.state.update"] = (protocol, checked_update)
        for method, bound in ((VIEW_SIZE_METHOD, _bounded_size), (VIEW_QUALITY_METHOD, _bounded_quality)):
            if method in handler.functionMap:
                protocol, function = handler.functionMap[method]
                handler.functionMap[method] = (protocol, bound(function))
        # Every call is run for the page that holds the viewer only: the older page still talks until it is let go.
        for method, (protocol, function) in list(handler.functionMap.items()):
            handler.functionMap[method] = (protocol, self._owner_only(handler, method, function))
        # An RPC's exception reaches the client as its type and message only; the traceback is logged here.
        send_error = handler.sendWrappedError

        async def without_traceback(rpcid, code, message, data=None, client_id=None):
            if isinstance(data, dict) and "trace" in data:
                logger.error("pvrelief viewer: %s failed:\n%s", data.get("method"), data["trace"])
                data = {"method": data.get("method"), "exception": data.get("exception")}
            await send_error(rpcid, code, message, data, client_id=client_id)

        handler.sendWrappedError = without_traceback

    def _owner_only(self, handler, method, function):
        def call(obj, *args, **kwargs):
            # wslink sets the sender just before the call: the page that holds the viewer at this moment
            if handler.web_app.last_active_client_id != self.user:
                logger.info("pvrelief viewer: ignored %s from a page that no longer holds the viewer", method)
                return None
            return function(obj, *args, **kwargs)

        return call

    async def _check_request(self, request, handler):
        from aiohttp import web

        reason = self.refusal(request)
        if reason is not None:
            # any page can send plain requests for the websocket (an <img>): not worth a line each
            level = logging.DEBUG if reason == WEBSOCKET_MESSAGE else logging.WARNING
            logger.log(level, "%s (Origin %s, Host %s)", reason, request.headers.get("Origin"), request.host)
            return web.Response(status=403, text=reason)
        path = normal_path(request.path)
        if path in PAGE_PATHS or path.endswith("/index.html"):  # the page, however spelt
            headers = {"Cache-Control": "no-store", "Referrer-Policy": "same-origin"}
            if not self.is_secret(request.query.get("secret")):
                page = _REFUSAL_PAGE.replace("{message}", html.escape(SECRET_MESSAGE))
                return web.Response(status=403, text=page, content_type="text/html", headers=headers)
            return web.Response(text=self._page, content_type="text/html", headers=headers)
        return await handler(request)

    async def _launcher(self, request):
        """Answer the trame client's launcher request: the websocket's address and secret, or why not."""
        from aiohttp import web

        try:
            config = json.loads(await request.text() or "{}")
        except ValueError:
            config = {}
        sent = config.get("secret") if isinstance(config, dict) else None
        if not self.is_secret(sent):
            return web.json_response({"error": SECRET_MESSAGE}, status=403)
        return web.json_response({"sessionURL": "ws://USE_HOST/ws", "secret": self.secret})


def _bounded_size(set_size):
    """trame-vtk's ``set_view_size(view, width, height)`` with the size bounded (see :func:`bounded_view_size`)."""

    def call(obj, view_id, width, height):
        try:
            width, height = bounded_view_size(width, height)
        except (TypeError, ValueError) as error:
            return {"error": str(error)}
        return set_size(obj, view_id, width, height)

    return call


def _bounded_quality(set_quality):
    """trame-vtk's ``set_view_quality(view, quality, ratio)``: the ratio (times the view size) at most 1."""

    def call(obj, view_id, quality, ratio=1):
        for value, name in ((quality, "quality"), (ratio, "ratio")):
            if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
                return {"error": f"the view {name} must be a number, got {value!r}"}
        return set_quality(obj, view_id, min(max(quality, 1), 100), min(max(ratio, 0.01), 1.0))

    return call
