"""The ``pvrelief`` command: demo, render, analyze and view relief datasets; render-raster for large rasters.

Every subcommand reports its steps on stderr (``-q`` silences them) and bad
input (a missing file, an unknown format, a bad option) ends the program with
exit code 2 and a one-line message, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import textwrap
import time
import warnings
from pathlib import Path

STYLES = ("combined", "features", "accessibility", "radiance_scaling", "enhanced_normals", "plain")
VIEWS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z", "iso")
BACKENDS = ("auto", "opencl", "numpy")
DEFAULT_SCALES = (35, 55, 75)
# The longer side of a picture when --size is not given; the other follows the object.
DEFAULT_LONG_SIDE = 1200
# A mesh whose thinnest extent is below this fraction of the middle one is a
# slab (a tablet, a terrain patch) and is seen face on.
FLAT_RATIO = 0.35

EPILOG_MAIN = """\
examples:
  pvrelief demo                          shade the built-in engraved tablet into pvrelief-demo.png
  pvrelief render scan.ply               decompose, analyse and shade a scan into scan-relief.png
  pvrelief render dem.tif --style features -o dem.png
  pvrelief analyze scan.ply -o scan.vtp  save the analysis arrays for PyVista or ParaView
  pvrelief view scan.vtp                 explore it in the browser
  pvrelief render-raster big.tif -o big-relief.tif --scheduler local
                                         shade a raster of any size tile by tile (Dask)

Run "pvrelief COMMAND --help" for the options of a command.
"""


class UsageError(Exception):
    """Bad input: reported as one line with exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (argparse prints the usage too)."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _resolution(text):
    value = _positive_int(text)
    if value < 32:
        raise argparse.ArgumentTypeError(f"the tablet needs at least 32 vertices along its width, got {text!r}")
    return value


def _scale(text):
    value = _positive_int(text)
    if value < 5 or value % 2 == 0:
        raise argparse.ArgumentTypeError(f"scales are odd sample counts >= 5, got {text!r}")
    return value


def _add_analysis_options(parser):
    group = parser.add_argument_group("analysis")
    group.add_argument(
        "--scales", type=_scale, nargs="+", default=list(DEFAULT_SCALES), metavar="N",
        help="sample counts of the fits, odd, >= 5 (default: %s)" % " ".join(map(str, DEFAULT_SCALES)),
    )
    group.add_argument(
        "--directions", type=_positive_int, default=8, metavar="D",
        help="slicing directions over half a turn (default: %(default)s)",
    )
    group.add_argument(
        "--relief-scale", type=_positive_float, default=None, metavar="L",
        help="for a mesh without relief_height: the largest feature size that counts as relief, in the "
        "mesh's units (default: 1%% of the bounding-box diagonal)",
    )
    group.add_argument(
        "--backend", choices=BACKENDS, default="auto",
        help="OpenCL or the NumPy reference (default: %(default)s: OpenCL when a device is available)",
    )


def _add_input_options(parser):
    group = parser.add_argument_group("input (rasters and point clouds)")
    group.add_argument(
        "--cell-size", type=_positive_float, default=None, metavar="D",
        help="cell size in the heights' unit: overrides a raster's; for a .las/.laz the grid's (default: "
        "about two points per cell); needed for a raster without georeferencing",
    )
    group.add_argument(
        "--classes", default="auto", metavar="auto|all|C,C",
        help=".las/.laz: the ASPRS classes gridded; auto: ground (2) when classified, else all (default: auto)",
    )
    group.add_argument(
        "--max-hole", type=_non_negative_int, default=None, metavar="CELLS",
        help=".las/.laz: widest hole filled by interpolation; wider ones stay nodata (default: 4)",
    )


def _non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def _read_options(args) -> dict:
    """The options of pvrelief.read that the input options give (only those given)."""
    options = {}
    if getattr(args, "cell_size", None) is not None:
        options["spacing"] = args.cell_size
    classes = getattr(args, "classes", "auto")
    if classes != "auto":
        if classes == "all":
            options["classes"] = "all"
        else:
            try:
                options["classes"] = [int(c) for c in classes.split(",")]
            except ValueError:
                raise UsageError(f"--classes: expected auto, all or class numbers such as 2,9, got {classes!r}") \
                    from None
    if getattr(args, "max_hole", None) is not None:
        options["max_hole"] = args.max_hole
    return options


def _non_negative_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _add_combine_options(parser):
    group = parser.add_argument_group("combination (pvrelief.combine)")
    group.add_argument(
        "--scale-weights", type=_non_negative_float, nargs="+", default=None, metavar="W",
        help="weight of each scale, one per --scales value (default: 1 each)",
    )
    group.add_argument(
        "--feature-filter", type=_non_negative_float, nargs=2, default=None, metavar=("LOW", "HIGH"),
        help="keep the prominent features only: thresholds of the anisotropic filter (default: off)",
    )
    group.add_argument("--gamma", type=_non_negative_float, default=1.0,
                       help="sharpness of the radiance-scaling curvature (default: %(default)s)")
    group.add_argument("--beta", type=_non_negative_float, default=1.0,
                       help="normal enhancement: > 1 exaggerates the relief, < 1 attenuates it (default: %(default)s)")


def _add_picture_options(parser, *, style):
    group = parser.add_argument_group("picture")
    group.add_argument(
        "--style", choices=STYLES, default=style,
        help="illustrative shading style (default: %(default)s)",
    )
    group.add_argument("--lambda", dest="lambda_", type=_non_negative_float, default=None, metavar="LAMBDA",
                       help="accessibility exponent: darker cavities when larger (default: the shader's, 8)")
    group.add_argument("--enhancement", type=_non_negative_float, default=None,
                       help="radiance-scaling strength (default: the shader's, 0.5)")
    group.add_argument(
        "--size", type=_positive_int, nargs=2, default=None, metavar=("W", "H"),
        help=f"picture size in pixels (default: {DEFAULT_LONG_SIDE} on the longer side, the object's aspect)",
    )
    group.add_argument(
        "--view", choices=VIEWS, default="auto",
        help="side the camera looks from; auto: a slab or height field face on, "
        "a bust from the front (up: its longest axis) (default: %(default)s)",
    )


def _wrap(text):
    # The raw formatter keeps the epilogs' layout; descriptions are wrapped here.
    return textwrap.fill(text, width=min(shutil.get_terminal_size().columns, 88) - 2)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pvrelief`` command."""
    parser = _Parser(
        prog="pvrelief",
        description=_wrap("Surface relief analysis and illustrative shading (Ammann et al., CGF 2012) "
        "for meshes (scans) and elevation rasters."),
        epilog=EPILOG_MAIN,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from pvrelief import __version__

    parser.add_argument("--version", action="version", version=f"pvrelief {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="print no progress")

    demo = commands.add_parser(
        "demo", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade the built-in engraved tablet (no input, no download)",
        description=_wrap("Build the built-in sample (a stone tablet with an engraved inscription, "
        "pvrelief.datasets.load_tablet), analyse it, combine the fits and write a shaded picture."),
        epilog="examples:\n  pvrelief demo\n  pvrelief demo -o tablet.png --style features",
    )
    demo.add_argument("-o", "--output", default="pvrelief-demo.png", metavar="FILE",
                      help="picture to write (default: %(default)s)")
    demo.add_argument("--resolution", type=_resolution, default=256, metavar="NX",
                      help="tablet vertices along its width, at least 32 (default: %(default)s)")
    demo.add_argument("--backend", choices=BACKENDS, default="auto", help="analysis backend (default: %(default)s)")
    _add_combine_options(demo)
    _add_picture_options(demo, style="combined")

    render = commands.add_parser(
        "render", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and write a shaded picture",
        description=_wrap("Read a mesh (.ply, .obj, .stl, .vtp, ...) or an elevation raster "
        "(.tif, .asc, .img, .vrt and whatever else GDAL reads, .npy, .npz, .png) or a LiDAR point cloud "
        "(.las, .laz, gridded), split a mesh without relief_height into base and relief "
        "(pvrelief.decompose), analyse, combine and write a shaded picture. For a raster or a point "
        "cloud, a .tif picture is a Cloud-Optimised GeoTIFF over the input (one pixel per cell, seen from "
        "above, RGBA: cells without data are transparent)."),
        epilog="examples:\n"
        "  pvrelief render scan.ply\n"
        "  pvrelief render scan.ply --relief-scale 0.5 --style features -o scan.png\n"
        "  pvrelief render dem.tif --scales 9 15 25 --size 1600 1200\n"
        "  pvrelief render dem.tif -o dem-relief.tif --products dem-products.tif   (COG + float32 products)\n"
        "  pvrelief render tile.laz --cell-size 0.5 -o tile.png\n"
        "  pvrelief render analysed.vtp      (reuses saved relief_fits)",
    )
    render.add_argument("input", metavar="INPUT", help="mesh or raster file")
    render.add_argument("-o", "--output", default=None, metavar="OUT.png",
                        help="picture to write (default: INPUT's name + '-relief.png' in the current directory)")
    render.add_argument("--products", default=None, metavar="OUT.tif",
                        help="raster or point cloud: also write the analysis products (relief_visibility, "
                        "relief_curvature, memberships, ...) as one float32 GeoTIFF, a band each")
    render.add_argument("--light", type=float, nargs=2, default=[315.0, 45.0], metavar=("AZIMUTH", "ALTITUDE"),
                        help="light of a .tif picture's Lambertian styles, degrees (default: 315 45)")
    _add_input_options(render)
    _add_analysis_options(render)
    _add_combine_options(render)
    _add_picture_options(render, style="combined")

    analyze = commands.add_parser(
        "analyze", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and save the relief arrays",
        description=_wrap("Read, decompose (a mesh without relief_height), analyse and combine, and save "
        "the dataset with the relief_* arrays: .vtp for a mesh, .vti for a height field "
        "(open it with pyvista.read or in ParaView), or .tif for a height field: the products as one "
        "float32 GeoTIFF over the input, a band each, NaN (nodata) where the input has no data."),
        epilog="examples:\n  pvrelief analyze scan.ply -o scan.vtp\n  pvrelief analyze dem.tif -o dem.vti\n"
        "  pvrelief analyze dem.asc -o dem-products.tif\n  pvrelief analyze tile.laz -o tile.vti --classes 2",
    )
    analyze.add_argument("input", metavar="INPUT", help="mesh or raster file")
    analyze.add_argument("-o", "--output", required=True, metavar="OUT.vtp|OUT.vti|OUT.tif",
                         help="file to write: .vtp for a mesh, .vti or .tif (GeoTIFF products) for a raster")
    _add_input_options(analyze)
    _add_analysis_options(analyze)
    _add_combine_options(analyze)

    view = commands.add_parser(
        "view", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="explore a dataset in the browser (trame viewer)",
        description=_wrap("Serve an interactive viewer of INPUT (styles and parameters live) on a local web port."),
        epilog="examples:\n  pvrelief view scan.vtp\n  pvrelief view dem.tif --port 8080",
    )
    view.add_argument("input", metavar="INPUT", help="mesh, raster, or a saved analysis (.vtp, .vti)")
    view.add_argument("--host", default="127.0.0.1", help="address to listen on (default: %(default)s)")
    view.add_argument("--port", type=int, default=0, metavar="N",
                      help="port to listen on; 0 picks a free one (default: %(default)s)")
    _add_render_raster(commands, common)
    return parser


def _add_render_raster(commands, common):
    raster = commands.add_parser(
        "render-raster", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade an elevation raster of any size, tile by tile, on Dask (no VTK)",
        description=_wrap("Read an elevation raster (anything GDAL reads, or Zarr) lazily, analyse, combine "
        "and shade it tile by tile with Dask (each tile with a halo of half the largest support, so that the "
        "tiles do not show), seen from above with a fixed light, and write the picture band by band as an "
        "RGBA Cloud-Optimised GeoTIFF with the input's CRS and transform (cells without data transparent), "
        "or chunk by chunk to Zarr. The raster is never held whole (a .las/.laz is gridded in memory "
        "first). Needs the dask extra."),
        epilog="examples:\n"
        "  pvrelief render-raster dem.tif -o dem-relief.tif\n"
        "  pvrelief render-raster dem.tif -o dem-relief.tif --style features --scales 9 17 25\n"
        "  pvrelief render-raster big.zarr -o big-relief.zarr --products\n"
        "  pvrelief render-raster dem.asc -o dem-relief.tif --products   (also dem-relief-products.tif)\n"
        "  pvrelief render-raster tile.laz -o tile-relief.tif --cell-size 0.5\n"
        "  pvrelief render-raster big.tif -o big-relief.tif --scheduler local --workers 2 --memory-limit 1GB\n"
        "  pvrelief render-raster big.tif -o big-relief.tif --scheduler tcp://10.0.0.5:8786",
    )
    raster.add_argument("input", metavar="IN", help="elevation raster: any single-band raster GDAL reads "
                        "(.tif, .asc, .img, .vrt, ...), a .zarr store, or a .las/.laz point cloud")
    raster.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="picture to write: .tif/.tiff (RGBA Cloud-Optimised GeoTIFF) or .zarr (array 'image')")
    _add_input_options(raster)
    analysis = raster.add_argument_group("analysis")
    analysis.add_argument(
        "--scales", type=_scale, nargs="+", default=list(DEFAULT_SCALES), metavar="N",
        help="sample counts of the fits, odd, >= 5, in cells (default: %s)" % " ".join(map(str, DEFAULT_SCALES)),
    )
    analysis.add_argument("--directions", type=_positive_int, default=8, metavar="D",
                          help="slicing directions over half a turn (default: %(default)s)")
    analysis.add_argument("--backend", choices=BACKENDS, default="auto",
                          help="analysis backend on each worker (default: %(default)s)")
    analysis.add_argument("--vertical-exaggeration", type=_positive_float, default=1.0, metavar="F",
                          help="factor on every height (default: %(default)s)")
    _add_combine_options(raster)
    picture = raster.add_argument_group("picture")
    picture.add_argument("--style", choices=STYLES, default="combined",
                         help="illustrative shading style (default: %(default)s)")
    picture.add_argument("--light", type=float, nargs=2, default=[315.0, 45.0], metavar=("AZIMUTH", "ALTITUDE"),
                         help="light of the Lambertian styles, degrees, azimuth clockwise from north "
                         "(default: 315 45)")
    picture.add_argument("--lambda", dest="lambda_", type=_non_negative_float, default=None, metavar="LAMBDA",
                         help="accessibility exponent: darker cavities when larger (default: the shader's, 8)")
    picture.add_argument("--enhancement", type=_non_negative_float, default=None,
                         help="radiance-scaling strength (default: the shader's, 0.5)")
    picture.add_argument("--products", action="store_true",
                         help="also write the relief_* products (north up, float32, NaN where there is no data): "
                         "into a .zarr output, or beside a .tif one as OUT-products.tif, a band each")
    tiles = raster.add_argument_group("tiles and scheduler")
    tiles.add_argument("--chunk", type=_positive_int, default=512, metavar="CELLS",
                       help="tile size, a multiple of 16 (default: %(default)s)")
    tiles.add_argument("--scheduler", default="threads", metavar="ADDRESS",
                       help="threads, synchronous, local (a LocalCluster of --workers processes) or the "
                       "address of a dask.distributed scheduler, e.g. tcp://10.0.0.5:8786 (default: %(default)s)")
    tiles.add_argument("--workers", type=_positive_int, default=2, metavar="N",
                       help="workers of --scheduler local, one thread each (default: %(default)s)")
    tiles.add_argument("--memory-limit", default="2GB", metavar="SIZE",
                       help="memory limit of each worker of --scheduler local (default: %(default)s)")


# -- steps ------------------------------------------------------------------------------------


class _Log:
    """Step messages on stderr, each with the time it took.

    A step is reported when it is done (``done``), so that a bad input gives
    just the error line; the long steps announce themselves first (``step``)
    since their progress bars follow.
    """

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def step(self, message=None):
        if message and not self.quiet:
            print(f"{message} ...", file=sys.stderr, flush=True)
        return time.perf_counter()

    def done(self, start, message):
        if not self.quiet:
            print(f"{message} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)


def _read(path, log, options=None):
    import pvrelief

    if not Path(path).exists():
        raise UsageError(f"{path}: no such file")
    start = log.step()
    dataset = pvrelief.read(path, **(options or {}))
    kind = "height field %d x %d" % dataset.dimensions[:2] if _is_grid(dataset) else "mesh"
    log.done(start, f"read {path}: {kind}, {dataset.n_points:,} points")
    return dataset


def _is_grid(dataset) -> bool:
    import pyvista as pv

    return isinstance(dataset, pv.ImageData)


def _check_scale_weights(args, n_scales):
    if args.scale_weights is not None and len(args.scale_weights) != n_scales:
        raise UsageError(f"--scale-weights: one weight per scale ({n_scales}), got {len(args.scale_weights)}")


def _read_for_relief(path, args, log):
    """Read INPUT; options that do not fit the analysis to come fail before the reading."""
    if Path(path).suffix.lower() not in (".vtp", ".vti", ".vtk"):  # no saved fits: the --scales apply
        _check_scale_weights(args, len(args.scales))
    return _read(path, log, _read_options(args))


def _relief(dataset, args, log):
    """Decompose (a mesh without heights), analyse and combine, reusing saved arrays."""
    import pvrelief

    data = dataset.point_data
    saved = "relief_fits" in data and "relief_scales" in dataset.field_data
    _check_scale_weights(args, len(dataset.field_data["relief_scales"]) if saved else len(args.scales))
    if "relief_height" not in data:
        scale = "default" if args.relief_scale is None else f"{args.relief_scale:g}"
        start = log.step(f"decompose: base and relief, relief scale {scale}")
        dataset = pvrelief.decompose(dataset, scale=args.relief_scale, progress_bar=not log.quiet)
        log.done(start, "decompose: done")
    if "relief_fits" not in dataset.point_data:
        scales = " ".join(map(str, args.scales))
        start = log.step(f"analyze: {dataset.n_points:,} points, {args.directions} directions, scales {scales}")
        dataset = pvrelief.analyze(
            dataset, scales=args.scales, directions=args.directions, backend=args.backend,
            progress_bar=not log.quiet,
        )
        log.done(start, "analyze: done")
    start = log.step()
    dataset = pvrelief.combine(
        dataset, scale_weights=args.scale_weights, feature_filter=args.feature_filter, gamma=args.gamma,
        beta=args.beta, backend=args.backend,
    )
    log.done(start, "combine: done")
    return dataset


def _render(dataset, output, args, log):
    start = log.step()
    params = {name: getattr(args, name) for name in ("lambda_", "enhancement") if getattr(args, name) is not None}
    if _is_grid(dataset) and Path(output).suffix.lower() in (".tif", ".tiff"):
        from pvrelief.raster import write_picture

        write_picture(dataset, output, style=args.style, light=tuple(getattr(args, "light", (315.0, 45.0))),
                      **params)
        log.done(start, "render: %s style, Cloud-Optimised GeoTIFF of %d x %d cells" % (args.style,
                                                                                       *dataset.dimensions[:2]))
        return
    size = render_picture(dataset, output, style=args.style, size=args.size, view=args.view, **params)
    log.done(start, "render: %s style, %d x %d pixels" % (args.style, *size))


def _check_products_path(path, inputs=()):
    if Path(path).suffix.lower() not in (".tif", ".tiff"):
        raise UsageError(f"{path}: the products must be a .tif GeoTIFF")
    _check_output(path, inputs)


def _write_products(dataset, path, log):
    from pvrelief.raster import write_products

    if not _is_grid(dataset):
        raise UsageError(f"{path}: GeoTIFF products need a raster or point-cloud input, not a mesh")
    start = log.step()
    write_products(dataset, path)
    log.done(start, f"products: {path}")
    print(f"wrote {path}")


def _check_picture_path(path, inputs=()):
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"):
        raise UsageError(f"{path}: the picture must be a .png, .jpg, .tif or .bmp file")
    _check_output(path, inputs)


def _check_output(path, inputs):
    """Before any work: the output is no input, and its folder takes files (see pvrelief.safeio)."""
    from pvrelief.safeio import check_output

    try:
        check_output(path, inputs)
    except ValueError as error:
        raise UsageError(str(error)) from None


# -- camera -------------------------------------------------------------------------------------


def _auto_view(surface, grid: bool):
    """(camera side, up axis) as unit vectors for a first look at ``surface``.

    A height field, or a mesh much thinner along one axis than the others, is
    seen face on, from the side its normals point to, with the longer side
    across the picture. A bulky mesh (a bust) stands on its longest axis and is
    seen along the middle one, from the side its surface centroid leans to:
    the front of a bust (face, ears, ornaments) carries more surface than its
    back, which is often smooth or cut flat.
    """
    import numpy as np

    if grid:
        return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    lo, hi = np.array(surface.bounds).reshape(3, 2).T
    extent = hi - lo
    thin, middle, longest = np.argsort(extent, kind="stable")
    axes = np.eye(3)
    cells = surface.compute_cell_sizes(length=False, volume=False)
    area = np.abs(np.asarray(cells["Area"]))
    centres = np.asarray(surface.cell_centers().points)
    if extent[thin] < FLAT_RATIO * extent[middle]:
        normals = np.asarray(surface.cell_normals)
        side = np.sign((area[:, None] * normals).sum(axis=0)[thin]) or 1.0
        return side * axes[thin], axes[middle]
    centroid = (area[:, None] * centres).sum(axis=0) / max(area.sum(), 1e-300)
    offset = centroid[middle] - 0.5 * (lo[middle] + hi[middle])
    side = np.sign(offset) or 1.0
    return side * axes[middle], axes[longest]


def _view_vectors(view, surface, grid):
    import numpy as np

    if view == "auto":
        return _auto_view(surface, grid)
    if view == "iso":
        return np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0), np.array([0.0, 0.0, 1.0])
    axis = "xyz".index(view[1])
    side = np.zeros(3)
    side[axis] = 1.0 if view[0] == "+" else -1.0
    # Up: z when looking sideways, y when looking along z (the conventions of scans and maps).
    return side, np.eye(3)[2 if axis != 2 else 1]


def _frame(points, side, up, size):
    """Parallel camera fitting ``points`` seen from ``side``; the picture size if ``size`` is None."""
    import numpy as np

    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    up = np.cross(side, right)
    u, v, w = points @ right, points @ up, points @ side
    width, height = np.ptp(u), np.ptp(v)
    if size is None:
        aspect = float(np.clip(width / max(height, 1e-300), 0.5, 2.0))
        size = (DEFAULT_LONG_SIDE, round(DEFAULT_LONG_SIDE / aspect)) if aspect >= 1 else (
            round(DEFAULT_LONG_SIDE * aspect), DEFAULT_LONG_SIDE)
    centre = (
        0.5 * (u.min() + u.max()) * right + 0.5 * (v.min() + v.max()) * up + 0.5 * (w.min() + w.max()) * side
    )
    depth = max(np.ptp(w), width, height, 1e-12)
    margin = 1.04
    scale = 0.5 * margin * max(height, width * size[1] / size[0])
    camera = {
        "position": centre + 2.0 * depth * side,
        "focal_point": centre,
        "up": up,
        "parallel_scale": scale,
    }
    return camera, tuple(int(s) for s in size)


def render_picture(dataset, path, *, style="combined", size=None, view="auto", **params):
    """Render a combined relief dataset offscreen, framed tightly, into ``path``; return the size.

    ``params`` are shading parameters of :func:`pvrelief.add_relief`. A height
    field with missing cells is drawn without them on a transparent background
    (in a .png), so that cells without data are transparent, not invented. A
    height field seen from straight above in a lit-sphere style is drawn per
    pixel without VTK (:mod:`pvrelief.shading.topdown`: the same picture,
    without rasterising two triangles per cell); everything else by VTK.
    """
    import numpy as np

    from pvrelief.shading.topdown import TOP_DOWN_STYLES

    if _is_grid(dataset) and view in ("auto", "+z") and style in TOP_DOWN_STYLES and set(params) <= {
        "lambda_", "enhancement"}:
        return _render_top_down(dataset, path, style=style, size=size, **params)

    import pyvista as pv

    from pvrelief.safeio import atomic_output
    from pvrelief.shading import add_relief
    from pvrelief.shading._surface import relief_surface

    surface = relief_surface(dataset)
    side, up = _view_vectors(view, surface, _is_grid(dataset))
    camera, size = _frame(np.asarray(surface.points, dtype=np.float64), side, up, size)
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.background_color = "white"
        add_relief(plotter, dataset, style=style, reset_camera=False, **params)
        plotter.enable_parallel_projection()
        plotter.camera.position = camera["position"]
        plotter.camera.focal_point = camera["focal_point"]
        plotter.camera.up = camera["up"]
        plotter.camera.parallel_scale = camera["parallel_scale"]
        plotter.reset_camera_clipping_range()
        holes = _is_grid(dataset) and "relief_valid" in dataset.point_data and \
            not np.all(dataset.point_data["relief_valid"])
        with atomic_output(path) as partial:  # no truncated picture if interrupted
            plotter.screenshot(str(partial), transparent_background=bool(holes))
    finally:
        plotter.close()
    return size


def _render_top_down(dataset, path, *, style, size, **params):
    """``render_picture`` of a height field seen from +z (+y up), framed as VTK's camera would be."""
    import numpy as np
    from PIL import Image

    from pvrelief.safeio import atomic_output
    from pvrelief.shading._surface import height_field_surface
    from pvrelief.shading.topdown import top_down_picture

    points, _ = height_field_surface(dataset)
    corners = np.array(np.meshgrid(*zip(points.min(axis=0), points.max(axis=0)))).reshape(3, -1).T
    side, up = _view_vectors("+z", None, True)
    camera, size = _frame(corners, side, up, size)
    holes = "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    picture = top_down_picture(
        dataset, size=size, centre=camera["focal_point"][:2], parallel_scale=camera["parallel_scale"], style=style,
        transparent_background=bool(holes), **params,
    )
    if Path(path).suffix.lower() in (".jpg", ".jpeg", ".bmp"):
        picture = picture[..., :3]  # no alpha in these formats: holes show the white background
    with atomic_output(path) as partial:  # no truncated picture if interrupted
        Image.fromarray(picture).save(str(partial), compress_level=1)  # (for a PNG) fast, a little larger
    return size


# -- commands -----------------------------------------------------------------------------------


def _demo(args, log):
    import pvrelief

    _check_picture_path(args.output)
    start = log.step()
    try:
        tablet = pvrelief.datasets.load_tablet(resolution=args.resolution)
    except ValueError as error:
        raise UsageError(f"--resolution: {error}") from None
    log.done(start, f"sample tablet: {tablet.n_points:,} points")
    args.scales, args.directions, args.relief_scale = list(DEFAULT_SCALES), 8, None
    tablet = _relief(tablet, args, log)
    _render(tablet, args.output, args, log)
    print(f"wrote {args.output}")


def _render_command(args, log):
    output = args.output or f"{Path(args.input).stem}-relief.png"
    _check_picture_path(output, [args.input])
    if args.products is not None:
        _check_products_path(args.products, [args.input])
    dataset = _read_for_relief(args.input, args, log)
    if args.products is not None and not _is_grid(dataset):
        raise UsageError(f"--products: {args.input} is a mesh; GeoTIFF products need a raster or point cloud")
    dataset = _relief(dataset, args, log)
    _render(dataset, output, args, log)
    print(f"wrote {output}")
    if args.products is not None:
        _write_products(dataset, args.products, log)


def _analyze_command(args, log):
    import pyvista as pv

    from pvrelief.io import RASTER_SUFFIXES

    suffix = Path(args.output).suffix.lower()
    if suffix not in (".vtp", ".vti", ".tif", ".tiff"):
        raise UsageError(f"{args.output}: the output must be a .vtp (mesh), .vti or .tif (height field) file")
    _check_output(args.output, [args.input])
    # A raster is known by its suffix: complain before reading it.
    raster = Path(args.input).suffix.lower() in RASTER_SUFFIXES
    if raster and suffix == ".vtp":
        raise UsageError(f"{args.output}: {args.input} is a raster (a height field), save it as .vti or .tif")
    dataset = _read_for_relief(args.input, args, log)
    grid = isinstance(dataset, pv.ImageData)
    if grid == (suffix == ".vtp"):
        kind, expected = ("a height field", ".vti or .tif") if grid else ("a mesh", ".vtp")
        raise UsageError(f"{args.output}: {args.input} is {kind}, save it as {expected}")
    dataset = _relief(dataset, args, log)
    if suffix in (".tif", ".tiff"):
        _write_products(dataset, args.output, log)
        return
    from pvrelief.safeio import atomic_output

    start = log.step()
    with atomic_output(args.output) as partial:
        dataset.save(partial)
    log.done(start, f"save {args.output}")
    print(f"wrote {args.output}")


def _view_command(args, log):
    if not Path(args.input).exists():
        raise UsageError(f"{args.input}: no such file")
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be between 0 and 65535, got {args.port}")
    try:
        from pvrelief import viewer
    except ImportError as error:
        raise UsageError(f"the viewer is not available ({error}); install pvrelief with its viewer extra") from None
    viewer.serve(args.input, host=args.host, port=args.port)


def _render_raster_command(args, log):
    from pvrelief.tiled.cli import products_path, render_raster

    render_raster(args, log)
    print(f"wrote {args.output}")
    if args.products and Path(args.output).suffix.lower() != ".zarr":
        print(f"wrote {products_path(Path(args.output))}")


COMMANDS = {"demo": _demo, "render": _render_command, "analyze": _analyze_command, "view": _view_command,
            "render-raster": _render_raster_command}


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"pvrelief: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    """Run the ``pvrelief`` command with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        # Headless: VTK would try X first and print a warning before falling back to EGL.
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        log = _Log(args.quiet)
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings
            COMMANDS[args.command](args, log)
    except (UsageError, ValueError, TypeError, OSError) as error:
        if os.environ.get("PVRELIEF_DEBUG") and not isinstance(error, UsageError):
            raise
        # One line: messages of readers and solvers may span several.
        message = " ".join(str(error).split())
        print(f"pvrelief: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pvrelief: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
