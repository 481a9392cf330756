"""End to end in headless Chromium: the page loads the built-in sample; a slider and the style change the picture.

Needs Debian's ``chromium`` (``/usr/bin/chromium``, or ``PVRELIEF_CHROMIUM``)
and Playwright for Python; skipped when either is missing. The server runs in a
subprocess on 127.0.0.1 (a free port) with a small tablet and small scales, so
that the whole test takes well under a minute; every wait has a timeout and the
server is killed on teardown.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pvrelief

CHROMIUM = os.environ.get("PVRELIEF_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
SERVER = """
import pvrelief, pvrelief.viewer
tablet = pvrelief.datasets.load_tablet(resolution=(96, 48))
pvrelief.viewer.serve(tablet, scales=(9, 15), directions=4)
"""

pytestmark = [
    pytest.mark.skipif(not (os.path.exists(CHROMIUM) or shutil.which(CHROMIUM)), reason=f"no {CHROMIUM}"),
]
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
pytest.importorskip("trame")
Image = pytest.importorskip("PIL.Image")

# The remote view shows each picture the server pushes as an <img> (a new blob
# URL each time) under its canvas: count the pictures that have loaded, and keep
# the last one's element (a quick picture, sent while parameters change, has
# fewer pixels than the element shows; the full one follows once they rest).
COUNT_PAINTS = """
window.__paints = 0;
window.__lastPicture = null;
document.addEventListener("load", (event) => {
  if (event.target.tagName === "IMG" && event.target.closest("#relief-view")) {
    window.__paints += 1;
    window.__lastPicture = event.target;
  }
}, true);
"""
# Whether the last picture loaded is a full one of the view's present size (the layout settles after 'ready').
LAST_PICTURE_IS_FULL = """() => {
  const img = window.__lastPicture, ratio = window.devicePixelRatio || 1;
  return img !== null && img.isConnected && img.clientWidth > 0
    && Math.abs(img.naturalWidth - img.clientWidth * ratio) <= 2
    && Math.abs(img.naturalHeight - img.clientHeight * ratio) <= 2;
}"""
# Every wait on the server or the browser: generous, so that a loaded machine is only slower.
TIMEOUT_S = 180


def _read_url(process, timeout):
    """The URL the server prints, read in a thread so that a silent server cannot hang the test."""
    found = []

    def read():
        for line in process.stdout:
            if "pvrelief viewer:" in line:
                found.append(line.split()[-1])
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    if not found:
        pytest.fail(f"the viewer printed no URL within {timeout} s (exit code {process.poll()})")
    return found[0]


@pytest.fixture(scope="module")
def server_url():
    root = str(Path(pvrelief.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    process = subprocess.Popen([sys.executable, "-c", SERVER], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True, env=env)
    try:
        url = _read_url(process, timeout=TIMEOUT_S)
        # Keep reading, so that a full pipe never blocks the server.
        threading.Thread(target=process.stdout.read, daemon=True).start()
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=TIMEOUT_S * 1000)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture(scope="module")
def page(server_url, browser):
    page = browser.new_page(viewport={"width": 1200, "height": 800})
    page.set_default_timeout(TIMEOUT_S * 1000)
    page.add_init_script(COUNT_PAINTS)
    page.console_errors = []
    page.on("console", lambda m: page.console_errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.console_errors.append(str(e)))
    page.goto(server_url)
    yield page
    page.close()


def view_picture(page) -> np.ndarray:
    shot = page.locator("#relief-view").screenshot()
    return np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), np.int16)


def paints(page) -> int:
    return page.evaluate("() => window.__paints")


def wait_for_full_picture(page, shows, what, timeout=TIMEOUT_S):
    """The view's picture once it is a full one (not a quick one) of the present layout and ``shows(picture)``.

    The server sends a quick picture of a change at once and the full one when
    the parameters rest; pictures of the layout before 'ready' and of earlier
    changes may still arrive meanwhile. The picture is taken between two reads
    of the paint count that agree, so it is the full one that was checked.
    """
    deadline = time.monotonic() + timeout
    while True:
        count = paints(page)
        if page.evaluate(LAST_PICTURE_IS_FULL):
            picture = view_picture(page)
            if paints(page) == count and shows(picture):
                return picture
        assert time.monotonic() < deadline, f"no full picture {what} within {timeout} s"
        time.sleep(0.1)


def differs_from(reference):
    return lambda picture: picture.shape == reference.shape and np.abs(picture - reference).mean() > 1.0


def test_slider_and_style_change_the_rendered_picture(page):
    # the analysis runs in the background; the page says when it is ready
    wait_ready(page)
    before = wait_for_full_picture(page, lambda picture: picture.std() > 5, "shows a surface")

    # a combine parameter: the first scale's weight, moved to 0 with the keyboard
    page.locator("#slider-weight_0 ~ .v-slider-thumb").focus()
    page.keyboard.press("Home")
    after_slider = wait_for_full_picture(page, differs_from(before), "differs from the one before the slider")
    assert page.evaluate("() => window.trame.state.get('weight_0')") == 0

    # a shader parameter: the style, chosen from the menu
    page.locator(".v-select", has=page.locator("#style-select")).click()  # the field, not its input
    page.get_by_role("option", name="Radiance scaling").click()
    wait_for_full_picture(page, differs_from(after_slider), "differs from the one before the style")
    assert page.evaluate("() => window.trame.state.get('style')") == "radiance_scaling"

    assert page.console_errors == []


def wait_ready(page):
    page.wait_for_function("() => window.trame?.state?.get('ready') === true", timeout=TIMEOUT_S * 1000)


def test_a_second_browser_takes_over_and_the_first_says_so(server_url, browser):
    """Two browsers (separate cookie jars) open the printed address: the newer one steers, the older one says why not.

    Runs after the test above (which holds the module's page).
    """
    contexts = [browser.new_context() for _ in range(3)]
    try:
        first, second, stranger = (context.new_page() for context in contexts)
        errors = []  # of the page in use (trame's client in a page let go rejects its pending calls)
        for page in (first, second):
            page.set_default_timeout(TIMEOUT_S * 1000)
        second.on("pageerror", lambda e: errors.append(str(e)))
        first.goto(server_url)
        wait_ready(first)
        second.goto(server_url)
        wait_ready(second)
        # the first page no longer shows the controls but why
        first.wait_for_selector("#closed-message")
        assert "another browser tab or window" in first.locator("#closed-message").inner_text()
        assert first.locator("#slider-weight_0").count() == 0
        # the second one steers the view
        second.locator("#slider-weight_0 ~ .v-slider-thumb").focus()
        second.keyboard.press("End")
        second.wait_for_function("() => window.trame.state.get('weight_0') === 2")
        assert errors == []
        # a reload (the secret is gone from the address bar) connects again, to the same parameters
        assert "secret" not in second.url
        second.reload()
        wait_ready(second)
        assert second.evaluate("() => window.trame.state.get('weight_0')") == 2
        # the address without the secret: refused, and told why
        response = stranger.goto(server_url.split("?")[0])
        assert response.status == 403 and "address that pvrelief printed" in stranger.content()
    finally:
        for context in contexts:
            context.close()


def test_a_page_of_another_site_cannot_open_the_websocket(server_url, browser):
    """A page served from another origin tries the viewer's websocket (the browser sends its Origin): refused."""
    from urllib.parse import urlsplit

    netloc = urlsplit(server_url).netloc
    context = browser.new_context()
    try:
        page = context.new_page()
        page.route("http://other.example/**", lambda route: route.fulfill(body="<html><body>other</body></html>",
                                                                          content_type="text/html"))
        page.goto("http://other.example/")
        outcome = page.evaluate("""(url) => new Promise((resolve) => {
            const ws = new WebSocket(url);
            ws.onopen = () => resolve("open");
            ws.onclose = (event) => resolve(`closed ${event.code}`);
        })""", f"ws://{netloc}/ws")
        assert outcome == "closed 1006"  # the handshake failed (403)
        # the same script from the viewer's own page opens it (so the test above can fail)
        page.goto(server_url)
        wait_ready(page)
        assert page.evaluate("""(url) => new Promise((resolve) => {
            const ws = new WebSocket(url);
            ws.onopen = () => { resolve("open"); ws.close(); };
            ws.onclose = (event) => resolve(`closed ${event.code}`);
        })""", f"ws://{netloc}/ws") == "open"
    finally:
        context.close()
