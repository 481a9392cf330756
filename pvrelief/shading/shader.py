"""The relief shading of an actor: the shader, uniforms and lit-sphere textures that read the relief arrays.

One shader serves every style. A style only sets uniforms (which effects are
on); parameters are uniforms or lit-sphere textures. So changing a style or a
parameter re-renders with the same compiled program: nothing in the mapper,
the property or the shader property that VTK watches for a rebuild changes.

:class:`ReliefShading` needs only a VTK actor, not PyVista's plotting: it
serves :class:`pvrelief.shading.ReliefActor` (a ``pyvista.Actor``) and the
command line's offscreen pictures (:mod:`pvrelief.shading.offscreen`), which
then do without importing ``pyvista.plotting`` (and Matplotlib with it).
"""

from __future__ import annotations

import weakref

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkImageData
from vtkmodules.vtkRenderingCore import vtkTexture
from vtkmodules.vtkRenderingOpenGL2 import vtkOpenGLPolyDataMapper, vtkShader

from pvrelief import arrays, params
from pvrelief._validate import check_choice
from pvrelief.shading import _glsl
from pvrelief.shading.litspheres import LITSPHERE_KEYS, default_litspheres, load_litsphere
from pvrelief.shading.styles import NORMALS, REFLECTANCES, SHADER_DEFAULTS, check_color, check_style, effects
from pvrelief.shading.surface import relief_surface

# relief array -> vertex attribute (declared by _glsl from the same table)
VERTEX_ATTRIBUTES = {array.name: array.attribute for array in arrays.SHADED}

# samplers of glsl/features.glsl: the four RGB lit-spheres packed into three RGBA textures
TEXTURE_NAMES = ("reliefLitSpheresA", "reliefLitSpheresB", "reliefLitSpheresC")

# The specular term of light i in VTK's lighting code for a light kit or directional lights, as VTK 9.7 writes it
# (a VTK that writes it otherwise keeps it: the same pixels, only slower).
SPECULAR_TERM = ("  sf = sign(df)*pow(max(1e-5, dot( reflect(lightDirectionVC{i}, normalVCVSOutput), "
                 "normalize(-vertexVC.xyz))), specularPower);\n  specular += (sf * lightColor{i});\n")
MAX_LIGHTS = 16  # the lights whose specular terms may be left out (those after them keep theirs)


class ReliefShading:
    """The relief shading of a VTK actor (a mix-in: the class it is mixed into is a ``vtkActor``).

    Draws a relief dataset's detailed surface with the relief shader. Change
    its style or parameters with :meth:`set_relief_params`; read them from
    :attr:`relief_params`. ``surface``: what :func:`~pvrelief.shading.surface.relief_surface`
    made of the dataset (or a piece of it), drawn as it is.
    """

    def __init__(self, dataset, *, style=params.STYLE, triangles=None, length=None, surface=None, **relief_params):
        super().__init__()
        mapper = vtkOpenGLPolyDataMapper()
        self.SetMapper(mapper)
        # a piece of a large mesh (triangles, length: see relief_surface), a surface already made from the dataset
        # (surface: e.g. a piece of another actor's, pvrelief.shading.surface.shared_pieces) or the whole surface
        self._surface = relief_surface(dataset, triangles=triangles, length=length) if surface is None else surface
        self._source = dataset  # what deform() moves
        self._deformation = None
        mapper.SetInputData(self._surface)
        mapper.ScalarVisibilityOff()
        for array, attribute in VERTEX_ATTRIBUTES.items():
            mapper.MapDataArrayToVertexAttribute(
                attribute, array, vtkDataObject.FIELD_ASSOCIATION_POINTS, -1
            )
        self.GetProperty().SetInterpolationToPhong()
        self._replacement_count = _glsl.inject(self.GetShaderProperty())
        leave_out_null_specular(self)

        self._textures = []
        for name in TEXTURE_NAMES:
            texture = vtkTexture()
            texture.InterpolateOn()
            texture.EdgeClampOn()
            texture.RepeatOff()
            texture.MipmapOff()
            self._textures.append(texture)
            self.GetProperty().SetTexture(name, texture)

        self._params = {"style": params.STYLE, **SHADER_DEFAULTS}
        self._litspheres = {}
        # Every uniform and texture must exist before the first render: set them all now.
        litspheres = default_litspheres()
        litspheres.update(relief_params.pop("litspheres", None) or {})
        self.set_relief_params(style=style, litspheres=litspheres, **relief_params)

    @property
    def relief_params(self) -> dict:
        """The current style and parameters (a copy; lit-spheres as arrays)."""
        return {**self._params, "litspheres": {k: v.copy() for k, v in self._litspheres.items()}}

    @property
    def relief_surface(self):
        """The drawn surface with the float32 relief arrays (do not resize it)."""
        if self._deformation is not None:
            self._deformation.carry_enhanced(self._surface)  # relief_normal of the last pose, when it was left out
        return self._surface

    @property
    def shader_replacement_count(self) -> int:
        """How many shader replacements the relief shading added."""
        return self._replacement_count

    def update_relief(self, dataset) -> None:
        """Draw new relief arrays (e.g. after ``combine`` with other parameters) on the same surface.

        The arrays and points are copied into the buffers of the drawn surface:
        the next render uploads them, with the same shader program.

        Parameters
        ----------
        dataset : pyvista.PolyData or pyvista.ImageData
            The dataset this actor was made from, or one with the same points
            and faces (new arrays).
        """
        surface = relief_surface(dataset)
        if surface.n_points != self._surface.n_points or surface.n_cells != self._surface.n_cells:
            raise ValueError(
                f"dataset must have the {self._surface.n_points} points and {self._surface.n_cells} faces "
                f"of the drawn surface, got {surface.n_points} and {surface.n_cells}"
            )
        self._surface.points[:] = surface.points
        for name in ("Normals", *VERTEX_ATTRIBUTES):
            self._surface.point_data[name][:] = surface.point_data[name]
        self._surface.field_data["relief_support_length"] = surface.field_data["relief_support_length"]
        self._surface.Modified()
        if self._deformation is not None:
            self._deformation.pending = None  # the surface is the dataset's again: no pose to catch up with
        self._update_uniforms()

    def deform(self, points) -> None:
        """Move the base of the drawn relief to ``points``, in place, without a new analysis.

        The drawn surface's points, detailed normals and enhanced normals are
        rewritten in their buffers, carried as :func:`pvrelief.deform` carries
        them (what does not depend on the points is computed at the first
        call); the next render uploads them with the same shader program. Call
        it once per frame of an animation, then ``plotter.render()``. While the
        style shades with the detailed normals, the enhanced ones are carried
        only when a style that uses them is chosen or :attr:`relief_surface`
        is read.

        Parameters
        ----------
        points : array_like, shape (n_points, 3)
            New positions of the base points of the dataset this actor was made
            from (a relief mesh: the same points, moved).

        Examples
        --------
        >>> import numpy as np
        >>> import pyvista as pv
        >>> import pvrelief
        >>> tablet = pvrelief.datasets.load_tablet(resolution=48)
        >>> relief = pvrelief.workflow.relief(tablet, scales=(9, 15), directions=4)
        >>> plotter = pv.Plotter(off_screen=True, window_size=(160, 120))
        >>> actor = pvrelief.add_relief(plotter, relief)
        >>> x, y, z = relief.points.T
        >>> for step in range(1, 4):                       # roll it up a little more each frame
        ...     radius = 300.0 / step
        ...     actor.deform(np.c_[(radius + z) * np.sin(x / radius), y, (radius + z) * np.cos(x / radius)])
        ...     image = plotter.screenshot(return_img=True)
        """
        if self._deformation is None:
            if not isinstance(self._source, pv.PolyData):
                raise TypeError(f"deform moves the base of a relief mesh; this actor draws a "
                                f"{type(self._source).__name__} (a height field's base is the plane of its grid)")
            self._deformation = _DrawnDeformation(self._source, self._surface)
        self._deformation.move(self._surface, points, enhanced=self._enhanced)

    def set_relief_params(self, **changes) -> None:
        """Change the style or parameters; the next render uses them, without a shader rebuild.

        Parameters
        ----------
        **changes
            Any of ``style``, ``litspheres``, ``lambda_``, ``enhancement``,
            ``base_color``, ``reflectance``, ``normals``
            (see :func:`pvrelief.add_relief`). Lit-sphere keys not given keep
            their current picture.
        """
        unknown = set(changes) - {"style", "litspheres", *SHADER_DEFAULTS}
        if unknown:
            raise TypeError(f"unknown relief parameter(s): {', '.join(sorted(unknown))}")
        new = dict(self._params)
        if "style" in changes:
            new["style"] = check_style(changes["style"])
        for name in ("lambda_", "enhancement"):
            if name in changes:
                new[name] = params.check_non_negative(changes[name], name)
        if "base_color" in changes:
            new["base_color"] = check_color(changes["base_color"])
        for name, choices in (("reflectance", REFLECTANCES), ("normals", NORMALS)):
            if name in changes:
                if changes[name] is not None:
                    check_choice(changes[name], name, choices)
                new[name] = changes[name]
        pictures = _check_litspheres(changes.get("litspheres"))  # validate all before changing anything

        self._params = new
        if pictures:
            self._litspheres.update(pictures)
            for texture, image in zip(self._textures, _packed_images(self._litspheres)):
                texture.SetInputData(image)
        self._update_uniforms()

    def _update_uniforms(self) -> None:
        p = self._params
        on = effects(p["style"], lambda_=p["lambda_"], enhancement=p["enhancement"], reflectance=p["reflectance"],
                     normals=p["normals"])
        self._enhanced = on["normals"] == "enhanced"
        if self._enhanced and self._deformation is not None:
            self._deformation.carry_enhanced(self._surface)
        length = float(self._surface.field_data["relief_support_length"][0])
        shader = self.GetShaderProperty()
        vertex = shader.GetVertexCustomUniforms()
        vertex.SetUniformf("reliefEnhancedNormals", 1.0 if on["normals"] == "enhanced" else 0.0)
        vertex.SetUniformf("reliefLambda", on["lambda_"])
        vertex.SetUniformf("reliefEnhancement", on["enhancement"])
        vertex.SetUniformf("reliefSupportLength", length)
        fragment = shader.GetFragmentCustomUniforms()
        fragment.SetUniformf("reliefLitSphereWeight", 1.0 if on["litsphere"] else 0.0)
        fragment.SetUniformf("reliefAccessibilityOn", 1.0 if on["accessibility"] else 0.0)
        fragment.SetUniformf("reliefRadianceScalingOn", 1.0 if on["radiance"] else 0.0)
        fragment.SetUniform3f("reliefBaseColor", p["base_color"])


class _DrawnDeformation:
    """The drawn surface's vectors, carried by a :class:`pvrelief.deform.Deformation` of its dataset."""

    _BASE, _DETAIL, _ENHANCED = "relief_base_normal", "drawn Normals", "drawn relief_normal"

    def __init__(self, dataset, surface):
        from pvrelief.deform import Deformation

        if "relief_base_normal" in dataset.point_data:
            base = dataset.point_data["relief_base_normal"]
        else:  # the normals relief_surface drew the detailed surface along
            base = pv.PolyData(np.asarray(dataset.points, np.float64), faces=surface.faces).point_normals
        vectors = {self._BASE: base, self._DETAIL: surface.point_data["Normals"],
                   self._ENHANCED: surface.point_data["relief_normal"]}
        self.deformation = Deformation(dataset, vectors=vectors)
        self.pending = None  # the frames whose enhanced normals are not drawn yet

    def move(self, surface, points, *, enhanced=True) -> None:
        """Draw the relief on base ``points``; the enhanced normals only if ``enhanced`` (else kept for later)."""
        deformation = self.deformation
        frames = deformation.frames(points)
        # Written straight into the drawn arrays (no temporaries, one rounding to float32), then marked modified:
        # only the modified arrays are uploaded again.
        base = deformation.vector(frames, self._BASE)
        deformation.detailed_points(frames, base, out=_values(surface.GetPoints().GetData()))
        deformation.vector(frames, self._DETAIL, out=_values(surface.GetPointData().GetArray("Normals")))
        # Left out, relief_normal is neither carried nor uploaded again (its array is not modified); the shader
        # mixes it in with a weight of 0, which gives the detailed normal whatever it holds.
        self.pending = frames
        if enhanced:
            self.carry_enhanced(surface)
        surface.Modified()

    def carry_enhanced(self, surface) -> None:
        """Bring ``relief_normal`` to the pose of the last :meth:`move`, if it was left out."""
        if self.pending is None:
            return
        frames, self.pending = self.pending, None
        self.deformation.vector(frames, self._ENHANCED, out=_values(surface.GetPointData().GetArray("relief_normal")))
        surface.Modified()


def _values(array):
    """The NumPy view of a VTK data array, marked modified for what is about to be written to it."""
    array.Modified()
    return vtk_to_numpy(array)


def leave_out_null_specular(actor) -> None:
    """Leave VTK's specular terms out of ``actor``'s program while its properties have no specular.

    Without specular (VTK's default and pvrelief's) each light's term, a
    ``pow`` per light and fragment, is multiplied by 0 and adds exactly 0: the
    pixels are the same without it, and a CPU renderer (llvmpipe) draws a
    frame faster. Checked before each render (the mapper's ``StartEvent``), so
    that giving the actor specular brings the terms back; a change of a
    property makes VTK rebuild the program anyway.
    """
    check = _NullSpecular(actor)
    check()
    actor.GetMapper().AddObserver("StartEvent", check)


class _NullSpecular:
    def __init__(self, actor):
        self._actor = weakref.ref(actor)  # the mapper holds this observer: no cycle through the actor
        self.left_out = False

    def __call__(self, *_):
        actor = self._actor()
        if actor is None:
            return
        back = actor.GetBackfaceProperty()
        leave_out = actor.GetProperty().GetSpecular() == 0 and (back is None or back.GetSpecular() == 0)
        if leave_out == self.left_out:
            return
        shader = actor.GetShaderProperty()
        for i in range(MAX_LIGHTS):
            if leave_out:  # after VTK's own substitution (replaceFirst False): VTK's code is there to edit
                shader.AddShaderReplacement(vtkShader.Fragment, SPECULAR_TERM.format(i=i), False, "", False)
            else:
                shader.ClearShaderReplacement(vtkShader.Fragment, SPECULAR_TERM.format(i=i), False)
        self.left_out = leave_out


def _check_litspheres(litspheres) -> dict:
    if litspheres is None:
        return {}
    if not isinstance(litspheres, dict):
        raise TypeError(f"litspheres must be a dict keyed by {', '.join(LITSPHERE_KEYS)}, "
                        f"got {type(litspheres).__name__}")
    unknown = set(litspheres) - set(LITSPHERE_KEYS)
    if unknown:
        raise ValueError(f"litspheres keys must be among {', '.join(LITSPHERE_KEYS)}, "
                         f"got {', '.join(map(repr, sorted(unknown)))}")
    defaults = None
    pictures = {}
    for key, source in litspheres.items():
        if source is None:
            defaults = defaults or default_litspheres()
            pictures[key] = defaults[key]
        else:
            pictures[key] = load_litsphere(source, f"litspheres[{key!r}]")
    return pictures


def _packed_images(litspheres: dict) -> list:
    """Three RGBA ``vtkImageData`` holding the four RGB lit-spheres, channel after channel.

    Pictures of different sizes are resampled to the largest one. Rows are
    flipped: a picture's row 0 is its top, VTK's row 0 is the bottom.
    """
    size = max(max(p.shape[:2]) for p in litspheres.values())
    channels = np.concatenate([_resample(litspheres[key], size) for key in LITSPHERE_KEYS], axis=2)
    rgba = (np.clip(channels[::-1], 0, 1) * 255.0 + 0.5).astype(np.uint8)
    images = []
    for i in range(3):
        image = vtkImageData()
        image.SetDimensions(size, size, 1)
        scalars = numpy_to_vtk(np.ascontiguousarray(rgba[:, :, 4 * i : 4 * i + 4].reshape(-1, 4)), deep=True)
        scalars.SetName("litspheres")
        image.GetPointData().SetScalars(scalars)
        images.append(image)
    return images


def _resample(picture: np.ndarray, size: int) -> np.ndarray:
    """Bilinear resampling of an ``(h, w, 3)`` picture to ``(size, size, 3)`` (pixel centres aligned)."""
    if picture.shape[:2] == (size, size):
        return picture
    from skimage.transform import resize

    return resize(picture, (size, size, picture.shape[2]), order=1, mode="edge", anti_aliasing=False,
                  preserve_range=True)
