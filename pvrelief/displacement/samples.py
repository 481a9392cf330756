"""Built-in textured samples: a cube-mapped sphere with a displacement map over an atlas of six charts, a plane.

Made on the fly (no download), for the example, the README and the tests:
:func:`load_displaced_sphere` gives a base mesh as VTK's OBJ reader would
(points split along the atlas' seams) and its displacement image, whose texels
hold a relief defined on the sphere (:func:`sphere_relief`), so that the same
surface can be built at any density to check the analysis per texel.

Examples
--------
>>> from pvrelief.displacement.samples import load_displaced_sphere
>>> base, image = load_displaced_sphere(quads=4, chart=16)
>>> base.n_cells, image.shape
(192, (40, 60))
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

#: The six faces of the cube: the axis each looks along and its two in-face axes (a right-handed frame).
_FACES = (((0, 1.0), (1, 2)), ((0, -1.0), (2, 1)), ((1, 1.0), (2, 0)), ((1, -1.0), (0, 2)), ((2, 1.0), (0, 1)),
          ((2, -1.0), (1, 0)))


def sphere_relief(points, *, frequency=9.0) -> np.ndarray:
    """A relief on the unit sphere, in ``[-1, 1]``: ridges and dimples of about ``2 pi / frequency`` across.

    ``points`` ``(..., 3)`` are projected on the sphere first, so the value is a
    function of the direction only.
    """
    p = np.asarray(points, np.float64)
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    ridges = np.sin(frequency * x) * np.sin(frequency * y) * np.cos(frequency * z)
    dimple = np.exp(-(np.sum((p - np.array([0.36, 0.48, 0.8])) ** 2, axis=-1)) / 0.02)
    return np.clip(0.8 * ridges - 0.6 * dimple, -1.0, 1.0)


def _chart_origin(face, chart, margin):
    column, row = face % 3, face // 3
    return column * (chart + 2 * margin) + margin, row * (chart + 2 * margin) + margin


def load_displaced_sphere(*, quads=8, chart=64, margin=None, frequency=9.0):
    """A unit sphere (a cube of ``quads`` x ``quads`` quads a face, projected) and its displacement map.

    Each face is a chart of ``chart`` x ``chart`` texels in an atlas of 3 x 2
    charts (``margin`` texels of gutter around each, default ``chart // 8``;
    neighbouring faces are not neighbours in the atlas, so every edge of the
    cube is a seam). Returns ``(base, values)``: ``base`` a ``pyvista.PolyData``
    with ``TCoords``, its points split along the seams; ``values`` the map
    ``(rows, cols)`` in ``[0, 1]`` around a mid-level of 0.5, the
    :func:`sphere_relief` of each texel's point of the cube, gutter included.
    """
    margin = chart // 8 if margin is None else margin
    width, height = 3 * (chart + 2 * margin), 2 * (chart + 2 * margin)
    s = np.linspace(-1.0, 1.0, quads + 1)
    points, uvs, faces = [], [], []
    for face, ((axis, sign), (a, b)) in enumerate(_FACES):
        grid_a, grid_b = np.meshgrid(s, s, indexing="xy")
        cube = np.zeros(grid_a.shape + (3,))
        cube[..., axis] = sign
        cube[..., a] = grid_a
        cube[..., b] = grid_b
        on_sphere = cube / np.linalg.norm(cube, axis=-1, keepdims=True)
        col0, row0 = _chart_origin(face, chart, margin)
        u = (col0 + (grid_a + 1) / 2 * chart) / width
        v = 1.0 - (row0 + (1 - grid_b) / 2 * chart) / height  # the chart's top is the face's +b side
        first = sum(len(p) for p in points)
        points.append(on_sphere.reshape(-1, 3))
        uvs.append(np.stack([u, v], axis=-1).reshape(-1, 2))
        index = first + np.arange((quads + 1) ** 2).reshape(quads + 1, quads + 1)
        q00, q10, q01, q11 = index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]
        winding = [q00, q10, q11, q00, q11, q01] if sign * _handedness(axis, a, b) > 0 else \
            [q00, q11, q10, q00, q01, q11]
        faces.append(np.stack([w.ravel() for w in winding[:3]], 1))
        faces.append(np.stack([w.ravel() for w in winding[3:]], 1))
    base = pv.PolyData.from_regular_faces(np.concatenate(points), np.concatenate(faces))
    base.point_data["TCoords"] = np.concatenate(uvs).astype(np.float32)
    base.point_data.active_texture_coordinates_name = "TCoords"
    return base, _sphere_map(width, height, chart, margin, frequency)


def _handedness(axis, a, b) -> float:
    e = np.eye(3)
    return float(np.dot(np.cross(e[a], e[b]), e[axis]))


def _sphere_map(width, height, chart, margin, frequency):
    """The texels of the atlas: each chart's texel centres on its face of the cube (beyond it in the gutter)."""
    values = np.full((height, width), 0.5)
    rows, cols = np.mgrid[0:height, 0:width] + 0.5
    for face, ((axis, sign), (a, b)) in enumerate(_FACES):
        col0, row0 = _chart_origin(face, chart, margin)
        ga = (cols - col0) / chart * 2 - 1
        gb = 1 - (rows - row0) / chart * 2
        here = (np.abs(ga) <= 1 + 2 * margin / chart) & (np.abs(gb) <= 1 + 2 * margin / chart)
        cube = np.zeros(rows.shape + (3,))
        cube[..., axis] = sign
        cube[..., a] = np.clip(ga, -1, 1)
        cube[..., b] = np.clip(gb, -1, 1)
        values[here] = 0.5 + 0.5 * sphere_relief(cube[here], frequency=frequency)
    return values


def load_textured_plane(*, size=1.0, quads=3):
    """A square plane ``[0, size]^2`` in ``z = 0`` of ``quads`` x ``quads`` quads (two triangles each), with
    ``TCoords`` ``(x, y) / size``."""
    plane = pv.Plane(center=(size / 2, size / 2, 0), i_size=size, j_size=size, i_resolution=quads,
                     j_resolution=quads).triangulate()
    out = pv.PolyData(plane.points, faces=plane.faces)
    out.point_data["TCoords"] = (np.asarray(plane.points)[:, :2] / size).astype(np.float64)
    out.point_data.active_texture_coordinates_name = "TCoords"
    return out


def load_inscribed_column(*, texels_per_cm=6.4, segments=32, rings=4):
    """A column (a drum 120 cm round and 40 cm high) with the built-in tablet's inscription carved into its front.

    The base is a coarse cylinder of ``segments`` x ``rings`` quads with
    texture coordinates ``u`` around (a seam at the back, where ``u`` is 0 and
    1) and ``v`` up; the displacement map holds the relief of
    :func:`pvrelief.datasets.load_tablet` (``"SPQR"``, in centimetres) in the
    middle half of ``u``, flat stone elsewhere: a float map to read with
    ``midlevel=0`` and ``strength=1`` (its values are the heights, in cm).
    Returns ``(base, values)``, ``values`` of ``40 * texels_per_cm`` rows.
    """
    from pvrelief.datasets import TABLET_HEIGHT, TABLET_WIDTH, load_tablet

    circumference, height = 2 * TABLET_WIDTH, 40.0
    cols, rows = int(round(circumference * texels_per_cm)), int(round(height * texels_per_cm))
    nx, ny = int(round(TABLET_WIDTH * texels_per_cm)), int(round(TABLET_HEIGHT * texels_per_cm))
    tablet = load_tablet(resolution=(nx, ny))
    relief = np.asarray(tablet["relief_height"]).reshape(ny, nx)[::-1]  # row 0 at the top
    values = np.zeros((rows, cols))
    top, left = (rows - ny) // 2, (cols - nx) // 2
    values[top:top + ny, left:left + nx] = relief
    radius = circumference / (2 * np.pi)
    u = np.linspace(0.0, 1.0, segments + 1)
    v = np.linspace(0.0, 1.0, rings + 1)
    uu, vv = np.meshgrid(u, v)
    angle = 2 * np.pi * (uu - 0.5)  # u = 0.5 faces +z, the seam at the back
    points = np.stack([radius * np.sin(angle), height * (vv - 0.5), radius * np.cos(angle)], axis=-1)
    points[:, -1] = points[:, 0]  # the seam: both sides at exactly the same positions
    index = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    q00, q10, q01, q11 = index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]
    faces = np.concatenate([np.stack([q00.ravel(), q10.ravel(), q11.ravel()], 1),
                            np.stack([q00.ravel(), q11.ravel(), q01.ravel()], 1)])
    base = pv.PolyData.from_regular_faces(points.reshape(-1, 3), faces)
    base.point_data["TCoords"] = np.stack([uu.ravel(), vv.ravel()], axis=1)
    base.point_data.active_texture_coordinates_name = "TCoords"
    return base, values
