"""The legibility benchmark's score and stone (benchmarks/bench_legibility.py), without RVT or rendering."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_legibility.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_legibility", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def mask():
    """Letter-like strokes: a few bars and a ring, about 15% of the pixels."""
    rows, cols = np.indices((128, 160))
    strokes = np.zeros((128, 160), dtype=bool)
    strokes[20:110, 20:28] = True
    strokes[20:28, 20:70] = True
    strokes[60:68, 90:150] = True
    ring = np.hypot(rows - 64, cols - 110)
    return strokes | ((ring > 30) & (ring < 37))


def test_the_mask_itself_scores_one(bench, mask):
    assert bench.legibility_auc(mask, mask) == 1.0
    # As an 8-bit RGB picture, and inverted (dark strokes on light stone).
    rgb = np.repeat((255 * ~mask).astype(np.uint8)[..., None], 3, axis=2)
    assert bench.legibility_auc(rgb, mask) == 1.0


def test_noise_scores_one_half(bench, mask):
    noise = np.random.default_rng(1).integers(0, 256, size=mask.shape + (3,), dtype=np.uint8)
    assert abs(bench.legibility_auc(noise, mask) - 0.5) < 0.03


def test_monotone_transforms_of_a_grey_picture_keep_the_score(bench, mask):
    rng = np.random.default_rng(2)
    grey = 0.8 * mask + rng.normal(size=mask.shape)  # overlapping classes: a score well inside (0.5, 1)
    score = bench.legibility_auc(grey, mask)
    assert 0.6 < score < 0.9
    for transformed in (np.exp(grey), -grey, grey**3, np.arctan(5 * grey)):
        assert bench.legibility_auc(transformed, mask) == pytest.approx(score, abs=1e-12)
    # The same grey in three equal channels (a singular scatter) scores the same.
    assert bench.legibility_auc(np.repeat(grey[..., None], 3, axis=2), mask) == pytest.approx(score, abs=1e-12)


def test_the_read_out_combines_channels(bench, mask):
    """Strokes that differ from the stone in hue only, at equal brightness, separate fully."""
    rng = np.random.default_rng(3)
    brightness = rng.uniform(0.2, 0.8, mask.shape)
    shift = np.where(mask, 0.1, -0.1)
    picture = np.stack([brightness + shift, brightness - shift, brightness], axis=-1)
    assert bench.legibility_auc(picture, mask) == 1.0
    # No single channel does it.
    assert all(bench.legibility_auc(picture[..., c], mask) < 0.8 for c in range(3))


def test_the_score_drops_as_the_picture_loses_the_strokes(bench, mask):
    rng = np.random.default_rng(4)
    noise = rng.normal(size=mask.shape)
    scores = [bench.legibility_auc(signal * mask + noise, mask) for signal in (4.0, 1.0, 0.25)]
    assert scores[0] > scores[1] > scores[2] > 0.5


def test_bad_pictures_are_refused(bench, mask):
    with pytest.raises(ValueError, match="picture"):
        bench.legibility_auc(np.zeros((10, 10)), mask)
    with pytest.raises(ValueError, match="finite"):
        bench.legibility_auc(np.full(mask.shape, np.nan), mask)
    with pytest.raises(ValueError, match="mask"):
        bench.legibility_auc(np.zeros(mask.shape), np.zeros(mask.shape, dtype=bool))


def test_the_stone_is_a_worn_inscription(bench):
    height, mask, spacing = bench.make_stone(256, seed=5)
    assert height.shape == (192, 256) and mask.shape == height.shape
    assert spacing == pytest.approx(bench.STONE_WIDTH / 255)
    assert 0.05 < mask.mean() < 0.3
    # The undulations dwarf the strokes ...
    assert np.ptp(height) > 3 * bench.STROKE_DEPTH
    # ... yet the strokes are cut into their surroundings (heights relative to a local mean).
    from scipy import ndimage

    detail = height - ndimage.uniform_filter(height, size=int(4 * bench.STROKE_HALF_WIDTH / spacing))
    assert np.median(detail[mask]) < np.median(detail[~mask]) - 0.5
    again, same_mask, _ = bench.make_stone(256, seed=5)
    np.testing.assert_array_equal(again, height)
    np.testing.assert_array_equal(same_mask, mask)
    assert not np.array_equal(bench.make_stone(256, seed=6)[1], mask)


def test_rvt_is_optional(bench, monkeypatch):
    monkeypatch.setitem(sys.modules, "rvt", None)  # import rvt raises ImportError
    monkeypatch.setitem(sys.modules, "rvt.vis", None)
    assert bench.rvt_pictures(np.zeros((16, 16)), 1.0) is None
