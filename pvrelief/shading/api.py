"""Public entry points of illustrative relief shading: add_relief, set_relief_params, screenshot, plot."""

from __future__ import annotations

import pyvista as pv

from pvrelief import params
from pvrelief.safeio import atomic_output
from pvrelief.shading._actor import ReliefActor, TexturedReliefActor, relief_actor
from pvrelief.shading.camera import VIEWS, set_camera, set_light
from pvrelief.shading.picture import check_picture_path, picture, save_picture
from pvrelief.shading.styles import check_style
from pvrelief.shading.surface import check_dataset, ensure_combined, is_height_field


def add_relief(plotter, dataset, *, style=params.STYLE, name=None, reset_camera=None, **shader_params) -> ReliefActor:
    """Add a relief dataset to a plotter, drawn with illustrative shading.

    A mesh is drawn as its detailed surface ``b + relief_height * relief_base_normal``,
    a height field as the grid warped by ``relief_height`` (plus
    ``relief_base_height`` when present), shaded with ``relief_detail_normal``.
    A dataset that lacks the combined arrays (``relief_membership``,
    ``relief_alpha``, ``relief_visibility``, ``relief_curvature``,
    ``relief_normal``) is analysed and combined with default parameters first
    (:func:`pvrelief.workflow.relief`), except for ``style="plain"``. The dataset itself is never modified.

    Parameters
    ----------
    plotter : pyvista.Plotter
        The plotter; its lights and camera are used.
    dataset : pyvista.PolyData or pyvista.ImageData
        A relief mesh or a height field (see the README's input contract).
    style : str, default: "combined"
        One of :data:`pvrelief.shading.styles.STYLES`.
        ``"features"``: lit-spheres blended by the memberships, faded to the base
        lit-sphere where ``relief_alpha`` is 0 (paper 5.3; alpha is clamped to 1 here);
        ``"accessibility"``: Lambertian shading less the occluded share ``1 - relief_visibility ** lambda_``
        of an ambient light of ``base_color`` (5.2; with lit-spheres, as in ``"combined"``, the colour
        is multiplied by ``relief_visibility ** lambda_``, the paper's formula);
        ``"radiance_scaling"``: Lambertian shading warped by ``relief_curvature`` (5.4);
        ``"enhanced_normals"``: Lambertian shading with ``relief_normal`` (5.1);
        ``"combined"``: features, accessibility and radiance scaling together;
        ``"plain"``: Lambertian shading with the detailed normals, for comparison.
    name : str, optional
        The actor's name in the plotter.
    reset_camera : bool, optional
        Reset the camera after adding the actor (PyVista's default when ``None``).
    **params
        litspheres : dict, optional
            Pictures keyed by ``"convex"``, ``"inflection"``, ``"concave"``, ``"base"``:
            an image path or an ``(h, w, 3)`` array each; missing keys take the
            package's defaults (:func:`pvrelief.shading.default_litspheres`).
        lambda_ : float, default: 4.0
            Exponent of the visibility (accessibility and combined styles).
        enhancement : float, default: 1.0
            Strength of radiance scaling, ``sigma = tanh(-enhancement * C * L)``
            with ``C`` = ``relief_curvature`` (negative on convexities, so that
            ``sigma > 0`` there) and ``L = mean((N_j - 1) dt)`` the mean support
            of the analysis, so that the picture does not depend on the model's
            size (radiance_scaling, combined).
        base_color : color, default: (0.86, 0.86, 0.84)
            Colour of Lambertian shading.
        reflectance : {"lambert", "litsphere"}, optional
            Override the style's base reflectance, e.g. radiance scaling over lit-spheres.
        normals : {"detail", "enhanced"}, optional
            Override the style's shading normals.

    Returns
    -------
    ReliefActor
        The actor (a ``pyvista.Actor``). ``actor.set_relief_params(**params)``
        or :func:`pvrelief.set_relief_params` changes the style and parameters
        without rebuilding the shader or re-running the analysis.

    Examples
    --------
    >>> import numpy as np
    >>> import pyvista as pv
    >>> import pvrelief
    >>> x, y = np.meshgrid(np.linspace(0, 4, 64), np.linspace(0, 4, 64))
    >>> grid = pvrelief.height_field(0.1 * np.sin(2 * np.pi * x), spacing=4 / 63)
    >>> plotter = pv.Plotter(off_screen=True, window_size=(200, 200))
    >>> actor = pvrelief.add_relief(plotter, grid, style="plain")
    >>> actor.set_relief_params(base_color="tan")
    >>> image = plotter.screenshot(return_img=True)
    """
    if not isinstance(plotter, pv.BasePlotter):
        raise TypeError(f"plotter must be a pyvista.Plotter, got {type(plotter).__name__}")
    check_style(style)
    if style != "plain":
        dataset = ensure_combined(dataset)
    actor = relief_actor(dataset, style=style, **shader_params)
    plotter.add_actor(actor, name=name, reset_camera=bool(reset_camera) if reset_camera is not None else False)
    if reset_camera is None and not plotter.camera_set:
        plotter.reset_camera(render=False)
    return actor


def set_relief_params(actor, **changes) -> None:
    """Change the style or parameters of an actor made by :func:`add_relief`.

    The next render uses them with the same compiled shader: parameters are
    uniforms and lit-sphere textures.

    Parameters
    ----------
    actor : ReliefActor
        The actor returned by :func:`add_relief`.
    **changes
        ``style``, ``litspheres`` (only the given keys change), ``lambda_``,
        ``enhancement``, ``base_color``, ``reflectance``, ``normals``.

    Examples
    --------
    >>> import numpy as np
    >>> import pyvista as pv
    >>> import pvrelief
    >>> grid = pvrelief.height_field(np.zeros((8, 8)))
    >>> plotter = pv.Plotter(off_screen=True)
    >>> actor = pvrelief.add_relief(plotter, grid, style="plain")
    >>> pvrelief.set_relief_params(actor, base_color="white")
    """
    if not isinstance(actor, (ReliefActor, TexturedReliefActor)):
        raise TypeError(f"actor must be an actor made by pvrelief.add_relief, got {type(actor).__name__}")
    actor.set_relief_params(**changes)


def screenshot(dataset, path=None, *, style=params.STYLE, window_size=(800, 600), camera="auto", light=None,
               background="white", **shader_params):
    """Render a relief dataset offscreen and save the picture.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A relief mesh or height field (see :func:`add_relief`).
    path : str or os.PathLike, optional
        Where to write the picture (PNG, JPEG, ...), through a temporary file
        renamed when complete. ``None``: only return it.
    style : str, default: "combined"
        The style (see :func:`add_relief`).
    window_size : tuple of int, default: (800, 600)
        Width and height in pixels, each from 1 to :data:`pvrelief.params.MAX_PICTURE_SIDE`.
    camera : str, list or pyvista.Camera, default: "auto"
        A named view of :data:`pvrelief.shading.camera.VIEWS` (``"auto"``: a
        slab or height field face on, a bust from the front, framed tightly, as
        ``pvrelief render`` does), anything else that ``Plotter.camera_position``
        accepts (``"xy"``, ``[position, focal_point, view_up]``), a
        ``pyvista.Camera``, or ``None`` for PyVista's default view.
    light : tuple of float, optional
        One directional light fixed to the camera, ``(azimuth, altitude)`` in
        degrees (azimuth clockwise from the picture's up), as ``pvrelief render
        --light``, e.g. ``(315, 45)`` for a hillshade. ``None``: PyVista's light kit.
    background : color, default: "white"
        Background colour.
    **shader_params
        Shading parameters (see :func:`add_relief`).

    Returns
    -------
    numpy.ndarray
        The picture, ``(height, width, 3)`` uint8.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> grid = pvrelief.height_field(np.zeros((16, 16)))
    >>> image = pvrelief.screenshot(grid, style="plain", window_size=(64, 48), camera="xy")
    >>> image.shape
    (48, 64, 3)
    """
    window_size = params.check_picture_size(window_size, "window_size")
    check_dataset(dataset)  # these fail before anything is drawn
    if path is not None:
        check_picture_path(path)
    _check_camera(camera, "camera")
    if isinstance(camera, str) and camera in VIEWS:  # the picture of `pvrelief render`
        image = picture(dataset, style=style, size=window_size, view=camera, light=light, background=background,
                        **shader_params)[..., :3]
        if path is not None:
            save_picture(image, path)
        return image
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    try:
        plotter.background_color = background
        actor = add_relief(plotter, dataset, style=style, **shader_params)
        _point_camera(plotter, actor, dataset, camera)
        set_light(plotter, light)
        if path is None:
            return plotter.screenshot(None, return_img=True)
        with atomic_output(path) as partial:  # no truncated picture if interrupted
            return plotter.screenshot(str(partial), return_img=True)
    finally:
        plotter.close()


def plot(dataset, *, style=params.STYLE, window_size=None, off_screen=None, screenshot=None, cpos="auto", light=None,
         **shader_params):
    """Show a relief dataset in a new plotter window; see :func:`add_relief` for ``style`` and ``params``.

    ``cpos`` is the first view, as ``camera`` of :func:`screenshot` (default: ``"auto"``).

    Returns what ``pyvista.Plotter.show`` returns.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> grid = pvrelief.height_field(np.zeros((16, 16)))
    >>> _ = grid.relief.plot(style="plain", off_screen=True)
    """
    if window_size is not None:
        window_size = list(params.check_picture_size(window_size, "window_size"))
    _check_camera(cpos, "cpos")
    plotter = pv.Plotter(window_size=window_size, off_screen=off_screen)
    actor = add_relief(plotter, dataset, style=style, **shader_params)
    _point_camera(plotter, actor, dataset, cpos)
    set_light(plotter, light)
    return plotter.show(screenshot=screenshot)


#: The named views of ``Plotter.camera_position``, which a camera name other than pvrelief's is passed to.
_PYVISTA_VIEWS = ("xy", "xz", "yz", "yx", "zx", "zy", "iso")


def _check_camera(camera, name) -> None:
    if isinstance(camera, str) and camera not in VIEWS and camera not in _PYVISTA_VIEWS:
        raise ValueError(f"{name} must be one of {', '.join(VIEWS)} (pvrelief's views), one of "
                         f"{', '.join(v for v in _PYVISTA_VIEWS if v not in VIEWS)} (PyVista's), a camera position "
                         f"or a pyvista.Camera, got {camera!r}")


def _point_camera(plotter, actor, dataset, camera):
    if isinstance(camera, str) and camera in VIEWS:
        set_camera(plotter, actor.relief_surface, camera, grid=is_height_field(dataset))
    elif isinstance(camera, pv.Camera):
        plotter.camera = camera
    elif camera is not None:
        plotter.camera_position = camera
