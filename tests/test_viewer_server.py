"""The viewer as a server, driven over its websocket as a browser would (wslink): who may connect, what they may set.

Each test starts the viewer in this process (trame's task mode, as in a notebook)
on a small analysed grid and talks to it with trame's own wslink client.
"""

from __future__ import annotations

import asyncio
import contextlib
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
    n = 32
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    z = 0.03 * np.sin(2 * np.pi * 3 * x) - 0.05 * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / 0.02)
    return pvrelief.analyze(pvrelief.height_field(z, spacing=1 / (n - 1)), scales=(5, 9), directions=4)


@contextlib.asynccontextmanager
async def running(analysis):
    """A started viewer whose analysis is done, and an HTTP session to reach it."""
    widget = pvrelief.show(analysis, height=300)
    try:
        await asyncio.wait_for(widget.viewer.server.ready, TIMEOUT)
        for _ in range(TIMEOUT * 10):
            if widget.viewer.state["ready"]:  # (state.ready is trame's method)
                break
            await asyncio.sleep(0.1)
        assert widget.viewer.state["ready"] is True
        async with aiohttp.ClientSession() as http:
            yield widget.viewer, http
    finally:
        await widget.stop()


def address(viewer):
    parts = urlsplit(viewer.url)
    return parts.netloc, parse_qs(parts.query)["secret"][0]


class Session(WsLinkSession):
    """trame's wslink client, whose calls answered with an error raise ``Exception(error)``.

    (trame-server 3's client hands the error dict itself to the call's future, which asyncio refuses.)
    """

    async def on_msg_complete(self, payload):
        future = self.in_flight_rpc.pop(payload.get("id"), None) if "error" in payload else None
        if future is None:
            return await super().on_msg_complete(payload)
        if not future.done():
            future.set_exception(Exception(payload["error"]))


class Client:
    """One wslink connection: RPCs, and the state pushes it received."""

    def __init__(self, ws):
        self.ws, self.session, self.pushed = ws, Session(ws), []
        self.session.register_subscription("trame.state.topic", self.pushed.append)
        self._listen = asyncio.ensure_future(self.session.listen())

    @classmethod
    async def connect(cls, viewer, http, *, origin=None, secret=None):
        netloc, good_secret = address(viewer)
        origin = f"http://{netloc}" if origin is None else origin
        ws = await http.ws_connect(f"ws://{netloc}/ws", headers={"Origin": origin})
        client = cls(ws)
        await asyncio.wait_for(await client.session.auth(secret=good_secret if secret is None else secret), TIMEOUT)
        return client

    async def call(self, method, *args):
        return await asyncio.wait_for(await self.session.call(method, list(args)), TIMEOUT)

    async def set(self, **values):
        changes = [{"key": key, "value": value} for key, value in values.items()]
        await self.call("trame.state.update", changes)

    async def state(self):
        return (await self.call("trame.state.get"))["state"]

    async def close(self):
        self._listen.cancel()
        await self.ws.close()


def test_page_and_websocket_need_the_secret_and_the_served_origin(analysis):
    async def run():
        async with running(analysis) as (viewer, http):
            netloc, secret = address(viewer)
            assert len(secret) >= 24 and secret != guard.new_secret()  # a new one per launch
            # the page: refused without the secret (the refusal brings a reload back with the one its tab kept)
            async with http.get(f"http://{netloc}/index.html") as response:
                text = await response.text()
                assert response.status == 403 and "secret" in text and guard.STORAGE_KEY in text
            async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as fresh:  # IP hosts too
                async with fresh.get(viewer.url) as response:
                    text = await response.text()
                    assert response.status == 200 and "<html" in text.lower() and guard.STORAGE_KEY in text
                    assert secret not in text  # the page reads it from its address
                async with fresh.get(f"http://{netloc}/index.html") as response:
                    assert response.status == 403, "no cookie stands for the secret (cookies ignore ports)"
            # a page of another site, or another name for this host (DNS rebinding), gets nothing
            for headers in ({"Origin": "http://evil.example"}, {"Origin": "null"},
                            {"Origin": f"http://{netloc}", "Host": "evil.example"}):
                with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                    await http.ws_connect(f"ws://{netloc}/ws", headers=headers)
                assert refused.value.status == 403
                async with http.post(f"http://{netloc}{guard.LAUNCHER_PATH}", json={"secret": secret},
                                     headers=headers) as response:
                    assert response.status == 403
            # the served origin with trame's default secret, or none: the hello fails
            for wrong in ("wslink-secret", ""):
                with pytest.raises(Exception, match="Authentication failed"):
                    await Client.connect(viewer, http, secret=wrong)
            client = await Client.connect(viewer, http)
            assert (await client.state())["ready"] is True
            await client.close()

    asyncio.run(run())


def test_a_newer_page_takes_over_and_the_older_one_is_told(analysis):
    async def run():
        async with running(analysis) as (viewer, http):
            first = await Client.connect(viewer, http)
            await first.set(gamma=2.0)
            second = await Client.connect(viewer, http)
            for _ in range(TIMEOUT * 10):
                if first.ws.closed:
                    break
                await asyncio.sleep(0.1)
            assert first.ws.closed, "the older page is still connected"
            assert {"closed_message": guard.TAKEN_OVER_MESSAGE} in first.pushed
            with pytest.raises(Exception):
                await first.set(gamma=3.0)
            await second.set(beta=0.5)
            state = await second.state()
            assert (state["gamma"], state["beta"]) == (2.0, 0.5)
            assert viewer.session.params["beta"] == 0.5 and viewer.session.params["gamma"] == 2.0
            assert state["closed_message"] == guard.STOPPED_MESSAGE
            await second.close()

    asyncio.run(run())


def test_state_keys_the_page_does_not_define_are_ignored(analysis):
    async def run():
        async with running(analysis) as (viewer, http):
            client = await Client.connect(viewer, http)
            before = await client.state()
            await client.set(trame__template_main="<img src=x onerror=alert(1)>", made_up=1, ready=False,
                             closed_message="<b>x</b>", combine_count=-5, gamma=1.5)
            after = await client.state()
            for key in ("trame__template_main", "ready", "closed_message"):
                assert after[key] == before[key], key
            assert after["combine_count"] == before["combine_count"] + 1  # gamma's combine, not -5
            assert "made_up" not in after and "made_up" not in viewer.state.to_dict()
            assert after["gamma"] == 1.5 and viewer.session.params["gamma"] == 1.5  # the good change applied
            await client.close()

    asyncio.run(run())


NUMBERS = [math.nan, math.inf, -math.inf, -1.0, "abc", None, [1.0], {"a": 1}, 1e9, True]
BAD_VALUES = (
    [(key, value) for key in ("gamma", "beta", "weight_0", "lambda_", "enhancement") for value in NUMBERS]
    + [("filter_on", value) for value in ("yes", 1, None, [True])]
    + [("filter_range", value) for value in ([math.nan, 1.0], [-1.0, 1.0], [1.0], "ab", None, [1.0, "x"],
                                             [0.0, math.inf], {"a": 1})]
    + [("style", value) for value in ("nope", 3, None, ["combined"])]
    + [("litspheres", value) for value in ("nope", None)]
    + [("array", value) for value in ("relief_fits", 5, None)]
)
GOOD = {"gamma": 0.7, "beta": 1.3, "weight_0": 0.4, "lambda_": 2.5, "enhancement": 0.9, "filter_on": True,
        "filter_range": [0.0, 0.2], "style": "combined", "litspheres": "clay", "array": "relief_alpha"}


def test_every_bad_value_is_refused_with_a_message_and_the_last_good_value_kept(analysis):
    async def run():
        async with running(analysis) as (viewer, http):
            client = await Client.connect(viewer, http)
            await client.set(**GOOD)
            assert viewer.session.params["gamma"] == GOOD["gamma"] and viewer.session.array == "relief_alpha"
            failures = []
            for key, bad in BAD_VALUES:
                client.pushed.clear()
                await client.set(**{key: bad})
                state = await client.state()
                if state[key] != GOOD[key] or not state["message"]:
                    failures.append(f"{key}={bad!r}: kept {state[key]!r}, message {state['message']!r}")
                elif {key: GOOD[key]} not in client.pushed:
                    failures.append(f"{key}={bad!r}: the good value was not sent back to the page")
                # the controls still work: a good change re-runs combine (the weight of the other scale)
                count = state["combine_count"]
                await client.set(weight_1=0.5 if state["weight_1"] != 0.5 else 0.6)
                state = await client.state()
                if state["combine_count"] != count + 1 or state["message"]:
                    failures.append(f"{key}={bad!r}: the next good change did not combine or left the message")
            assert not failures, "\n".join(failures)
            assert viewer.session.params["gamma"] == GOOD["gamma"]
            assert viewer.session.params["feature_filter"] == tuple(GOOD["filter_range"])
            await client.close()

    asyncio.run(run())


def test_rpc_errors_reach_the_client_without_the_server_traceback(analysis):
    async def run():
        async with running(analysis) as (viewer, http):
            client = await Client.connect(viewer, http)
            with pytest.raises(Exception) as error:
                await client.call("trame.trigger", "export_png", [1, 2, 3], {})
            reply = error.value.args[0]
            assert reply["message"] == "Exception raised" and "TypeError" in reply["data"]["exception"]
            assert "trace" not in reply["data"] and "Traceback" not in str(reply) and ".py" not in str(reply)
            # the server keeps serving
            await client.set(gamma=0.25)
            assert viewer.session.params["gamma"] == 0.25
            await client.close()

    asyncio.run(run())


def _window_picture(window):
    """The window's back buffer as rendered last (what trame-vtk encodes), without a new render."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter

    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.ReadFrontBufferOff()
    grab.ShouldRerenderOff()
    grab.Update()
    image = grab.GetOutput()
    width, height, _ = image.GetDimensions()
    return vtk_to_numpy(image.GetPointData().GetScalars()).reshape(height, width, -1).copy()


def test_a_large_surface_drawn_in_pieces_reaches_the_page_whole(analysis, monkeypatch):
    """Through trame-vtk's own image delivery: a quick picture of a change, then the full one, drawn a piece at a
    time (trame-vtk's render draws the last), pixel for pixel the surface drawn whole."""
    from trame_vtk.modules.vtk.protocols import vtkWebPublishImageDelivery

    from pvrelief.viewer import session as session_module

    monkeypatch.setattr(session_module, "PIECE_TRIANGLES", 500)  # the 31 x 31 x 2 triangles: 4 pieces
    monkeypatch.setattr(session_module, "COARSE_MIN_POINTS", 100)

    async def run():
        async with running(analysis) as (viewer, http):
            session, window = viewer.session, viewer.plotter.render_window
            assert len(session.pieces) == 4 and session.coarse_actor is not None
            sent = []  # (quick, picture) of each picture trame-vtk rendered and encoded
            for protocol in viewer.server.protocol.getLinkProtocols():
                if isinstance(protocol, vtkWebPublishImageDelivery):
                    still_render = protocol.still_render

                    def recorded(options, still_render=still_render):
                        reply = still_render(options)
                        sent.append((session.coarse_actor.visibility, _window_picture(window)))
                        return reply

                    protocol.still_render = recorded
            client = await Client.connect(viewer, http)
            await client.call("viewport.image.push.observer.add", viewer.state["viewId"])
            sent.clear()
            await client.set(gamma=2.0)
            for _ in range(TIMEOUT * 10):
                if sent and not sent[-1][0] and session.pieces[-1].visibility:
                    break
                await asyncio.sleep(0.1)
            assert sent[0][0], "the change's first picture is the quick one"
            assert not sent[-1][0] and viewer._drawing is None, "no full picture was sent"
            for piece in session.pieces:  # the surface drawn whole, as before it was drawn in pieces
                piece.visibility = False
            session.actor.visibility = True
            window.Render()
            np.testing.assert_array_equal(sent[-1][1], _window_picture(window))
            assert (sent[-1][1] != 255).any()
            await client.close()

    asyncio.run(run())
