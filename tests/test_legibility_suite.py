"""The legibility suite's synthetic cases (benchmarks/legibility/cases.py), tiny, without rendering or bench data."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

SUITE = Path(__file__).resolve().parent.parent / "benchmarks" / "legibility"


@pytest.fixture(scope="module")
def cases():
    sys.path.insert(0, str(SUITE))
    try:
        import cases as module
    finally:
        sys.path.remove(str(SUITE))
    return module


def test_the_split_is_even_and_every_family_is_in_both(cases):
    splits = [split for _, split, _, _ in cases.CASES.values()]
    assert splits.count("tune") == splits.count("held-out")
    for family in {family for family, _, _, _ in cases.CASES.values()}:
        assert {split for f, split, _, _ in cases.CASES.values() if f == family} == set(cases.SPLITS)
    assert cases.select(split="held-out") == [n for n, v in cases.CASES.items() if v[1] == "held-out"]


def test_earthworks_raise_and_lower_the_terrain_where_their_masks_say(cases):
    rng = np.random.default_rng(0)
    delta, convex, concave = cases.add_earthworks(rng, (128, 128), 1.0, density=2.0)
    assert 0.005 < convex.mean() < 0.2 and 0.005 < concave.mean() < 0.2 and not (convex & concave).any()
    assert delta[convex].min() > 0.0 and delta[concave].max() < 0.0
    assert 0.1 <= max(delta.max(), -delta.min()) <= 0.6 + 1e-9
    # The synthetic case: the terrain plus those earthworks, deterministic from the seed.
    case = cases.make("earthworks-rolling", seed=3, size=128)
    again = cases.make("earthworks-rolling", seed=3, size=128)
    assert np.array_equal(case.height, again.height) and np.array_equal(case.mask, case.convex | case.concave)


def test_inscriptions_are_the_stone_with_parameters(cases):
    bench = cases.bench

    height, mask, _ = cases.make_inscription(seed=0, grid=128)
    stone_height, stone_mask, _ = bench.make_stone(128, 0)
    assert np.array_equal(height, stone_height) and np.array_equal(mask, stone_mask)
    flat, flat_mask, spacing = cases.make_inscription(seed=1, spacing=3.2, ratio=25.0, pits=False, crack=False)
    assert flat.shape == (round(300 / 3.2) + 1, round(400 / 3.2) + 1) and spacing == 3.2
    assert 0.05 < flat_mask.mean() < 0.3
    # The strokes are cut: below the stone around them (the undulation removed by a local median).
    from scipy import ndimage

    local = flat - ndimage.median_filter(flat, size=9)
    assert np.median(local[flat_mask]) < -0.5 and abs(np.median(local[~flat_mask])) < 0.3
    assert np.ptp(flat) > 0.8 * 25 * bench.STROKE_DEPTH  # undulation 1:25


def test_grooves_are_cut_along_the_normal_on_the_front(cases):
    import pyvista as pv

    sphere = pv.Sphere(radius=1.0, theta_resolution=120, phi_resolution=120)
    side, up = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    cut = cases.cut_grooves(sphere, side, up, (0.2, 0.8, 0.3, 0.7), half_width=0.03, depth=0.01, seed=0)
    feature = np.asarray(cut.point_data["feature"])
    radius = np.linalg.norm(cut.points, axis=1)
    grooved = feature > 0
    assert 0.002 < grooved.mean() < 0.2
    assert np.allclose(radius[grooved], 1.0 - 0.01 * feature[grooved], atol=2e-3)  # inwards along the normal
    assert (np.asarray(cut.points)[grooved] @ side).min() > 0.3  # only on the side the camera sees


def test_the_score_separates_the_mask_from_noise(cases):
    score = cases.bench.legibility_auc
    case = cases.make("earthworks-rolling", seed=0, size=128)
    assert score(case.mask, case.mask) == 1.0
    noise = np.random.default_rng(1).random(case.mask.shape + (3,))
    assert abs(score(noise, case.mask) - 0.5) < 0.05
