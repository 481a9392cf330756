"""The QGIS Processing algorithms' options and work, without QGIS.

:mod:`pvrelief.qgis_provider` wraps them in QGIS's classes. Two algorithms:
``render``, the relief picture of ``pvrelief render dem.tif -o x.tif`` (an RGBA
Cloud-Optimised GeoTIFF), and ``analyze``, the float32 products of
``pvrelief analyze dem.tif -o x.tif``. Their parameters are the command's
options, read from the option groups of :mod:`pvrelief.cli.options` (so a new
or changed option of the command shows in QGIS, checked the same way): each
``argparse`` option becomes an :class:`Option`, the values QGIS gives are
turned back into command-line arguments and parsed by the same options
(:func:`arguments`), and :func:`run` does what the command does with them,
reporting progress and stopping when asked to.

Examples
--------
>>> from pvrelief import qgis_algorithms
>>> [option.name for option in qgis_algorithms.options("render")][:4]
['CELL_SIZE', 'CLASSES', 'MAX_HOLE', 'SCALE_LENGTHS']
>>> args = qgis_algorithms.arguments("render", {"SCALES": "9 15", "STYLE": "features"})
>>> args.scales, args.style, args.directions
([9, 15], 'features', 8)
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

from pvrelief import params
from pvrelief.cli import options as cli

ALGORITHMS = ("render", "analyze")
#: Options shown under "Advanced parameters" in QGIS's dialog (by ``argparse`` dest).
ADVANCED = frozenset({"directions", "backend", "scale_weights", "gamma", "beta", "lambda_", "enhancement",
                      "cell_size", "classes", "max_hole"})
#: What the two algorithms write: GeoTIFFs.
SUFFIXES = (".tif", ".tiff")


class Cancelled(Exception):
    """The work was stopped on request (:func:`run`'s ``canceled``); nothing was written."""


def _parser(algorithm) -> argparse.ArgumentParser:
    """The options of ``algorithm``: the option groups of the ``pvrelief`` command that apply to it."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    parser = _Parser(prog=f"pvrelief:{algorithm}", add_help=False)
    cli.add_input_options(parser)
    cli.add_relief_scale_option(cli.add_analysis_options(parser))  # a raster's landform
    cli.add_combine_options(parser)
    if algorithm == "render":
        picture = cli.add_shading_options(parser)
        # render's --light, with the default it has for a .tif picture
        light = " ".join(f"{v:g}" for v in params.LIGHT)
        picture.add_argument("--light", type=float, nargs=2, default=list(params.LIGHT), metavar=("AZ", "ALT"),
                             help="one directional light for the Lambertian styles, degrees: azimuth clockwise from "
                             f"north, altitude above the ground (default: {light})")
    return parser


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise cli.UsageError(message)


@dataclass(frozen=True)
class Option:
    """One parameter of an algorithm, from one option of the command.

    Attributes
    ----------
    name : str
        The QGIS parameter's name: the option's in capitals (``--scales``: ``SCALES``).
    dest, flag : str
        The option's ``argparse`` destination and flag.
    label, help : str
        A label (``Vertical scale``) and the option's help.
    kind : {"enum", "bool", "int", "float", "text"}
        What QGIS asks for: one of ``choices``, a flag, a number, or text
        (several values separated by spaces, or a word such as ``auto``).
    default : object
        The option's default as QGIS shows it (text: the values joined by spaces).
    choices : tuple of str or None
    optional : bool
        Whether the option may be left out (its default is ``None``).
    advanced : bool
        Shown among the advanced parameters.
    several : bool
        Takes several values (``--scales 35 55 75``).
    """

    name: str
    dest: str
    flag: str
    label: str
    help: str
    kind: str
    default: object
    choices: tuple | None
    optional: bool
    advanced: bool
    several: bool


def _kind(action) -> str:
    if action.choices is not None:
        return "enum"
    if action.nargs == 0:
        return "bool"
    if action.nargs not in (None, "?"):
        return "text"
    if isinstance(action.default, bool):
        return "bool"
    if isinstance(action.default, int):
        return "int"
    if isinstance(action.default, float):
        return "float"
    if action.default is None and action.type is not None:
        try:  # an option without a default: a number if its type makes one of "1"
            probe = action.type("1")
        except (argparse.ArgumentTypeError, TypeError, ValueError):
            return "text"
        return "int" if isinstance(probe, int) else "float" if isinstance(probe, float) else "text"
    return "text"


def _shown(value) -> object:
    if isinstance(value, (list, tuple)):
        return " ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return value


def _help(action) -> str:
    """The option's help as ``--help`` prints it (``%(default)s`` filled in), on one line."""
    text = action.help or ""
    values = {name: _shown(value) for name, value in vars(action).items()}
    try:
        text = text % values
    except (KeyError, TypeError, ValueError):
        pass
    return " ".join(text.split())


def options(algorithm) -> tuple[Option, ...]:
    """The parameters of ``algorithm`` (``"render"`` or ``"analyze"``), one per option of the command, in order."""
    found = []
    for action in _parser(algorithm)._actions:
        if not action.option_strings:
            continue
        flag = max(action.option_strings, key=len)
        kind = _kind(action)
        several = kind == "text" and action.nargs not in (None, "?")
        default = action.default
        if kind == "text":
            default = None if default is None else _shown(default)
        found.append(Option(
            name=flag.lstrip("-").replace("-", "_").upper(), dest=action.dest, flag=flag,
            label=flag.lstrip("-").replace("-", " ").capitalize(), help=_help(action),
            kind=kind, default=default, choices=None if action.choices is None else tuple(action.choices),
            optional=action.default is None, advanced=action.dest in ADVANCED, several=several,
        ))  # fmt: skip
    return tuple(found)


def arguments(algorithm, values: dict) -> argparse.Namespace:
    """The command's parsed options from ``values``: a value (``None``: the default) by :class:`Option` name.

    An enum's value is its choice (or the choice's index); several values are
    given as text, separated by spaces or commas (``"35 55 75"``). The values
    are checked as the command checks its options: a bad one raises
    ``ValueError`` naming the parameter.
    """
    known = {option.name: option for option in options(algorithm)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"unknown parameters {', '.join(unknown)} of pvrelief:{algorithm}: expected some of "
                         f"{', '.join(known)}")
    argv = []
    for name, value in values.items():
        option = known[name]
        if value is None or (isinstance(value, str) and not value.strip()):
            continue
        if option.kind == "enum":
            if isinstance(value, int) and not isinstance(value, bool):
                if not 0 <= value < len(option.choices):
                    raise ValueError(f"{option.label} ({name}): expected one of {', '.join(option.choices)}, "
                                     f"got {value}")
                value = option.choices[value]
            argv += [option.flag, str(value)]
        elif option.kind == "bool":
            if value:
                argv.append(option.flag)
        elif option.several:
            words = str(value).replace(",", " ").split() if isinstance(value, str) else [_shown(v) for v in value]
            argv += [option.flag, *map(str, words)]
        else:
            argv.append(f"{option.flag}={value!r}" if isinstance(value, float) else f"{option.flag}={value}")
    parser = _parser(algorithm)
    try:
        args = parser.parse_args(argv)
    except cli.UsageError as error:
        message = str(error)
        for option in known.values():
            message = message.replace(f"argument {option.flag}:", f"{option.label} ({option.name}):")
        raise ValueError(message) from None
    return args


def run(algorithm, source, output, args, *, arrays=None, progress=None, canceled=None, log=None) -> Path:
    """Do what ``pvrelief render SOURCE -o OUTPUT.tif`` (or ``analyze``) does with the options ``args``; return OUTPUT.

    Parameters
    ----------
    algorithm : {"render", "analyze"}
        The relief picture (RGBA Cloud-Optimised GeoTIFF) or the float32 products.
    source : str or os.PathLike
        A raster GDAL reads, or a LAS/LAZ point cloud (:func:`pvrelief.read`).
    output : str or os.PathLike
        The GeoTIFF to write (``.tif`` or ``.tiff``); never the input.
    args : argparse.Namespace
        The options, from :func:`arguments`.
    arrays : sequence of str, optional
        ``analyze``: the products to write (default: all of them, as the command).
    progress : callable, optional
        ``progress(fraction)``, ``fraction`` from 0 to 1.
    canceled : callable, optional
        ``canceled()`` returns whether to stop: it is asked at every progress
        report of the work, which then stops with :class:`Cancelled`, leaving
        no output (nor a partial one).
    log : callable, optional
        ``log(message)``, a line per step.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio
    >>> from pvrelief import qgis_algorithms
    >>> folder = tempfile.mkdtemp()
    >>> dem = os.path.join(folder, "dem.tif")
    >>> z = np.add.outer(np.sin(np.arange(30) / 3), np.cos(np.arange(40) / 4)).astype("float32")
    >>> with rasterio.open(dem, "w", driver="GTiff", width=40, height=30, count=1, dtype="float32",
    ...                    crs="EPSG:32633", transform=rasterio.Affine(1, 0, 500000, 0, -1, 4000000)) as f:
    ...     f.write(z, 1)
    >>> args = qgis_algorithms.arguments("render", {"SCALES": "5 9", "DIRECTIONS": 4})
    >>> out = qgis_algorithms.run("render", dem, os.path.join(folder, "relief.tif"), args)
    >>> with rasterio.open(out) as f:
    ...     f.count, f.shape, f.crs.to_epsg()
    (4, (30, 40), 32633)
    """
    import pyvista as pv

    from pvrelief import workflow
    from pvrelief.io import read
    from pvrelief.safeio import check_output, discard

    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    if Path(os.fspath(output)).suffix.lower() not in SUFFIXES:
        raise ValueError(f"output {os.fspath(output)!r}: the output must be a .tif GeoTIFF")
    if not Path(os.fspath(source)).is_file():
        raise ValueError(f"{os.fspath(source)}: no such file")
    check_output(output, [source])
    try:
        analysis, combination = cli.parameters(args)
    except cli.UsageError as error:
        raise ValueError(str(error)) from None
    canceled = canceled or (lambda: False)
    say = log or (lambda message: None)

    def report(fraction):
        if canceled():
            raise Cancelled("cancelled: nothing was written")
        if progress is not None:
            progress(min(max(fraction, 0.0), 1.0))

    def share(done):  # of the relief's stages: after the reading's 5 %, before the writing's
        return 0.05 + 0.9 * done

    report(0.0)
    dataset = read(source, **cli.input_options(args))
    if not isinstance(dataset, pv.ImageData):
        raise ValueError(f"{os.fspath(source)}: a mesh, not a raster or point cloud")
    say("read %s: height field %d x %d" % (os.fspath(source), *dataset.dimensions[:2]))
    report(0.05)
    say(f"analyze: {dataset.n_points:,} points, {analysis.directions} directions, "
        f"scales {' '.join(map(str, analysis.scales))}")
    relief = workflow.relief(dataset, analysis=analysis, combination=combination, backend=args.backend,
                             progress=lambda done, total: report(share(done / total)), keep_fits=False)
    report(share(1.0))
    if algorithm == "render":
        from pvrelief.shading.georeferenced import write_picture

        write_picture(relief, output, style=args.style, light=tuple(args.light), lambda_=args.lambda_,
                      enhancement=args.enhancement)
        what = f"{args.style} style, RGBA Cloud-Optimised GeoTIFF"
    else:
        from pvrelief.raster import write_products

        write_products(relief, output, arrays=None if arrays is None else list(arrays))
        what = "products, float32"
    if canceled():  # asked for while the file was written: it goes too
        discard(output)
        raise Cancelled("cancelled: nothing was written")
    if progress is not None:
        progress(1.0)
    say(f"wrote {os.fspath(output)} ({what})")
    return Path(os.fspath(output))


def product_arrays() -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The products ``analyze`` can write, each with its bands' names: ``(array, (band, ...))``."""
    from pvrelief import arrays

    return tuple((a.name, arrays.component_names(a.name, a.components)) for a in arrays.PRODUCTS)


__all__ = ["ALGORITHMS", "Cancelled", "Option", "arguments", "options", "product_arrays", "run"]
