"""The names of a textured relief's texture maps (field arrays), and how to know one: shared by shading and
:mod:`pvrelief.displacement`, which makes them.

Examples
--------
>>> from pvrelief.shading.texels import texel_field_name
>>> texel_field_name("relief_membership")
'relief_texels_membership'
"""

from __future__ import annotations

#: The field array holding a textured relief's texture size, ``(rows, cols)``.
TEXELS_SHAPE = "relief_texels_shape"
#: The field array of its texel mask: 2 in a chart, 1 in its gutter, 0 elsewhere.
TEXELS_MASK = "relief_texels_mask"


def texel_field_name(array: str) -> str:
    """The field array of a relief array's texture map: ``relief_membership`` -> ``relief_texels_membership``."""
    return "relief_texels_" + array.removeprefix("relief_")


def is_textured(dataset) -> bool:
    """Whether ``dataset`` is a textured relief: a surface whose relief is in texture maps (``relief_texels_*``)."""
    field = getattr(dataset, "field_data", None)
    return field is not None and TEXELS_SHAPE in field and hasattr(dataset, "faces")
