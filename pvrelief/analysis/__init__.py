"""analyze(): multi-direction, multi-scale cubic fits of the relief around every point."""

from pvrelief.analysis.api import analyze

__all__ = ["analyze"]
