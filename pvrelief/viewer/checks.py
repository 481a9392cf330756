"""The checks of the values a page sends the viewer: each refuses (TypeError/ValueError) what its control cannot send.

A refused value is not applied; the page is told why and shown the last good value again
(:meth:`pvrelief.viewer.app.ReliefViewer`'s gate).
"""

from __future__ import annotations

import numbers

from pvrelief import params

#: The range of each slider; a value a client sends outside it is refused (the last good one is kept).
SLIDER_RANGES = {"weight": (0.0, 2.0), "gamma": (0.0, 4.0), "beta": (0.0, 3.0), "lambda_": (0.0, 16.0),
                 "enhancement": (0.0, 5.0)}
SLIDER_LABELS = {"gamma": "γ", "beta": "β", "lambda_": "λ", "enhancement": "enhancement"}


def slider_check(kind, label):
    """The check of a slider's value: a number in its :data:`SLIDER_RANGES` range, named ``label`` in messages."""
    low, high = SLIDER_RANGES[kind]

    def check(value):
        value = params.check_non_negative(value, label)
        if not low <= value <= high:
            raise ValueError(f"{label} must be in [{low:g}, {high:g}], got {value:g}")
        return value

    return check


def check_bool(value):
    """The feature filter switch: ``True`` or ``False``."""
    if not isinstance(value, bool):
        raise TypeError(f"the feature filter switch must be true or false, got {value!r}")
    return value


def check_range(value, maximum):
    """The feature filter's range as the page sends it: two numbers, checked as combine's filter, within the slider.

    ``maximum`` is the slider's top (``filter_max``); the page's slider never sends more, nor ``low > high``.
    """
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(
            isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
        raise TypeError(f"the feature filter range must be two numbers, got {value!r}")
    low, high = params.check_feature_filter(value)
    if high > maximum * (1 + 1e-9):  # (the page's float rounding of the top)
        raise ValueError(f"the feature filter range must be within [0, {maximum:g}], got [{low:g}, {high:g}]")
    return [low, high]
