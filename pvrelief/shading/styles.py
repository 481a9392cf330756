"""The shading styles, defined once: name, title, and the effects each switches on.

The VTK shader (:class:`pvrelief.shading.ReliefActor`), the per-cell shading
of rasters (:func:`pvrelief.tiled.shade_cells`), the CLI's ``--style`` and the
viewer's style menu all read :data:`STYLES`. Kept free of VTK so that Dask
workers shading rasters never load VTK's rendering modules.

Examples
--------
>>> from pvrelief.shading.styles import STYLES
>>> STYLES["combined"].title, STYLES["combined"].reflectance
('Combined', 'litsphere')
"""

from __future__ import annotations

from typing import NamedTuple

from pvrelief import params


class Style(NamedTuple):
    """One shading style (paper section 5)."""

    name: str
    title: str  # as menus show it
    reflectance: str  # "lambert" (the scene's lights) or "litsphere" (features, 5.3)
    accessibility: bool  # darkened where visibility ** lambda_ < 1 (5.2, glsl/accessibility.glsl)
    radiance: bool  # radiance scaling by the curvature (5.4)
    normals: str  # shading normals: "detail" or "enhanced" (5.1)


#: The styles by name; the default (:data:`pvrelief.params.STYLE`) first.
STYLES = {
    style.name: style
    for style in (
        Style("combined", "Combined", "litsphere", True, True, "detail"),
        Style("features", "Features (lit-spheres)", "litsphere", False, False, "detail"),
        Style("accessibility", "Accessibility", "lambert", True, False, "detail"),
        Style("radiance_scaling", "Radiance scaling", "lambert", False, True, "detail"),
        Style("enhanced_normals", "Enhanced normals", "lambert", False, False, "enhanced"),
        Style("plain", "Plain (no relief shading)", "lambert", False, False, "detail"),
    )
}

#: The shader's parameters and their defaults (``None``: the style's choice).
SHADER_DEFAULTS = {
    "lambda_": params.LAMBDA,
    "enhancement": params.ENHANCEMENT,
    "base_color": params.BASE_COLOR,
    "reflectance": None,
    "normals": None,
}
REFLECTANCES = ("lambert", "litsphere")
NORMALS = ("detail", "enhanced")


def effects(style: str, *, lambda_=params.LAMBDA, enhancement=params.ENHANCEMENT, reflectance=None,
            normals=None) -> dict:
    """What a style does with these parameters: ``litsphere``, ``accessibility`` and ``radiance`` on or off,
    the ``lambda_`` and ``enhancement`` in effect (0 when off) and the ``normals`` kind.

    The shader's uniforms and the per-cell shading are both set from this.
    """
    s = STYLES[style]
    accessibility = s.accessibility and lambda_ > 0
    radiance = s.radiance and enhancement > 0
    return {
        "litsphere": (reflectance or s.reflectance) == "litsphere",
        "accessibility": accessibility,
        "radiance": radiance,
        "lambda_": lambda_ if s.accessibility else 0.0,
        "enhancement": enhancement if s.radiance else 0.0,
        "normals": normals or s.normals,
    }
