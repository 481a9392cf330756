"""Compose the GLSL files of ``glsl/`` and inject them through VTK's shader replacements.

Every replacement keeps VTK's own tag (``//VTK::Light::Impl``) and puts our code
before or after it, so that VTK's default code still runs: lighting, clipping,
picking and render passes keep working, and our code sees VTK's results.
"""

from __future__ import annotations

from vtkmodules.vtkRenderingOpenGL2 import vtkShader

from pvrelief._resources import read_resource

_STAGES = {"vertex": vtkShader.Vertex, "fragment": vtkShader.Fragment}

# (stage, VTK tag, files before the tag, files after the tag). ``None`` blanks the tag.
RELIEF_REPLACEMENTS = (
    ("vertex", "//VTK::Normal::Dec", (), ("relief_vs_dec.glsl", "accessibility.glsl", "radiance_sigma.glsl")),
    ("vertex", "//VTK::Normal::Impl", (), ("relief_vs_impl.glsl",)),
    ("fragment", "//VTK::Normal::Dec", (), ("relief_fs_dec.glsl",)),
    # After VTK's sampler declarations (TMap::Dec), which our functions use.
    (
        "fragment",
        "//VTK::TMap::Dec",
        (),
        ("litsphere.glsl", "features.glsl", "radiance_scaling.glsl", "relief_shade.glsl"),
    ),
    ("fragment", "//VTK::Light::Impl", ("relief_fs_base_color.glsl",), ("relief_fs_impl.glsl",)),
    # Named textures are lit-spheres, not colour maps over texture coordinates.
    ("fragment", "//VTK::TCoord::Impl", None, None),
)


def compose(*filenames: str) -> str:
    """Return the GLSL files ``filenames`` of ``glsl/`` joined in order."""
    return "\n".join(read_resource("glsl", name).rstrip("\n") for name in filenames) + "\n"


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
