"""Jupyter for real: the example notebook in a kernel (nbclient), and ``explore()`` in JupyterLab in headless Chromium.

Both run the kernel of this interpreter (a kernelspec written to a temporary
``JUPYTER_PATH``) with this checkout on ``PYTHONPATH``, in an empty folder.
The JupyterLab test starts ``jupyter lab`` on 127.0.0.1 (a free port, no token,
no browser, settings and workspaces in the temporary folder), opens a notebook
whose cell calls ``dataset.relief.explore()``, runs the cell from the keyboard,
and checks the widget the cell shows (the viewer's page in an iframe) as
tests/test_viewer_browser.py checks the page: the relief is drawn, and moving
a slider changes the picture. Every wait has a timeout; the server is stopped
on teardown.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import pvrelief

ROOT = Path(pvrelief.__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
TIMEOUT_S = 90


def kernel_environment(folder: Path) -> dict:
    """A Jupyter process's environment: this interpreter's kernel, this checkout, Jupyter's folders in ``folder``."""
    spec = folder / "jupyter-data" / "kernels" / "python3"
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (pvrelief tests)", "language": "python"}))
    env = {**os.environ, "JUPYTER_PATH": str(folder / "jupyter-data"),
           "JUPYTER_CONFIG_DIR": str(folder / "jupyter-config"), "JUPYTER_RUNTIME_DIR": str(folder / "runtime"),
           "JUPYTERLAB_SETTINGS_DIR": str(folder / "lab-settings"),
           "JUPYTERLAB_WORKSPACES_DIR": str(folder / "lab-workspaces"), "IPYTHONDIR": str(folder / "ipython"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW"):  # offscreen, as in CI
        env.pop(name, None)
    return env


# ---------------------------------------------------------------------------------------------------------
# The example notebook, in a kernel


def test_the_example_notebook_runs_in_a_kernel(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    Image = pytest.importorskip("PIL.Image")
    for name, value in kernel_environment(tmp_path).items():
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("PVRELIEF_EXAMPLE_SMALL", "1")
    notebook = nbformat.read(EXAMPLES / "relief_tablet.ipynb", as_version=4)
    nbformat.validate(notebook)
    # one more cell, to read the kernel's result: the letters are grooves, more concave than the rest
    notebook.cells.append(nbformat.v4.new_code_cell(
        "print('CHECK', float(membership[letters, 2].mean() - membership[~letters, 2].mean()))"))
    nbclient.NotebookClient(notebook, timeout=TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [output for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs]
    assert not [output for output in outputs if output.output_type == "error"]
    text = "".join(output.get("text", "") for output in outputs if output.output_type == "stream")
    assert "analyze + combine:" in text and "mean membership" in text
    assert float(text.split("CHECK")[1].split()[0]) > 0.1
    # the figures came back from the kernel as pictures, each of a shaded tablet
    pictures = [output.data["image/png"] for output in outputs if "image/png" in output.get("data", {})]
    assert len(pictures) == 2
    import base64

    for picture in pictures:
        assert np.asarray(Image.open(io.BytesIO(base64.b64decode(picture))).convert("L")).std() > 10
    assert (tmp_path / "tablet_relief.vtp").is_file()


# ---------------------------------------------------------------------------------------------------------
# explore() in JupyterLab

EXPLORE = """\
import pvrelief
tablet = pvrelief.datasets.load_tablet(resolution=(96, 48))
tablet.relief.explore(scales=(9, 15), directions=4, height=600)
"""


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def jupyter_lab(tmp_path_factory):
    """``jupyter lab`` serving a folder with explore.ipynb; yields the notebook's address."""
    pytest.importorskip("jupyterlab")
    pytest.importorskip("ipykernel")
    nbformat = pytest.importorskip("nbformat")
    folder = tmp_path_factory.mktemp("lab")
    notebook = nbformat.v4.new_notebook()
    notebook.cells.append(nbformat.v4.new_code_cell(EXPLORE))
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(notebook, folder / "explore.ipynb")
    # no question about Jupyter's news over the page (nor any request for them)
    settings = folder / "lab-settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(json.dumps({"fetchNews": "false",
                                                                          "checkForUpdates": False}))
    port = free_port()
    log = open(folder / "jupyter.log", "w")
    process = subprocess.Popen(
        [sys.executable, "-m", "jupyter", "lab", "--no-browser", f"--port={port}", "--ip=127.0.0.1",
         f"--ServerApp.root_dir={folder}", "--IdentityProvider.token=", "--ServerApp.password=",
         "--allow-root", "--LabApp.news_url=", "--LabApp.extension_manager=readonly",
         "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"],
        cwd=folder, env=kernel_environment(folder), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status", timeout=2).read()
                break
            except OSError:
                if process.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"jupyter lab did not start: {(folder / 'jupyter.log').read_text()[-2000:]}")
                time.sleep(0.3)
        yield f"http://127.0.0.1:{port}/lab/tree/explore.ipynb", folder
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)
        log.close()


def run_first_cell(page, timeout=TIMEOUT_S):
    """Run the notebook's first cell from the keyboard (Ctrl+Enter), as a user would, once its kernel takes it.

    A cell run before the page has connected to the kernel is not executed (its
    prompt stays ``[ ]``): run it again until the prompt shows it queued or run.
    """
    deadline = time.monotonic() + timeout
    prompt = page.locator(".jp-Notebook .jp-Cell .jp-InputPrompt").first
    while True:
        # focus, not a click: a notification JupyterLab pops up on a slow start may lie over the cell
        page.locator(".jp-Notebook .jp-Cell .cm-content").first.focus()
        page.keyboard.press("Control+Enter")
        try:
            page.wait_for_function("(element) => /\\[(\\*|\\d+)\\]/.test(element.textContent)",
                                   arg=prompt.element_handle(), timeout=3000)
            return
        except Exception:
            assert time.monotonic() < deadline, f"the cell was not run within {timeout} s"


def test_explore_shows_the_relief_in_jupyterlab_and_a_slider_changes_it(jupyter_lab):
    pytest.importorskip("trame")
    Image = pytest.importorskip("PIL.Image")
    browser_test = pytest.importorskip("test_viewer_browser")  # its Chromium, page checks and helpers
    if not (os.path.exists(browser_test.CHROMIUM) or shutil.which(browser_test.CHROMIUM)):
        pytest.skip(f"no {browser_test.CHROMIUM}")
    url, folder = jupyter_lab
    with browser_test.sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=browser_test.CHROMIUM, args=browser_test.CHROMIUM_ARGS,
                                    timeout=TIMEOUT_S * 1000)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(TIMEOUT_S * 1000)
            page.add_init_script(browser_test.COUNT_PAINTS)  # runs in the widget's frame too
            page.goto(url)
            # the notebook open, its kernel started and idle
            page.wait_for_selector(".jp-Notebook .jp-Cell .cm-content")
            run_first_cell(page)
            # the widget: the viewer's page in an iframe in the cell's output
            try:
                frame_element = page.wait_for_selector(".jp-OutputArea-output iframe.trame-iframe")
            except browser_test.sync_api.TimeoutError:
                page.screenshot(path=str(folder / "jupyterlab-failed.png"))
                raise
            frame = frame_element.content_frame()
            # the launch's address (the page then drops the secret from its own)
            assert frame_element.get_attribute("src").startswith("http://127.0.0.1:")
            assert "secret=" in frame_element.get_attribute("src")
            # The iframe asks for the page as soon as the output shows, maybe before the kernel's loop has run
            # the server's task: the address listens already (show()), the first request waits, never refused.
            try:
                browser_test.wait_ready(frame)
            except browser_test.sync_api.TimeoutError:
                page.screenshot(path=str(folder / "jupyterlab-not-ready.png"))
                raise AssertionError(f"the viewer never became ready; its frame is at {frame.url}") from None
            before = browser_test.wait_for_full_picture(frame, lambda picture: picture.std() > 5, "shows a surface")
            page.screenshot(path=str(folder / "jupyterlab.png"))
            frame.locator("#slider-weight_0 ~ .v-slider-thumb").focus()
            page.keyboard.press("Home")  # to the focused thumb, in the frame
            after = browser_test.wait_for_full_picture(frame, browser_test.differs_from(before),
                                                       "differs from the one before the slider")
            assert frame.evaluate("() => window.trame.state.get('weight_0')") == 0
            page.screenshot(path=str(folder / "jupyterlab-slider.png"))
            Image.fromarray(after.astype(np.uint8)).save(folder / "widget-after.png")
            # the relief itself: the picture has the tablet's grey and the features' colours, not one flat tone
            assert before.std() > 5 and np.abs(after - before).mean() > 1.0
        finally:
            browser.close()
