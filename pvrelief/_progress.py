"""Progress bars (tqdm, imported lazily) that cost nothing when turned off."""

from __future__ import annotations

import contextlib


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

    with tqdm(total=total, desc=description, unit="item", leave=False) as bar:
        yield bar
