"""The single-piece commands: ``demo``, ``render``, ``analyze`` and ``view``."""

from __future__ import annotations

import argparse
from pathlib import Path

import pyvista as pv

from pvrelief import datasets, params, workflow
from pvrelief.io import RASTER_SUFFIXES, read
from pvrelief.safeio import atomic_output
from pvrelief.cli.options import (
    UsageError,
    add_analysis_options,
    add_backend_option,
    add_combine_options,
    add_input_options,
    add_relief_scale_option,
    add_shading_options,
    add_vertical_scale_option,
    check_output,
    check_scale_weights,
    input_options,
    positive_int,
    wrap,
)
from pvrelief.cli.picture import DEFAULT_LONG_SIDE, VIEWS, render_picture


def _resolution(text):
    value = positive_int(text)
    if value < 32:
        raise argparse.ArgumentTypeError(f"the tablet needs at least 32 vertices along its width, got {text!r}")
    return value


def _add_picture_options(parser):
    group = add_shading_options(parser)
    group.add_argument(
        "--size", type=positive_int, nargs=2, default=None, metavar=("W", "H"),
        help=f"picture size in pixels (default: {DEFAULT_LONG_SIDE} on the longer side, the object's aspect)",
    )
    group.add_argument(
        "--view", choices=VIEWS, default="auto",
        help="side the camera looks from; auto: a slab or height field face on, "
        "a bust from the front (up: its longest axis) (default: %(default)s)",
    )


def add_commands(commands, common):
    """Add ``demo``, ``render``, ``analyze`` and ``view`` to the subparsers ``commands``."""
    demo = commands.add_parser(
        "demo", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade the built-in engraved tablet (no input, no download)",
        description=wrap("Build the built-in sample (a stone tablet with an engraved inscription, "
        "pvrelief.datasets.load_tablet), analyse it, combine the fits and write a shaded picture."),
        epilog="examples:\n  pvrelief demo\n  pvrelief demo -o tablet.png --style features",
    )
    demo.add_argument("-o", "--output", default="pvrelief-demo.png", metavar="FILE",
                      help="picture to write (default: %(default)s)")
    demo.add_argument("--resolution", type=_resolution, default=256, metavar="NX",
                      help="tablet vertices along its width, at least 32 (default: %(default)s)")
    add_backend_option(demo, help="analysis backend (default: %(default)s)")
    add_combine_options(demo)
    _add_picture_options(demo)

    render = commands.add_parser(
        "render", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and write a shaded picture",
        description=wrap("Read a mesh (.ply, .obj, .stl, .vtp, ...) or an elevation raster "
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
    render.add_argument("--light", type=float, nargs=2, default=list(params.LIGHT), metavar=("AZIMUTH", "ALTITUDE"),
                        help="light of a .tif picture's Lambertian styles, degrees (default: %s)"
                        % " ".join(f"{v:g}" for v in params.LIGHT))
    add_input_options(render)
    add_relief_scale_option(add_analysis_options(render))
    add_combine_options(render)
    _add_picture_options(render)

    analyze = commands.add_parser(
        "analyze", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and save the relief arrays",
        description=wrap("Read, decompose (a mesh without relief_height), analyse and combine, and save "
        "the dataset with the relief_* arrays: .vtp for a mesh, .vti for a height field "
        "(open it with pyvista.read or in ParaView), or .tif for a height field: the products as one "
        "float32 GeoTIFF over the input, a band each, NaN (nodata) where the input has no data."),
        epilog="examples:\n  pvrelief analyze scan.ply -o scan.vtp\n  pvrelief analyze dem.tif -o dem.vti\n"
        "  pvrelief analyze dem.asc -o dem-products.tif\n  pvrelief analyze tile.laz -o tile.vti --classes 2",
    )
    analyze.add_argument("input", metavar="INPUT", help="mesh or raster file")
    analyze.add_argument("-o", "--output", required=True, metavar="OUT.vtp|OUT.vti|OUT.tif",
                         help="file to write: .vtp for a mesh, .vti or .tif (GeoTIFF products) for a raster")
    add_input_options(analyze)
    add_relief_scale_option(add_analysis_options(analyze))
    add_combine_options(analyze)

    view = commands.add_parser(
        "view", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="explore a dataset in the browser (trame viewer)",
        description=wrap("Serve an interactive viewer of INPUT (styles and parameters live) on a local web port."),
        epilog="examples:\n  pvrelief view scan.vtp\n  pvrelief view dem.tif --port 8080",
    )
    view.add_argument("input", metavar="INPUT", help="mesh, raster, or a saved analysis (.vtp, .vti)")
    view.add_argument("--host", default="127.0.0.1", help="address to listen on (default: %(default)s)")
    view.add_argument("--port", type=int, default=0, metavar="N",
                      help="port to listen on; 0 picks a free one (default: %(default)s)")
    add_vertical_scale_option(view)


# -- steps ------------------------------------------------------------------------------------


def _read(path, log, options=None):
    if not Path(path).exists():
        raise UsageError(f"{path}: no such file")
    start = log.step()
    dataset = read(path, **(options or {}))
    kind = "height field %d x %d" % dataset.dimensions[:2] if isinstance(dataset, pv.ImageData) else "mesh"
    log.done(start, f"read {path}: {kind}, {dataset.n_points:,} points")
    return dataset


def _read_for_relief(path, args, log):
    """Read INPUT; options that do not fit the analysis to come fail before the reading."""
    if Path(path).suffix.lower() not in (".vtp", ".vti", ".vtk"):  # no saved fits: the --scales apply
        check_scale_weights(args, len(args.scales))
    return _read(path, log, input_options(args))


def _relief(dataset, args, log):
    """Decompose (a mesh without heights), analyse and combine (pvrelief.workflow.relief), reusing saved arrays."""
    saved = "relief_fits" in dataset.point_data and "relief_scales" in dataset.field_data
    check_scale_weights(args, len(dataset.field_data["relief_scales"]) if saved else len(args.scales))
    todo = workflow.stages(dataset)
    scale = "default" if args.relief_scale is None else f"{args.relief_scale:g}"
    announce = {
        "decompose": f"decompose: base and relief, relief scale {scale}",
        "analyze": f"analyze: {dataset.n_points:,} points, {args.directions} directions, "
                   f"scales {' '.join(map(str, args.scales))}",
        "combine": None,
    }
    current = {"stage": -1, "start": 0.0}

    def progress(done, total):
        # a stage is done when the count passes its end; the next one is announced then
        stage = min(int(done), total)
        while current["stage"] < stage:
            if current["stage"] >= 0:
                log.done(current["start"], f"{todo[current['stage']]}: done")
            current["stage"] += 1
            if current["stage"] < total:
                current["start"] = log.step(announce[todo[current["stage"]]])

    progress(0, len(todo))
    return workflow.relief(
        dataset, relief_scale=args.relief_scale, scales=args.scales, directions=args.directions,
        vertical_scale=args.vertical_scale, backend=args.backend, scale_weights=args.scale_weights, feature_filter=args.feature_filter,
        gamma=args.gamma, beta=args.beta, progress=progress, progress_bar=not log.quiet,
    )


def _render(dataset, output, args, log):
    start = log.step()
    if isinstance(dataset, pv.ImageData) and Path(output).suffix.lower() in (".tif", ".tiff"):
        from pvrelief.raster import write_picture

        write_picture(dataset, output, style=args.style, light=tuple(getattr(args, "light", params.LIGHT)),
                      lambda_=args.lambda_, enhancement=args.enhancement)
        log.done(start, "render: %s style, Cloud-Optimised GeoTIFF of %d x %d cells" % (args.style,
                                                                                       *dataset.dimensions[:2]))
        return
    size = render_picture(dataset, output, style=args.style, size=args.size, view=args.view, lambda_=args.lambda_,
                          enhancement=args.enhancement)
    log.done(start, "render: %s style, %d x %d pixels" % (args.style, *size))


def _check_products_path(path, inputs=()):
    if Path(path).suffix.lower() not in (".tif", ".tiff"):
        raise UsageError(f"{path}: the products must be a .tif GeoTIFF")
    check_output(path, inputs)


def _write_products(dataset, path, log):
    from pvrelief.raster import write_products

    if not isinstance(dataset, pv.ImageData):
        raise UsageError(f"{path}: GeoTIFF products need a raster or point-cloud input, not a mesh")
    start = log.step()
    write_products(dataset, path)
    log.done(start, f"products: {path}")
    print(f"wrote {path}")


def _check_picture_path(path, inputs=()):
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"):
        raise UsageError(f"{path}: the picture must be a .png, .jpg, .tif or .bmp file")
    check_output(path, inputs)


# -- commands -----------------------------------------------------------------------------------


def _demo(args, log):
    _check_picture_path(args.output)
    start = log.step()
    try:
        tablet = datasets.load_tablet(resolution=args.resolution)
    except ValueError as error:
        raise UsageError(f"--resolution: {error}") from None
    log.done(start, f"sample tablet: {tablet.n_points:,} points")
    args.scales, args.directions, args.relief_scale = list(params.SCALES), params.DIRECTIONS, None
    args.vertical_scale = params.VERTICAL_SCALE
    tablet = _relief(tablet, args, log)
    _render(tablet, args.output, args, log)
    print(f"wrote {args.output}")


def _render_command(args, log):
    output = args.output or f"{Path(args.input).stem}-relief.png"
    _check_picture_path(output, [args.input])
    if args.products is not None:
        _check_products_path(args.products, [args.input])
    dataset = _read_for_relief(args.input, args, log)
    if args.products is not None and not isinstance(dataset, pv.ImageData):
        raise UsageError(f"--products: {args.input} is a mesh; GeoTIFF products need a raster or point cloud")
    dataset = _relief(dataset, args, log)
    _render(dataset, output, args, log)
    print(f"wrote {output}")
    if args.products is not None:
        _write_products(dataset, args.products, log)


def _analyze_command(args, log):
    suffix = Path(args.output).suffix.lower()
    if suffix not in (".vtp", ".vti", ".tif", ".tiff"):
        raise UsageError(f"{args.output}: the output must be a .vtp (mesh), .vti or .tif (height field) file")
    check_output(args.output, [args.input])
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
    viewer.serve(args.input, host=args.host, port=args.port, vertical_scale=args.vertical_scale)


COMMANDS = {"demo": _demo, "render": _render_command, "analyze": _analyze_command, "view": _view_command}
