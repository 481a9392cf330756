"""The ``pvrelief render-raster`` subcommand: shade a raster of any size, tile by tile, on Dask.

``pvrelief.cli`` adds it with :func:`add_render_raster_parser` and runs it with
:func:`run_render_raster`.
"""

from __future__ import annotations

import argparse
import sys
import time

from pvrelief.tiled.shading import STYLES

DESCRIPTION = """\
Analyse and shade a GeoTIFF or Zarr elevation raster of any size, tile by tile, with Dask, and
write the picture (RGB) as a tiled GeoTIFF with the input's georeferencing, or to Zarr. The
raster is never held whole: tiles are read, analysed with a halo and written in bands (GeoTIFF)
or chunk by chunk (Zarr).
"""


def add_render_raster_parser(subparsers):
    """Add ``render-raster`` to an ``argparse`` subparsers object; returns its parser."""
    parser = subparsers.add_parser(
        "render-raster",
        help="shade a large GeoTIFF/Zarr raster tile by tile on Dask",
        description=DESCRIPTION,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("input", metavar="IN", help="elevation raster: .tif/.tiff (first band) or .zarr")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="picture to write: .tif/.tiff (RGB GeoTIFF) or .zarr (array 'image')")
    parser.add_argument("--style", default="combined", choices=tuple(STYLES), help="shading style")
    parser.add_argument("--scheduler", default="threads", metavar="ADDRESS",
                        help="'threads', 'synchronous', 'local' (a LocalCluster of --workers processes) "
                             "or the address of a dask.distributed scheduler, e.g. tcp://10.0.0.5:8786")
    parser.add_argument("--workers", type=int, default=2, help="workers of --scheduler local (one thread each)")
    parser.add_argument("--memory-limit", default="2GB", help="memory limit per worker of --scheduler local")
    parser.add_argument("--chunk", type=int, default=512, help="tile size in cells (a multiple of 16)")
    parser.add_argument("--scales", type=int, nargs="+", default=[35, 55, 75], help="scales, as sample counts")
    parser.add_argument("--directions", type=int, default=8, help="slicing directions")
    parser.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"), help="analysis backend")
    parser.add_argument("--vertical-exaggeration", type=float, default=1.0, help="factor on every height")
    parser.add_argument("--lambda", dest="lambda_", type=float, default=1.0, help="accessibility exponent")
    parser.add_argument("--enhancement", type=float, default=1.0, help="radiance-scaling strength")
    parser.add_argument("--light", type=float, nargs=2, default=[315.0, 45.0], metavar=("AZIMUTH", "ALTITUDE"),
                        help="light of the Lambertian styles, degrees (azimuth clockwise from north)")
    parser.add_argument("--products", action="store_true",
                        help="with a .zarr output, also store every relief_* array (north-up, float32)")
    parser.set_defaults(func=run_render_raster)
    return parser


def run_render_raster(args) -> int:
    """Run ``render-raster`` with parsed ``args``; returns the exit status."""
    import dask

    from pvrelief.tiled.analysis import relief_arrays
    from pvrelief.tiled.io import open_raster, write_geotiff, write_zarr
    from pvrelief.tiled.shading import shade

    out = str(args.output)
    to_tiff = out.lower().endswith((".tif", ".tiff"))
    if not to_tiff and not out.lower().endswith(".zarr"):
        raise SystemExit(f"render-raster: OUT must end in .tif, .tiff or .zarr, got {out!r}")
    if args.chunk < 16 or args.chunk % 16:
        raise SystemExit(f"render-raster: --chunk must be a positive multiple of 16, got {args.chunk}")
    if not args.vertical_exaggeration > 0:
        raise SystemExit(f"render-raster: --vertical-exaggeration must be > 0, got {args.vertical_exaggeration}")
    try:
        elevation, info = open_raster(args.input, chunks=args.chunk)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"render-raster: {exc}") from None

    client = cluster = None
    try:
        if args.scheduler in ("threads", "synchronous"):
            config = dask.config.set(scheduler=args.scheduler)
        else:
            from dask.distributed import Client, LocalCluster

            if args.scheduler == "local":
                cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                       memory_limit=args.memory_limit, dashboard_address=None)
                client = Client(cluster)
            else:
                client = Client(args.scheduler)
            config = dask.config.set(scheduler=client)
        with config:
            start = time.perf_counter()
            # files are north-up (row 0 north); the analysis wants row 0 at the smallest y
            height, nodata = elevation[::-1], info.nodata
            if args.vertical_exaggeration != 1:  # NaN marks the missing cells, so that nodata is not scaled
                import dask.array as da

                missing = ~da.isfinite(height) if nodata is None else (height == nodata) | ~da.isfinite(height)
                height = da.where(missing, float("nan"), height * args.vertical_exaggeration)
                nodata = None
            try:
                relief = relief_arrays(
                    height, spacing=info.spacing, nodata=nodata, scales=tuple(args.scales),
                    directions=args.directions, backend=args.backend,
                )  # fmt: skip
                image = shade(relief, style=args.style, lambda_=args.lambda_, enhancement=args.enhancement,
                              light=tuple(args.light))[::-1]
            except (TypeError, ValueError) as exc:
                raise SystemExit(f"render-raster: {exc}") from None
            rows = elevation.shape[0]
            done = [0]

            def report(n):
                done[0] += n
                print(f"\rrender-raster: {done[0]}/{rows} rows", end="", file=sys.stderr, flush=True)

            if to_tiff:
                write_geotiff(image, out, info=info, tile=min(256, args.chunk), progress=report)
                print(file=sys.stderr)
            else:
                arrays = {"image": image}
                if args.products:
                    arrays.update({name: values[::-1] for name, values in relief.items()})
                write_zarr(arrays, out, info=info)
            seconds = time.perf_counter() - start
        print(f"render-raster: wrote {out} ({elevation.shape[1]} x {rows} cells, style {args.style}) "
              f"in {seconds:.1f} s")
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return 0


def main(argv=None) -> int:
    """Run ``render-raster`` alone: ``python -m pvrelief.tiled.cli IN -o OUT``."""
    parser = argparse.ArgumentParser(prog="pvrelief")
    sub = parser.add_subparsers(dest="command", required=True)
    add_render_raster_parser(sub)
    args = parser.parse_args(["render-raster", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
