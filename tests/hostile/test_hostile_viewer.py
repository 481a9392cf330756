"""The viewer's gate against a hostile local client: leaked cookies, no Origin, path aliases, plain GETs, huge views.

Each test starts the viewer in this process (trame's task mode) on 127.0.0.1
with a small analysed grid and talks to it over HTTP, raw sockets and wslink.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pytest

import pvrelief

pytest.importorskip("trame")
pytest.importorskip("trame_vtk")
aiohttp = pytest.importorskip("aiohttp")
from trame_server.client import WsLinkSession  # noqa: E402

from pvrelief.viewer import guard  # noqa: E402

TIMEOUT = 20


@pytest.fixture(scope="module")
def analysis():
    n = 24
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    z = 0.03 * np.sin(2 * np.pi * 3 * x) - 0.05 * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / 0.02)
    return pvrelief.analyze(pvrelief.height_field(z, spacing=1 / (n - 1)), scales=(5, 9), directions=4)


@contextlib.asynccontextmanager
async def running(analysis):
    """A started viewer whose analysis is done, its address and secret, and an HTTP session."""
    widget = pvrelief.show(analysis, height=300)
    try:
        await asyncio.wait_for(widget.viewer.server.ready, TIMEOUT)
        for _ in range(TIMEOUT * 10):
            if widget.viewer.state["ready"]:
                break
            await asyncio.sleep(0.1)
        assert widget.viewer.state["ready"] is True
        parts = urlsplit(widget.viewer.url)
        async with aiohttp.ClientSession() as http:
            yield widget.viewer, parts.netloc, parse_qs(parts.query)["secret"][0], http
    finally:
        await widget.stop()


class Session(WsLinkSession):
    """trame's wslink client, whose calls answered with an error raise ``Exception(error)``."""

    async def on_msg_complete(self, payload):
        future = self.in_flight_rpc.pop(payload.get("id"), None) if "error" in payload else None
        if future is None:
            return await super().on_msg_complete(payload)
        if not future.done():
            future.set_exception(Exception(payload["error"]))


class Client:
    """One wslink connection."""

    def __init__(self, ws):
        self.ws, self.session = ws, Session(ws)
        self._listen = asyncio.ensure_future(self.session.listen())

    @classmethod
    async def connect(cls, netloc, http, token, **headers):
        ws = await http.ws_connect(f"ws://{netloc}/ws", headers=headers)
        client = cls(ws)
        await asyncio.wait_for(await client.session.auth(secret=token), TIMEOUT)
        return client

    async def call(self, method, *args):
        return await asyncio.wait_for(await self.session.call(method, list(args)), TIMEOUT)

    async def close(self):
        self._listen.cancel()
        await self.ws.close()


async def raw_get(netloc, target, headers=""):
    """Status and body of ``GET target`` sent byte for byte (no client normalises the path)."""
    host, port = netloc.rsplit(":", 1)
    reader, writer = await asyncio.open_connection(host, int(port))
    try:
        writer.write(f"GET {target} HTTP/1.1\r\nHost: {netloc}\r\n{headers}Connection: close\r\n\r\n".encode())
        await writer.drain()
        reply = await asyncio.wait_for(reader.read(), TIMEOUT)
    finally:
        writer.close()
    head, _, body = reply.partition(b"\r\n\r\n")
    return int(head.split()[1]), body.decode("latin-1")


def test_cookies_the_page_sets_do_not_connect_and_the_websocket_needs_the_origin(analysis):
    async def run():
        async with running(analysis) as (viewer, netloc, secret, http):
            origin = {"Origin": f"http://{netloc}"}
            async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as browser:
                async with browser.get(viewer.url) as response:
                    assert response.status == 200
                    assert not any(secret in value for value in response.headers.getall("Set-Cookie", []))
                    assert secret not in await response.text()  # the page reads it from its address
                # whatever cookies the page left reach every other server on 127.0.0.1: they are all another
                # server gets, and must not be enough, even with this server's Origin forged
                leaked = {cookie.key: cookie.value for cookie in browser.cookie_jar}
            async with aiohttp.ClientSession(cookies=leaked) as thief:
                async with thief.post(f"http://{netloc}{guard.LAUNCHER_PATH}", json={}, headers=origin) as response:
                    assert response.status == 403 and secret not in await response.text()
                for token in ["", *leaked.values()]:
                    with pytest.raises(Exception, match="Authentication failed"):
                        await Client.connect(netloc, thief, token, **origin)
            # the secret without a browser page's Origin: refused at the handshake
            with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                await Client.connect(netloc, http, secret)
            assert refused.value.status == 403
            assert viewer.gate.user is None
            client = await Client.connect(netloc, http, secret, **origin)  # the page's own connection works
            assert (await client.call("trame.state.get"))["state"]["ready"] is True
            await client.close()

    asyncio.run(run())


PAGE_ALIASES = ["/index.html/", "/./index.html", "/static/../index.html", "/index.html%2F", "//index.html",
                "/%2E/index.html", "/index.html/."]


def test_every_spelling_of_the_page_needs_the_secret(analysis):
    async def run():
        async with running(analysis) as (viewer, netloc, secret, http):
            for target in PAGE_ALIASES:
                status, body = await raw_get(netloc, target)
                assert status in (403, 404), (target, status)
                assert "index-" not in body, target  # not trame's page (its script)
            status, body = await raw_get(netloc, f"/index.html?secret={secret}")
            assert status == 200 and "index-" in body

    asyncio.run(run())


def test_a_plain_get_of_the_websocket_is_a_quiet_refusal(analysis, caplog):
    async def run():
        async with running(analysis) as (viewer, netloc, secret, http):
            caplog.clear()
            upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\n"  # (no key, no version: a bad handshake)
            for headers in ("", f"Origin: http://{netloc}\r\n", "Origin: http://evil.example\r\n",
                            f"Origin: http://{netloc}\r\n{upgrade}"):
                for _ in range(5):
                    status, _ = await raw_get(netloc, "/ws", headers)
                    assert 400 <= status < 500, (headers, status)
            assert not [record for record in caplog.records if record.levelno >= logging.ERROR or record.exc_info]

    with caplog.at_level(logging.INFO):
        asyncio.run(run())


def test_the_view_size_a_page_asks_for_is_bounded(analysis):
    async def run():
        async with running(analysis) as (viewer, netloc, secret, http):
            client = await Client.connect(netloc, http, secret, Origin=f"http://{netloc}")
            view = viewer.state["viewId"]
            await client.call("viewport.image.push.observer.add", view)
            await client.call("viewport.image.push.original.size", view, 6000, 100)
            await client.call("viewport.image.push", {"view": view})
            width, height = viewer.plotter.render_window.GetSize()
            assert width <= 4096 and height <= 100, (width, height)
            await client.call("viewport.image.push.quality", view, 80, 50.0)  # ratio 50: 50 times the size
            width, height = viewer.plotter.render_window.GetSize()
            assert width <= 4096 and height <= 100, (width, height)
            for bad in ((math.nan, 100), ("x", 100), (100, -5), (True, 100)):
                reply = await client.call("viewport.image.push.original.size", view, *bad)
                assert "error" in reply, bad
            await client.close()

    asyncio.run(run())


@pytest.mark.parametrize("size", [(6000, 6000), (4096, 4096), (100000, 2000), (1200, 800)])
def test_bounded_view_size(size):
    width, height = guard.bounded_view_size(*size)
    assert width <= guard.MAX_VIEW_SIDE and height <= guard.MAX_VIEW_SIDE
    assert width * height <= guard.MAX_VIEW_PIXELS
    assert abs(width / height - size[0] / size[1]) <= 0.02 * size[0] / size[1] + 1 / height  # the shape kept
    if size == (1200, 800):
        assert (width, height) == size


def test_only_the_page_that_took_over_changes_the_view(analysis):
    async def run():
        async with running(analysis) as (viewer, netloc, secret, http):
            origin = {"Origin": f"http://{netloc}"}
            first = await Client.connect(netloc, http, secret, **origin)
            await first.call("trame.state.update", [{"key": "gamma", "value": 1.0}])
            second = asyncio.ensure_future(Client.connect(netloc, http, secret, **origin))
            owner = viewer.gate.user
            for _ in range(TIMEOUT * 100):
                if viewer.gate.user != owner:
                    break
                await asyncio.sleep(0.01)
            assert viewer.gate.user != owner
            # the older page is told and let go a moment later; until then what it sends is not applied
            applied = 0
            for value in (1.5, 2.5, 3.5):
                with contextlib.suppress(Exception):  # (its connection may close meanwhile)
                    await first.call("trame.state.update", [{"key": "gamma", "value": value}])
                applied += viewer.session.params["gamma"] == value or viewer.state["gamma"] == value
            assert applied == 0
            second = await second
            await second.call("trame.state.update", [{"key": "gamma", "value": 0.5}])
            assert viewer.session.params["gamma"] == 0.5
            await first.close()
            await second.close()

    asyncio.run(run())
