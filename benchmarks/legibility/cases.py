"""Cases of the legibility suite: relief with a known feature mask, each tagged "tune" or "held-out".

Every case is made from a seed (and, for the real ones, a file of ``--bench-data``, read and never
copied) and is one of three families:

- ``earthworks``: ring ditches, barrows (a mound in its ditch), banks, hollow ways and a patch of
  ridge and furrow, 0.1 to 0.6 m high or deep, added to a DEM in metres (TM1, Jacksboro scaled
  down to a field's size, a synthetic rolling terrain); convex and concave masks apart;
- ``inscription``: bench_legibility's worn inscription with its stroke depth to undulation ratio,
  cell size and pitting as parameters (the existing stone is one case, unchanged);
- ``scan``: V-grooves cut along the normal into a scan (igea, nefertiti), a few edges wide, along
  letter-like strokes laid over the side the front camera sees; the mask is a point array
  (``feature``) rendered with the case's camera.

Height fields are images: row 0 at the top (north), heights in the unit of ``spacing``, as
bench_legibility's stone and as ``np.savez(path, elevation=height, dx=spacing, dy=spacing)`` is read
by ``pvrelief render`` (``pvrelief.height_field(height[::-1], spacing=spacing)`` in Python).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BENCHMARKS = Path(__file__).resolve().parent.parent
if str(BENCHMARKS) not in sys.path:
    sys.path.insert(0, str(BENCHMARKS))

import bench_legibility as bench  # noqa: E402

SPLITS = ("tune", "held-out")


@dataclass
class Case:
    """One case: a height field (``height``, ``spacing``) or a mesh, and its feature mask.

    ``mask`` (``convex`` | ``concave`` for earthworks) is aligned with ``height``; for a scan it is
    None and ``mesh.point_data["feature"]`` (0 off the grooves, up to 1 at their bottom) is drawn
    with ``camera`` to make it. ``feature_width`` and ``feature_depth`` (the case's unit) set the
    competitors' tried scales.
    """

    name: str
    family: str
    split: str
    description: str
    feature_width: float
    feature_depth: float
    unit: str
    height: np.ndarray | None = None
    spacing: float | None = None
    mask: np.ndarray | None = None
    convex: np.ndarray | None = None
    concave: np.ndarray | None = None
    mesh: object = None
    camera: dict = field(default_factory=lambda: {"kind": "top-down"})


# -- helpers ---------------------------------------------------------------------------------------


def _coordinates(shape, spacing):
    """x right, y up, row 0 at the top: the grids bench_legibility's polyline helpers expect."""
    rows, cols = shape
    return np.meshgrid(np.arange(cols) * spacing, (rows - 1 - np.arange(rows)) * spacing)


def _smooth_noise(rng, shape, sigma_cells):
    """Gaussian-filtered white noise of unit variance, features about 2 sigma wide."""
    from scipy import ndimage

    pad = int(3 * sigma_cells) + 1
    noise = rng.standard_normal((shape[0] + 2 * pad, shape[1] + 2 * pad))
    smooth = ndimage.gaussian_filter(noise, sigma_cells)[pad:-pad, pad:-pad]
    return (smooth - smooth.mean()) / (smooth.std() + 1e-12)


def _bump(t):
    """A smooth profile: 1 at t = 0, 0 from |t| = 1 on, flat at both ends."""
    return np.clip(1.0 - np.asarray(t) ** 2, 0.0, None) ** 2


# -- earthworks ------------------------------------------------------------------------------------

# A feature pixel: where the feature's own height (or depth) is at least this share of its peak.
EARTHWORK_THRESHOLD = 0.3


def add_earthworks(rng, shape, spacing, density=1.0):
    """Earthworks in metres on a grid of ``shape`` and ``spacing`` m: ``(delta, convex, concave)``.

    Per 256 x 256 m (times ``density``): 2 ring ditches (radius 6-14 m, 2-3.5 m wide, 0.15-0.45 m
    deep), 2 barrows (mounds 5-10 m in radius, 0.3-0.6 m high, in a ditch 0.1-0.3 m deep), a bank
    (3-5 m wide, 0.15-0.4 m high) and a hollow way (4-7 m wide, 0.25-0.6 m deep), meandering, and
    one patch of ridge and furrow (ridges 6-9 m apart, 0.1-0.3 m crest to trough).
    """
    x, y = _coordinates(shape, spacing)
    width, height = shape[1] * spacing, shape[0] * spacing
    per_area = density * width * height / 256.0**2
    count = lambda n: max(1, int(round(n * per_area)))  # noqa: E731
    delta = np.zeros(shape)
    convex = np.zeros(shape, dtype=bool)
    concave = np.zeros(shape, dtype=bool)
    taken = []  # (cx, cy, radius) of the round features, kept apart

    def place(radius):
        for _ in range(200):
            cx, cy = rng.uniform(radius + 5, width - radius - 5), rng.uniform(radius + 5, height - radius - 5)
            if all(np.hypot(cx - ox, cy - oy) > radius + orad + 6 for ox, oy, orad in taken):
                taken.append((cx, cy, radius))
                return cx, cy
        return None

    def add(profile, peak):
        nonlocal delta
        delta += profile
        share = profile / peak
        if peak > 0:
            convex[share > EARTHWORK_THRESHOLD] = True
        else:
            concave[share > EARTHWORK_THRESHOLD] = True

    for _ in range(count(2)):  # ring ditches
        radius, half, depth = rng.uniform(6, 14), rng.uniform(1.0, 1.75), rng.uniform(0.15, 0.45)
        centre = place(radius + half)
        if centre is not None:
            r = np.hypot(x - centre[0], y - centre[1])
            add(-depth * _bump((r - radius) / half), -depth)
    for _ in range(count(2)):  # barrows in their ditches
        radius, rise = rng.uniform(5, 10), rng.uniform(0.3, 0.6)
        half, depth = rng.uniform(0.8, 1.5), rng.uniform(0.1, 0.3)
        centre = place(radius + 2 * half)
        if centre is not None:
            r = np.hypot(x - centre[0], y - centre[1])
            add(rise * np.clip(1.0 - (r / radius) ** 2, 0.0, None) ** 1.5, rise)
            add(-depth * _bump((r - radius - half) / half), -depth)
    for kind in ["bank"] * count(1) + ["hollow way"] * count(1):
        if kind == "bank":
            half, peak = rng.uniform(1.5, 2.5), rng.uniform(0.15, 0.4)
        else:
            half, peak = rng.uniform(2.0, 3.5), -rng.uniform(0.25, 0.6)
        start = (rng.uniform(0.1, 0.9) * width, -5.0) if rng.random() < 0.5 else (-5.0, rng.uniform(0.1, 0.9) * height)
        heading = np.pi / 2 if start[1] < 0 else 0.0
        path = bench._crack(rng, start, heading + rng.normal(0, 0.3), 1.2 * max(width, height))
        distance = bench._distance_to_polylines([path], x, y, half + spacing)
        add(peak * _bump(distance / half), peak)
    for _ in range(count(1)):  # ridge and furrow: a rotated field of parallel ridges
        side = rng.uniform(40, 70)
        centre = place(side / np.sqrt(2))
        if centre is None:
            continue
        pitch, amplitude, angle = rng.uniform(6, 9), rng.uniform(0.05, 0.15), rng.uniform(0, np.pi)
        along = (x - centre[0]) * np.cos(angle) + (y - centre[1]) * np.sin(angle)
        across = -(x - centre[0]) * np.sin(angle) + (y - centre[1]) * np.cos(angle)
        inside = (np.abs(along) < side / 2) & (np.abs(across) < side / 2)
        # Tapered at the field's edges over 4 m, so that the field's outline is no step.
        taper = np.clip((side / 2 - np.maximum(np.abs(along), np.abs(across))) / 4.0, 0.0, 1.0) * inside
        wave = np.cos(2 * np.pi * across / pitch)
        delta += amplitude * wave * taper
        convex |= inside & (taper > 0.5) & (wave > 0.5)
        concave |= inside & (taper > 0.5) & (wave < -0.5)
    both = convex & concave
    return delta, convex & ~both, concave & ~both


def _earthwork_case(name, split, terrain, spacing, seed, description):
    rng = np.random.default_rng(seed)
    delta, convex, concave = add_earthworks(rng, terrain.shape, spacing)
    return Case(name=name, family="earthworks", split=split, description=description, feature_width=4.0,
                feature_depth=0.3, unit="m", height=(terrain + delta).astype(np.float64), spacing=spacing,
                mask=convex | concave, convex=convex, concave=concave)


def rolling_terrain(rng, shape, spacing):
    """Synthetic rolling farmland (m): swells 15 m high over 150-400 m, a tilt, a 3 cm roughness."""
    swell = 0.7 * _smooth_noise(rng, shape, 60.0 / spacing) + 0.3 * _smooth_noise(rng, shape, 25.0 / spacing)
    x, y = _coordinates(shape, spacing)
    tilt = 0.02 * (x * np.cos(1.0) + y * np.sin(1.0))
    return 15.0 * swell / np.ptp(swell) + tilt + 0.03 * _smooth_noise(rng, shape, 0.7)


def earthworks_rolling(seed=0, size=256, **_):
    rng = np.random.default_rng(seed + 1000)
    terrain = rolling_terrain(rng, (size, size), 1.0)
    return _earthwork_case("earthworks-rolling", "tune", terrain, 1.0, seed,
                           f"earthworks on a synthetic rolling terrain, {size} x {size} cells of 1 m")


def _tm1(bench_data, row, col, size):
    path = Path(bench_data) / "TM1_564_146.npy"
    if not path.exists():
        raise FileNotFoundError(f"{path} (pass --bench-data)")
    dem = np.load(path).astype(np.float64)
    return dem[row:row + size, col:col + size]


def earthworks_tm1(seed=0, size=256, bench_data=None):
    terrain = _tm1(bench_data, 120, 80, size)
    return _earthwork_case("earthworks-tm1", "held-out", terrain, 1.0, seed + 1,
                           f"earthworks in TM1 (LiDAR, 1 m), window rows 120-, columns 80-, {size} x {size}")


def earthworks_tm1_b(seed=0, size=256, bench_data=None):
    terrain = _tm1(bench_data, 1000 - size - 60, 1000 - size - 150, size)
    return _earthwork_case("earthworks-tm1-b", "tune", terrain, 1.0, seed + 2,
                           f"earthworks in another window of TM1 (its south-east), {size} x {size} cells of 1 m")


def _coarser(terrain):
    """The mean of each 2 x 2 block of cells: the same ground as a DEM of cells twice as large."""
    rows, cols = (n // 2 * 2 for n in terrain.shape)
    return terrain[:rows, :cols].reshape(rows // 2, 2, cols // 2, 2).mean(axis=(1, 3))


def earthworks_rolling_2m(seed=0, size=256, **_):
    rng = np.random.default_rng(seed + 1004)
    terrain = rolling_terrain(rng, (size, size), 2.0)
    return _earthwork_case("earthworks-rolling-2m", "tune", terrain, 2.0, seed + 4,
                           f"earthworks on a synthetic rolling terrain, {size} x {size} cells of 2 m")


def earthworks_tm1_2m(seed=0, size=256, bench_data=None):
    terrain = _coarser(_tm1(bench_data, 0, 0, min(2 * size, 1000)))
    return _earthwork_case("earthworks-tm1-2m", "held-out", terrain, 2.0, seed + 5,
                           f"earthworks in TM1 averaged to 2 m cells (its north-west), {len(terrain)} x "
                           f"{terrain.shape[1]}")


# Jacksboro's cells, 3 arc-seconds: about 74 m east-west, 93 m north-south.
JACKSBORO_CELL = (93.0, 74.0)
# ... shrunk, heights and lengths alike, to a terrain of this many metres per original east-west cell.
JACKSBORO_SHRINK = 2.0


def earthworks_jacksboro(seed=0, size=256, bench_data=None):
    """Jacksboro's fold-and-fault terrain shrunk to fields: lengths and heights times 2/74, cells 1 m."""
    from scipy import ndimage

    path = Path(bench_data) / "jacksboro_fault_dem.npz"
    if not path.exists():
        raise FileNotFoundError(f"{path} (pass --bench-data)")
    dem = np.load(path)["elevation"].astype(np.float64)
    factor = JACKSBORO_SHRINK / JACKSBORO_CELL[1]
    # Square 1 m cells: each original cell becomes 2 (east-west) by 2 * 93/74 (north-south) cells.
    zoom = (JACKSBORO_CELL[0] * factor, JACKSBORO_CELL[1] * factor)
    need = (int(np.ceil(size / zoom[0])) + 4, int(np.ceil(size / zoom[1])) + 4)
    r0, c0 = (dem.shape[0] - need[0]) // 2, (dem.shape[1] - need[1]) // 2
    window = dem[r0:r0 + need[0], c0:c0 + need[1]]
    # The 1 m integer steps, shrunk to 2.7 cm, are smoothed out before the spline.
    window = ndimage.gaussian_filter(window, 0.7)
    terrain = ndimage.zoom(window, zoom, order=3)[:size, :size] * factor
    return _earthwork_case("earthworks-jacksboro", "held-out", terrain, 1.0, seed + 3,
                           f"earthworks in Jacksboro's terrain shrunk {1 / factor:.0f} times (1 m cells), "
                           f"{size} x {size}")


# -- inscriptions ----------------------------------------------------------------------------------


def make_inscription(seed=0, spacing=None, ratio=bench.UNDULATION / bench.STROKE_DEPTH, pits=True, crack=True,
                     grid=None):
    """bench_legibility's stone with parameters: ``(height, mask, spacing)`` in mm.

    ``ratio``: the slab's undulation (trough to crest) over the strokes' cut depth (4 mm); ``spacing``
    the cell size in mm (or ``grid`` points across the 400 mm); ``pits`` and ``crack`` the distractors.
    With the defaults (ratio 4.5, pits, crack) and ``grid`` it is ``bench.make_stone(grid, seed)``
    point for point: the same draws in the same order.
    """
    if spacing is None:
        spacing = bench.STONE_WIDTH / ((grid or 512) - 1)
    columns = int(round(bench.STONE_WIDTH / spacing)) + 1
    rows = int(round(bench.STONE_HEIGHT / spacing)) + 1
    x, y = np.meshgrid(np.arange(columns) * spacing, (rows - 1 - np.arange(rows)) * spacing)
    rng = np.random.default_rng(seed)
    strokes = bench._inscription_strokes(rng)
    distance = bench._distance_to_polylines(strokes, x, y, bench.STROKE_HALF_WIDTH + spacing)
    wear = bench.MAX_WEAR * bench.STROKE_DEPTH * np.clip(0.5 + 0.35 * bench._value_noise(rng, x, y, 60.0), 0.0, 1.0)
    groove = np.maximum(bench.STROKE_DEPTH * (1.0 - distance / bench.STROKE_HALF_WIDTH) - wear, 0.0)
    mask = groove > 0
    pitted = np.zeros_like(x)
    if pits:
        for _ in range(bench.PITS):
            cx, cy = rng.uniform(0, bench.STONE_WIDTH), rng.uniform(0, bench.STONE_HEIGHT)
            radius, depth = rng.uniform(*bench.PIT_RADIUS), rng.uniform(*bench.PIT_DEPTH)
            window = bench._window(cx - radius, cx + radius, cy - radius, cy + radius, x.shape, spacing)
            r2 = ((x[window] - cx) ** 2 + (y[window] - cy) ** 2) / radius**2
            np.maximum(pitted[window], depth * np.clip(1.0 - r2, 0.0, None) ** 2, out=pitted[window])
    cracked = np.zeros_like(x)
    if crack:
        main = bench._crack(rng, (-5.0, rng.uniform(0.3, 0.7) * bench.STONE_HEIGHT), rng.normal(0.0, 0.2),
                            1.15 * bench.STONE_WIDTH)
        middle = main[len(main) // 2]
        branch = bench._crack(rng, middle, rng.choice([-1.0, 1.0]) * rng.uniform(0.6, 1.2), 0.35 * bench.STONE_WIDTH)
        crack_distance = bench._distance_to_polylines([main, branch], x, y, bench.CRACK_HALF_WIDTH + spacing)
        cracked = bench.CRACK_DEPTH * np.clip(1.0 - crack_distance / bench.CRACK_HALF_WIDTH, 0.0, None)
    swell = 0.7 * bench._value_noise(rng, x, y, 180.0) + 0.3 * bench._value_noise(rng, x, y, 90.0)
    swell *= ratio * bench.STROKE_DEPTH / np.ptp(swell)
    grain = bench.GRAIN * bench._value_noise(rng, x, y, 2.5)
    height = swell + grain - np.maximum(np.maximum(groove, pitted), cracked)
    return height, mask, spacing


def _inscription_case(name, split, description, **parameters):
    height, mask, spacing = make_inscription(**parameters)
    return Case(name=name, family="inscription", split=split, description=description,
                feature_width=2 * bench.STROKE_HALF_WIDTH, feature_depth=bench.STROKE_DEPTH, unit="mm",
                height=height, spacing=spacing, mask=mask)


def stone(seed=0, size=256, **_):
    """bench_legibility's stone as it is (ratio 1:4.5, pits, crack); ``size`` its grid (512 there)."""
    grid = 512 if size >= 512 else 256
    height, mask, spacing = bench.make_stone(grid, seed)
    return Case(name="stone", family="inscription", split="tune",
                description=f"bench_legibility's stone: 1:4.5, pitted, cracked, grid {grid} ({spacing:.2f} mm)",
                feature_width=2 * bench.STROKE_HALF_WIDTH, feature_depth=bench.STROKE_DEPTH, unit="mm",
                height=height, spacing=spacing, mask=mask)


def inscription_1to3(seed=0, size=256, **_):
    spacing = 1.0 if size >= 512 else 1.6
    return _inscription_case("inscription-1to3", "held-out",
                             f"inscription 1:3 (undulation 12 mm), no pits, {spacing:g} mm cells",
                             seed=seed + 11, spacing=spacing, ratio=3.0, pits=False)


def inscription_1to10(seed=0, size=256, **_):
    spacing = 0.8 if size >= 512 else 1.6
    return _inscription_case("inscription-1to10", "tune",
                             f"inscription 1:10 (undulation 40 mm), pitted, {spacing:g} mm cells",
                             seed=seed + 12, spacing=spacing, ratio=10.0, pits=True)


def inscription_1to25(seed=0, size=256, **_):
    spacing = 0.8 if size >= 512 else 1.0
    return _inscription_case("inscription-1to25", "held-out",
                             f"inscription 1:25 (undulation 100 mm), pitted, {spacing:g} mm cells",
                             seed=seed + 13, spacing=spacing, ratio=25.0, pits=True)


# -- scans -----------------------------------------------------------------------------------------


def _segments_distance(points, polylines):
    """Distance of 2D ``points`` (n, 2) to the nearest segment of ``polylines``."""
    distance = np.full(len(points), np.inf)
    for line in polylines:
        for a, b in zip(line[:-1], line[1:]):
            d = b - a
            t = np.clip(((points - a) @ d) / max(d @ d, 1e-300), 0.0, 1.0)
            np.minimum(distance, np.linalg.norm(points - a - t[:, None] * d, axis=1), out=distance)
    return distance


def cut_grooves(mesh, side, up, box, half_width, depth, seed=0, letters_per_line=4, lines=2):
    """Cut V-grooves along the normal into the front (``side``) of ``mesh``, along letter-like strokes.

    ``box``: (u0, u1, v0, v1), the inscription's extent in the picture plane (right = up x side, up),
    as fractions of the mesh's extent there. Only points that face the camera (normal . side > 0.3)
    and lie within ``2 * half_width`` of the front-most surface above them are cut. Returns the
    cut mesh (a copy) with ``point_data["feature"]``: the cut's depth over ``depth``, 0 elsewhere.
    """
    rng = np.random.default_rng(seed)
    side, up = np.asarray(side, float), np.asarray(up, float)
    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    surface = mesh.extract_surface(algorithm="dataset_surface").triangulate()
    surface = surface.compute_normals(point_normals=True, cell_normals=False, auto_orient_normals=True,
                                      split_vertices=False)
    points = np.asarray(surface.points, dtype=np.float64)
    normals = np.asarray(surface.point_data["Normals"], dtype=np.float64)
    uv = np.stack([points @ right, points @ up], axis=1)
    w = points @ side
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    # Visible: facing the camera and near the front-most point of its bin in the picture plane.
    bins = np.floor((uv - lo) / half_width).astype(np.int64)
    key = bins[:, 0] * (bins[:, 1].max() + 1) + bins[:, 1]
    front = np.full(key.max() + 1, -np.inf)
    np.maximum.at(front, key, w)
    visible = (normals @ side > 0.3) & (w > front[key] - 2 * half_width)
    # Letters: bench_legibility's glyphs, in lines across the box.
    u0, u1 = lo[0] + box[0] * (hi[0] - lo[0]), lo[0] + box[1] * (hi[0] - lo[0])
    v0, v1 = lo[1] + box[2] * (hi[1] - lo[1]), lo[1] + box[3] * (hi[1] - lo[1])
    cell_w, cell_h = (u1 - u0) / letters_per_line, (v1 - v0) / lines
    letters = sorted(bench.GLYPHS)
    strokes = []
    for line in range(lines):
        for k in range(letters_per_line):
            glyph = bench.GLYPHS[letters[rng.integers(len(letters))]]
            origin = np.array([u0 + (k + 0.15) * cell_w, v1 - (line + 0.85) * cell_h])
            for polyline in glyph:
                strokes.append(np.asarray(polyline, float) * [0.7 * cell_w, 0.7 * cell_h] + origin)
    distance = np.full(len(points), np.inf)
    distance[visible] = _segments_distance(uv[visible], strokes)
    cut = depth * np.clip(1.0 - distance / half_width, 0.0, None)
    surface.points = points - cut[:, None] * normals
    surface.point_data["feature"] = cut / depth
    del surface.point_data["Normals"]
    return surface


def _scan_case(name, split, path, view, box, seed, edges_wide, depth_over_width, description, size, subdivide=0):
    import pyvista as pv

    from pvrelief.shading.camera import picture_size, view_vectors

    if not Path(path).exists():
        raise FileNotFoundError(f"{path} (pass --bench-data)")
    mesh = pv.read(path)
    if subdivide:  # a denser mesh of the same shape: grooves of so many edges are then finer on the object
        mesh = mesh.triangulate().clean().subdivide(subdivide, "loop")
    side, up = view_vectors(view, mesh)
    edges = mesh.extract_all_edges()
    ends = np.asarray(edges.lines).reshape(-1, 3)[:, 1:]
    mean_edge = float(np.linalg.norm(edges.points[ends[:, 0]] - edges.points[ends[:, 1]], axis=1).mean())
    half_width = 0.5 * edges_wide * mean_edge
    depth = depth_over_width * 2 * half_width
    cut = cut_grooves(mesh, side, up, box, half_width, depth, seed=seed)
    width, height = picture_size(cut.points, side, up)
    if size < 512:  # small: pictures 600 px on the long side
        width, height = round(width / 2), round(height / 2)
    return Case(name=name, family="scan", split=split, description=description + f"; grooves {2 * half_width:.3g} "
                f"wide ({edges_wide} edges), {depth:.3g} deep; picture {width} x {height}",
                feature_width=2 * half_width, feature_depth=depth, unit="mesh units", mesh=cut,
                camera={"kind": "front", "view": view, "size": (int(width), int(height))})


def scan_igea(seed=0, size=256, bench_data=None):
    return _scan_case("scan-igea", "tune", Path(bench_data or ".") / "igea.ply", "+z", (0.2, 0.8, 0.3, 0.7),
                      seed + 21, 4, 0.25, "igea, grooves over the face, seen from the front (+z)", size)


def scan_nefertiti(seed=0, size=256, bench_data=None):
    return _scan_case("scan-nefertiti", "held-out", Path(bench_data or ".") / "nefertiti.obj", "-y",
                      (0.3, 0.7, 0.62, 0.86), seed + 22, 3, 0.25,
                      "nefertiti, grooves on the crown, seen from the front (-y)", size)


def scan_igea_subdivided(seed=0, size=256, bench_data=None):
    return _scan_case("scan-igea-subdivided", "tune", Path(bench_data or ".") / "igea.ply", "+z", (0.2, 0.8, 0.3, 0.7),
                      seed + 23, 5, 0.25, "igea Loop-subdivided once (537k vertices), grooves over the face, seen "
                      "from the front (+z)", size, subdivide=1)


def scan_nefertiti_subdivided(seed=0, size=256, bench_data=None):
    return _scan_case("scan-nefertiti-subdivided", "held-out", Path(bench_data or ".") / "nefertiti.obj", "-y",
                      (0.3, 0.7, 0.62, 0.86), seed + 24, 5, 0.25, "nefertiti Loop-subdivided once (200k vertices), "
                      "grooves on the crown, seen from the front (-y)", size, subdivide=1)


#: name -> (family, split, needs bench data, generator(seed=, size=, bench_data=))
CASES = {
    "earthworks-rolling": ("earthworks", "tune", False, earthworks_rolling),
    "earthworks-tm1-b": ("earthworks", "tune", True, earthworks_tm1_b),
    "earthworks-tm1": ("earthworks", "held-out", True, earthworks_tm1),
    "earthworks-jacksboro": ("earthworks", "held-out", True, earthworks_jacksboro),
    "earthworks-rolling-2m": ("earthworks", "tune", False, earthworks_rolling_2m),
    "earthworks-tm1-2m": ("earthworks", "held-out", True, earthworks_tm1_2m),
    "stone": ("inscription", "tune", False, stone),
    "inscription-1to10": ("inscription", "tune", False, inscription_1to10),
    "inscription-1to3": ("inscription", "held-out", False, inscription_1to3),
    "inscription-1to25": ("inscription", "held-out", False, inscription_1to25),
    "scan-igea": ("scan", "tune", True, scan_igea),
    "scan-nefertiti": ("scan", "held-out", True, scan_nefertiti),
    "scan-igea-subdivided": ("scan", "tune", True, scan_igea_subdivided),
    "scan-nefertiti-subdivided": ("scan", "held-out", True, scan_nefertiti_subdivided),
}


def select(names=None, split="all"):
    """The names of the cases asked for, in the suite's order."""
    chosen = list(CASES) if not names else list(names)
    unknown = [name for name in chosen if name not in CASES]
    if unknown:
        raise ValueError(f"unknown cases {unknown}; known: {list(CASES)}")
    return [name for name in chosen if split == "all" or CASES[name][1] == split]


def make(name, seed=0, size=256, bench_data=None) -> Case:
    family, split, needs_data, generator = CASES[name]
    if needs_data and bench_data is None:
        raise ValueError(f"case {name} needs --bench-data")
    case = generator(seed=seed, size=size, bench_data=bench_data)
    assert case.name == name and case.split == split and case.family == family
    return case
