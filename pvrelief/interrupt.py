"""Ctrl-C and SIGTERM in the ``pvrelief`` program: exit at once, with one line, leaving no partial output.

Raising ``KeyboardInterrupt`` wherever the interrupt lands is not safe in a
VTK program: landing inside the import of VTK's rendering modules leaves them
half initialised, and the next import fails (``ImportError``) or the
interpreter crashes while finalising them (segmentation fault). So the program
(never a library user: :func:`install_for_program` checks how Python was
started) handles SIGINT by removing the partial outputs being written
(:func:`pvrelief.safeio.discard_partial_outputs`), printing
``pvrelief: interrupted`` and ending the process with :func:`os._exit` (no
unwinding, no finalisation), as soon as the interpreter runs again: exit code
130. SIGTERM (``kill``, ``timeout``, systemd stopping a service) takes the same
path, with ``pvrelief: terminated`` and exit code 143 (128 + the signal's number).

Commands that own resources to release (a Dask cluster's worker processes) use
:func:`raising` around that part: there the interrupt raises
``KeyboardInterrupt`` as usual (:class:`Terminated`, one of them, for SIGTERM)
and the command's ``with`` blocks clean up.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["Terminated", "deferred", "finished", "install_for_program", "raising"]

EXIT_CODE = 130
MESSAGE = b"pvrelief: interrupted\n"
#: SIGTERM's exit code (128 + 15, the shells' convention) and line.
TERMINATED_EXIT_CODE = 143
TERMINATED_MESSAGE = b"pvrelief: terminated\n"
# The signals handled alike: each one's exit code and line.
_SIGNALS = {signal.SIGINT: (EXIT_CODE, MESSAGE), signal.SIGTERM: (TERMINATED_EXIT_CODE, TERMINATED_MESSAGE)}


class Terminated(KeyboardInterrupt):
    """SIGTERM inside :func:`raising`: a ``KeyboardInterrupt`` whose exit code is :data:`TERMINATED_EXIT_CODE`."""

    exit_code = TERMINATED_EXIT_CODE
    message = TERMINATED_MESSAGE.decode().rstrip()

_installed = False
_exiting = threading.Lock()
_raising = False  # inside raising(): the watcher leaves the interrupt to KeyboardInterrupt


def _exit_now(signum, frame):  # pragma: no cover (runs in the program, tested through a subprocess)
    if not _exiting.acquire(blocking=False):  # the watcher and the handler both got it: one exits
        time.sleep(60)
        return
    code, message = _SIGNALS.get(signum, _SIGNALS[signal.SIGINT])
    try:
        # not imported yet (an interrupt while it is): no partial output was registered
        discard = getattr(sys.modules.get("pvrelief.safeio"), "discard_partial_outputs", None)
        if discard is not None:
            discard()
    finally:
        os.write(2, message)
        os._exit(code)


def _raise_terminated(signum, frame):
    raise Terminated()


def _started_as_program() -> bool:
    """Whether this process is the ``pvrelief`` command (its console script or ``python -m pvrelief``)."""
    argv = getattr(sys, "orig_argv", None) or []
    if "-m" in argv[:-1] and argv[argv.index("-m") + 1] == "pvrelief":
        return True
    return bool(sys.argv) and os.path.basename(sys.argv[0]) == "pvrelief"


def _watch(fd):  # pragma: no cover (a thread of the program)
    """Exit on SIGINT or SIGTERM while the main thread is inside a long call that released the GIL (VTK's Render)."""
    while True:
        try:
            data = os.read(fd, 64)
        except OSError:
            return
        if not data:
            return
        for signum in _SIGNALS:
            if signum in data and not _raising:
                _exit_now(signum, None)


def install_for_program() -> bool:
    """Handle SIGINT and SIGTERM as described above if this process is the ``pvrelief`` command; return whether it is.

    Called first thing when :mod:`pvrelief` is imported, so that an interrupt
    during the imports exits cleanly too. Python runs a signal handler only
    between two bytecodes of the main thread, which may be seconds away (a
    render); Python's C-level handler also writes the signal's number to a
    wake-up pipe at once, which a small thread watches, to exit without
    waiting. Does nothing in a library user's process, or outside the main thread.
    """
    global _installed
    if not _installed and _started_as_program():
        try:  # first: an interrupt during the imports below exits cleanly too
            for signum in _SIGNALS:
                signal.signal(signum, _exit_now)
        except ValueError:  # not the main thread
            return False
        # What the exit needs, imported now: importing it from the watcher thread while the main thread is
        # inside an import (pathlib's, say) finds half-initialised modules and fails.
        import pvrelief.safeio  # noqa: F401

        read_end, write_end = os.pipe()
        os.set_blocking(write_end, False)
        signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
        threading.Thread(target=_watch, args=(read_end,), name="pvrelief-sigint", daemon=True).start()
        _installed = True
    return _installed


def finished() -> None:
    """The command's work is done (its outputs complete): a later SIGINT or SIGTERM is ignored while Python shuts down.

    Python restores SIGINT's default action while it finalises, so an interrupt
    then would end the finished program by the signal instead of its exit code.
    """
    if _installed:
        for signum in _SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


@contextmanager
def raising():
    """Inside the block, SIGINT raises ``KeyboardInterrupt`` (Python's default), SIGTERM :class:`Terminated`.

    So that ``with`` blocks clean up.

    Examples
    --------
    >>> from pvrelief.interrupt import raising
    >>> with raising():
    ...     pass
    """
    global _raising
    if not _installed:
        yield
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_terminated)
    _raising = True
    try:
        yield
    finally:
        _raising = False
        for signum in _SIGNALS:
            signal.signal(signum, _exit_now)


@contextmanager
def deferred():
    """Inside :func:`raising`, hold SIGINT and SIGTERM back until the block is done, then act on them.

    For a step that cannot be left half done: a Dask ``LocalCluster`` interrupted
    while it starts cannot be closed (it has no name yet, and its workers are
    starting); once started, the interrupt closes it. Elsewhere nothing changes.

    Examples
    --------
    >>> from pvrelief.interrupt import deferred
    >>> with deferred():
    ...     pass
    """
    if not (_installed and _raising):
        yield
        return
    held = []
    saved = {signum: signal.signal(signum, lambda signum, frame: held.append(signum)) for signum in _SIGNALS}
    try:
        yield
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
        if held:
            saved[held[0]](held[0], None)
