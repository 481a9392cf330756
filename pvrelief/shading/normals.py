"""The normal that the ``enhanced_normals`` style shades with, shared by the shader's input and per-cell shading.

``relief_normal`` (from :func:`pvrelief.combine`) is the base normal turned
towards the fitted relief normal by ``beta`` (paper 5.1): at the analysis'
scales it is smooth, and shading with it alone loses the detail that ``plain``
shows. The style shades instead with the detailed normal turned further by the
same rotation, ``normalize(n_detail + relief_normal - n_base)``: at ``beta = 0``
this is ``plain``; as ``beta`` grows the relief's features are exaggerated on
top of the detail, never in place of it.
"""

from __future__ import annotations

import numpy as np


def enhanced_shading_normal(detail_normal, relief_normal, base_normal) -> np.ndarray:
    """``normalize(detail_normal + relief_normal - base_normal)``, row by row (``(..., 3)`` arrays).

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading.normals import enhanced_shading_normal
    >>> up = np.array([[0.0, 0.0, 1.0]])
    >>> enhanced_shading_normal(up, up, up)  # no enhancement: the detail normal
    array([[0., 0., 1.]])
    """
    n = np.asarray(detail_normal, np.float64) + np.asarray(relief_normal, np.float64) - np.asarray(
        base_normal, np.float64)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    fallback = np.asarray(detail_normal, np.float64)
    return np.where(norm > 1e-12, n / np.maximum(norm, 1e-12), fallback)
