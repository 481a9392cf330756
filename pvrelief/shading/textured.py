"""Per-pixel relief shading through texture maps: a base mesh drawn with the relief of its texels.

A *textured relief* (made by :func:`pvrelief.displacement.analyze_texels`) is
the base mesh as drawn (a point per position and texture coordinate) with the
relief of every texel of its texture as field arrays ``relief_texels_*``. Its
actor draws the base with three float RGBA textures (the detail normal and
alpha; the enhanced style's normal and the visibility; the memberships and
the curvature) looked up per fragment with linear filtering, and the same
shading code as the per-vertex actor (``glsl/relief_shade.glsl``) evaluated on
them: the picture follows the texture, not the triangles, so a close-up of a
coarse base shows no tessellation.

Styles and parameters are uniforms and lit-spheres, as for
:class:`~pvrelief.shading.shader.ReliefShading`, whose interface it keeps.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkRenderingCore import vtkTexture
from vtkmodules.vtkRenderingOpenGL2 import vtkOpenGLPolyDataMapper

from pvrelief import params
from pvrelief.shading import _glsl
from pvrelief.shading.litspheres import default_litspheres
from pvrelief.shading.normals import enhanced_shading_normal
from pvrelief.shading.shader import TEXTURE_NAMES, ReliefShading
from pvrelief.shading.styles import SHADER_DEFAULTS, effects
from pvrelief.shading.surface import support_length
from pvrelief.shading.texels import TEXELS_MASK, TEXELS_SHAPE, is_textured, texel_field_name

#: The samplers of glsl/textured_fs_normal.glsl.
TEXEL_TEXTURES = ("reliefTexelsA", "reliefTexelsB", "reliefTexelsC")

TEXTURED_REPLACEMENTS = (
    ("fragment", "//VTK::Normal::Dec", (), ("textured_fs_dec.glsl",)),
    ("fragment", "//VTK::TMap::Dec", (),
     ("litsphere.glsl", "features.glsl", "radiance_scaling.glsl", "accessibility.glsl", "radiance_sigma.glsl",
      "relief_shade.glsl")),
    ("fragment", "//VTK::Normal::Impl", (), ("textured_fs_normal.glsl",)),
    ("fragment", "//VTK::Light::Impl", ("relief_fs_base_color.glsl",), ("relief_fs_impl.glsl",)),
    ("fragment", "//VTK::TCoord::Impl", None, None),  # the textures are relief terms, not colours
)


def texel_images(dataset) -> list[np.ndarray]:
    """The three float32 RGBA images ``(rows, cols, 4)`` the shader reads (row 0 at the top), from the maps.

    Texels without data (mask 0) take the fall-backs of the per-vertex
    surface: the base normal's neighbour (+z), alpha 0, visibility 1,
    memberships ``(0, 1, 0)``, curvature 0. A map the dataset lacks takes its
    fall-back everywhere.
    """
    rows, cols = (int(v) for v in np.ravel(dataset.field_data[TEXELS_SHAPE]))
    n = rows * cols
    field = dataset.field_data

    def read(name, components, fallback):
        key = texel_field_name(name)
        if key in field:
            values = np.asarray(field[key], np.float64).reshape(n, -1)
            if values.shape[1] == components:
                return values
        return np.broadcast_to(np.asarray(fallback, np.float64), (n, components)).copy()

    mask = np.asarray(field[TEXELS_MASK]).ravel() if TEXELS_MASK in field else np.ones(n, np.uint8)
    up = (0.0, 0.0, 1.0)
    detail = read("relief_detail_normal", 3, up)
    base = read("relief_base_normal", 3, up)
    relief_normal = read("relief_normal", 3, up)
    shading = enhanced_shading_normal(detail, relief_normal, base)
    a = np.column_stack([detail, read("relief_alpha", 1, 0.0)])
    b = np.column_stack([shading, read("relief_visibility", 1, 1.0)])
    c = np.column_stack([read("relief_membership", 3, (0.0, 1.0, 0.0)), read("relief_curvature", 1, 0.0)])
    empty = mask == 0
    for image, fallback in ((a, (0, 0, 1, 0)), (b, (0, 0, 1, 1)), (c, (0, 1, 0, 0))):
        image[empty] = fallback
    return [image.astype(np.float32).reshape(rows, cols, 4) for image in (a, b, c)]


def textured_surface(dataset) -> pv.PolyData:
    """The drawn base of a textured relief: its triangles, ``TCoords``, ``Normals`` and ``relief_support_length``."""
    if not is_textured(dataset):
        raise ValueError("dataset is not a textured relief (no relief_texels_shape field array): make one with "
                         "pvrelief.displacement.analyze_texels")
    coords = dataset.point_data.active_texture_coordinates
    if coords is None and "TCoords" in dataset.point_data:
        coords = dataset.point_data["TCoords"]
    if coords is None:
        raise ValueError("dataset: a textured relief needs its texture coordinates (TCoords)")
    faces = (dataset if dataset.is_all_triangles else dataset.triangulate()).faces
    surface = pv.PolyData(np.asarray(dataset.points, np.float64), faces=faces)
    surface.point_data["TCoords"] = np.asarray(coords, np.float32)
    surface.point_data.active_texture_coordinates_name = "TCoords"
    normals = dataset.point_data["Normals"] if "Normals" in dataset.point_data else surface.point_normals
    surface.point_data["Normals"] = np.asarray(normals, np.float32)
    surface.point_data.active_normals_name = "Normals"
    surface.field_data["relief_support_length"] = np.array([support_length(dataset, surface.length)])
    return surface


def _vtk_image(rgba: np.ndarray) -> vtkImageData:
    """A ``vtkImageData`` of an ``(rows, cols, 4)`` float32 picture (row 0 at the top; VTK's row 0 is ``v = 0``)."""
    rows, cols, _ = rgba.shape
    image = vtkImageData()
    image.SetDimensions(cols, rows, 1)
    scalars = numpy_to_vtk(np.ascontiguousarray(rgba[::-1].reshape(-1, 4)), deep=True)
    scalars.SetName("texels")
    image.GetPointData().SetScalars(scalars)
    return image


class TexturedShading(ReliefShading):
    """The per-pixel relief shading of a VTK actor drawing a textured relief (a mix-in, as ``ReliefShading``)."""

    def __init__(self, dataset, *, style=params.STYLE, **relief_params):
        super(ReliefShading, self).__init__()  # the actor's own initialisation, not ReliefShading's
        mapper = vtkOpenGLPolyDataMapper()
        self.SetMapper(mapper)
        self._surface = textured_surface(dataset)
        self._source, self._deformation = dataset, None
        mapper.SetInputData(self._surface)
        mapper.ScalarVisibilityOff()
        self.GetProperty().SetInterpolationToPhong()
        self._replacement_count = _glsl.inject(self.GetShaderProperty(), TEXTURED_REPLACEMENTS)
        self._textures = []
        for name in TEXTURE_NAMES:
            texture = vtkTexture()
            texture.InterpolateOn()
            texture.EdgeClampOn()
            texture.RepeatOff()
            texture.MipmapOff()
            self._textures.append(texture)
            self.GetProperty().SetTexture(name, texture)
        self._texel_textures = []
        for name, image in zip(TEXEL_TEXTURES, texel_images(dataset)):
            texture = vtkTexture()
            texture.SetColorModeToDirectScalars()  # floats as they are, not through a colour map
            texture.InterpolateOn()
            texture.EdgeClampOn()
            texture.RepeatOff()
            texture.MipmapOff()
            texture.SetInputData(_vtk_image(image))
            self._texel_textures.append(texture)
            self.GetProperty().SetTexture(name, texture)
        self._params = {"style": params.STYLE, **SHADER_DEFAULTS}
        self._litspheres = {}
        litspheres = default_litspheres()
        litspheres.update(relief_params.pop("litspheres", None) or {})
        self.set_relief_params(style=style, litspheres=litspheres, **relief_params)

    @property
    def texel_shape(self) -> tuple[int, int]:
        """The texture maps' ``(rows, cols)``."""
        dims = self._texel_textures[0].GetInput().GetDimensions()
        return dims[1], dims[0]

    def deform(self, points) -> None:
        """Not for a textured relief: its normals are texture maps in the base's own coordinates."""
        raise TypeError("deform moves the base of a relief mesh drawn per vertex; a textured relief's normals are "
                        "texture maps in the coordinates of the base it was analysed on: analyse the moved base "
                        "again (pvrelief.displacement.analyze_texels)")

    def update_relief(self, dataset) -> None:
        """Draw new texture maps (e.g. combined with other parameters) of the same base and texture size."""
        surface = textured_surface(dataset)
        if surface.n_points != self._surface.n_points or surface.n_cells != self._surface.n_cells:
            raise ValueError(f"dataset must have the {self._surface.n_points} points and {self._surface.n_cells} "
                             f"faces of the drawn base, got {surface.n_points} and {surface.n_cells}")
        images = texel_images(dataset)
        if images[0].shape[:2] != self.texel_shape:
            raise ValueError(f"dataset: texture maps of {self.texel_shape[1]} x {self.texel_shape[0]} texels are "
                             f"drawn, got {images[0].shape[1]} x {images[0].shape[0]}")
        self._surface.points[:] = surface.points
        self._surface.point_data["Normals"][:] = surface.point_data["Normals"]
        self._surface.field_data["relief_support_length"] = surface.field_data["relief_support_length"]
        self._surface.Modified()
        for texture, image in zip(self._texel_textures, images):
            texture.SetInputData(_vtk_image(image))
        self._update_uniforms()

    def _update_uniforms(self) -> None:
        p = self._params
        on = effects(p["style"], lambda_=p["lambda_"], enhancement=p["enhancement"], reflectance=p["reflectance"],
                     normals=p["normals"])
        fragment = self.GetShaderProperty().GetFragmentCustomUniforms()
        fragment.SetUniformf("reliefEnhancedNormals", 1.0 if on["normals"] == "enhanced" else 0.0)
        fragment.SetUniformf("reliefLambda", on["lambda_"])
        fragment.SetUniformf("reliefEnhancement", on["enhancement"])
        fragment.SetUniformf("reliefSupportLength", float(self._surface.field_data["relief_support_length"][0]))
        fragment.SetUniformf("reliefLitSphereWeight", 1.0 if on["litsphere"] else 0.0)
        fragment.SetUniformf("reliefAccessibilityOn", 1.0 if on["accessibility"] else 0.0)
        fragment.SetUniformf("reliefRadianceScalingOn", 1.0 if on["radiance"] else 0.0)
        fragment.SetUniform3f("reliefBaseColor", p["base_color"])


def shading_class(dataset):
    """The shading mix-in that draws ``dataset``: :class:`TexturedShading` for a textured relief, else
    :class:`~pvrelief.shading.shader.ReliefShading`."""
    return TexturedShading if is_textured(dataset) else ReliefShading
