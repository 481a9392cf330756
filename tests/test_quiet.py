"""Quiet output: no display warnings from the API or the examples, clean progress lines from the CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import headless_env

ROOT = Path(__file__).resolve().parent.parent


def test_no_display_warnings_from_the_python_api():
    # A plain pyvista.Plotter after `import pvrelief`, as the examples and the README do.
    code = (
        "import numpy as np, pyvista as pv, pvrelief\n"
        "grid = pvrelief.height_field(np.random.default_rng(0).normal(size=(24, 24)))\n"
        "plotter = pv.Plotter(window_size=(64, 64))\n"
        "pvrelief.add_relief(plotter, grid, style='plain')\n"
        "plotter.screenshot('a.png')\n"
        "pvrelief.screenshot(grid, style='plain', window_size=(64, 64))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=headless_env(), timeout=300,
                         cwd=os.environ.get("TMPDIR", "/tmp"))
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr  # no "bad X server connection", nothing else


@pytest.mark.parametrize("script", ["dem.py", "filter_chain.py"])
def test_examples_print_no_warnings(script, tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "examples" / script)], capture_output=True, text=True,
                         env=headless_env({"PVRELIEF_EXAMPLE_SMALL": "1"}), cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr


def test_cli_progress_is_clean_lines(tmp_path):
    run = subprocess.run([sys.executable, "-m", "pvrelief", "demo", "--resolution", "48", "-o", "demo.png",
                          "--backend", "numpy"], capture_output=True, text=True, env=headless_env(), cwd=tmp_path,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    # Steps only, one per line: no progress bar's carriage returns, no VTK warning.
    assert "\r" not in run.stderr and "it/s" not in run.stderr and "WARN" not in run.stderr
    for line in run.stderr.splitlines():  # a step, the scales analysed, or pvrelief's own one-line warning
        assert line.endswith(("...", "s)")) or line.startswith(("scales: lengths ", "pvrelief: warning: ")), line

