"""``pvrelief render-raster``: shade an elevation raster of any size, tile by tile, on Dask (:mod:`pvrelief.tiled`).

The command parses and checks its options and calls :func:`pvrelief.tiled.render.render_raster`,
which decides and does the work. Bad input raises ``UsageError`` / ``ValueError`` / ``OSError``,
reported as one line with exit code 2; so is a cluster that loses its workers for good
(:class:`~pvrelief.tiled.render.WorkerFailure`), once dask gives up on them.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from pvrelief import params
from pvrelief.cli.options import (
    UsageError,
    add_analysis_options,
    add_combine_options,
    add_input_options,
    add_relief_scale_option,
    add_shading_options,
    check_output,
    check_scale_weights,
    input_options,
    parameters,
    positive_int,
    wrap,
)


def add_command(commands, common):
    """Add ``render-raster`` to the subparsers ``commands``."""
    raster = commands.add_parser(
        "render-raster", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade an elevation raster of any size, tile by tile, on Dask (no VTK)",
        description=wrap("Read an elevation raster (anything GDAL reads, or Zarr) lazily, analyse, combine "
        "and shade it tile by tile with Dask (each tile with a halo of half the largest support, so that the "
        "tiles do not show), seen from above with a fixed light, and write the picture band by band as an "
        "RGBA Cloud-Optimised GeoTIFF with the input's CRS and transform (cells without data transparent), "
        "or chunk by chunk to Zarr. The raster is never held whole. LiDAR point clouds (a .las/.laz of any "
        "size, COPC included, a folder of tiles or several files: one mosaic, without seams) are first gridded "
        "tile by tile on the same scheduler, their points streamed in chunks, to a DEM (--dem keeps it). Needs "
        "the dask extra."),
        epilog="examples:\n"
        "  pvrelief render-raster dem.tif -o dem-relief.tif\n"
        "  pvrelief render-raster dem.tif -o dem-relief.tif --style features --scales 9 17 25\n"
        "  pvrelief render-raster big.zarr -o big-relief.zarr --products\n"
        "  pvrelief render-raster dem.asc -o dem-relief.tif --products   (also dem-relief-products.tif)\n"
        "  pvrelief render-raster tile.laz -o tile-relief.tif --cell-size 0.5\n"
        "  pvrelief render-raster tiles/ -o mosaic.tif --dem mosaic-dem.zarr   (a folder of .laz tiles)\n"
        "  pvrelief render-raster a.laz b.laz c.copc.laz -o mosaic.tif --scheduler local\n"
        "  pvrelief render-raster big.tif -o big-relief.tif --scheduler local --workers 2 --memory-limit 1GB\n"
        "  pvrelief render-raster big.tif -o big-relief.tif --scheduler tcp://10.0.0.5:8786",
    )
    raster.add_argument("input", metavar="IN", nargs="+", help="elevation raster: any single-band raster GDAL "
                        "reads (.tif, .asc, .img, .vrt, ...), a .zarr store; or LiDAR: a .las/.laz point cloud, "
                        "a folder of them, or several of them (one mosaic)")
    raster.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="picture to write: .tif/.tiff (RGBA Cloud-Optimised GeoTIFF) or .zarr (array 'image')")
    group = add_input_options(raster)
    group.add_argument("--dem", default=None, metavar="DEM.zarr|DEM.tif",
                       help=".las/.laz: also keep the gridded DEM (float64, NaN where holes stay) as a Zarr store "
                       "(array 'elevation') or a GeoTIFF")
    # --scale-lengths, --vertical-scale and --relief-scale: one value for the whole raster
    add_relief_scale_option(add_analysis_options(raster))
    add_combine_options(raster)
    picture = add_shading_options(raster)
    picture.add_argument("--light", type=float, nargs=2, default=list(params.LIGHT), metavar=("AZIMUTH", "ALTITUDE"),
                         help="light of the Lambertian styles, degrees, azimuth clockwise from north "
                         "(default: %s)" % " ".join(f"{v:g}" for v in params.LIGHT))
    picture.add_argument("--products", action="store_true",
                         help="also write the relief_* products (north up, float32, NaN where there is no data): "
                         "into a .zarr output, or beside a .tif one as OUT-products.tif, a band each")
    tiles = raster.add_argument_group("tiles and scheduler")
    tiles.add_argument("--chunk", type=positive_int, default=512, metavar="CELLS",
                       help="tile size, a multiple of 16 (default: %(default)s); on the threads or synchronous "
                       f"scheduler, a raster of at most {params.IN_ONE_PIECE_TILES} tiles bound for a GeoTIFF is "
                       "analysed "
                       "in one piece, in memory")
    tiles.add_argument("--scheduler", default="threads", metavar="ADDRESS",
                       help="threads, synchronous, local (a LocalCluster of --workers processes) or the "
                       "address of a dask.distributed scheduler, e.g. tcp://10.0.0.5:8786 (default: %(default)s)")
    tiles.add_argument("--workers", type=positive_int, default=2, metavar="N",
                       help="workers of --scheduler local, one thread each (default: %(default)s)")
    tiles.add_argument("--memory-limit", default="2GB", metavar="SIZE",
                       help="memory limit of each worker of --scheduler local (default: %(default)s)")


def render_raster(args, log):
    """Run ``render-raster`` with the parsed ``args`` of :func:`pvrelief.cli.build_parser`; print what it wrote."""
    if importlib.util.find_spec("dask") is None:
        raise UsageError("render-raster needs dask; install pvrelief with its dask extra")
    from pvrelief.tiled.render import SUFFIXES, check_scheduler
    from pvrelief.tiled.render import render_raster as render

    if Path(args.output).suffix.lower() not in SUFFIXES:
        raise UsageError(f"{args.output}: the output must be a .tif, .tiff (GeoTIFF) or .zarr store")
    if args.chunk < 16 or args.chunk % 16:
        raise UsageError(f"--chunk must be a positive multiple of 16, got {args.chunk}")
    try:
        check_scheduler(args.scheduler, args.memory_limit, names=("--scheduler", "--memory-limit"))
    except ValueError as error:
        raise UsageError(str(error)) from None
    check_scale_weights(args, parameters(args)[0].n_scales)
    for path in args.input:
        if not Path(path).exists():
            raise UsageError(f"{path}: no such file")
        if Path(path).suffix.lower() in (".npy", ".npz") and args.dem is None:  # (--dem: its own message)
            raise UsageError(f"{path}: render-raster reads rasters lazily through GDAL (GeoTIFF, .asc, .vrt, ...), "
                             f"Zarr and LiDAR; a NumPy file is read whole: use `pvrelief render {path} -o OUT.tif`")
    source = args.input[0] if len(args.input) == 1 else list(args.input)
    if args.dem is not None:
        check_output(args.dem, args.input)
    check_output(args.output, args.input)  # (render checks the products' path and what the input reads)
    analysis, combination = parameters(args)

    line_open = [False]  # a progress line without its end: an error or Ctrl-C starts a line of its own

    def progress(done, rows):
        if not log.quiet:
            line_open[0] = done < rows
            print(f"\r  {done}/{rows} rows", end="" if line_open[0] else "\n", file=sys.stderr, flush=True)

    try:
        written = render(source, args.output, products=args.products, dem=args.dem, analysis=analysis,
                         combination=combination, backend=args.backend, chunk=args.chunk, scheduler=args.scheduler,
                         workers=args.workers, memory_limit=args.memory_limit, read_options=input_options(args),
                         log=log, progress=progress, style=args.style, light=tuple(args.light), lambda_=args.lambda_,
                         enhancement=args.enhancement)
    finally:
        if line_open[0]:
            print(file=sys.stderr, flush=True)
    named = {Path(args.output): args.output, **({Path(args.dem): args.dem} if args.dem is not None else {})}
    for path in written:
        print(f"wrote {named.get(path, path)}")
