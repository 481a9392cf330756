"""What the subcommands share: one-line errors, the option types, the option groups (declared once), the step log."""

from __future__ import annotations

import argparse
import shutil
import sys
import textwrap
import time
import warnings
from pathlib import Path

from pvrelief import params
from pvrelief.shading.styles import STYLES


class UsageError(Exception):
    """Bad input: reported as one line with exit code 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (argparse prints the usage too)."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def wrap(text):
    """A description wrapped to the terminal (the raw formatter keeps the epilogs' layout)."""
    return textwrap.fill(text, width=min(shutil.get_terminal_size().columns, 88) - 2)


# -- option types -------------------------------------------------------------------------------


def positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def vertical_scale(text):
    if text == "auto":
        return text
    try:
        return params.check_vertical_scale(positive_float(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or a positive number, got {text!r}") from None
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).replace("vertical_scale must be", "expected")) from None


def cell_size(text):
    try:
        return params.check_spacing(positive_float(text), "the cell size")
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


class PictureSizeAction(argparse.Action):
    """``--size W H``: two pixel counts of a picture that can be drawn (:func:`pvrelief.params.check_picture_size`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            setattr(namespace, self.dest, params.check_picture_size([positive_int(v) for v in values], "size"))
        except (argparse.ArgumentTypeError, ValueError) as error:
            parser.error(f"argument {option_string}: {error}")


class FeatureFilterAction(argparse.Action):
    """``--feature-filter auto``, ``off`` or ``--feature-filter LOW HIGH`` (two numbers >= 0)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values in (["auto"], ["off"]):
            setattr(namespace, self.dest, "auto" if values == ["auto"] else None)
            return
        if len(values) != 2:
            parser.error(f"argument {option_string}: expected 'auto', 'off' or two thresholds LOW HIGH, "
                         f"got {' '.join(values)}")
        try:
            setattr(namespace, self.dest, [non_negative_float(value) for value in values])
        except argparse.ArgumentTypeError as error:
            parser.error(f"argument {option_string}: {error}")


class ScaleLengthsAction(argparse.Action):
    """``--scale-lengths auto`` or ``--scale-lengths L [L ...]`` (lengths > 0)."""

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.given_options = getattr(namespace, "given_options", frozenset()) | {self.dest}
        if values == ["auto"]:
            setattr(namespace, self.dest, "auto")
            return
        try:
            setattr(namespace, self.dest, [positive_float(value) for value in values])
        except argparse.ArgumentTypeError as error:
            parser.error(f"argument {option_string}: {error}")


class Given(argparse.Action):
    """Store the value, as ``store`` does, and record that the option was given (:func:`given`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace.given_options = getattr(namespace, "given_options", frozenset()) | {self.dest}


def given(args, dest) -> bool:
    """Whether the option of ``dest`` was on the command line (declared with ``action=Given``), not its default."""
    return dest in getattr(args, "given_options", ())


def scale(text):
    value = positive_int(text)
    if value < 5 or value % 2 == 0:
        raise argparse.ArgumentTypeError(f"scales are odd sample counts >= 5, got {text!r}")
    if value > params.MAX_SCALE:
        raise argparse.ArgumentTypeError(f"scales are at most {params.MAX_SCALE} samples, got {text!r}")
    return value


def directions(text):
    value = positive_int(text)
    if value > params.MAX_DIRECTIONS:
        raise argparse.ArgumentTypeError(f"directions must be at most {params.MAX_DIRECTIONS}, got {text!r}")
    return value


# -- option groups --------------------------------------------------------------------------------


def add_backend_option(group, help="OpenCL or the NumPy reference (default: %(default)s: OpenCL when a device is "
                                   "available)"):
    group.add_argument("--backend", choices=params.BACKENDS, default=params.BACKEND, help=help)


def add_analysis_options(parser, *, unit=""):
    """``--scale-lengths``, ``--scales``, ``--directions``, ``--vertical-scale`` and ``--backend`` (pvrelief.analyze);
    returns the group."""
    group = parser.add_argument_group("analysis")
    group.add_argument(
        "--scale-lengths", action=ScaleLengthsAction, nargs="+", default=params.SCALE_LENGTHS, metavar="L",
        help=f"the scales as lengths in the data's unit{unit}, the full length of a fit's slice: the same relief "
        "whatever the sampling; auto: 7.5, 12.5 and 20 times a raster's detail length (the narrowest relief it "
        "carries), sampled every 1.25 of it; 1.2%%, 2.1%% and 3%% of a mesh's bounding-box diagonal "
        "(default: %(default)s)",
    )
    group.add_argument(
        "--scales", action=Given, type=scale, nargs="+", default=None, metavar="N",
        help="the scales as sample counts instead (odd, >= 5), which change with the sampling (default: from "
        "--scale-lengths)",
    )
    group.add_argument(
        "--directions", action=Given, type=directions, default=params.DIRECTIONS, metavar="D",
        help="slicing directions over half a turn (default: %(default)s)",
    )
    add_vertical_scale_option(group)
    add_backend_option(group)
    return group


def add_vertical_scale_option(group):
    """``--vertical-scale`` (pvrelief.analyze's ``vertical_scale``)."""
    group.add_argument(
        "--vertical-scale", action=Given, type=vertical_scale, default=params.VERTICAL_SCALE, metavar="S",
        help="factor on the heights for the analysis only (the features; never the geometry or the shading "
        "normals): auto chooses it from the relief, so that features do not depend on the unit of height; "
        "1 is the paper as published (default: %(default)s)",
    )


def add_relief_scale_option(group):
    group.add_argument(
        "--relief-scale", action=Given, type=non_negative_float, default=None, metavar="L",
        help="the largest feature size that counts as relief, in the data's unit: for a mesh without "
        "relief_height, its split into base and relief (default: 0.75%% of the bounding-box diagonal); for a raster, "
        "its landform smoothed over L is taken out before the fits (default: half the largest scale length; 0: "
        "none)",
    )


def add_input_options(parser):
    """The reading options of rasters and point clouds (pvrelief.read); returns the group."""
    group = parser.add_argument_group("input (rasters and point clouds)")
    group.add_argument(
        "--cell-size", type=cell_size, default=None, metavar="D",
        help="cell size in the heights' unit: overrides a raster's; for a .las/.laz the grid's (default: "
        "about two points per cell); needed for a raster without georeferencing",
    )
    group.add_argument(
        "--classes", default="auto", metavar="auto|all|C,C",
        help=".las/.laz: the ASPRS classes gridded; auto: ground (2) when classified, else all (default: auto)",
    )
    group.add_argument(
        "--max-hole", type=non_negative_int, default=None, metavar="CELLS",
        help=".las/.laz: widest hole filled by interpolation; wider ones stay nodata (default: 4)",
    )
    return group


def add_mesh_from_points_option(group):
    """``--mesh-from-points`` (pvrelief.read's ``mesh_from_points``: scans given as points)."""
    from pvrelief.points import METHOD, METHODS

    group.add_argument(
        "--mesh-from-points", choices=METHODS, default=None, metavar="|".join(METHODS),
        help="a scan as points (a .ply without faces, .e57, .xyz, .pts): how it is meshed; poisson fits a "
        "surface, trimmed to where points are; ball-pivoting joins the measured points themselves (faster; "
        f"holes where few points sample small features) (default: {METHOD})",
    )


def input_options(args) -> dict:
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
    if getattr(args, "mesh_from_points", None) is not None:
        options["mesh_from_points"] = args.mesh_from_points
    return options


def add_combine_options(parser):
    """The options of pvrelief.combine."""
    group = parser.add_argument_group("combination (pvrelief.combine)")
    group.add_argument(
        "--scale-weights", type=non_negative_float, nargs="+", default=params.SCALE_WEIGHTS, metavar="W",
        help="weight of each scale, one per --scales value (default: 1 each)",
    )
    group.add_argument(
        "--feature-filter", action=FeatureFilterAction, nargs="+", default=params.FEATURE_FILTER, metavar="T",
        help="colour the features that stand out only, by the strength std(eta) |F| of their fits: 'auto' "
        "(thresholds from the data: its 40th and 80th percentiles over the features), two thresholds LOW HIGH "
        "(docs/math.md 6.4), or 'off' (default: %(default)s)",
    )
    group.add_argument("--gamma", type=non_negative_float, default=params.GAMMA,
                       help="sharpness of the radiance-scaling curvature (default: %(default)s)")
    group.add_argument("--beta", type=non_negative_float, default=params.BETA,
                       help="normal enhancement: > 1 exaggerates the relief, < 1 attenuates it (default: %(default)s)")


def add_shading_options(parser):
    """``--style``, ``--lambda`` and ``--enhancement`` (the shader's); returns the group."""
    group = parser.add_argument_group("picture")
    group.add_argument("--style", choices=tuple(STYLES), default=params.STYLE,
                       help="illustrative shading style (default: %(default)s)")
    group.add_argument("--lambda", dest="lambda_", type=non_negative_float, default=params.LAMBDA, metavar="LAMBDA",
                       help="accessibility exponent: darker cavities when larger (default: %(default)s)")
    group.add_argument("--enhancement", type=non_negative_float, default=params.ENHANCEMENT,
                       help="radiance-scaling strength (default: %(default)s)")
    return group


def parameters(args) -> tuple[params.AnalysisParameters, params.CombineParameters]:
    """The parameter objects of the options a command has (the others keep their defaults), built once."""
    analysis = {name: getattr(args, name) for name in params.ANALYSIS_FIELDS if getattr(args, name, None) is not None}
    combination = {name: getattr(args, name) for name in params.COMBINE_FIELDS if hasattr(args, name)}
    try:
        return params.parameters(**analysis, **combination)
    except (TypeError, ValueError) as error:
        raise UsageError(str(error)) from None


def check_output(path, inputs=()):
    """Before any work: the output is no input, and its folder takes files (see pvrelief.safeio)."""
    from pvrelief.safeio import check_output as check

    # a folder named like a file (a Zarr store is a folder): refused now, not once the work is done
    if Path(path).is_dir() and Path(path).suffix.lower() != ".zarr":
        raise UsageError(f"{path}: is a folder, not a file to write")
    try:
        check(path, inputs)
    except ValueError as error:
        raise UsageError(str(error)) from None


def scale_lengths_text(lengths) -> str:
    """``--scale-lengths`` as the log shows it."""
    return lengths if isinstance(lengths, str) else " ".join(f"{length:g}" for length in lengths)


def analysed_scales_text(field_data, *, automatic: bool) -> str:
    """The scales an analysis realised, as the log shows them, and where ``automatic`` lengths came from: a
    user whose relief is finer or coarser than they chose knows what to give."""
    lengths = " ".join(f"{length:.3g}" for length in field_data["relief_scale_lengths"])
    counts = ", ".join(str(int(n)) for n in field_data["relief_scales"])
    text = f"lengths {lengths} in the data's unit ({counts} samples)"
    if not automatic:
        return text
    detail = field_data["relief_detail_length"][0] if "relief_detail_length" in field_data else 0.0
    source = (f"its detail length {detail:.3g}, the finest relief it carries" if detail > 0 else
              "its bounding box's diagonal")
    return f"{text}: automatic, from {source}; --scale-lengths gives the size of the relief looked for"


def check_scale_weights(args, n_scales):
    """``--scale-weights`` must give one weight per scale."""
    if args.scale_weights is not None and len(args.scale_weights) != n_scales:
        raise UsageError(f"--scale-weights: one weight per scale ({n_scales}), got {len(args.scale_weights)}")
    if args.scale_weights is not None and not any(args.scale_weights):
        warnings.warn("--scale-weights are all 0: no scale is combined, and the picture shows no relief features")


# -- steps ------------------------------------------------------------------------------------


class Log:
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

    def note(self, message):
        if not self.quiet:
            print(message, file=sys.stderr, flush=True)

    def done(self, start, message):
        if not self.quiet:
            print(f"{message} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)
