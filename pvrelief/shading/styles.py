"""The shading styles, defined once: name, title, and the effects each switches on.

The VTK shader (:class:`pvrelief.shading.ReliefActor`), the per-cell shading
of rasters (:func:`pvrelief.shading.cells.shade_cells`), the CLI's ``--style`` and the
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
from pvrelief._validate import check_choice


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
#: The styles shaded by lit-spheres (the others by a light): those whose pictures need the lit-sphere kernels.
LITSPHERE_STYLES = tuple(name for name, style in STYLES.items() if style.reflectance == "litsphere")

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


def check_style(style) -> str:
    """Return ``style`` if it names one of :data:`STYLES`; the one check of every picture's style."""
    return check_choice(style, "style", tuple(STYLES))


def check_color(color, name: str = "base_color") -> tuple[float, float, float]:
    """Return a colour as an RGB triple of floats in [0, 1]; the one check of ``base_color`` everywhere.

    ``color`` is an RGB triple in [0, 1], or anything :class:`pyvista.Color`
    takes (a name such as ``"tan"``, ``"#d2b48c"``, 0-255 integers). Each
    component is rounded to 8 bits, as VTK's pictures draw it, so that the
    per-cell shading and the VTK shader start from the same colour.

    Examples
    --------
    >>> from pvrelief.shading.styles import check_color
    >>> check_color((1, 0.6, 0))
    (1.0, 0.6, 0.0)
    >>> check_color("white")
    (1.0, 1.0, 1.0)
    """
    if not isinstance(color, str):
        try:
            values = tuple(float(c) for c in color)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a colour (a name, hex or RGB), got {color!r}") from None
        if len(values) == 3 and all(0.0 <= v <= 1.0 for v in values):  # no import of PyVista's plotting
            return tuple(round(v * 255) / 255 for v in values)
    try:
        import pyvista as pv  # its colour names live in PyVista's plotting, loaded only for them

        return tuple(float(c) for c in pv.Color(color).float_rgb)
    except (ValueError, TypeError):  # (PyVista's message, examples of its own API, would only confuse here)
        raise ValueError(f"{name} must be a colour: a name such as 'tan', hex such as '#d2b48c', RGB in [0, 1] or "
                         f"0-255 integers, got {color!r}") from None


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
