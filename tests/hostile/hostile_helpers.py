"""What the hostile cases share: running the command, its one-line refusals, leftovers, tiny inputs."""

from __future__ import annotations

import os

import numpy as np

from pvrelief import cli
from pvrelief.safeio import TEMP_MARK

#: Options that keep an analysis fast.
FAST = ["--scales", "5", "9", "--directions", "4", "-q"]


def run(capsys, *argv):
    """Run ``pvrelief ARGV`` in this process: (exit code, stdout, stderr)."""
    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, out, err):
    """The one line of a refusal (exit 2, ``pvrelief: error: ...``, no traceback)."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pvrelief: error: ") and "Traceback" not in err, err
    return lines[0]


def leftovers(folder):
    """The partial outputs left in ``folder``."""
    return [name for name in os.listdir(folder) if name.startswith(TEMP_MARK)]


def snapshot(path):
    """Every file under ``path`` (a file or a folder) with its bytes."""
    if os.path.isfile(path):
        return {"": open(path, "rb").read()}
    return {os.path.relpath(os.path.join(root, f), path): open(os.path.join(root, f), "rb").read()
            for root, _, files in os.walk(path) for f in files}


def write_tif(path, size=48):
    """A small georeferenced float32 GeoTIFF of smooth relief."""
    import rasterio
    from affine import Affine

    y, x = np.mgrid[0:size, 0:size]
    z = (np.sin(x / 4.0) + np.cos(y / 6.0)).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 500000, 0, -10, 4000000 + 10 * size)) as f:
        f.write(z, 1)
    return path
