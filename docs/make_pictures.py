"""Make the README's pictures from the built-in samples (no download).

Usage::

    python docs/make_pictures.py [OUTPUT_DIR] [--bench-data DIR]   # default: docs/images next to this script

Every picture goes through the ``pvrelief`` command, as a user would make it:
the engraved tablet in each style, and the Jacksboro fault DEM plain and combined.
With ``--bench-data DIR`` (a folder holding igea.ply, nefertiti.obj and
TM1_564_146.npy, which are not part of the project), also those scans and that
1 m DEM in the ``features`` and ``combined`` styles.
"""

from __future__ import annotations

import argparse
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


#: Scans and DEMs of a bench-data folder: file name, picture stem, picture size.
BENCH = (("igea.ply", "igea", ("320", "400")), ("nefertiti.obj", "nefertiti", ("320", "400")),
         ("TM1_564_146.npy", "tm1", ("320", "320")))


def make_bench_pictures(out: Path, folder: Path) -> list[Path]:
    written = []
    for name, stem, size in BENCH:
        for style in ("features", "combined"):
            path = out / f"{stem}-{style}.png"
            main(["render", "-q", str(folder / name), "--style", style, "--size", *size, "-o", str(path)])
            written.append(path)
    return written


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Make the README's pictures.")
    parser.add_argument("output", nargs="?", type=Path, default=Path(__file__).resolve().parent / "images")
    parser.add_argument("--bench-data", type=Path, default=None,
                        help="folder of igea.ply, nefertiti.obj, TM1_564_146.npy")
    args = parser.parse_args()
    pictures = make_pictures(args.output)
    if args.bench_data is not None:
        pictures += make_bench_pictures(args.output, args.bench_data)
    for picture in pictures:
        print(picture)
