"""A raster of any size rendered to a picture file: read, analysed, combined, shaded and written tile by tile.

:func:`render_raster` is ``pvrelief render-raster`` for Python users: it decides
whether a raster is analysed in one piece or tile by tile on Dask, runs it on
the scheduler asked for (threads, a ``LocalCluster``, or a ``dask.distributed``
cluster, :class:`Scheduler`), and watches the cluster's workers
(:class:`WorkerFailure` when they are lost for good). Every output is complete
or not written (:mod:`pvrelief.safeio`).
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from pvrelief import interrupt, params
from pvrelief._opencl import warm_up
from pvrelief.arrays import PRODUCTS
from pvrelief.raster.writing import bands_of, rgba
from pvrelief.safeio import atomic_output, check_distinct, check_output
from pvrelief.shading.cells import LITSPHERE_PROGRAM, CellShader
from pvrelief.shading.styles import LITSPHERE_STYLES
from pvrelief.tiled.analysis import relief_arrays, relief_job, tiled_combination
from pvrelief.tiled.shading import shade
from pvrelief.tiled.sources import open_raster_source
from pvrelief.tiled.writers import write_geotiff, write_zarr

__all__ = ["IN_ONE_PIECE_TILES", "IN_PROCESS", "Scheduler", "WorkerFailure", "check_cells_present",
           "check_scheduler", "products_path", "render_raster"]

#: The schedulers that run in this process.
IN_PROCESS = ("threads", "synchronous")
IN_ONE_PIECE_TILES = params.IN_ONE_PIECE_TILES
#: Picture suffixes :func:`render_raster` writes.
SUFFIXES = (".tif", ".tiff", ".zarr")

#: How long tasks of a LocalCluster wait for a worker before they fail (its nanny restarts killed workers
#: in seconds); dask's own ``distributed.scheduler.no-workers-timeout``, when set, wins.
NO_WORKERS_TIMEOUT = "60s"
#: Once a worker of a LocalCluster has died, how long its scheduler may go without a task changing state
#: before the run is given up (dask can lose track of tasks when workers die mid-task, and then waits forever).
STALL_SECONDS = 60.0


class WorkerFailure(ConnectionError):
    """The Dask workers died and the run could not go on: reported as one line, nothing written."""




class _Silent:
    """The step log of a call without one: :func:`render_raster`'s ``log`` protocol, saying nothing."""

    quiet = True

    def step(self, message=None):
        return time.perf_counter()

    def done(self, start, message):
        pass


def render_raster(path, output, *, products=False, analysis=None, combination=None, backend=params.BACKEND,
                  chunk=512, scheduler="threads", workers=2, memory_limit="2GB", read_options=None, dem=None,
                  log=None, progress=None, **shading) -> list:
    """Render the elevation raster ``path`` to the picture ``output``: a RGBA Cloud-Optimised GeoTIFF or Zarr.

    The raster (anything :func:`pvrelief.tiled.open_raster_source` opens) is
    flipped to the analysis' row order, analysed and combined tile by tile
    (:func:`pvrelief.tiled.relief_arrays`), shaded per cell
    (:func:`pvrelief.tiled.shade`), flipped back north up and written band by
    band to a COG (alpha 0 where the input has no data) or chunk by chunk to
    Zarr (array ``image``), on ``scheduler``. A raster of at most
    :data:`IN_ONE_PIECE_TILES` tiles bound for a GeoTIFF, on an in-process
    scheduler, is read whole and analysed in one piece instead
    (:meth:`pvrelief.tiled.ReliefJob.run`: the same products).

    Point clouds (a ``.las``/``.laz`` file of any size, COPC included, a
    folder of tiles or a list of files: one mosaic) are first gridded tile by
    tile on ``scheduler`` (:func:`pvrelief.lidar_stream.grid_to_zarr`: the
    points streamed, each worker sorting its parts of the files and gridding
    its own tiles) to a DEM, ``dem`` or a temporary one beside ``output``,
    which is then rendered as a raster.

    Parameters
    ----------
    path : str, os.PathLike or list of them
        The raster, or point clouds.
    output : str or os.PathLike
        The picture (``.tif``, ``.tiff`` or ``.zarr``); it is checked against
        every file the input reads before any work.
    products : bool, default: False
        Also write the ``relief_*`` products (north up, float32, NaN where there
        is no data): into a Zarr output, or beside a GeoTIFF one as
        :func:`products_path` (both renamed into place once both are complete).
    analysis, combination : pvrelief.params.AnalysisParameters, CombineParameters, optional
        As :func:`pvrelief.tiled.relief_arrays` takes them (no ``"auto"`` feature filter).
    backend : {"auto", "opencl", "numpy"}, default: "auto"
    chunk : int, default: 512
        The tile size, a multiple of 16.
    scheduler : str, default: "threads"
        ``"threads"``, ``"synchronous"``, ``"local"`` (a ``LocalCluster`` of
        ``workers`` processes of ``memory_limit`` each) or the address of a
        ``dask.distributed`` scheduler.
    read_options : dict, optional
        Options of :func:`pvrelief.tiled.open_raster_source` (``spacing``, point-cloud options: ``classes``,
        ``max_hole``; a point cloud's ``spacing`` is its cell size).
    dem : str or os.PathLike, optional
        Point clouds only: keep the gridded DEM there, a Zarr store (``.zarr``, array ``elevation``, float64)
        or a GeoTIFF (``.tif``, float64, NaN nodata).
    log : object, optional
        A step log: ``log.step(message)`` returns a start time, ``log.done(start, message)`` reports a step.
    progress : callable, optional
        ``progress(rows_written, rows)`` while the picture is written.
    **shading
        The parameters of :class:`pvrelief.shading.cells.CellShader` (``style``, ``light``, ``lambda_``, ...).

    Returns
    -------
    list of pathlib.Path
        The files written: the picture, the products, the DEM.

    Raises
    ------
    WorkerFailure
        If the cluster's workers are lost for good; nothing is written.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio
    >>> from rasterio.transform import from_origin
    >>> from pvrelief.tiled.render import render_raster
    >>> folder = tempfile.mkdtemp()
    >>> dem = os.path.join(folder, "dem.tif")
    >>> z = np.add.outer(np.sin(np.arange(48) / 3), np.cos(np.arange(64) / 4)).astype("float32")
    >>> with rasterio.open(dem, "w", driver="GTiff", width=64, height=48, count=1, dtype="float32",
    ...                    crs="EPSG:32633", transform=from_origin(0, 48, 1, 1)) as f:
    ...     f.write(z, 1)
    >>> [p.name for p in render_raster(dem, os.path.join(folder, "relief.tif"), scales=(5, 9), directions=4,
    ...                                 backend="numpy", style="features")]
    ['relief.tif']
    """
    log = log or _Silent()
    fields = {name: shading.pop(name) for name in params.ANALYSIS_FIELDS + params.COMBINE_FIELDS if name in shading}
    analysis, combination = params.parameters(analysis, combination, **fields)
    out = Path(output)
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{output}: the output must be a .tif, .tiff (GeoTIFF) or .zarr store")
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 16 or chunk % 16:
        raise ValueError(f"chunk must be a positive multiple of 16, got {chunk!r}")
    tiled_combination(combination, analysis.n_scales)
    check_scheduler(scheduler, memory_limit)
    read_options = dict(read_options or {})
    clouds = is_point_cloud_input(path)
    if clouds:  # the headers are read and checked now, the points once the scheduler runs
        from pvrelief import lidar_stream

        cloud_options = _cloud_options(read_options)
        found = lidar_stream.survey(path, classes=cloud_options.pop("classes"))
        inputs = [f.path for f in found.files]
    else:
        if dem is not None:
            raise ValueError(f"dem: only point clouds are gridded to a DEM, but {path} is a raster")
        if not Path(path).exists():
            raise ValueError(f"{path}: no such file")
        inputs = [path]
    check_output(out, inputs)  # the writers check it again, against what they read
    outputs = [out]
    if products and suffix != ".zarr":
        check_output(products_path(out), inputs)
        outputs.append(products_path(out))
    if dem is not None:
        if Path(dem).suffix.lower() not in SUFFIXES:
            raise ValueError(f"{dem}: the DEM must be a .tif, .tiff (GeoTIFF) or .zarr store")
        check_output(Path(dem), inputs)
        outputs.append(Path(dem))
    check_distinct(outputs)  # a link at one of them may name another
    if backend != "numpy" and shading.get("style", params.STYLE) in LITSPHERE_STYLES:
        warm_up(lambda: [LITSPHERE_PROGRAM])  # the shading's kernels, built while the raster is analysed
    if not clouds:
        start = log.step()
        work = _Work(open_raster_source(path, **read_options), path, out, products, chunk, scheduler, analysis,
                     combination, backend, shading, log, start)

    written = [out]
    scratch = None
    try:
        with interrupt.raising(), Scheduler(scheduler, workers=workers, memory_limit=memory_limit) as where:
            # (Ctrl-C: the cluster's workers are closed)
            if clouds:
                import dask

                dem_store = Path(dem) if dem is not None and Path(dem).suffix.lower() == ".zarr" else None
                if dem_store is None:  # a DEM of the run's own, beside the picture, removed at the end
                    scratch = Path(tempfile.mkdtemp(prefix=".pvrelief-dem-", dir=out.resolve().parent))
                    dem_store = scratch / "dem.zarr"
                with dask.config.set(scheduler=where.scheduler), where.failures():
                    start = log.step(f"grid {found.name}: {found.points:,} points, on {where}")
                    gridded = lidar_stream.grid_to_zarr(path, dem_store, chunk=chunk, found=found, log=log,
                                                        run=lidar_stream.run_on_dask, compress=dem is not None,
                                                        **cloud_options)
                    log.done(start, f"grid: {gridded.description}, "
                                    f"{gridded.points / max(time.perf_counter() - start, 1e-9):,.0f} points/s")
                    source = open_raster_source(dem_store)
                    if dem is not None and dem_store != Path(dem):
                        write_geotiff(source.lazy(chunk), dem, info=source.info, tile=min(256, chunk),
                                      nodata=float("nan"))
                if dem is not None:
                    written.append(Path(dem))
                start = log.step()
                work = _Work(source, found.name, out, products, chunk, scheduler, analysis, combination, backend,
                             shading, log, start)
            whole, relief, rgb, height, missing, info = (work.whole, work.relief, work.rgb, work.height,
                                                         work.missing, work.info)
            rows, cols = work.shape
            scales, dt = (work.job.scales, work.job.dt) if whole else (relief.scales, relief.sample_spacing)
            start = log.step(f"render-raster: {shading.get('style', params.STYLE)} style, scales "
                             f"{' '.join(f'{(n - 1) * dt:.4g}' for n in scales)} "
                             f"({' '.join(map(str, scales))} samples), {analysis.directions} directions, "
                             + ("in memory" if whole else f"on {where}"))
            done = [0]

            def rows_written(n):
                done[0] += n
                if progress is not None:
                    progress(done[0], rows)

            # the writers leave nothing behind when a task fails (they write to a temporary name)
            if not whole:
                import dask
            tiles = contextlib.nullcontext() if whole else dask.config.set(scheduler=where.scheduler)
            with tiles, where.failures():
                if whole:
                    relief = work.job.run(height)
                    rgb = shade(relief, backend=work.job.backend, **shading)
                image = rgba(rgb, missing)[::-1]
                bands = dict(bands_of({array.name: relief[array.name][::-1] for array in PRODUCTS}, missing[::-1])) \
                    if products else None
                if suffix == ".zarr":
                    write_zarr({"image": image, **(bands or {})}, out, info=info)
                else:
                    # both files are renamed into place once both are complete: never a new picture beside old
                    # products
                    beside = atomic_output(products_path(out)) if bands is not None else contextlib.nullcontext()
                    with atomic_output(out) as picture, beside as stack_path:
                        write_geotiff(image, picture, info=info, tile=min(256, chunk), progress=rows_written,
                                      cog=True)
                        if bands is not None:
                            names = list(bands)
                            stack = np.stack([bands[name] for name in names], axis=2)
                            write_geotiff(stack, stack_path, info=info, tile=min(256, chunk), descriptions=names,
                                          nodata=float("nan"))
                            written.insert(1, products_path(out))
            log.done(start, f"render-raster: {cols * rows / max(time.perf_counter() - start, 1e-9):,.0f} cells/s")
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    return written


def is_point_cloud_input(path) -> bool:
    """Whether :func:`render_raster` grids ``path``: a ``.las``/``.laz``, a folder of them, or a list of files."""
    from pvrelief import lidar_stream

    if isinstance(path, (list, tuple)):
        return True
    return Path(path).suffix.lower() in lidar_stream.SUFFIXES or lidar_stream.is_mosaic(path)


def _cloud_options(read_options) -> dict:
    """The options of :func:`pvrelief.lidar_stream.grid_to_zarr` in ``read_options`` (those of ``pvrelief.read``)."""
    from pvrelief import lidar

    options = dict(read_options)
    spacing = options.pop("spacing", None)
    if spacing is not None:
        pair = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,))
        if pair[0] != pair[1]:
            raise ValueError(f"spacing: a point cloud is gridded to square cells, got {spacing!r}")
        spacing = lidar.check_cell_size(float(pair[0]))
    max_hole = options.pop("max_hole", None)
    classes = options.pop("classes", "auto")
    if options:
        raise ValueError(f"{', '.join(options)}: not options of a point cloud")
    return {"cell_size": spacing, "classes": classes,
            "max_hole": lidar.check_max_hole(lidar.MAX_HOLE if max_hole is None else max_hole)}


class _Work:
    """The raster opened and its analysis prepared, in one piece or lazily by tiles; options checked."""

    def __init__(self, source, name, out, products, chunk, scheduler, analysis, combination, backend, shading, log,
                 start):
        self.info, self.shape = info, (rows, cols) = source.info, source.shape
        check_disk(out, rows * cols * (4 + (4 * _n_bands(analysis.n_scales) if products else 0)))
        self.whole = whole = scheduler in IN_PROCESS and out.suffix.lower() != ".zarr" \
            and rows * cols <= IN_ONE_PIECE_TILES * chunk**2
        options = dict(spacing=info.spacing, nodata=info.nodata, backend=backend, analysis=analysis,
                       combination=combination)
        self.job = self.relief = self.rgb = None
        # files are north up (row 0 north); the analysis wants row 0 at the smallest y
        if whole:
            self.height = source.read()[::-1]
            self.job = relief_job(self.height, **options)
            CellShader(support_length=self.job.support_length, **shading)  # its checks, before any work
        else:
            import dask

            self.height = source.lazy(chunk)[::-1]
            # the vertical scale's samples are read here, by threads (a scheduler's name imports dask.distributed)
            with dask.config.set(scheduler=dask.threaded.get):
                self.relief = relief_arrays(self.height, **options)
            self.rgb = shade(self.relief, backend=backend, **shading)
        height = self.height
        self.missing = ~np.isfinite(height) if info.nodata is None else (height == info.nodata) | ~np.isfinite(height)
        check_cells_present(self.missing, name)
        # reported once every option is known to be good: a bad one gives just the error line
        log.done(start, f"open {name}: {cols} x {rows} cells of {info.spacing[0]:g} x {info.spacing[1]:g}, "
                        + ("in one piece" if whole else f"tiles of {chunk}"))


#: The best deflate ratio the outputs are counted on before their room on disk is checked (a relief picture
#: deflates by about 2; a constant raster by far more, and is refused only when it could not fit at this ratio).
BEST_COMPRESSION = 8


def check_disk(output, nbytes) -> None:
    """Raise ``ValueError`` when outputs of ``nbytes`` uncompressed bytes could not fit beside ``output``.

    Counted at :data:`BEST_COMPRESSION`, so that only outputs that cannot fit are refused, before the work
    (a raster's header may claim any size: 200000 x 200000 cells are a 160 GB picture).
    """
    folder = Path(output).resolve().parent
    free = shutil.disk_usage(folder).free
    if nbytes / BEST_COMPRESSION > free:
        raise ValueError(f"{output}: the outputs take up to {nbytes / 2**30:,.1f} GiB uncompressed, at least "
                         f"{nbytes / BEST_COMPRESSION / 2**30:,.1f} GiB deflated, and {folder} has "
                         f"{free / 2**30:,.1f} GiB free")


def _n_bands(n_scales) -> int:
    return sum(array.n_components(n_scales) for array in PRODUCTS)


def products_path(out) -> Path:
    """Where :func:`render_raster` puts the products of a GeoTIFF picture: ``NAME-products.tif``."""
    out = Path(out)
    return out.with_name(f"{out.stem}-products{out.suffix}")


#: render-raster warns when fewer of the cells it samples than this hold data.
MOSTLY_MISSING = 0.1
# Tiles read (along each axis) to tell whether a raster is nearly empty: a bounded cost whatever its size.
_SAMPLED_TILES = 8


def check_cells_present(missing, name) -> None:
    """Refuse a raster whose every cell is missing (``ValueError``), as :func:`pvrelief.height_field` does; warn
    when nearly every one is. At most 8 x 8 tiles of a lazy mask are counted (a sample: it warns), all of a NumPy
    one."""
    if isinstance(missing, np.ndarray):
        counts, whole = [(np.count_nonzero(missing), missing.size)], True
    else:
        import dask

        rows, cols = (np.unique(np.linspace(0, n - 1, min(n, _SAMPLED_TILES)).round().astype(int))
                      for n in missing.numblocks)
        whole = len(rows) * len(cols) == missing.numblocks[0] * missing.numblocks[1]
        tiles = [missing.blocks[i, j] for i in rows for j in cols]
        counts = dask.compute(*[(tile.sum(), tile.size) for tile in tiles], scheduler=dask.threaded.get)
    share = 1.0 - sum(int(n) for n, _ in counts) / max(1, sum(size for _, size in counts))
    if share == 0.0 and whole:
        raise ValueError(f"{name}: no cell holds data (every one is nodata or not finite)")
    if share == 0.0:
        warnings.warn(f"{name}: no cell of the sampled tiles holds data (all nodata): the picture will be "
                      f"transparent", stacklevel=2)
    elif share < MOSTLY_MISSING:
        warnings.warn(f"{name}: only {100 * share:.1f}% of the sampled cells hold data (the rest is nodata): "
                      f"the picture will be mostly transparent", stacklevel=2)


def check_scheduler(address, memory_limit="2GB", *, names=("scheduler", "memory_limit")) -> None:
    """Raise ``ValueError`` unless :class:`Scheduler` can use ``address`` (``names``: how messages call the two)."""
    scheduler, limit = names
    if address in IN_PROCESS:
        return
    try:
        import distributed  # noqa: F401
    except ImportError as error:
        raise ValueError(f"{scheduler} {address} needs dask.distributed ({error})") from None
    if address == "local":
        from dask.utils import parse_bytes

        try:
            parse_bytes(memory_limit)
        except (ValueError, TypeError):
            raise ValueError(f"{limit} must be a size such as 2GB, got {memory_limit!r}") from None
    elif not isinstance(address, str) or ("://" not in address and ":" not in address):
        raise ValueError(f"{scheduler} must be threads, synchronous, local or an address such as "
                         f"tcp://host:8786, got {address!r}")


class Scheduler:
    """Context manager of the scheduler ``address`` names (see :func:`render_raster`); closes what it started.

    ``scheduler`` is what ``dask.config.set(scheduler=...)`` takes: a name (a
    function for the in-process schedulers), never the ``Client`` itself. A
    nanny hands the global configuration to the worker it restarts, and a
    ``Client`` in it cannot be pickled: the nanny then fails ("cannot pickle
    '_asyncio.Future'") and the computation waits forever.
    """

    def __init__(self, address="threads", *, workers=2, memory_limit="2GB"):
        check_scheduler(address, memory_limit)
        self.address, self.workers, self.memory_limit = address, workers, memory_limit
        self.client = self.cluster = None
        self._name = address
        self._asyncio_level = None

    def __enter__(self):
        try:
            return self._start()
        except BaseException:  # an interrupt once the cluster started: close it
            self.__exit__(*sys.exc_info())
            raise

    def _start(self):
        if self.address in IN_PROCESS:
            return self
        import dask
        from dask.distributed import Client, LocalCluster

        if self.address == "local":
            # Tasks that no worker can run fail after a while (the default is to wait forever).
            timeout = dask.config.get("distributed.scheduler.no-workers-timeout", None) or NO_WORKERS_TIMEOUT
            # interrupted while it starts, a LocalCluster is left half made (closed at exit with a traceback)
            with dask.config.set({"distributed.scheduler.no-workers-timeout": timeout}), interrupt.deferred():
                # ":0": a free port for the scheduler's HTTP server, which starts even without a dashboard
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            memory_limit=self.memory_limit, dashboard_address=":0",
                                            silence_logs=logging.CRITICAL)  # restarts and shutdowns are noise
            # the scheduler's failures after a worker died come through asyncio's handler: one line, ours, says it
            asyncio_logger = logging.getLogger("asyncio")
            self._asyncio_level = asyncio_logger.level
            asyncio_logger.setLevel(logging.CRITICAL)
            self.client = Client(self.cluster)
        else:
            self.client = Client(self.address, timeout="10s")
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
            return f"a LocalCluster of {self.workers} workers"
        if self.client is not None:
            return f"the cluster at {self.address}"
        return f"the {self.address} scheduler"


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
