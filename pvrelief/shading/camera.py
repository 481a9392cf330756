"""The one first-look camera of every picture: ``pvrelief render``, ``screenshot``, ``plot`` and the viewer.

A height field, or a mesh much thinner along one axis than the others, is seen
face on; a bulky mesh (a bust) from the front, standing on its longest axis.
The named views look along an axis or diagonally; every view is a parallel
projection framing the whole surface tightly.
"""

from __future__ import annotations

import warnings

import numpy as np

from pvrelief import params

#: The named views: ``auto`` (see :func:`view_vectors`), along an axis, or diagonally (``iso``).
VIEWS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z", "iso")
#: The longer side of a picture whose size is not given; the other follows the object.
DEFAULT_LONG_SIDE = 1200
# A mesh whose thinnest extent is below this fraction of the middle one is a
# slab (a tablet, a terrain patch) and is seen face on.
FLAT_RATIO = 0.35
# Room around the object, as a factor on its extent.
MARGIN = 1.04


def auto_view(surface, grid: bool = False):
    """(camera side, up axis) as unit vectors for a first look at ``surface``.

    A height field, or a mesh much thinner along one axis than the others, is
    seen face on, from the side its normals point to, with the longer side
    across the picture. A bulky mesh (a bust, a statue) stands on its longest
    axis and is seen along the middle one, from the side that carries the
    more relief detail (:func:`_detail_towards`): the face of a bust or a
    gargoyle rather than its smooth back or its wide wings.
    """
    if grid:
        return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    lo, hi = np.array(surface.bounds).reshape(3, 2).T
    extent = hi - lo
    thin, middle, longest = np.argsort(extent, kind="stable")
    axes = np.eye(3)
    if extent[thin] < FLAT_RATIO * extent[middle]:
        _, area_normal, _ = _area_sums(surface)
        side = np.sign(area_normal[thin]) or 1.0
        return side * axes[thin], axes[middle]
    sides = [-axes[middle], axes[middle]]  # a statue's front and back (its sides are narrower)
    detail = _detail_towards(surface, sides)
    return sides[int(np.argmax(detail))], axes[longest]


def _detail_towards(surface, sides) -> np.ndarray:
    """How much relief detail faces each of ``sides``: the sum over the faces of their area, times how far their
    normal departs from their corners' vertex normals (a fold, a groove, a curl: 0 on a smooth surface,
    whatever its size), times how squarely they face that side."""
    mesh = surface if surface.is_all_triangles else surface.triangulate()
    from pvrelief._mesh import face_normals, vertex_sums

    points = np.asarray(mesh.points)
    faces = np.asarray(mesh.regular_faces)
    if not len(faces):
        return np.zeros(len(sides))
    vertex = vertex_sums(points, faces)  # the area-weighted vertex normals, unnormalised
    vertex /= np.maximum(np.linalg.norm(vertex, axis=1), 1e-300)[:, None]
    detail = np.zeros(len(sides))
    for first in range(0, len(faces), _BLOCK):  # in blocks of faces: small temporaries
        block = faces[first:first + _BLOCK]
        doubled = face_normals(points, block)
        area = 0.5 * np.linalg.norm(doubled, axis=1)
        unit = doubled / np.maximum(2 * area, 1e-300)[:, None]
        bend = sum(np.linalg.norm(unit - vertex[block[:, k]], axis=1) for k in range(3)) / 3
        weight = area * bend
        detail += [weight @ np.clip(unit @ side, 0.0, None) for side in sides]
    return detail


# Faces per block of the sums over faces.
_BLOCK = 1 << 18


def _area_sums(surface):
    """The surface's area, and the sums over its faces of area times unit normal and times centre."""
    if surface.is_all_triangles:  # NumPy: several times quicker than VTK's cell filters
        from pvrelief._mesh import face_normals

        points = np.asarray(surface.points)
        faces = np.asarray(surface.regular_faces)
        total, normal, centre = 0.0, np.zeros(3), np.zeros(3)
        for first in range(0, len(faces), _BLOCK):  # in blocks of faces: small temporaries
            block = faces[first:first + _BLOCK]
            doubled = face_normals(points, block)  # twice the area times the unit normal
            area = 0.5 * np.sqrt(np.einsum("ij,ij->i", doubled, doubled))
            centres = (np.take(points, block[:, 0], axis=0).astype(np.float64) + points[block[:, 1]]
                       + points[block[:, 2]]) / 3.0
            total, normal, centre = total + area.sum(), normal + 0.5 * doubled.sum(axis=0), centre + area @ centres
        return total, normal, centre
    area = np.abs(np.asarray(surface.compute_cell_sizes(length=False, volume=False)["Area"]))
    normals = np.asarray(surface.cell_normals)
    centres = np.asarray(surface.cell_centers().points)
    return area.sum(), area @ normals, area @ centres


def view_vectors(view, surface, grid: bool = False):
    """(camera side, up) unit vectors of a named view (one of :data:`VIEWS`) of ``surface``.

    ``iso`` looks diagonally down onto the side that ``auto`` shows, with
    ``auto``'s up; ``+x`` ... ``-z`` look from that side of the axis, up ``z``
    (``y`` when looking along ``z``, as for scans and maps).
    """
    from pvrelief._validate import check_choice

    check_choice(view, "view", VIEWS)
    if view in ("auto", "iso"):
        side, up = auto_view(surface, grid)
        if view == "auto":
            return side, up
        right = np.cross(up, side)
        side = side + 0.6 * up + 0.6 * right
        return side / np.linalg.norm(side), up
    axis = "xyz".index(view[1])
    side = np.zeros(3)
    side[axis] = 1.0 if view[0] == "+" else -1.0
    return side, np.eye(3)[2 if axis != 2 else 1]


def frame(points, side, up, size=None):
    """Parallel camera fitting ``points`` seen from ``side``; the picture size follows the object if ``size`` is None.

    Returns ``(camera, size)``: a dict of ``position``, ``focal_point``, ``up``
    and ``parallel_scale``, and the ``(width, height)`` in pixels.
    """
    points = np.asarray(points, dtype=np.float64)
    side = np.asarray(side, dtype=np.float64)
    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    up = np.cross(side, right)
    u, v, w = points @ right, points @ up, points @ side
    width, height = np.ptp(u), np.ptp(v)
    ratio = max(width, height) / max(min(width, height), 1e-300)
    if ratio > 20:
        warnings.warn(f"the surface is {ratio:,.0f} times longer than wide: the picture shows a thin strip "
                      "(try another view or picture size)", stacklevel=2)
    if size is None:
        aspect = float(np.clip(width / max(height, 1e-300), 0.5, 2.0))
        size = (DEFAULT_LONG_SIDE, round(DEFAULT_LONG_SIDE / aspect)) if aspect >= 1 else (
            round(DEFAULT_LONG_SIDE * aspect), DEFAULT_LONG_SIDE)
    centre = (
        0.5 * (u.min() + u.max()) * right + 0.5 * (v.min() + v.max()) * up + 0.5 * (w.min() + w.max()) * side
    )
    depth = max(np.ptp(w), width, height, 1e-12)
    scale = 0.5 * MARGIN * max(height, width * size[1] / size[0])
    camera = {
        "position": centre + 2.0 * depth * side,
        "focal_point": centre,
        "up": up,
        "parallel_scale": scale,
    }
    return camera, tuple(int(s) for s in size)


def set_camera(plotter, surface, view="auto", *, grid: bool = False, vectors=None) -> None:
    """Point ``plotter``'s camera at ``surface`` from a named view, framed tightly (parallel projection).

    Parameters
    ----------
    plotter : pyvista.Plotter
        Its active renderer (subplot) and window size set the framing.
    surface : pyvista.PolyData
        The drawn surface (``pvrelief.shading`` draws the detailed one).
    view : str, default: "auto"
        One of :data:`VIEWS`.
    grid : bool, default: False
        ``surface`` is a height field: ``auto`` looks down onto it, north up.
    vectors : tuple, optional
        ``(side, up)``, :func:`view_vectors` of ``view`` and ``surface`` found
        before (the ``auto`` view of a large scan weighs its every face).

    Examples
    --------
    >>> import pyvista as pv
    >>> from pvrelief.shading.camera import set_camera
    >>> plotter = pv.Plotter(off_screen=True, window_size=(200, 100))
    >>> _ = plotter.add_mesh(pv.Plane(i_size=2, j_size=1))
    >>> set_camera(plotter, pv.Plane(i_size=2, j_size=1))
    >>> round(plotter.camera.parallel_scale, 2)
    0.52
    """
    side, up = view_vectors(view, surface, grid) if vectors is None else vectors
    # The active renderer's share of the window (a subplot is a part of it).
    x0, y0, x1, y1 = plotter.renderer.GetViewport()
    width, height = plotter.window_size
    size = (max(1, round(width * (x1 - x0))), max(1, round(height * (y1 - y0))))
    apply_camera(plotter, frame(surface.points, side, up, size)[0])


def apply_camera(plotter, camera) -> None:
    """Point ``plotter``'s camera as :func:`frame` says (``position``, ``focal_point``, ``up``, ``parallel_scale``)."""
    plotter.enable_parallel_projection()
    plotter.camera.position = camera["position"]
    plotter.camera.focal_point = camera["focal_point"]
    plotter.camera.up = camera["up"]
    plotter.camera.parallel_scale = camera["parallel_scale"]
    plotter.reset_camera_clipping_range()


def picture_size(points, side, up) -> tuple:
    """The (width, height) of a picture of ``points`` seen from ``side``, its size not given: the object's aspect."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a thin strip: the camera's framing warns of it, once
        return frame(points, side, up)[1]


#: The light of every picture (:data:`pvrelief.params.LIGHT`), as in cartographic hill shading: azimuth in
#: degrees clockwise from the picture's up (north for a map seen from above), altitude above its plane.
LIGHT = params.LIGHT


def set_light(plotter, light=LIGHT) -> None:
    """Light ``plotter`` with one directional light fixed to the camera, from ``(azimuth, altitude)``.

    The light moves with the camera, so that a picture is lit from its upper
    left whatever the view; ``None`` keeps the plotter's own lights.

    Examples
    --------
    >>> import pyvista as pv
    >>> from pvrelief.shading.camera import set_light
    >>> plotter = pv.Plotter(off_screen=True)
    >>> set_light(plotter, (315, 45))
    >>> len(plotter.renderer.lights)
    1
    """
    if light is None:
        return
    import pyvista as pv

    towards = light_direction(light)
    plotter.remove_all_lights()
    plotter.add_light(pv.Light(position=towards, focal_point=(0, 0, 0), light_type="camera light"))


def light_direction(light) -> tuple:
    """The unit vector towards the light ``(azimuth, altitude)`` in camera coordinates (x right, y up, z out)."""
    azimuth, altitude = params.check_light(light)
    az, alt = np.radians(azimuth), np.radians(altitude)
    return (np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt))
