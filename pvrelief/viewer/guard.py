"""The viewer as a server: one user at a time, a per-launch secret, same-origin connections only.

trame serves one shared state to every connected browser, so a second browser
would see and steer the first one's view. :class:`Gate` therefore admits one
page at a time and keeps everybody else out:

- a **secret**, random per launch, travels in the printed address
  (``http://127.0.0.1:PORT/?secret=...``, as Jupyter's token does); trame's
  client reads it from there and sends it when it connects. The page also
  gets an HTTP-only, same-site cookie holding it, so that a reload (trame's
  client removes the secret from the address bar) still connects;
- the **Origin** of every request that carries one must be the served
  address, so a page of another site cannot open the websocket; on a loopback
  address the ``Host`` must be a loopback name too (DNS rebinding);
- the **newest page** of the user (who holds the secret) takes over: the older
  one is disconnected and says so ("open in another tab or window; reload to
  use it here"). Taking over rather than refusing the newcomer lets a reload
  in, whose new connection can arrive before the old one has closed, and a
  user whose old tab is stale (a sleeping laptop); a refused newcomer's page
  could not be told why, as trame's client shows a fixed text then;
- every **state change** a client sends passes through the application's
  check before trame applies it (unknown keys and bad values never reach the
  state), and **RPC errors** reach the client without the server's traceback.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import secrets
from urllib.parse import urlsplit

#: How long the older page has to receive the take-over message before it is disconnected.
NOTICE_SECONDS = 0.3
#: Where the trame client asks for its websocket address (answered here, so no launcher is needed).
LAUNCHER_PATH = "/paraview/"
#: The page itself: opened with the secret, or with the cookie it left (a reload); the rest is static.
PAGE_PATHS = ("/", "/index.html")
TAKEN_OVER_MESSAGE = (
    "This pvrelief viewer is now open in another browser tab or window: it serves one page at a time. "
    "Reload this page to use it here."
)
STOPPED_MESSAGE = "The connection to the pvrelief viewer is closed: the viewer has stopped."
SECRET_MESSAGE = "This page needs the address that pvrelief printed when it started (it holds a secret)."
FOREIGN_MESSAGE = "pvrelief viewer: requests from other sites are refused"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")

logger = logging.getLogger(__name__)


def new_secret() -> str:
    """A random secret for one launch of the viewer."""
    return secrets.token_urlsafe(24)


def _origin_netloc(origin: str) -> str | None:
    parts = urlsplit(origin)
    return parts.netloc.lower() if parts.scheme in ("http", "https") and parts.netloc else None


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
        self.cookie = f"pvrelief-{secrets.token_hex(4)}"  # one name per launch: launches on one host differ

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

        wslink_server.app.middlewares.append(check_request)
        wslink_server.app.router.add_post(LAUNCHER_PATH, self._launcher)

        async def guard_handlers(app):
            # at start-up, not now: trame 3 takes wslink's routes out of the router during on_server_bind
            handlers = {getattr(route.handler, "__self__", None) for route in app.router.routes()}
            self._handlers = [handler for handler in handlers if isinstance(handler, WslinkHandler)]
            if not self._handlers:  # no checks, no server
                raise RuntimeError("pvrelief viewer: no wslink websocket handler to guard")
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
        # An RPC's exception reaches the client as its type and message only; the traceback is logged here.
        send_error = handler.sendWrappedError

        async def without_traceback(rpcid, code, message, data=None, client_id=None):
            if isinstance(data, dict) and "trace" in data:
                logger.error("pvrelief viewer: %s failed:\n%s", data.get("method"), data["trace"])
                data = {"method": data.get("method"), "exception": data.get("exception")}
            await send_error(rpcid, code, message, data, client_id=client_id)

        handler.sendWrappedError = without_traceback

    async def _check_request(self, request, handler):
        from aiohttp import web

        reason = self.refusal(request)
        if reason is not None:
            logger.warning("%s (Origin %s, Host %s)", reason, request.headers.get("Origin"), request.host)
            return web.Response(status=403, text=reason)
        with_secret = self.is_secret(request.query.get("secret"))
        if request.path in PAGE_PATHS and not (with_secret or self.is_secret(request.cookies.get(self.cookie))):
            return web.Response(status=403, text=SECRET_MESSAGE)
        response = await handler(request)
        if with_secret and isinstance(response, web.StreamResponse):
            # the page was opened with the secret: remember it for reloads
            response.set_cookie(self.cookie, self.secret, httponly=True, samesite="Strict", path="/")
        return response

    async def _launcher(self, request):
        """Answer the trame client's launcher request: the websocket's address and secret, or why not."""
        from aiohttp import web

        try:
            config = json.loads(await request.text() or "{}")
        except ValueError:
            config = {}
        sent = config.get("secret") if isinstance(config, dict) else None
        if not (self.is_secret(sent) or self.is_secret(request.cookies.get(self.cookie))):
            return web.json_response({"error": SECRET_MESSAGE}, status=403)
        return web.json_response({"sessionURL": "ws://USE_HOST/ws", "secret": self.secret})
