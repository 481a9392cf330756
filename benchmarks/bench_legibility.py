"""Legibility of a worn inscription: how well each picture separates the letters' strokes from the stone.

Usage::

    python benchmarks/bench_legibility.py [--grid 512] [--seed 0] [--out DIR] [--arrays]
        [--render-options "--scales 15 25 35" ...]

The stone is made here, from the seed (nothing is downloaded or read): a
400 x 300 mm slab sampled on a square grid of ``--grid`` points across,
heights in millimetres, carrying

- an inscription of three lines of letter-like capitals built from straight and
  curved strokes (A C D E F H I L M N O P R S T V X), each stroke a V-groove
  10 mm wide and 4 mm deep as cut, worn down by a smoothly varying 0 to 2.6 mm,
  so that the grooves left are 1.4 to 4 mm deep and 3.5 to 10 mm wide;
- pitting at the strokes' own scale: about 450 bowl-shaped pits 5 to 12 mm
  across and 1 to 3 mm deep, on letters and stone alike;
- a crack across the whole slab, a narrow V 3 mm wide and 3.5 mm deep, with a branch;
- undulations of the slab 18 mm from trough to crest (4.5 times the deepest
  stroke) at wavelengths of 90 to 180 mm, and a fine grain (0.1 mm);

and the stroke mask: the points where a groove of the inscription is cut (the
pits and the crack are stone). The stone is written as an ``.npz`` raster
(``elevation``, ``dx``, ``dy``) that ``pvrelief render`` reads.

Pictures scored, all pixel-aligned with the grid (one pixel per grid point):

- ``pvrelief default``: the picture of ``pvrelief render STONE.npz`` with every
  default, run as a separate process as a user would; it is framed by the CLI
  (its own size and margin), so it is resampled onto the grid through the
  stone's footprint in the picture (the non-background bounding box);
- ``pvrelief <style>``: each style of :func:`pvrelief.add_relief` on the
  default analysis (``pvrelief.read`` + ``analyze`` + ``combine``, defaults),
  drawn from straight above with a parallel camera one pixel per point;
- ``VTK plain``: PyVista's smooth shading of the same surface, default lights,
  same camera; ``VTK SSAO``: the same with ``Plotter.enable_ssao`` (bias
  0.05 mm, 128 samples, blurred);
- RVT (``rvt-py``, optional, for this benchmark only: ``pip install --no-deps rvt-py``;
  ``--no-deps`` because its metadata asks for GDAL, geopandas and jupyter, of
  which ``rvt.vis`` needs none; it declares Python < 3.12): positive and
  negative openness and the sky-view factor (16 directions), MSRM (features
  from 1 mm, scaling factor 2), SLRM, and the multi-direction hillshade as
  RVT's 8-bit product shows it (an RGB of hillshades from azimuths 315, 22.5
  and 90 degrees, sun 35 degrees up); rasters on the grid itself, scored as
  their float values.

The comparison methods' scale (the SSAO radius, the search radius of openness
and sky-view factor, the SLRM radius within the 10-50 cells RVT allows, MSRM's
largest feature) is tried at 0.5, 1, 2, 4, 8 and 16 stroke widths (5 to 160 mm) and
each method is reported at its best (an upper bound for it: the setting is
chosen on the stone it is scored on); every setting's score is printed too.
pvrelief is scored with its defaults only.

The score (:func:`legibility_auc`): the AUC (area under the ROC curve) of the
best linear read-out of the picture's channels, i.e. how well any weighted sum
of R, G and B ranks stroke pixels above stone pixels. The weights are Fisher's
linear discriminant (LDA) fitted on half of the pixels and the AUC measured on
the other half: the grid is cut into 32 x 32 tiles coloured like a
checkerboard, LDA is fitted on the white tiles and scored on the black ones and
the other way round, and the two AUCs are averaged. Three weights cannot
overfit 100k pixels, but held-out tiles keep the measure honest anyway (and on
these pictures LDA comes within 0.005 of a direct search of the read-out
direction that maximises the AUC). 0.5 is
chance, 1.0 a perfect separation; the score does not change under an affine
change of the channels, and for a grey picture under any increasing or
decreasing transform of its grey levels.

With ``--out DIR`` the stone (``stone.npz``), its height and mask
(``height.png``, ``mask.png``), every picture (``<method>.png``) with the
mask's outline drawn over it in red (``<method>_overlay.png``) and a contact
sheet of all of them with their scores (``sheet.png``) are written there, so
that a person can look; otherwise they go to a temporary folder that is removed.
Prints a table of (method, setting, AUC, seconds), every setting tried, and the
total time. ``--render-options`` scores further ``pvrelief render`` pictures
with the given options (to try parameters against the default), ``--arrays``
the ``relief_*`` arrays of the default analysis read as rasters (which of them
carries the strokes).
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# The slab, in millimetres.
STONE_WIDTH = 400.0
STONE_HEIGHT = 300.0
# The inscription as cut: V-grooves 2 * STROKE_HALF_WIDTH wide and STROKE_DEPTH deep ...
STROKE_HALF_WIDTH = 5.0
STROKE_DEPTH = 4.0
# ... worn down by up to this fraction of their depth.
MAX_WEAR = 0.65
LETTER_HEIGHT = 60.0
LETTER_WIDTH = 42.0
LETTER_GAP = 12.0
LINES, LETTERS_PER_LINE = 3, 6
LINE_GAP = 30.0
PITS = 450
PIT_RADIUS = (2.5, 6.0)
PIT_DEPTH = (1.0, 3.0)
CRACK_HALF_WIDTH, CRACK_DEPTH = 1.5, 3.5
UNDULATION = 4.5 * STROKE_DEPTH  # trough to crest
GRAIN = 0.1

# Score: LDA fitted and scored on the two colours of a checkerboard of tiles this many points wide.
TILE = 32

# Comparison methods, lengths in millimetres. Each one's scale is tried at these multiples of the
# stroke's width and the method is scored at its best: the goal (pvrelief's default above every one
# of them) must not rest on a poor choice of their parameters.
TRIED_SCALES = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
STROKE_WIDTH = 2 * STROKE_HALF_WIDTH
SSAO_BIAS, SSAO_SAMPLES = 0.05, 128
SVF_DIRECTIONS = 16
MSRM_FEATURE_MIN, MSRM_SCALING = 1.0, 2
HILLSHADE_AZIMUTHS, HILLSHADE_ELEVATION = (315.0, 22.5, 90.0), 35.0



# -- the score ----------------------------------------------------------------------------------


def _auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for boolean ``labels`` (Mann-Whitney, ties count half)."""
    from scipy.stats import rankdata

    positives = int(labels.sum())
    negatives = labels.size - positives
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def _lda_direction(features: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Fisher's discriminant: the weights of the channels that best separate the two classes."""
    stroke, stone = features[labels], features[~labels]
    difference = stroke.mean(axis=0) - stone.mean(axis=0)
    within = np.atleast_2d(np.cov(stroke, rowvar=False) + np.cov(stone, rowvar=False))
    # A ridge: grey pictures (R = G = B) and constant classes make the scatter singular.
    ridge = 1e-6 * (np.trace(within) / len(within)) + 1e-12
    return np.linalg.solve(within + ridge * np.eye(len(within)), difference)


def legibility_auc(picture, mask, *, tile: int = TILE) -> float:
    """Held-out AUC of the best linear read-out of ``picture``'s channels for the stroke ``mask``.

    Parameters
    ----------
    picture : array_like
        ``(rows, cols)`` or ``(rows, cols, channels)``, aligned with ``mask``
        (any real values: 8-bit RGB, floats).
    mask : array_like of bool
        ``(rows, cols)``: True on stroke pixels; both classes present.
    tile : int, default: 32
        Side of the checkerboard tiles that split the pixels into two folds.

    Returns
    -------
    float
        The mean over the two folds of the AUC on one fold of the LDA
        read-out fitted on the other: 0.5 is chance, 1.0 a perfect separation.
    """
    values = np.asarray(picture, dtype=np.float64)
    labels = np.asarray(mask, dtype=bool)
    if values.ndim == 2:
        values = values[..., None]
    if values.ndim != 3 or values.shape[:2] != labels.shape:
        raise ValueError(f"picture must be (rows, cols[, channels]) like mask {labels.shape}, got {values.shape}")
    if not np.isfinite(values).all():
        raise ValueError("picture must be finite")
    rows, cols = np.indices(labels.shape)
    fold = ((rows // tile + cols // tile) % 2).astype(bool)
    features = values.reshape(-1, values.shape[2])
    labels, fold = labels.ravel(), fold.ravel()
    scores = []
    for train in (fold, ~fold):
        test = ~train
        if not (labels[train].any() and (~labels[train]).any() and labels[test].any() and (~labels[test]).any()):
            raise ValueError("mask: both folds need stroke and stone pixels (a larger picture or a smaller tile)")
        # Channels standardised on the training fold: the ridge is then relative to each channel's spread.
        centre, spread = features[train].mean(axis=0), features[train].std(axis=0)
        spread[spread == 0] = 1.0
        weights = _lda_direction((features[train] - centre) / spread, labels[train])
        scores.append(_auc(((features[test] - centre) / spread) @ weights, labels[test]))
    return float(np.mean(scores))


# -- the stone ------------------------------------------------------------------------------------


def _value_noise(rng, x, y, wavelength):
    """Smooth random field of unit variance, features about ``wavelength`` mm wide, fixed in stone coordinates.

    Random values on a lattice of step ``wavelength / 2`` mm, interpolated by cubic
    splines: the same stone at every grid size.
    """
    from scipy import ndimage

    step = wavelength / 2.0
    lattice = rng.standard_normal((int(STONE_HEIGHT / step) + 6, int(STONE_WIDTH / step) + 6))
    coords = np.stack([y / step + 2.5, x / step + 2.5])
    field = ndimage.map_coordinates(lattice, coords.reshape(2, -1), order=3, mode="nearest").reshape(x.shape)
    return (field - field.mean()) / (field.std() + 1e-12)


def _arc(cx, cy, rx, ry, start, stop, n=16):
    angles = np.radians(np.linspace(start, stop, n))
    return [(cx + rx * np.cos(a), cy + ry * np.sin(a)) for a in angles]


# Letters as strokes (polylines) in a unit box, y up.
GLYPHS = {
    "A": [[(0, 0), (0.5, 1), (1, 0)], [(0.22, 0.4), (0.78, 0.4)]],
    "C": [_arc(0.55, 0.5, 0.5, 0.5, 50, 310)],
    "D": [[(0.1, 0), (0.1, 1)], [(0.1, 1)] + _arc(0.4, 0.5, 0.55, 0.5, 90, -90) + [(0.1, 0)]],
    "E": [[(1, 1), (0.05, 1), (0.05, 0), (1, 0)], [(0.05, 0.5), (0.75, 0.5)]],
    "F": [[(1, 1), (0.05, 1), (0.05, 0)], [(0.05, 0.5), (0.75, 0.5)]],
    "H": [[(0, 0), (0, 1)], [(1, 0), (1, 1)], [(0, 0.5), (1, 0.5)]],
    "I": [[(0.5, 0), (0.5, 1)]],
    "L": [[(0.05, 1), (0.05, 0), (0.95, 0)]],
    "M": [[(0, 0), (0.05, 1), (0.5, 0.3), (0.95, 1), (1, 0)]],
    "N": [[(0, 0), (0, 1), (1, 0), (1, 1)]],
    "O": [_arc(0.5, 0.5, 0.5, 0.5, 0, 360, 28)],
    "P": [[(0.05, 0), (0.05, 1)], [(0.05, 1)] + _arc(0.5, 0.75, 0.45, 0.25, 90, -90) + [(0.05, 0.5)]],
    "R": [[(0.05, 0), (0.05, 1)], [(0.05, 1)] + _arc(0.5, 0.75, 0.45, 0.25, 90, -90) + [(0.05, 0.5)],
          [(0.45, 0.5), (1, 0)]],
    "S": [_arc(0.5, 0.75, 0.42, 0.25, 20, 270) + _arc(0.5, 0.25, 0.42, 0.25, 90, -160)],
    "T": [[(0, 1), (1, 1)], [(0.5, 1), (0.5, 0)]],
    "V": [[(0, 1), (0.5, 0), (1, 1)]],
    "X": [[(0, 0), (1, 1)], [(0, 1), (1, 0)]],
}


def _inscription_strokes(rng):
    """Polylines (arrays of (x, y) mm, y up from the slab's bottom edge) of three lines of random letters."""
    letters = sorted(GLYPHS)
    block_w = LETTERS_PER_LINE * LETTER_WIDTH + (LETTERS_PER_LINE - 1) * LETTER_GAP
    block_h = LINES * LETTER_HEIGHT + (LINES - 1) * LINE_GAP
    x0, y0 = (STONE_WIDTH - block_w) / 2, (STONE_HEIGHT + block_h) / 2 - LETTER_HEIGHT
    strokes = []
    for line in range(LINES):
        for k in range(LETTERS_PER_LINE):
            glyph = GLYPHS[letters[rng.integers(len(letters))]]
            # Cut by hand: each letter slightly off its place, size and upright.
            scale = LETTER_HEIGHT * rng.uniform(0.95, 1.05)
            angle = np.radians(rng.normal(0.0, 2.0))
            cx = x0 + k * (LETTER_WIDTH + LETTER_GAP) + rng.normal(0.0, 1.5)
            cy = y0 - line * (LETTER_HEIGHT + LINE_GAP) + rng.normal(0.0, 1.5)
            rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
            for polyline in glyph:
                unit = np.asarray(polyline, dtype=np.float64) * [LETTER_WIDTH / LETTER_HEIGHT, 1.0]
                strokes.append(unit * scale @ rotation.T + [cx, cy])
    return strokes


def _window(x_lo, x_hi, y_lo, y_hi, shape, spacing):
    """The (rows, cols) slices of the grid points within a box of stone coordinates (row 0 at the top)."""
    rows, cols = shape
    c0, c1 = int(np.floor(x_lo / spacing)), int(np.ceil(x_hi / spacing)) + 1
    r0, r1 = int(np.floor(rows - 1 - y_hi / spacing)), int(np.ceil(rows - 1 - y_lo / spacing)) + 1
    return slice(min(max(r0, 0), rows), min(max(r1, 0), rows)), slice(min(max(c0, 0), cols), min(max(c1, 0), cols))


def _distance_to_polylines(polylines, x, y, reach):
    """Distance (mm) of every point to the nearest polyline, computed within ``reach`` of each segment."""
    distance = np.full(x.shape, np.inf)
    spacing = x[0, 1] - x[0, 0]
    for line in polylines:
        for (ax, ay), (bx, by) in zip(line[:-1], line[1:]):
            window = _window(min(ax, bx) - reach, max(ax, bx) + reach, min(ay, by) - reach, max(ay, by) + reach,
                             x.shape, spacing)
            px, py = x[window], y[window]
            if px.size == 0:
                continue
            dx, dy = bx - ax, by - ay
            t = np.clip(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
            np.minimum(distance[window], np.hypot(px - ax - t * dx, py - ay - t * dy), out=distance[window])
    return distance


def _crack(rng, start, heading, length):
    """A meandering polyline: steps of 4 mm whose heading wanders."""
    points = [np.asarray(start, dtype=np.float64)]
    for _ in range(int(length / 4.0)):
        heading += rng.normal(0.0, 0.25) - 0.05 * (heading - np.round(heading / np.pi) * np.pi)
        points.append(points[-1] + 4.0 * np.array([np.cos(heading), np.sin(heading)]))
    return np.array(points)


def make_stone(grid: int = 512, seed: int = 0):
    """The worn inscription on a grid ``grid`` points across.

    Returns ``(height, mask, spacing)``: heights in mm as an image (row 0 at the
    top, i.e. at the largest y), the stroke mask alike, and the cell size in mm.
    """
    if grid < 128:
        raise ValueError(f"grid must be at least 128 points across, got {grid}")
    spacing = STONE_WIDTH / (grid - 1)
    rows = int(round(STONE_HEIGHT / spacing)) + 1
    # y up from the bottom edge; row 0 of the image is the top.
    x, y = np.meshgrid(np.arange(grid) * spacing, (rows - 1 - np.arange(rows)) * spacing)
    rng = np.random.default_rng(seed)

    # Inscription: V-grooves, worn by a smoothly varying depth.
    strokes = _inscription_strokes(rng)
    distance = _distance_to_polylines(strokes, x, y, STROKE_HALF_WIDTH + spacing)
    wear = MAX_WEAR * STROKE_DEPTH * np.clip(0.5 + 0.35 * _value_noise(rng, x, y, 60.0), 0.0, 1.0)
    groove = np.maximum(STROKE_DEPTH * (1.0 - distance / STROKE_HALF_WIDTH) - wear, 0.0)
    mask = groove > 0

    # Pits at the strokes' scale: smooth bowls, deepest at their centre.
    pits = np.zeros_like(x)
    for _ in range(PITS):
        cx, cy = rng.uniform(0, STONE_WIDTH), rng.uniform(0, STONE_HEIGHT)
        radius, depth = rng.uniform(*PIT_RADIUS), rng.uniform(*PIT_DEPTH)
        window = _window(cx - radius, cx + radius, cy - radius, cy + radius, x.shape, spacing)
        r2 = ((x[window] - cx) ** 2 + (y[window] - cy) ** 2) / radius**2
        np.maximum(pits[window], depth * np.clip(1.0 - r2, 0.0, None) ** 2, out=pits[window])

    # A crack from the left edge to the right one, and a branch from its middle.
    main = _crack(rng, (-5.0, rng.uniform(0.3, 0.7) * STONE_HEIGHT), rng.normal(0.0, 0.2), 1.15 * STONE_WIDTH)
    middle = main[len(main) // 2]
    branch = _crack(rng, middle, rng.choice([-1.0, 1.0]) * rng.uniform(0.6, 1.2), 0.35 * STONE_WIDTH)
    crack_distance = _distance_to_polylines([main, branch], x, y, CRACK_HALF_WIDTH + spacing)
    crack = CRACK_DEPTH * np.clip(1.0 - crack_distance / CRACK_HALF_WIDTH, 0.0, None)

    # The slab: undulations several times deeper than the strokes, and a fine grain.
    swell = 0.7 * _value_noise(rng, x, y, 180.0) + 0.3 * _value_noise(rng, x, y, 90.0)
    swell *= UNDULATION / np.ptp(swell)
    grain = GRAIN * _value_noise(rng, x, y, 2.5)
    height = swell + grain - np.maximum(np.maximum(groove, pits), crack)
    return height, mask, spacing


# -- pictures -------------------------------------------------------------------------------------


def _top_view(plotter, shape, spacing, z_range):
    """A parallel camera straight above the grid, one pixel per grid point (pixel centres on the points)."""
    rows, cols = shape
    centre = ((cols - 1) * spacing / 2, (rows - 1) * spacing / 2, float(np.mean(z_range)))
    plotter.enable_parallel_projection()
    plotter.camera.focal_point = centre
    plotter.camera.position = (centre[0], centre[1], centre[2] + 10.0 * max(rows, cols) * spacing)
    plotter.camera.up = (0.0, 1.0, 0.0)
    plotter.camera.parallel_scale = rows * spacing / 2
    plotter.reset_camera_clipping_range()


def _plotter(shape):
    import pyvista as pv

    rows, cols = shape
    plotter = pv.Plotter(off_screen=True, window_size=[cols, rows])
    plotter.background_color = "white"
    return plotter


def pvrelief_style_pictures(dataset, shape, spacing, z_range):
    """Each pvrelief style of the combined ``dataset``, seen from above on the grid.

    Returns ``{method: [("defaults", picture, seconds)]}``.
    """
    import pvrelief
    from pvrelief.shading.styles import STYLES

    pictures = {}
    for style in STYLES:
        start = time.perf_counter()
        plotter = _plotter(shape)
        try:
            pvrelief.add_relief(plotter, dataset, style=style, reset_camera=False)
            _top_view(plotter, shape, spacing, z_range)
            picture = plotter.screenshot(return_img=True)
        finally:
            plotter.close()
        pictures[f"pvrelief {style}"] = [("defaults", picture, time.perf_counter() - start)]
    return pictures


def vtk_pictures(dataset, shape, spacing, z_range):
    """PyVista's smooth shading of the height field, plain and with SSAO at each tried radius, from above.

    Returns ``{method: [(setting, picture, seconds), ...]}``.
    """
    from pvrelief import params

    surface = dataset.warp_by_scalar("relief_height").extract_surface(algorithm="dataset_surface")
    surface = surface.compute_normals(cell_normals=False, split_vertices=False)
    settings = [("VTK plain", "", None)]
    settings += [("VTK SSAO", f"radius {k * STROKE_WIDTH:g} mm", k * STROKE_WIDTH) for k in TRIED_SCALES]
    pictures = {}
    for name, setting, radius in settings:
        start = time.perf_counter()
        plotter = _plotter(shape)
        try:
            plotter.add_mesh(surface, color=params.BASE_COLOR, smooth_shading=True)
            _top_view(plotter, shape, spacing, z_range)
            if radius is not None:
                plotter.enable_ssao(radius=radius, bias=SSAO_BIAS, kernel_size=SSAO_SAMPLES, blur=True)
            picture = plotter.screenshot(return_img=True)
        finally:
            plotter.close()
        pictures.setdefault(name, []).append((setting, picture, time.perf_counter() - start))
    return pictures


def cli_picture(stone_path, output, shape, options=()):
    """``pvrelief render STONE [OPTIONS]`` (every default without options), as a user runs it, on the grid.

    Returns ``(picture on the grid, the CLI's picture, seconds)``. The CLI frames the
    stone with a margin at its own size: the stone's footprint in the picture (the
    bounding box of what differs from the background, the corner pixel's colour)
    maps onto the grid's first and last points.
    """
    import skimage.io
    from scipy import ndimage

    start = time.perf_counter()
    command = [sys.executable, "-m", "pvrelief", "render", str(stone_path), "-o", str(output), "-q", *options]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    image = skimage.io.imread(output)[..., :3].astype(np.float64)
    stone = np.any(image != image[0, 0], axis=2)
    found_rows, found_cols = np.nonzero(stone.any(axis=1))[0], np.nonzero(stone.any(axis=0))[0]
    r0, r1, c0, c1 = found_rows[0], found_rows[-1], found_cols[0], found_cols[-1]
    rows, cols = shape
    # The footprint's edges lie half a pixel outside the centres of its outermost pixels.
    pixel_rows = (r1 - r0 + 1) / (rows - 1)
    pixel_cols = (c1 - c0 + 1) / (cols - 1)
    if abs(pixel_rows / pixel_cols - 1.0) > 0.02 or min(r0, c0) == 0:
        raise RuntimeError(f"the CLI's picture does not frame the stone as expected: footprint rows {r0}-{r1}, "
                           f"columns {c0}-{c1} of {image.shape[:2]} for a grid of {shape}")
    # Average over a grid cell's footprint before sampling at the grid points.
    smooth = ndimage.gaussian_filter(image, sigma=(0.4 * pixel_rows, 0.4 * pixel_cols, 0))
    grid_rows, grid_cols = np.meshgrid(r0 - 0.5 + np.arange(rows) * pixel_rows,
                                       c0 - 0.5 + np.arange(cols) * pixel_cols, indexing="ij")
    resampled = np.stack([ndimage.map_coordinates(smooth[..., c], [grid_rows, grid_cols], order=1, mode="nearest")
                          for c in range(3)], axis=-1)
    return resampled, image, seconds


def rvt_pictures(height, spacing):
    """RVT's visualisations of the raster, each at the tried scales; None without rvt-py.

    Returns ``{method: [(setting, picture, seconds), ...]}``, a picture being a float
    raster (or an RGB of three, the multi-direction hillshade).
    """
    try:
        import rvt.vis
    except ImportError:
        return None
    pictures = {}

    def add(name, setting, picture, start, share=1):
        pictures.setdefault(name, []).append((setting, picture, (time.perf_counter() - start) / share))

    for k in TRIED_SCALES:
        length = k * STROKE_WIDTH
        cells = max(int(round(length / spacing)), 1)
        setting = f"radius {length:g} mm"
        start = time.perf_counter()
        result = rvt.vis.sky_view_factor(height, spacing, compute_svf=True, compute_opns=True,
                                         svf_n_dir=SVF_DIRECTIONS, svf_r_max=cells)
        add("RVT sky-view factor", setting, result["svf"], start, share=2)
        add("RVT openness +", setting, result["opns"], start, share=2)
        start = time.perf_counter()
        negative = rvt.vis.sky_view_factor(-height, spacing, compute_svf=False, compute_opns=True,
                                           svf_n_dir=SVF_DIRECTIONS, svf_r_max=cells)
        add("RVT openness -", setting, negative["opns"], start)
        # RVT takes SLRM radii of 10 to 50 cells only.
        slrm_cells = min(max(cells, 10), 50)
        slrm_setting = f"radius {slrm_cells * spacing:.3g} mm"
        if slrm_setting not in [tried for tried, _, _ in pictures.get("RVT SLRM", [])]:
            start = time.perf_counter()
            add("RVT SLRM", slrm_setting, rvt.vis.slrm(height, radius_cell=slrm_cells), start)
        start = time.perf_counter()
        msrm = rvt.vis.msrm(height, spacing, feature_min=MSRM_FEATURE_MIN, feature_max=length,
                            scaling_factor=MSRM_SCALING)
        add("RVT MSRM", f"features {MSRM_FEATURE_MIN:g} to {length:g} mm", msrm, start)

    start = time.perf_counter()
    bands = [rvt.vis.hillshade(height, spacing, spacing, sun_azimuth=azimuth, sun_elevation=HILLSHADE_ELEVATION)
             for azimuth in HILLSHADE_AZIMUTHS]
    add("RVT multi-hillshade", "", np.stack(bands, axis=-1), start)
    return pictures


def _finite(picture):
    """RVT leaves NaN at the border: the median of each channel there."""
    values = np.array(picture, dtype=np.float64)
    if values.ndim == 2:
        values = values[..., None]
    for c in range(values.shape[2]):
        channel = values[..., c]
        bad = ~np.isfinite(channel)
        if bad.any():
            channel[bad] = np.median(channel[~bad])
    return values


# -- output -------------------------------------------------------------------------------------


def _to_8bit(picture):
    """A picture for a person: 8-bit as it is, floats stretched from the 1st to the 99th percentile."""
    values = np.asarray(picture)
    if values.dtype == np.uint8:
        return values
    values = _finite(values)
    lo, hi = np.percentile(values, [1, 99], axis=(0, 1))
    stretched = np.clip((values - lo) / np.where(hi > lo, hi - lo, 1.0), 0, 1)
    if stretched.shape[2] == 1:
        stretched = np.repeat(stretched, 3, axis=2)
    return (255 * stretched).round().astype(np.uint8)


def _outline(mask):
    from scipy import ndimage

    return mask & ~ndimage.binary_erosion(mask)


def _slug(name):
    name = name.lower().replace(" +", " positive").replace(" -", " negative")
    return name.replace(" ", "_").replace("-", "_")


def save_pictures(out_dir, pictures, titles, height, mask):
    """Write the mask, the height, each picture with and without the mask's outline, and a contact sheet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import skimage.io

    out_dir = Path(out_dir)
    skimage.io.imsave(out_dir / "mask.png", (255 * mask).astype(np.uint8), check_contrast=False)
    skimage.io.imsave(out_dir / "height.png", _to_8bit(height), check_contrast=False)
    outline = _outline(mask)
    shown = {}
    for name, picture in pictures.items():
        image = _to_8bit(picture)
        skimage.io.imsave(out_dir / f"{_slug(name)}.png", image, check_contrast=False)
        overlay = image.copy()
        overlay[outline] = (255, 0, 0)
        skimage.io.imsave(out_dir / f"{_slug(name)}_overlay.png", overlay, check_contrast=False)
        shown[name] = image
    columns = 4
    rows = -(-(len(shown) + 1) // columns)
    aspect = mask.shape[0] / mask.shape[1]
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 4 * aspect * rows + 0.4 * rows))
    for axis in axes.ravel():
        axis.set_axis_off()
    axes.ravel()[0].imshow(mask, cmap="gray")
    axes.ravel()[0].set_title("stroke mask", fontsize=10)
    for axis, (name, image) in zip(axes.ravel()[1:], shown.items()):
        axis.imshow(image)
        axis.set_title(titles[name], fontsize=9)
    figure.tight_layout()
    figure.savefig(out_dir / "sheet.png", dpi=100)
    plt.close(figure)


def array_scores(dataset, mask):
    """The AUC of each ``relief_*`` point array of ``dataset`` read as a raster (its components as channels)."""
    rows, cols = mask.shape
    scores = {}
    for name in dataset.point_data.keys():
        values = np.asarray(dataset.point_data[name], dtype=np.float64)
        if not name.startswith("relief_") or values.size % (rows * cols) or values.size > 8 * rows * cols:
            continue
        if np.ptp(values, axis=0).max() == 0:  # constant: nothing to read
            continue
        # Point order is x fastest, y up: flip the rows to the picture's (row 0 at the top).
        scores[name] = legibility_auc(_finite(values.reshape(rows, cols, -1)[::-1]), mask)
    return scores


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=int, default=512, help="grid points across the slab, >= 128 (default: 512)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the stone (default: 0)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="folder for the stone, the pictures, their overlays and a contact sheet")
    parser.add_argument("--render-options", action="append", default=[], metavar="OPTIONS",
                        help="also score 'pvrelief render STONE OPTIONS', e.g. --render-options '--scales 15 25 35' "
                        "(repeat for more pictures; they are named 'pvrelief render 1', 2, ...)")
    parser.add_argument("--arrays", action="store_true",
                        help="also score each relief_* array of the default analysis as a raster")
    args = parser.parse_args(argv)
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pvrelief

    total = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        out_dir = Path(args.out) if args.out else Path(scratch)
        out_dir.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        height, mask, spacing = make_stone(args.grid, args.seed)
        stone_path = out_dir / "stone.npz"
        np.savez(stone_path, elevation=height, dx=spacing, dy=spacing)
        print(f"stone: {height.shape[1]} x {height.shape[0]} points, {spacing:.3f} mm cells, "
              f"{mask.mean():.1%} stroke pixels, heights {np.ptp(height):.1f} mm from lowest to highest "
              f"({time.perf_counter() - start:.1f} s)")
        z_range = (float(height.min()), float(height.max()))

        # {method: [(setting, picture, seconds), ...]}
        resampled, _, cli_seconds = cli_picture(stone_path, out_dir / "pvrelief_default_cli.png", height.shape)
        candidates = {"pvrelief default": [("pvrelief render, defaults", resampled, cli_seconds)]}
        for k, options in enumerate(args.render_options, start=1):
            resampled, _, cli_seconds = cli_picture(stone_path, out_dir / f"pvrelief_render_{k}_cli.png",
                                                    height.shape, shlex.split(options))
            candidates[f"pvrelief render {k}"] = [(options, resampled, cli_seconds)]
        start = time.perf_counter()
        dataset = pvrelief.combine(pvrelief.analyze(pvrelief.read(stone_path)))
        analysis_seconds = time.perf_counter() - start
        candidates.update(pvrelief_style_pictures(dataset, height.shape, spacing, z_range))
        candidates.update(vtk_pictures(dataset, height.shape, spacing, z_range))
        rvt = rvt_pictures(height, spacing)
        if rvt is None:
            print("RVT is missing (pip install --no-deps rvt-py): its methods are not scored")
        else:
            candidates.update(rvt)

        # Each method at its best setting.
        best, tried = {}, {}
        for name, options in candidates.items():
            tried[name] = [(setting, legibility_auc(_finite(picture), mask)) for setting, picture, _ in options]
            pick = max(range(len(options)), key=lambda i: tried[name][i][1])
            best[name] = (options[pick][0], tried[name][pick][1], options[pick][2], options[pick][1])
        # The CLI's picture and the aligned render of the same style must coincide: a check of the resampling.
        from skimage.registration import phase_cross_correlation

        shift = phase_cross_correlation(best["pvrelief combined"][3][..., 1].astype(np.float64),
                                        best["pvrelief default"][3][..., 1], upsample_factor=10)[0]
        print(f"alignment: the CLI's picture lies ({shift[1]:+.1f}, {shift[0]:+.1f}) grid cells (x, y) "
              f"from the aligned render of the same style")
        if args.out:
            titles = {name: f"{name}: {b[1]:.3f}" + (f"\n{b[0]}" if b[0] not in ("", "defaults") else "")
                      for name, b in best.items()}
            save_pictures(out_dir, {name: b[3] for name, b in best.items()}, titles, height, mask)

    names = sorted(best, key=lambda name: best[name][1], reverse=True)
    width = max(len(name) for name in names)
    setting_width = max(len(best[name][0]) for name in names)
    print(f"\n{'method':<{width}}  {'setting':<{setting_width}}  {'AUC':>6}  {'seconds':>7}")
    for name in names:
        setting, score, seconds, _ = best[name]
        if name.startswith("pvrelief") and name != "pvrelief default":
            seconds += analysis_seconds
        print(f"{name:<{width}}  {setting:<{setting_width}}  {score:6.3f}  {seconds:7.1f}")
    print(f"\n(seconds: pvrelief styles include the analysis, {analysis_seconds:.1f} s; the default is the whole "
          "CLI run; the others are the best setting's own time)")
    print("settings tried:")
    for name in names:
        if len(tried[name]) > 1:
            print(f"  {name}: " + ", ".join(f"{setting} {score:.3f}" for setting, score in tried[name]))
    if args.arrays:
        print("\nrelief arrays of the default analysis, scored as rasters:")
        scores = array_scores(dataset, mask)
        for name in sorted(scores, key=scores.get, reverse=True):
            print(f"  {name:<28} {scores[name]:6.3f}")
    print(f"\ntotal: {time.perf_counter() - total:.1f} s")
    if args.out:
        print(f"pictures in {args.out}: <method>.png, <method>_overlay.png (mask outline in red), sheet.png")


if __name__ == "__main__":
    main()
