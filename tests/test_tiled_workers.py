"""render-raster on a LocalCluster whose two workers are killed 1.5 s apart while it computes.

The run must recover (the picture of an undisturbed run) or fail with one line
within a bounded time, and leave no partial output either way. The command runs
in a subprocess; its workers (the processes its nannies spawn) get SIGKILL.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pvrelief

pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")
rasterio = pytest.importorskip("rasterio")
tiled = pytest.importorskip("pvrelief.tiled")

OPTIONS = ["--chunk", "64", "--scales", "9", "15", "--directions", "4", "--backend", "numpy"]
# The stall limit of a LocalCluster after a worker died, its client's close and the cluster's shutdown.
BOUND_SECONDS = 240


def render(dem, out, *options, env=None):
    root = str(Path(pvrelief.__file__).resolve().parent.parent)
    env = {**os.environ, **(env or {}), "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", "pvrelief", "render-raster", str(dem), "-o", str(out),
                             *OPTIONS, *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    n = 448
    y, x = np.mgrid[0:n, 0:n] / 16.0
    z = (np.sin(x) * np.cos(0.7 * y) * 3 + np.random.default_rng(0).normal(size=(n, n)) * 0.02).astype(np.float32)
    path = tmp_path_factory.mktemp("dem") / "dem.tif"
    tiled.write_geotiff(z, path, tile=64)
    return path


def kill_workers_while_computing(process, gap=1.5):
    """Once the cluster computes, SIGKILL its two workers ``gap`` seconds apart.

    Returns the stderr lines (filled until the process's stderr closes) and their reader thread.
    """
    lines, computing = [], threading.Event()

    def read():
        for line in process.stderr:
            lines.append(line)
            if "on a LocalCluster" in line:
                computing.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert computing.wait(120), "".join(lines)
    time.sleep(2.0)
    workers = [p for p in psutil.Process(process.pid).children(recursive=True)
               if "spawn_main" in " ".join(p.cmdline())]
    assert len(workers) == 2, workers
    for worker in workers:
        assert process.poll() is None, "the run ended before the workers were killed: make the raster larger"
        worker.send_signal(signal.SIGKILL)
        time.sleep(gap)
    return lines, reader


def test_two_workers_killed_recover_or_fail_in_one_line_without_partial_output(tmp_path, dem):
    out = tmp_path / "out" / "picture.tif"
    out.parent.mkdir()
    process = render(dem, out, "--scheduler", "local", "--workers", "2", "--memory-limit", "1GB")
    try:
        lines, reader = kill_workers_while_computing(process)
        killed = time.monotonic()
        code = process.wait(timeout=BOUND_SECONDS)
        elapsed = time.monotonic() - killed
    finally:
        if process.poll() is None:
            for child in psutil.Process(process.pid).children(recursive=True):
                child.kill()
            process.kill()
            process.wait()
    reader.join(60)  # the last lines: the reader ends when the run's stderr closes
    stderr = "".join(lines)
    assert "Traceback" not in stderr
    written = sorted(p.name for p in out.parent.iterdir())
    print(f"exit {code} {elapsed:.0f} s after the last kill: {stderr.splitlines()[-1:]}")
    if code == 0:  # recovered: the picture of an undisturbed run
        assert written == ["picture.tif"]
        reference = tmp_path / "reference.tif"
        assert render(dem, reference, "--scheduler", "threads").wait(timeout=300) == 0
        with rasterio.open(out) as got, rasterio.open(reference) as expected:
            np.testing.assert_array_equal(got.read(), expected.read())
    else:
        assert code == 2, stderr
        assert written == [], f"partial output left after {elapsed:.0f} s: {written}"
        errors = [line for line in stderr.splitlines() if "error" in line.lower()]
        assert len(errors) == 1 and errors[0].startswith("pvrelief: error: render-raster:") and \
            "worker" in errors[0] and "nothing was written" in errors[0], stderr
