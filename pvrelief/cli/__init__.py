"""The ``pvrelief`` command: demo, render, analyze and view relief datasets; render-raster for large rasters.

Every subcommand reports its steps on stderr (``-q`` silences them) and bad
input (a missing file, an unknown format, a bad option) ends the program with
exit code 2 and a one-line message, never a traceback.

One module per command group (:mod:`~pvrelief.cli.relief`: demo, render,
analyze, view; :mod:`~pvrelief.cli.raster`: render-raster), the options they
share declared once in :mod:`~pvrelief.cli.options` with the defaults of
:mod:`pvrelief.params`.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import warnings

from pvrelief import interrupt
from pvrelief._display import has_display
from pvrelief.cli import raster, relief
from pvrelief.cli.options import Log, Parser, UsageError, wrap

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

COMMANDS = {**relief.COMMANDS, "render-raster": raster.render_raster}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pvrelief`` command."""
    parser = Parser(
        prog="pvrelief",
        description=wrap("Surface relief analysis and illustrative shading (Ammann et al., CGF 2012) "
        "for meshes (scans) and elevation rasters."),
        epilog=EPILOG_MAIN,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from pvrelief import __version__

    parser.add_argument("--version", action="version", version=f"pvrelief {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="print no progress")
    relief.add_commands(commands, common)
    raster.add_command(commands, common)
    return parser


# The library's names of the options that its messages advise, as the command spells them.
_OPTION_NAMES = re.compile(r"(?<![-\w])(?:scale_lengths\b=?|vertical_scale\b=?|scales=|(?:scales|color_by)(?=:))")


def _command_words(message: str) -> str:
    """A library message as the command's user reads it: ``give scales=`` becomes ``give --scales``, ``scales:`` and
    ``color_by:`` (the argument at fault) ``--scales:`` and ``--color-by:``."""
    return _OPTION_NAMES.sub(lambda found: "--" + found.group(0).rstrip("=").replace("_", "-"), message)


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"pvrelief: warning: {_command_words(str(message))}", file=sys.stderr)


# Commands that leave nothing running when they return (no server, no worker processes, no open files).
_ONE_SHOT = ("demo", "render", "analyze")
_finished = []  # the one-shot commands that have returned successfully in this process


def run() -> None:
    """The ``pvrelief`` program (its console script and ``python -m pvrelief``): :func:`main`, then exit.

    After a one-shot command the process ends without Python's teardown of its
    modules and objects, which takes about 0.2 s (PyVista's and VTK's modules
    mostly; 5% of a scan's ``render``): its files are written and closed by
    then, and the streams are flushed here. Other commands exit as usual.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    if code == 0 and _finished:
        os._exit(0)
    sys.exit(code)


def main(argv=None) -> int:
    """Run the ``pvrelief`` command with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    try:
        return _main(argv)
    finally:
        interrupt.finished()


def _main(argv):
    if not has_display():
        # Headless: VTK would try X first and print a warning before falling back to EGL.
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    from pvrelief.vtklog import route_vtk_messages

    route_vtk_messages()  # VTK's own lines would pass -q and the one-line errors
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        log = Log(args.quiet)
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings
            COMMANDS[args.command](args, log)
        if args.command in _ONE_SHOT:
            _finished.append(args.command)
    except (UsageError, ValueError, TypeError, OSError) as error:
        if os.environ.get("PVRELIEF_DEBUG") and not isinstance(error, UsageError):
            raise
        # One line: messages of readers and solvers may span several.
        message = _command_words(" ".join(str(error).split()))
        print(f"pvrelief: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM (interrupt.Terminated) inside interrupt.raising()
        print(getattr(stop, "message", interrupt.MESSAGE.decode().rstrip()), file=sys.stderr)
        return getattr(stop, "exit_code", interrupt.EXIT_CODE)
    return 0


__all__ = ["UsageError", "build_parser", "main", "run"]
