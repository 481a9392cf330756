"""Latency of the relief viewer measured through a real browser: from a slider key press to the new picture.

Usage::

    python benchmarks/bench_viewer.py MESH_PATH [--changes 20] [--preview-ratio 0.5] [--chromium PATH]

The mesh is decomposed (when it has no ``relief_height``) and analysed with
8 directions x scales (35, 55, 75) first, not timed; then the viewer serves it
on 127.0.0.1 and headless Chromium (Playwright) opens the page. The style is set
to "combined", which uses every parameter. Each change is one arrow-key press on
a slider's thumb, alternating right and left:

- shader parameter: the radiance-scaling enhancement (only uniforms change);
- combine parameter: gamma (re-runs :func:`pvrelief.combine`).

The latency of a change is measured in the page, from the ``keydown`` event to
the ``load`` event of the next picture the remote view receives (it shows each
pushed JPEG as an ``<img>``). Printed, for each kind: median and p90 of the first
picture (a quick one of ``--preview-ratio`` times the size) and of the full
picture (sent once the slider rests), the pictures per change, and the server's share
(parameter update; render + JPEG encoding in ``still_render``), measured in the
server process, so that the rest is transport and decoding in the browser.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]

# Run in the server process: prepare the dataset, time the server's work, serve.
SERVER = r"""
import sys, time
import pyvista as pv
import pvrelief, pvrelief.viewer
from pvrelief.viewer.session import ReliefSession
from trame_vtk.modules.vtk.protocols.publish_image_delivery import vtkWebPublishImageDelivery

path, scales, directions = sys.argv[1], tuple(int(s) for s in sys.argv[2].split(",")), int(sys.argv[3])
preview_ratio = float(sys.argv[4])
start = time.perf_counter()
data = pvrelief.read(path)
if "relief_height" not in data.point_data:
    data = pvrelief.decompose(data)
data = pvrelief.analyze(data, scales=scales, directions=directions)
print(f"PREPARED {data.n_points} {time.perf_counter() - start:.1f}", flush=True)


def timed(name, function):
    def wrapper(*args, **kwargs):
        t, wall = time.perf_counter(), time.time()
        result = function(*args, **kwargs)
        width = result["size"][0] if isinstance(result, dict) else 0
        print(f"TIMING {name} {1000 * (time.perf_counter() - t):.2f} {1000 * wall:.1f} {width}", flush=True)
        return result
    return wrapper


ReliefSession.set_params = timed("params", ReliefSession.set_params)
vtkWebPublishImageDelivery.still_render = timed("still_render", vtkWebPublishImageDelivery.still_render)
pvrelief.viewer.serve(data, preview_ratio=preview_ratio)
"""

# Run in the page before its scripts: when keys go down and pictures arrive.
RECORD = """
window.__keys = [];
window.__origin = performance.timeOrigin;
window.__loads = [];
document.addEventListener("keydown", () => window.__keys.push(performance.now()), true);
window.__widths = [];
document.addEventListener("load", (event) => {
  if (event.target.tagName === "IMG" && event.target.closest("#relief-view")) {
    window.__loads.push(performance.now());
    window.__widths.push(event.target.naturalWidth);
  }
}, true);
"""


class Server:
    """The viewer in a subprocess; collects its timing lines."""

    def __init__(self, mesh, scales, directions, preview_ratio):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parent.parent),
                                                           os.environ.get("PYTHONPATH", "")])}
        self.process = subprocess.Popen(
            [sys.executable, "-c", SERVER, str(mesh), ",".join(map(str, scales)), str(directions), str(preview_ratio)],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env,
        )
        self.url = None
        self.prepared = None
        self.timings = []
        self._url_ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            words = line.split()
            if line.startswith("TIMING"):
                self.timings.append((words[1], float(words[2]), float(words[3]), int(words[4])))
            elif line.startswith("PREPARED"):
                self.prepared = (int(words[1]), float(words[2]))
            elif "pvrelief viewer:" in line:
                self.url = words[-1]
                self._url_ready.set()
        self._url_ready.set()

    def wait_for_url(self, timeout):
        self._url_ready.wait(timeout)
        if self.url is None:
            raise RuntimeError(f"the viewer did not start (exit code {self.process.poll()})")
        return self.url

    def take_timings(self):
        taken, self.timings = self.timings, []
        return taken

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def measure(page, server, key, changes, settle):
    """Press arrow keys on the slider of ``key``; return per-change figures and server timings.

    Per change: latency (ms) of the first picture and of the last (the full
    picture, when the first is a quick preview), their widths, and how many
    pictures arrived.
    """
    page.locator(f"#slider-{key} ~ .v-slider-thumb").focus()
    first, last, widths, pictures, params, renders = [], [], [], [], [], []
    for i in range(changes):
        time.sleep(settle)
        keys, loads = page.evaluate("() => [window.__keys.length, window.__loads.length]")
        server.take_timings()
        page.keyboard.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
        page.wait_for_function("(n) => window.__loads.length > n", arg=loads, timeout=30_000)
        time.sleep(settle)  # the full picture, and any further picture this change caused
        pressed, arrived, width = page.evaluate(
            "([k, n]) => [window.__keys[k], window.__loads.slice(n), window.__widths.slice(n)]", [keys, loads]
        )
        first.append(arrived[0] - pressed)
        last.append(arrived[-1] - pressed)
        widths.append((width[0], width[-1]))
        pictures.append(len(arrived))
        timings = server.take_timings()
        params.append(sum(ms for name, ms, _, _ in timings if name == "params"))
        # > 1 ms: a render, not a wait for the encoder
        renders.extend((width, ms) for name, ms, _, width in timings if name == "still_render" and ms > 1)
        if os.environ.get("BENCH_TRACE"):
            origin = page.evaluate("() => window.__origin")
            print("  key at 0; server:", [(name, round(ms, 1), round(wall - origin - pressed, 1))
                                         for name, ms, wall, _ in timings if ms > 1],
                  "pictures at", [round(t - pressed, 1) for t in arrived], "widths", width)
    return {
        "first": np.array(first), "last": np.array(last), "widths": widths, "pictures": np.array(pictures),
        "params": np.array(params), "renders": renders,
    }


def _figures(values):
    return f"median {np.median(values):6.1f} ms  p90 {np.percentile(values, 90):6.1f} ms"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh", help="mesh file (a raw scan is decomposed first)")
    parser.add_argument("--changes", type=int, default=20, help="slider changes of each kind")
    parser.add_argument("--scales", default="35,55,75")
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--settle", type=float, default=1.5, help="seconds of quiet before and after a change")
    parser.add_argument("--preview-ratio", type=float, default=0.5,
                        help="size of the quick pictures while a slider moves (1: full pictures only)")
    parser.add_argument("--chromium", default=os.environ.get("PVRELIEF_CHROMIUM", "/usr/bin/chromium"))
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    server = Server(args.mesh, [int(s) for s in args.scales.split(",")], args.directions, args.preview_ratio)
    try:
        url = server.wait_for_url(timeout=1800)
        n_points, seconds = server.prepared
        print(f"{Path(args.mesh).name}: {n_points:,} points, decomposed and analysed in {seconds:.1f} s (not timed)")
        with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
            browser = p.chromium.launch_persistent_context(
                profile, executable_path=args.chromium, args=CHROMIUM_ARGS, headless=True,
                viewport={"width": 1400, "height": 900}, timeout=60_000,
            )
            try:
                page = browser.pages[0] if browser.pages else browser.new_page()
                page.add_init_script(RECORD)
                errors = []
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.goto(url)
                page.wait_for_function("() => window.trame?.state?.get('ready') === true", timeout=120_000)
                page.wait_for_function("() => window.__loads.length > 0", timeout=60_000)
                page.evaluate("() => window.trame.state.set('style', 'combined')")
                time.sleep(2.0)
                size = page.evaluate("() => { const i = document.querySelector('#relief-view img');"
                                     " return [i.naturalWidth, i.naturalHeight]; }")
                print(f"picture {size[0]} x {size[1]} pixels, {args.changes} changes of each kind")
                for label, key, target in (("shader (enhancement)", "enhancement", 150),
                                           ("combine (gamma)", "gamma", 300)):
                    r = measure(page, server, key, args.changes, args.settle)
                    quick, full = r["widths"][0]
                    print(f"{label}: target < {target} ms, {r['pictures'].mean():.2f} pictures per change")
                    print(f"  first picture ({quick} px wide):  {_figures(r['first'])}")
                    print(f"  full picture ({full} px wide):   {_figures(r['last'])}")
                    renders = {}
                    for width, ms in r["renders"]:
                        renders.setdefault(width, []).append(ms)
                    print(f"  server: parameter update median {np.median(r['params']):.1f} ms; render + JPEG"
                          " (still_render) median " + ", ".join(f"{np.median(v):.1f} ms at {w} px ({len(v)})"
                                                                for w, v in sorted(renders.items())))
                if errors:
                    print(f"browser console errors: {errors}")
            finally:
                browser.close()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
