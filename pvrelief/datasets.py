"""Built-in samples: a procedurally engraved stone tablet and matplotlib's Jacksboro DEM.

Both are made on the fly from what the dependencies already ship: nothing is
downloaded and no file is read from the repository.
"""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np
import pyvista as pv

# The tablet, in centimetres: a 60 x 30 cm slab whose front face is bent
# about the vertical axis (sagitta 3 cm), like a stele cut from a drum.
TABLET_WIDTH = 60.0
TABLET_HEIGHT = 30.0
TABLET_RADIUS = 150.0
# Few, large letters: they span enough vertices to read at all three default scales.
DEFAULT_TEXT = "SPQR"

# Groove walls rise 0.8 cm per cm from the stroke's centre line (a V cut),
# capped so that broad strokes keep a plausible depth.
GROOVE_SLOPE = 0.8
GROOVE_MAX_DEPTH = 1.0
# The cut runs this far outside the font's outline: chiselled strokes are
# broader than the font's, and a groove must span several vertices.
GROOVE_WIDENING = 0.2

_SUPERSAMPLE = 2  # glyphs are rasterised on a grid this much finer than the mesh


def _check_resolution(resolution) -> tuple[int, int]:
    if isinstance(resolution, numbers.Integral) and not isinstance(resolution, bool):
        nx = int(resolution)
        pair = (nx, int(round((nx - 1) * TABLET_HEIGHT / TABLET_WIDTH)) + 1)
    else:
        try:
            pair = tuple(resolution)
        except TypeError:
            raise TypeError(
                f"resolution must be an integer or a pair (nx, ny), got {resolution!r}"
            ) from None
        if len(pair) != 2 or not all(
            isinstance(n, numbers.Integral) and not isinstance(n, bool) for n in pair
        ):
            raise TypeError(
                f"resolution must be an integer or a pair of integers (nx, ny), got {resolution!r}"
            )
        pair = (int(pair[0]), int(pair[1]))
    if min(pair) < 16:
        raise ValueError(f"resolution must be at least 16 vertices along each side, got {pair}")
    return pair


def _glyph_polygons(text: str):
    """Closed outlines of ``text`` (one or more lines) in tablet centimetres, centred."""
    import matplotlib
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    # The file bundled with matplotlib: the same glyphs on every machine.
    font = FontProperties(fname=Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSerif-Bold.ttf")
    lines = text.split("\n")
    if not text.strip():
        raise ValueError(f"text must contain at least one visible character, got {text!r}")
    paths = [TextPath((0, 0), line, size=1.0, prop=font) if line.strip() else None for line in lines]
    cap = 0.73  # cap height of the font at size 1
    leading = 1.6 * cap
    widths = [p.get_extents().width if p is not None else 0.0 for p in paths]
    block_w = max(widths)
    block_h = cap + leading * (len(lines) - 1)
    if block_w <= 0:
        raise ValueError(f"text must contain at least one visible character, got {text!r}")
    # Fit the block in the inscription field, leaving a margin for the panel's rim.
    scale = min(0.78 * TABLET_WIDTH / block_w, 0.62 * TABLET_HEIGHT / block_h)
    polygons = []
    for k, (path, width) in enumerate(zip(paths, widths)):
        if path is None:
            continue
        x0 = path.get_extents().x0
        baseline = block_h / 2 - cap - k * leading
        for poly in path.to_polygons(closed_only=True):
            xy = np.empty_like(poly)
            xy[:, 0] = (poly[:, 0] - x0 - width / 2) * scale
            xy[:, 1] = (poly[:, 1] + baseline) * scale
            polygons.append(xy)
    return polygons


def _inside(polygons, u, v) -> np.ndarray:
    """Even-odd fill of the outlines (so that the holes of A, B, O stay stone)."""
    from matplotlib.path import Path as MplPath

    points = np.column_stack([u.ravel(), v.ravel()])
    inside = np.zeros(len(points), dtype=bool)
    for poly in polygons:
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        near = np.all((points >= lo) & (points <= hi), axis=1)
        if near.any():
            inside[near] ^= MplPath(poly).contains_points(points[near])
    return inside.reshape(u.shape)


def _value_noise(rng, u, v, wavelength, *, angle=0.0, stretch=1.0) -> np.ndarray:
    """Smooth random field of unit variance, features about ``wavelength`` cm wide.

    Random values on a lattice fixed in tablet coordinates, cubic-spline
    interpolated: the same stone at every mesh resolution. ``stretch`` elongates
    the features along the direction ``angle`` (tool marks).
    """
    from scipy import ndimage

    c, s = np.cos(angle), np.sin(angle)
    p = (c * u + s * v) / stretch
    q = -s * u + c * v
    reach = 0.5 * np.hypot(TABLET_WIDTH, TABLET_HEIGHT)
    step = wavelength / 2.0
    n = int(np.ceil(2 * reach / step)) + 4
    lattice = rng.standard_normal((n, n))
    coords = np.stack([(p + reach) / step + 1.5, (q + reach) / step + 1.5])
    field = ndimage.map_coordinates(lattice, coords.reshape(2, -1), order=3, mode="nearest")
    field = field.reshape(u.shape)
    return field / (field.std() + 1e-12)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _tablet_relief(u, v, text, seed, spacing):
    """Relief height (cm) and glyph mask on the (fine) grid of tablet coordinates."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    half_w, half_h = TABLET_WIDTH / 2, TABLET_HEIGHT / 2

    # Inscription: signed distance to the glyph outlines shapes a V-section groove.
    mask = _inside(_glyph_polygons(text), u, v)
    signed = (ndimage.distance_transform_edt(mask) - ndimage.distance_transform_edt(~mask)) * spacing
    depth = GROOVE_SLOPE * np.maximum(signed + GROOVE_WIDENING, 0.0)
    groove = np.minimum(depth, GROOVE_MAX_DEPTH)
    # Worn letters: the cut is shallower where the stone weathered more.
    wear = 1.0 - 0.25 * _smoothstep(0.5 + 0.5 * _value_noise(rng, u, v, 25.0))
    height = -groove * wear
    cut = depth > 0

    # Recessed inscription panel: a 0.3 cm step, 2.5 cm in from the edges.
    to_rim = np.minimum(half_w - np.abs(u), half_h - np.abs(v))
    height -= 0.3 * _smoothstep((to_rim - 2.5) / 0.6)
    # Worn arris: the face rolls off within 1.2 cm of the edge.
    height -= 0.4 * (1.0 - _smoothstep(to_rim / 1.2)) ** 2

    # Tooling: two passes of a drove chisel, streaks 0.9 cm wide, blended by region.
    pass_a = _value_noise(rng, u, v, 0.9, angle=np.radians(35), stretch=6.0)
    pass_b = _value_noise(rng, u, v, 0.9, angle=np.radians(-55), stretch=6.0)
    blend = _smoothstep(0.5 + 0.8 * _value_noise(rng, u, v, 18.0))
    height += 0.015 * (blend * pass_a + (1 - blend) * pass_b)

    # Weathering at three scales, plus scattered pits and a few chipped edges.
    height += 0.12 * _value_noise(rng, u, v, 20.0)
    height += 0.07 * _value_noise(rng, u, v, 7.0)
    height += 0.025 * _value_noise(rng, u, v, 2.5)
    for _ in range(70):
        cu, cv = rng.uniform(-half_w, half_w), rng.uniform(-half_h, half_h)
        radius = rng.uniform(0.25, 0.8)
        height -= 0.25 * radius * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / radius**2)
    for _ in range(5):
        side = rng.integers(4)
        t = rng.uniform(-1, 1)
        edges = [(t * half_w, half_h), (t * half_w, -half_h), (half_w, t * half_h), (-half_w, t * half_h)]
        cu, cv = edges[side]
        radius = rng.uniform(1.5, 3.5)
        height -= 0.4 * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / radius**2)
    return height, cut


def load_tablet(*, resolution=(256, 128), detailed=False, text=DEFAULT_TEXT, seed=2012) -> pv.PolyData:
    """Load the built-in sample: a stone tablet with an engraved inscription.

    A 60 x 30 cm slab (lengths and heights in centimetres) whose front face is
    gently bent about the vertical axis and carries a V-cut inscription in
    capitals, drove-chisel tooling, a recessed panel, worn edges, pits and
    weathering at several scales. It is generated on the fly from seeded noise
    and the glyph outlines of the serif font bundled with matplotlib, so two
    calls with the same arguments return the same mesh.

    Parameters
    ----------
    resolution : int or tuple of int, default: (256, 128)
        Vertices of the front face along its width and height, or the number
        along the width only (the height follows the 2:1 aspect).
    detailed : bool, default: False
        Return the detailed surface itself (points displaced by the relief, no
        ``relief_*`` arrays), as a scanner would deliver it, instead of the base
        surface with its heights.
    text : str, default: "SPQR"
        The inscription in capitals; ``"\\n"`` separates lines. It is scaled
        to fill the panel, so longer texts give smaller letters.
    seed : int, default: 2012
        Seed of the tooling and weathering noise.

    Returns
    -------
    pyvista.PolyData
        A triangulated grid of ``nx * ny`` points. By default the base surface
        (the smooth bent face) with the point arrays ``relief_height`` (float64,
        cm, negative in the grooves) and ``relief_base_normal`` (float32, unit,
        outward, towards ``+z``), ready for :func:`pvrelief.analyze`. With
        ``detailed=True`` the displaced surface ``b + h n_B``. Both carry the
        point array ``inscription`` (uint8): 1 on vertices inside a letter's cut.

    Examples
    --------
    >>> import pvrelief
    >>> tablet = pvrelief.datasets.load_tablet()
    >>> tablet.n_points
    32768
    >>> bool(tablet["relief_height"][tablet["inscription"] == 1].mean() < -0.3)
    True
    """
    from scipy import ndimage  # imported here: `import pvrelief` stays light

    nx, ny = _check_resolution(resolution)
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be an integer, got {seed!r}")

    # Compute the relief on a finer grid (smoother glyph outlines and distances),
    # then keep the samples that fall on the mesh's vertices.
    s = _SUPERSAMPLE
    fine_u = np.linspace(-TABLET_WIDTH / 2, TABLET_WIDTH / 2, s * (nx - 1) + 1)
    fine_v = np.linspace(-TABLET_HEIGHT / 2, TABLET_HEIGHT / 2, s * (ny - 1) + 1)
    spacing = fine_u[1] - fine_u[0]
    uu, vv = np.meshgrid(fine_u, fine_v)
    height, mask = _tablet_relief(uu, vv, text, int(seed), spacing)
    # Soften the groove arrises a little (wear, and no aliasing at the vertex scale).
    height = ndimage.gaussian_filter(height, sigma=0.5 * s)[::s, ::s]
    mask = mask[::s, ::s]
    u, v = uu[::s, ::s], vv[::s, ::s]

    # Base surface: the cylinder of radius R through the origin, face towards +z.
    angle = u / TABLET_RADIUS
    normal = np.stack([np.sin(angle), np.zeros_like(angle), np.cos(angle)], axis=-1).reshape(-1, 3)
    base = np.stack(
        [TABLET_RADIUS * np.sin(angle), v, TABLET_RADIUS * (np.cos(angle) - 1.0)], axis=-1
    ).reshape(-1, 3)
    heights = height.ravel().astype(np.float64)
    points = base + heights[:, None] * normal if detailed else base

    # Two counter-clockwise triangles per grid cell (seen from +z).
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    tri = np.concatenate(
        [
            np.stack([corner, corner + 1, corner + nx + 1], axis=1),
            np.stack([corner, corner + nx + 1, corner + nx], axis=1),
        ]
    )
    faces = np.column_stack([np.full(len(tri), 3), tri]).ravel()
    mesh = pv.PolyData(points, faces=faces)
    if not detailed:
        mesh.point_data["relief_height"] = heights
        mesh.point_data["relief_base_normal"] = normal.astype(np.float32)
    mesh.point_data["inscription"] = mask.ravel().astype(np.uint8)
    return mesh


def load_jacksboro() -> pv.ImageData:
    """Load the Jacksboro fault DEM that ships with matplotlib, as a height field.

    A 403 x 344 grid of elevations (int16 metres, 236 to 1076) with 3 arc-second
    cells in Tennessee (USA), converted to metres on the ground at the grid's mean
    latitude: about 74.5 m east-west by 92.6 m north-south. North is ``+y``.

    Returns
    -------
    pyvista.ImageData
        A height field (see :func:`pvrelief.height_field`) of dimensions
        ``(403, 344, 1)`` with ``relief_height`` in metres.

    Examples
    --------
    >>> import pvrelief
    >>> dem = pvrelief.datasets.load_jacksboro()
    >>> dem.dimensions
    (403, 344, 1)
    """
    from matplotlib import cbook

    from pvrelief.io import read  # degrees to metres, rows north up

    return read(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
