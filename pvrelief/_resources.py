"""Locate the OpenCL kernels and GLSL sources in a wheel and in a source checkout.

In a wheel the folders are installed inside the package (``pvrelief/kernels``);
in an editable install or a plain checkout they sit beside the package, at the
repository's top level.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


@cache
def resource_dir(name: str) -> Path:
    """Return the directory holding the ``kernels`` or ``glsl`` sources."""
    for candidate in (_PACKAGE_DIR / name, _PACKAGE_DIR.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"pvrelief resource folder {name!r} not found beside {_PACKAGE_DIR}")


def read_resource(name: str, filename: str) -> str:
    """Return the text of ``filename`` in the resource folder ``name``."""
    return (resource_dir(name) / filename).read_text(encoding="utf-8")
