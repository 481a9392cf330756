"""Offscreen pictures of a relief dataset with VTK alone: the picture of ``pvrelief render``.

The same picture as a ``pyvista.Plotter`` with :func:`pvrelief.add_relief`,
:func:`~pvrelief.shading.camera.set_camera` and
:func:`~pvrelief.shading.camera.set_light` (the tests compare their pixels):
the same actor shading (:class:`~pvrelief.shading.shader.ReliefShading`), the
same camera and light, PyVista's defaults for the rest (8 samples of
multisampling, its light kit when no light is given, the front buffer read
back). Without PyVista's plotting, a command that draws one picture does not
import it and Matplotlib (0.6-0.9 s of a one-shot command).
"""

from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkRenderingCore import vtkLight, vtkLightKit, vtkRenderer, vtkRenderWindow, vtkWindowToImageFilter
from vtkmodules.vtkRenderingOpenGL2 import vtkOpenGLActor

from pvrelief import params
from pvrelief.shading.camera import frame, light_direction, picture_size, view_vectors
from pvrelief.shading.shader import ReliefShading
from pvrelief.shading.surface import detailed_outline, piece_ranges
from pvrelief.shading.texels import is_textured
from pvrelief.shading.textured import TexturedShading

# PyVista's default (its theme's multi_samples): the edges are smoothed alike.
MULTI_SAMPLES = 8


class _ReliefActor(ReliefShading, vtkOpenGLActor):
    """The relief shading on a plain VTK actor."""


class _TexturedActor(TexturedShading, vtkOpenGLActor):
    """The per-pixel relief shading of a textured relief on a plain VTK actor."""


def relief_picture(dataset, *, size, style=params.STYLE, view="auto", light=None, background=(1.0, 1.0, 1.0),
                   transparent=False, grid=False, **shader_params) -> np.ndarray:
    """Render ``dataset`` offscreen in ``size`` (width, height) pixels; an RGB (RGBA if ``transparent``) uint8 array.

    ``size`` None: the long side :data:`~pvrelief.shading.camera.DEFAULT_LONG_SIDE`, the other after the object.
    Row 0 is the top. ``light`` is ``(azimuth, altitude)`` of one light fixed to
    the camera, or None for PyVista's light kit; ``background`` an RGB triple
    in [0, 1]; ``grid`` says that ``dataset`` is a height field (its ``auto``
    view looks down, north up); ``shader_params`` are those of
    :func:`pvrelief.add_relief`.
    """
    textured = is_textured(dataset)
    pieces = None if textured else piece_ranges(dataset)
    if pieces is None:
        actor = (_TexturedActor if textured else _ReliefActor)(dataset, style=style, **shader_params)
        outline = actor.relief_surface
    else:  # a large mesh: framed whole, drawn a piece at a time into the same picture
        actor = None
        outline = detailed_outline(dataset)
    points = outline.points
    side, up = view_vectors(view, outline, grid)
    if size is None:
        size = picture_size(points, side, up)
    window = vtkRenderWindow()
    try:
        window.SetOffScreenRendering(1)
        window.SetMultiSamples(MULTI_SAMPLES)
        window.SetSize(int(size[0]), int(size[1]))
        renderer = vtkRenderer()
        renderer.SetBackground(*background)
        window.AddRenderer(renderer)
        if actor is not None:
            renderer.AddActor(actor)
        if light is None:
            _add_light_kit(renderer)
        else:
            lamp = vtkLight()
            lamp.SetPosition(light_direction(light))
            lamp.SetFocalPoint(0.0, 0.0, 0.0)
            lamp.SetLightTypeToCameraLight()
            renderer.AddLight(lamp)
        framing, _ = frame(points, side, up, size)
        camera = renderer.GetActiveCamera()
        camera.SetParallelProjection(True)
        camera.SetPosition(framing["position"])
        camera.SetFocalPoint(framing["focal_point"])
        camera.SetViewUp(framing["up"])
        camera.SetParallelScale(framing["parallel_scale"])
        if actor is not None:
            renderer.ResetCameraClippingRange()
            window.Render()
        else:
            _render_pieces(window, renderer, dataset, pieces, outline, style=style, **shader_params)
        grab = vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.FixBoundaryOn()
        grab.ShouldRerenderOff()
        grab.ReadFrontBufferOn()  # the multisampled picture as VTK resolved it (as PyVista reads it)
        if transparent:
            grab.SetInputBufferTypeToRGBA()
        else:
            grab.SetInputBufferTypeToRGB()
        grab.Update()
        image = grab.GetOutput()
        width, height, _ = image.GetDimensions()
        pixels = vtk_to_numpy(image.GetPointData().GetScalars())
        return pixels.reshape(height, width, -1)[::-1].copy()
    finally:
        window.Finalize()


def _render_pieces(window, renderer, dataset, pieces, outline, **shader_params) -> None:
    """Draw ``dataset`` piece by piece (:func:`~pvrelief.shading.surface.piece_ranges`) into one picture.

    The camera's depth range is the whole surface's, and every piece after the
    first is drawn over the picture so far (the renderer does not erase): its
    depth test against the pieces before gives, sample for sample, the picture
    of the whole surface drawn at once, while the buffers of one piece only are
    held at a time.
    """
    renderer.ResetCameraClippingRange(outline.bounds)
    near_far = renderer.GetActiveCamera().GetClippingRange()
    length = outline.length
    try:
        for k, triangles in enumerate(pieces):
            actor = _ReliefActor(dataset, triangles=triangles, length=length, **shader_params)
            renderer.AddActor(actor)
            renderer.GetActiveCamera().SetClippingRange(near_far)
            renderer.SetErase(k == 0)
            window.Render()
            renderer.RemoveActor(actor)
            actor.ReleaseGraphicsResources(window)
            del actor
    finally:
        renderer.SetErase(True)


def _add_light_kit(renderer) -> None:
    """VTK's light kit, its colours in 8 bits per channel as PyVista's copy of it has them."""
    vtkLightKit().AddLightsToRenderer(renderer)
    lights = renderer.GetLights()
    lights.InitTraversal()
    for _ in range(lights.GetNumberOfItems()):
        light = lights.GetNextItem()
        for name in ("AmbientColor", "DiffuseColor", "SpecularColor"):
            colour = np.round(np.array(getattr(light, "Get" + name)()) * 255.0) / 255.0
            getattr(light, "Set" + name)(*colour)
