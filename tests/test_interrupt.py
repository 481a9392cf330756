"""Ctrl-C: the program exits 130 with one line and no partial output, wherever the interrupt lands."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pvrelief.safeio import TEMP_MARK

TRIES = 20
TASKS = "/proc/{pid}/task"  # a process's threads (Linux)


def png_is_complete(path, size):
    from PIL import Image

    with Image.open(path) as image:
        image.load()  # reads every row: a truncated file raises
        return image.size == size


def wait_until_handled(process, timeout=120):
    """Wait until the program handles SIGINT itself; return that moment (``time.perf_counter()``).

    Python's own start-up (before pvrelief's first line runs) is not pvrelief's
    to handle, and lasts from a tenth of a second to seconds on a loaded
    machine. pvrelief's first line installs the handler, then starts the
    program's first thread (the watcher of :mod:`pvrelief.interrupt`): its
    appearance says the handler is in place.
    """
    deadline = time.monotonic() + timeout
    while True:
        try:
            if len(os.listdir(TASKS.format(pid=process.pid))) > 1:
                return time.perf_counter()
        except OSError:  # the process has ended
            pass
        if process.poll() is not None:
            pytest.fail(f"the program ended (exit {process.returncode}) before it handled SIGINT")
        if time.monotonic() > deadline:
            pytest.fail(f"the program did not handle SIGINT within {timeout} s")
        time.sleep(0.001)


@pytest.fixture(scope="module")
def small_dem(tmp_path_factory):
    y, x = np.mgrid[0:64, 0:64]
    path = tmp_path_factory.mktemp("dem") / "dem.npy"
    np.save(path, np.sin(x / 3.0) * np.cos(y / 4.0) + 0.01 * x)
    return path


@pytest.mark.skipif(not os.path.isdir(TASKS.format(pid=os.getpid())), reason="needs Linux's /proc")
def test_ctrl_c_at_random_moments_of_render_exits_130_with_one_line_and_no_partial_output(small_dem, tmp_path):
    out = tmp_path / "out.png"
    command = [sys.executable, "-m", "pvrelief", "render", str(small_dem), "-o", str(out), "-q",
               "--scales", "7", "11", "--directions", "4", "--size", "240", "160"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ready = wait_until_handled(process)
    assert process.communicate(timeout=300) and process.returncode == 0
    work = time.perf_counter() - ready  # from the handler's installation to the exit
    out.unlink()
    rng = random.Random(13)
    interrupted = 0
    for attempt in range(TRIES):
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready = wait_until_handled(process)
        moment = rng.uniform(0, work)
        time.sleep(max(0.0, ready + moment - time.perf_counter()))
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)  # a hang fails here
        where = f"try {attempt}, SIGINT at {moment:.2f} s of {work:.2f} s: exit {process.returncode}, {err!r}"
        leftovers = [name for name in os.listdir(tmp_path) if name.startswith(TEMP_MARK)]
        assert leftovers == [], where
        if process.returncode == 0:  # the signal came after the work: a complete picture, a finished program
            assert png_is_complete(out, (240, 160)), where
            out.unlink()
            # the machine runs faster than when the work was timed: aim the next moments inside the work
            work = min(work, time.perf_counter() - ready)
            continue
        assert process.returncode == 130, where  # never a crash (-11), never killed by the signal (-2)
        assert err == "pvrelief: interrupted\n", where  # one line: no traceback, no ImportError
        if out.exists():  # interrupted after the picture was renamed into place: it is whole
            assert png_is_complete(out, (240, 160)), where
            out.unlink()
        interrupted += 1
    assert interrupted >= TRIES // 2  # most moments fall inside the work


def test_a_library_user_keeps_pythons_ctrl_c():
    """Importing pvrelief changes nothing about SIGINT outside the pvrelief program.

    Checked in a fresh process: this one's handler is whatever the tests before left (pytest, asyncio, VTK).
    """
    code = ("import signal, pvrelief\n"
            "from pvrelief import interrupt\n"
            "assert not interrupt.install_for_program()\n"
            "assert signal.getsignal(signal.SIGINT) is signal.default_int_handler, signal.getsignal(signal.SIGINT)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
