"""Progress bars (tqdm, imported lazily) that cost nothing when turned off."""

from __future__ import annotations

import contextlib
import os
import sys


class _NoProgress:
    def update(self, n=1):
        pass

    def set_description(self, text):
        pass


@contextlib.contextmanager
def progress(enabled: bool, total: int, description: str):
    """Yield an object with ``update(n)``: a tqdm bar when ``enabled``."""
    if not enabled:
        yield _NoProgress()
        return
    from tqdm.auto import tqdm

    # A bar redraws its line with carriage returns: drawn on a terminal or in a
    # notebook only, never into a log file or a captured stream. It still counts
    # (the viewer reads the running bars).
    shown = "ipykernel" in sys.modules or (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    with contextlib.ExitStack() as stack:
        file = None if shown else stack.enter_context(open(os.devnull, "w"))
        bar = stack.enter_context(tqdm(total=total, desc=description, unit="item", leave=False, file=file))
        yield bar
