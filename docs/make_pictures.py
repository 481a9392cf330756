"""Make the README's pictures from the built-in samples (no download).

Usage::

    python docs/make_pictures.py [OUTPUT_DIR]   # default: docs/images next to this script

Every picture goes through the ``pvrelief`` command, as a user would make it:
the engraved tablet in each style, and the Jacksboro fault DEM plain and combined.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import pvrelief
from pvrelief.cli import main

# Each style at its defaults (pvrelief.params), as every entry point draws it.
STYLES = {style: [] for style in ("plain", "features", "accessibility", "radiance_scaling", "enhanced_normals",
                                  "combined")}


def make_pictures(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for style, options in STYLES.items():
        path = out / f"tablet-{style}.png"
        main(["demo", "-q", "--style", style, *options, "--size", "400", "200", "-o", str(path)])
        written.append(path)
    with tempfile.TemporaryDirectory() as tmp:
        dem = Path(tmp) / "jacksboro.vti"
        pvrelief.datasets.load_jacksboro().save(dem)
        for style in ("plain", "combined"):
            path = out / f"jacksboro-{style}.png"
            main(["render", "-q", str(dem), "--style", style, "--size", "320", "280", "-o", str(path)])
            written.append(path)
    return written


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "images"
    for picture in make_pictures(target):
        print(picture)
