"""Colour maps of relief arrays, shared by ``pvrelief render --color-by`` and the viewer.

A signed array (curvatures, heights over the base) gets a diverging map centred
on 0, so that white is flat and the two colours are the two signs; any other
array a sequential map over its 1st to 99th percentile. Titles are words, not
array names.
"""

from __future__ import annotations

import numpy as np

#: The diverging map of signed arrays (blue negative, red positive) and the map of the others.
DIVERGING, SEQUENTIAL = "RdBu_r", "viridis"

_TITLES = {
    "relief_height": "height over the base",
    "relief_curvature": "curvature (radiance scaling)",
    "relief_mean_curvature": "mean curvature",
    "relief_feature_curvature": "feature curvature",
    "relief_visibility": "visibility (accessibility)",
    "relief_alpha": "feature strength (alpha)",
    "relief_inflection_distance": "distance to the inflection",
    "relief_height_fit": "fitted height",
    "relief_membership": "membership",
    "relief_scale_weight": "scale weight",
}


def color_map(values):
    """``(cmap, (low, high))`` for ``values``: diverging and centred on 0 when they take both signs.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading.colormap import color_map
    >>> color_map(np.linspace(-1, 3, 101))
    ('RdBu_r', (-2.96, 2.96))
    >>> color_map(np.linspace(0, 1, 101))[0]
    'viridis'
    """
    values = np.asarray(values, dtype=np.float64)
    finite = values[np.isfinite(values)]
    low, high = (float(v) for v in np.percentile(finite, [1, 99])) if finite.size else (0.0, 1.0)
    if low < 0.0 < high:
        bound = max(-low, high)
        return DIVERGING, (-round(bound, 12), round(bound, 12))
    if not high > low:
        low, high = low - 0.5, high + 0.5
    return SEQUENTIAL, (low, high)


def array_title(entry: str) -> str:
    """A readable title of an array, or of one component ``"name [label]"``.

    >>> from pvrelief.shading.colormap import array_title
    >>> array_title("relief_curvature"), array_title("relief_membership [concave]")
    ('curvature (radiance scaling)', 'membership: concave')
    """
    name, _, label = entry.partition(" [")
    title = _TITLES.get(name) or name.removeprefix("relief_").replace("_", " ")
    return f"{title}: {label.rstrip(']')}" if label else title
