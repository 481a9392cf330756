"""``pvrelief render-raster``: shade an elevation raster of any size, tile by tile, on Dask (:mod:`pvrelief.tiled`).

Bad input raises ``UsageError`` / ``ValueError`` / ``OSError``, which the
command reports as one line with exit code 2; so is a cluster that loses its
workers for good (:class:`WorkerFailure`), once dask gives up on them.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from pvrelief import interrupt, params
from pvrelief.safeio import atomic_output, check_distinct
from pvrelief.cli.options import (
    UsageError,
    add_analysis_options,
    add_combine_options,
    add_input_options,
    add_shading_options,
    check_output,
    check_scale_weights,
    input_options,
    positive_float,
    positive_int,
    wrap,
)


#: The schedulers that run in this process.
IN_PROCESS = ("threads", "synchronous")
#: On them, a raster of at most this many tiles (``--chunk``) bound for a GeoTIFF is analysed in one piece, in
#: memory: about what the threads hold at once on a few cores, without the halos and Dask's start-up.
IN_ONE_PIECE_TILES = 4


def add_command(commands, common):
    """Add ``render-raster`` to the subparsers ``commands``."""
    raster = commands.add_parser(
        "render-raster", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade an elevation raster of any size, tile by tile, on Dask (no VTK)",
        description=wrap("Read an elevation raster (anything GDAL reads, or Zarr) lazily, analyse, combine "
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
    add_input_options(raster)
    add_analysis_options(raster, unit=", in cells")  # --vertical-scale: one value for the whole raster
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
                       f"scheduler, a raster of at most {IN_ONE_PIECE_TILES} tiles bound for a GeoTIFF is analysed "
                       "in one piece, in memory")
    tiles.add_argument("--scheduler", default="threads", metavar="ADDRESS",
                       help="threads, synchronous, local (a LocalCluster of --workers processes) or the "
                       "address of a dask.distributed scheduler, e.g. tcp://10.0.0.5:8786 (default: %(default)s)")
    tiles.add_argument("--workers", type=positive_int, default=2, metavar="N",
                       help="workers of --scheduler local, one thread each (default: %(default)s)")
    tiles.add_argument("--memory-limit", default="2GB", metavar="SIZE",
                       help="memory limit of each worker of --scheduler local (default: %(default)s)")


#: How long tasks of a LocalCluster wait for a worker before they fail (its nanny restarts killed workers
#: in seconds); dask's own ``distributed.scheduler.no-workers-timeout``, when set, wins.
NO_WORKERS_TIMEOUT = "60s"
#: Once a worker of a LocalCluster has died, how long its scheduler may go without a task changing state
#: before the run is given up (dask can lose track of tasks when workers die mid-task, and then waits forever).
STALL_SECONDS = 60.0


class WorkerFailure(ConnectionError):
    """The Dask workers died and the run could not go on: reported as one line, nothing written."""


def render_raster(args, log):
    """Run ``render-raster`` with the parsed ``args`` of :func:`pvrelief.cli.build_parser`; print the output's name.

    Opens ``args.input`` (:func:`pvrelief.tiled.io.open_raster_source`), flips
    it to the analysis' row order (row 0 at the smallest ``y``), analyses and
    combines it tile by tile (:func:`pvrelief.tiled.relief_arrays`), shades it
    (:func:`pvrelief.tiled.shade`), flips it back to north up and writes it band
    by band to a Cloud-Optimised GeoTIFF (RGBA, alpha 0 where the input has no
    data; :func:`pvrelief.tiled.write_geotiff`) or chunk by chunk to Zarr
    (:func:`pvrelief.tiled.write_zarr`), on the scheduler ``args.scheduler``.
    With ``--products``, the ``relief_*`` products (NaN where there is no data)
    go to the Zarr store, or to a float32 GeoTIFF beside a .tif picture.

    A raster of at most :data:`IN_ONE_PIECE_TILES` tiles bound for a GeoTIFF, on
    the threads or synchronous scheduler, is read whole and analysed in one piece
    instead (:meth:`pvrelief.tiled.ReliefJob.run`: the same products, without the
    tiles' halos and Dask's start-up).
    """
    import importlib.util

    if importlib.util.find_spec("dask") is None:
        raise UsageError("render-raster needs dask; install pvrelief with its dask extra")
    from pvrelief.tiled.analysis import relief_job
    from pvrelief.tiled.io import open_raster_source, write_geotiff, write_zarr
    from pvrelief.shading.cells import CellShader
    from pvrelief.tiled.shading import shade

    out = Path(args.output)
    suffix = out.suffix.lower()
    if suffix not in (".tif", ".tiff", ".zarr"):
        raise UsageError(f"{args.output}: the output must be a .tif, .tiff (GeoTIFF) or .zarr store")
    if args.chunk < 16 or args.chunk % 16:
        raise UsageError(f"--chunk must be a positive multiple of 16, got {args.chunk}")
    if args.feature_filter == "auto":
        raise UsageError("--feature-filter auto needs the whole raster at once: give two thresholds LOW HIGH")
    _check_scheduler(args)
    check_scale_weights(args, len(args.scales))
    if not Path(args.input).exists():
        raise UsageError(f"{args.input}: no such file")
    check_output(args.output, [args.input])  # the writers check it again, against what they read
    if args.products and suffix != ".zarr":
        check_output(products_path(out), [args.input])
        check_distinct([out, products_path(out)])  # a link at one of them may name the other
    start = log.step()
    source = open_raster_source(args.input, **input_options(args))
    info, (rows, cols) = source.info, source.shape
    whole = args.scheduler in IN_PROCESS and suffix != ".zarr" and rows * cols <= IN_ONE_PIECE_TILES * args.chunk**2
    analysis = dict(spacing=info.spacing, nodata=info.nodata, scales=tuple(args.scales), directions=args.directions,
                    vertical_scale=args.vertical_scale, backend=args.backend, scale_weights=args.scale_weights,
                    feature_filter=args.feature_filter, gamma=args.gamma, beta=args.beta)
    shading = dict(style=args.style, light=tuple(args.light), lambda_=args.lambda_, enhancement=args.enhancement)
    # files are north up (row 0 north); the analysis wants row 0 at the smallest y
    if whole:
        xp, height = np, source.read()[::-1]
        job = relief_job(height, **analysis)
        CellShader(support_length=job.support_length, **shading)  # its checks, before any work
    else:
        import dask
        import dask.array as xp

        from pvrelief.tiled.analysis import relief_arrays

        height = source.lazy(args.chunk)[::-1]
        # the vertical scale's samples are read here, by threads (a scheduler's name imports dask.distributed)
        with dask.config.set(scheduler=dask.threaded.get):
            relief = relief_arrays(height, **analysis)
        rgb = shade(relief, **shading)
    missing = ~xp.isfinite(height) if info.nodata is None else (height == info.nodata) | ~xp.isfinite(height)
    warn_if_mostly_missing(missing, args.input)
    # reported once every option is known to be good: a bad one gives just the error line
    log.done(start, f"open {args.input}: {cols} x {rows} cells of {info.spacing[0]:g} x {info.spacing[1]:g}, "
                    + ("in one piece" if whole else f"tiles of {args.chunk}"))

    with interrupt.raising(), _scheduler(args) as where:  # Ctrl-C: the cluster's workers are closed
        start = log.step(f"render-raster: {args.style} style, scales {' '.join(map(str, args.scales))}, "
                         f"{args.directions} directions, " + ("in memory" if whole else f"on {where}"))
        done = [0]

        def progress(n):
            done[0] += n
            if not log.quiet:
                print(f"\r  {done[0]}/{rows} rows", end="\n" if done[0] >= rows else "", file=sys.stderr, flush=True)

        # the writers leave nothing behind when a task fails (they write to a temporary name)
        tiles = contextlib.nullcontext() if whole else dask.config.set(scheduler=where.scheduler)
        with tiles, where.failures():
            if whole:
                relief = job.run(height)
                rgb = shade(relief, **shading)
            image = _picture(rgb, missing, xp)
            products = _products(relief, missing, xp) if args.products else None
            if suffix == ".zarr":
                write_zarr({"image": image, **(products or {})}, out, info=info)
            else:
                # both files are renamed into place once both are complete: never a new picture beside old products
                beside = atomic_output(products_path(out)) if products is not None else contextlib.nullcontext()
                with atomic_output(out) as picture, beside as stack_path:
                    write_geotiff(image, picture, info=info, tile=min(256, args.chunk), progress=progress, cog=True)
                    if products is not None:
                        names = list(products)
                        stack = xp.stack([products[name] for name in names], axis=2)
                        write_geotiff(stack, stack_path, info=info, tile=min(256, args.chunk),
                                      descriptions=names, nodata=float("nan"))
        log.done(start, f"render-raster: {cols * rows / max(time.perf_counter() - start, 1e-9):,.0f} cells/s")
    print(f"wrote {args.output}")
    if products is not None and suffix != ".zarr":
        print(f"wrote {products_path(out)}")


def products_path(out: Path) -> Path:
    """Where ``render-raster --products`` puts the products of a GeoTIFF picture: ``NAME-products.tif``."""
    return out.with_name(f"{out.stem}-products{out.suffix}")


def _picture(rgb, missing, xp):
    """The north-up RGBA picture: cells without data transparent (``xp``: numpy or dask.array, as the arrays)."""
    return xp.concatenate([xp.where(missing[..., None], np.uint8(0), rgb),
                           xp.where(missing, np.uint8(0), np.uint8(255))[..., None]], axis=2)[::-1]


def _products(relief, missing, xp):
    """The products as north-up float32 arrays, one per band (memberships by component), NaN on missing."""
    from pvrelief.arrays import PRODUCTS, component_names

    bands = {}
    for array in PRODUCTS:
        values = relief[array.name]
        names = component_names(array.name, 1 if values.ndim == 2 else values.shape[2])
        for k, band in enumerate(names):
            bands[band] = xp.where(missing, np.float32(np.nan), values if values.ndim == 2 else values[..., k])[::-1]
    return bands


#: render-raster warns when fewer of the cells it samples than this hold data.
MOSTLY_MISSING = 0.1
# Tiles read (along each axis) to tell whether a raster is nearly empty: a bounded cost whatever its size.
_SAMPLED_TILES = 8


def warn_if_mostly_missing(missing, name) -> None:
    """Warn when (nearly) every cell is missing: count at most 8 x 8 tiles of a lazy mask, or all of a NumPy one."""
    if isinstance(missing, np.ndarray):
        counts = [(np.count_nonzero(missing), missing.size)]
    else:
        import dask

        rows, cols = (np.unique(np.linspace(0, n - 1, min(n, _SAMPLED_TILES)).round().astype(int))
                      for n in missing.numblocks)
        tiles = [missing.blocks[i, j] for i in rows for j in cols]
        counts = dask.compute(*[(tile.sum(), tile.size) for tile in tiles], scheduler=dask.threaded.get)
    share = 1.0 - sum(int(n) for n, _ in counts) / max(1, sum(size for _, size in counts))
    if share == 0.0:
        warnings.warn(f"{name}: no cell of the sampled tiles holds data (all nodata): the picture will be "
                      f"transparent", stacklevel=2)
    elif share < MOSTLY_MISSING:
        warnings.warn(f"{name}: only {100 * share:.1f}% of the sampled cells hold data (the rest is nodata): "
                      f"the picture will be mostly transparent", stacklevel=2)


def _check_scheduler(args):
    if args.scheduler in IN_PROCESS:
        return
    try:
        import distributed  # noqa: F401
    except ImportError as error:
        raise UsageError(f"--scheduler {args.scheduler} needs dask.distributed ({error})") from None
    if args.scheduler == "local":
        from dask.utils import parse_bytes

        try:
            parse_bytes(args.memory_limit)
        except (ValueError, TypeError):
            raise UsageError(f"--memory-limit must be a size such as 2GB, got {args.memory_limit!r}") from None
    elif "://" not in args.scheduler and ":" not in args.scheduler:
        raise UsageError(f"--scheduler must be threads, synchronous, local or an address such as "
                         f"tcp://host:8786, got {args.scheduler!r}")


class _scheduler:
    """Context manager of the scheduler ``--scheduler`` names; closes what it started.

    ``scheduler`` is what ``dask.config.set(scheduler=...)`` takes: a name (a
    function for the in-process schedulers), never the ``Client`` itself. A
    nanny hands the global configuration to the worker it restarts, and a
    ``Client`` in it cannot be pickled: the nanny then fails ("cannot pickle
    '_asyncio.Future'") and the computation waits forever.
    """

    def __init__(self, args):
        self.args = args
        self.client = self.cluster = None
        self._name = args.scheduler
        self._asyncio_level = None

    def __enter__(self):
        try:
            return self._start()
        except BaseException:  # an interrupt once the cluster started: close it
            self.__exit__(*sys.exc_info())
            raise

    def _start(self):
        args = self.args  # checked by _check_scheduler
        if args.scheduler in IN_PROCESS:
            return self
        import dask
        from dask.distributed import Client, LocalCluster

        if args.scheduler == "local":
            # Tasks that no worker can run fail after a while (the default is to wait forever).
            timeout = dask.config.get("distributed.scheduler.no-workers-timeout", None) or NO_WORKERS_TIMEOUT
            # interrupted while it starts, a LocalCluster is left half made (closed at exit with a traceback)
            with dask.config.set({"distributed.scheduler.no-workers-timeout": timeout}), interrupt.deferred():
                # ":0": a free port for the scheduler's HTTP server, which starts even without a dashboard
                self.cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                            memory_limit=args.memory_limit, dashboard_address=":0",
                                            silence_logs=logging.CRITICAL)  # restarts and shutdowns are noise
            # the scheduler's failures after a worker died come through asyncio's handler: one line, ours, says it
            asyncio_logger = logging.getLogger("asyncio")
            self._asyncio_level = asyncio_logger.level
            asyncio_logger.setLevel(logging.CRITICAL)
            self.client = Client(self.cluster)
        else:
            self.client = Client(args.scheduler, timeout="10s")
        self._name = "dask.distributed"  # the client, which is the default one
        return self

    @property
    def scheduler(self):
        """What ``dask.config.set(scheduler=...)`` takes: the client's name, or the in-process scheduler's function.

        A function rather than ``"threads"``: with a name, dask imports
        dask.distributed (a second or so) to look for a client first.
        """
        if self._name == "threads":
            import dask.threaded

            return dask.threaded.get
        if self._name == "synchronous":
            import dask.local

            return dask.local.get_sync
        return self._name

    @contextlib.contextmanager
    def failures(self):
        """Turn the cluster losing its workers into one :class:`WorkerFailure`, within a bounded time.

        dask restarts killed workers and reruns their tasks; when that cannot
        work (a task's workers died too often, no worker came back, a failure
        after a worker died, or, on a LocalCluster, no progress for
        :data:`STALL_SECONDS` after a worker died) the run stops: the client
        is closed, which cancels what is still computing, and the writers
        remove their partial outputs.
        """
        if self.client is None:
            yield
            return
        import dask
        from distributed.scheduler import KilledWorker, NoValidWorkerError

        watchdog = _Watchdog(self.cluster.scheduler, self.client) if self.cluster is not None else None
        try:
            yield
        except KilledWorker as error:
            raise WorkerFailure(f"render-raster: the Dask workers running a task died "
                                f"{error.allowed_failures + 1} times (distributed.scheduler.allowed-failures); "
                                f"nothing was written") from None
        except NoValidWorkerError:
            timeout = dask.config.get("distributed.scheduler.no-workers-timeout", None) or NO_WORKERS_TIMEOUT
            raise WorkerFailure(f"render-raster: the Dask workers died and none came back within {timeout}; "
                                f"nothing was written") from None
        except Exception as error:
            if watchdog is None or not watchdog.lost:
                raise
            what = ("its scheduler made no progress for "
                    f"{STALL_SECONDS:g} s" if watchdog.stalled else f"{type(error).__name__}: {error}")
            raise WorkerFailure(f"render-raster: {watchdog.lost} Dask worker(s) died and the run could not "
                                f"go on ({what}); nothing was written") from None
        finally:
            if watchdog is not None:
                watchdog.stop()

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self._asyncio_level is not None:
            logging.getLogger("asyncio").setLevel(self._asyncio_level)

    def __str__(self):
        if self.cluster is not None:
            return f"a LocalCluster of {self.args.workers} workers"
        if self.client is not None:
            return f"the cluster at {self.args.scheduler}"
        return f"the {self.args.scheduler} scheduler"


class _Watchdog(threading.Thread):
    """Watch a LocalCluster's scheduler (in this process): count lost workers; close the client on a stall."""

    def __init__(self, scheduler, client, period=1.0):
        super().__init__(daemon=True, name="pvrelief-dask-watchdog")
        self.scheduler, self.client, self.period = scheduler, client, period
        self.lost, self.stalled = 0, False
        self._done = threading.Event()
        self.start()

    def run(self):
        workers = set(self.scheduler.workers)
        counter, since = self.scheduler.transition_counter, time.monotonic()
        while not self._done.wait(self.period):
            now = set(self.scheduler.workers)
            self.lost += len(workers - now)  # a restarted worker has a new address
            workers = now
            if self.scheduler.transition_counter != counter:
                counter, since = self.scheduler.transition_counter, time.monotonic()
            elif self.lost and time.monotonic() - since > STALL_SECONDS:
                self.stalled = True
                self.client.close(timeout=10)  # cancels the computations: the writers stop and clean up
                return

    def stop(self):
        self._done.set()
