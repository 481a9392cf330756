"""Compose the GLSL files of ``glsl/`` and inject them through VTK's shader replacements.

Every replacement keeps VTK's own tag (``//VTK::Light::Impl``) and puts our code
before or after it, so that VTK's default code still runs: lighting, clipping,
picking and render passes keep working, and our code sees VTK's results.
"""

from __future__ import annotations

from vtkmodules.vtkRenderingOpenGL2 import vtkShader

from pvrelief import arrays
from pvrelief._resources import read_resource

_STAGES = {"vertex": vtkShader.Vertex, "fragment": vtkShader.Fragment}

#: Stands for the declarations of the relief vertex attributes, generated from :mod:`pvrelief.arrays`.
ATTRIBUTES = "<relief attributes>"

# (stage, VTK tag, files before the tag, files after the tag). ``None`` blanks the tag.
RELIEF_REPLACEMENTS = (
    ("vertex", "//VTK::Normal::Dec", (),
     (ATTRIBUTES, "relief_vs_dec.glsl", "accessibility.glsl", "radiance_sigma.glsl")),
    ("vertex", "//VTK::Normal::Impl", (), ("relief_vs_impl.glsl",)),
    ("fragment", "//VTK::Normal::Dec", (), ("relief_fs_dec.glsl",)),
    # After VTK's sampler declarations (TMap::Dec), which our functions use.
    (
        "fragment",
        "//VTK::TMap::Dec",
        (),
        ("litsphere.glsl", "features.glsl", "radiance_scaling.glsl", "accessibility.glsl", "relief_shade.glsl"),
    ),
    ("fragment", "//VTK::Light::Impl", ("relief_fs_base_color.glsl",), ("relief_fs_impl.glsl",)),
    # Named textures are lit-spheres, not colour maps over texture coordinates.
    ("fragment", "//VTK::TCoord::Impl", None, None),
)


def compose(*filenames: str) -> str:
    """Return the GLSL files ``filenames`` of ``glsl/`` (or :data:`ATTRIBUTES`) joined in order."""
    texts = (arrays.shader_declarations() if name == ATTRIBUTES else read_resource("glsl", name) for name in filenames)
    return "\n".join(text.rstrip("\n") for text in texts) + "\n"


def inject(shader_property, replacements=RELIEF_REPLACEMENTS) -> int:
    """Add ``replacements`` to a ``vtkOpenGLShaderProperty``; return how many were added.

    Each replacement runs before VTK's own substitution of the tag
    (``replaceFirst``) and leaves the tag in place, so VTK then fills it in.
    """
    for stage, tag, before, after in replacements:
        if before is None and after is None:
            code = ""
        else:
            code = compose(*before) + tag + "\n" + compose(*after)
        shader_property.AddShaderReplacement(_STAGES[stage], tag, True, code, False)
    return len(replacements)
