"""Progress of long steps: a callback ``progress(done, total)``, a tqdm bar (imported lazily), or nothing.

One mechanism serves every front end: the CLI's bars, the viewer's page and a
VTK algorithm's ``UpdateProgress`` are all callbacks; nothing reads a
library's private state.
"""

from __future__ import annotations

import contextlib


def check_progress(progress, progress_bar) -> None:
    """Raise unless ``progress`` is ``None`` or callable and ``progress_bar`` a bool."""
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be None or a callable progress(done, total), got {progress!r}")
    if not isinstance(progress_bar, bool):
        raise TypeError(f"progress_bar must be a bool, got {progress_bar!r}")


class _Reporter:
    """``update(n)``, as a tqdm bar has, forwarded to a bar and to a callback."""

    def __init__(self, total, bar, callback):
        self.total, self.done, self.bar, self.callback = total, 0, bar, callback

    def update(self, n=1):
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        if self.callback is not None:
            self.callback(min(self.done, self.total), self.total)

    def set_description(self, text):
        if self.bar is not None:
            self.bar.set_description(text)


@contextlib.contextmanager
def progress(total: int, description: str, *, bar: bool = False, callback=None):
    """Yield an object with ``update(n)`` that moves a tqdm bar (when ``bar``) and calls ``callback(done, total)``."""
    if not bar:
        yield _Reporter(total, None, callback)
        return
    from tqdm.auto import tqdm

    with tqdm(total=total, desc=description, unit="item", leave=False) as shown:
        yield _Reporter(total, shown, callback)


def staged(callback, stage: int, n_stages: int):
    """A callback of one stage that reports to ``callback`` in stages: ``(stage + done / total, n_stages)``."""
    if callback is None:
        return None

    def report(done, total):
        callback(stage + (done / total if total else 1.0), n_stages)

    return report
