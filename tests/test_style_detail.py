"""Every style at its defaults shows at least the detail of plain (band-limited contrast energy)."""

from __future__ import annotations

import numpy as np
import pytest

import pvrelief
from pvrelief.shading.detail import style_energies
from pvrelief.shading.picture import picture, save_picture


@pytest.fixture(scope="module")
def engraved():
    """A height field with strokes (grooves), pits and ridges at the analysis' scales, and fine texture."""
    n = 160
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.6, round(0.6 * n)))
    rng = np.random.default_rng(3)
    height = 0.02 * np.sin(3 * x)  # a gentle base
    for _ in range(14):
        cx, cy, r = rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.5), rng.uniform(0.02, 0.05)
        height += rng.choice([-1, 1]) * 0.01 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / r**2)
    height -= 0.008 * np.exp(-(((y - 0.3) - 0.2 * np.sin(8 * x)) / 0.012) ** 2)  # a winding groove
    height += 0.0005 * rng.normal(size=height.shape)
    grid = pvrelief.height_field(height, spacing=1 / (n - 1))
    return pvrelief.combine(pvrelief.analyze(grid, scales=(9, 15, 21), directions=8, backend="numpy"))


@pytest.fixture(scope="module")
def valleys():
    """A DEM-like height field: broad ridges and valleys, the fine detail (ditches, field edges) in the valleys.

    Accessibility darkens the valleys, where the detail is: as a factor on the
    whole shading (the former formula) it showed 0.77 times plain's detail here.
    """
    n = 160
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.6, round(0.6 * n)))
    rng = np.random.default_rng(4)
    base = 0.04 * np.cos(2 * np.pi * 3 * x + 0.5 * np.sin(5 * y))
    floor = np.clip(-base / 0.04, 0, 1) ** 2  # 1 on the valley floors, 0 on the ridges
    fine = 0.3 * rng.normal(size=x.shape)
    for _ in range(40):
        angle, offset = rng.uniform(0, np.pi), rng.uniform(0, 1)
        fine -= np.exp(-((np.cos(angle) * x + np.sin(angle) * y - offset) / 0.006) ** 2)
    grid = pvrelief.height_field(base + 0.006 * floor * fine, spacing=1 / (n - 1))
    return pvrelief.combine(pvrelief.analyze(grid, scales=(9, 15, 21), directions=8, backend="numpy"))


@pytest.mark.parametrize("surface", ["engraved", "valleys"])
def test_every_style_at_its_defaults_shows_at_least_the_detail_of_plain(surface, request):
    energies = style_energies(request.getfixturevalue(surface), size=(400, 240))
    for style, value in energies.items():
        # enhanced normals turn the normals of the features only: with the automatic feature filter (the
        # default), the valleys' broad bends are left as plain draws them (1.6% more detail there)
        margin = 1.01 if style == "enhanced_normals" else 1.02
        assert value >= margin * energies["plain"] or style == "plain", (style, energies)


def test_the_fitted_normal_alone_is_softer_than_plain(engraved):
    """The measure tells soft from detailed: the fitted normal alone (the former enhanced style) is softer."""
    plain = style_energies(engraved, size=(400, 240))["plain"]
    smooth = engraved.copy()
    smooth["relief_detail_normal"] = engraved["relief_normal"]
    soft = style_energies(smooth, size=(400, 240))["plain"]
    assert soft < 0.8 * plain


def test_enhanced_normals_at_beta_0_is_plain(engraved, tmp_path):
    import skimage.io

    flat = pvrelief.combine(engraved, beta=0.0)
    for style in ("plain", "enhanced_normals"):
        save_picture(picture(flat, style=style, size=(200, 120)), tmp_path / f"{style}.png")
    plain, enhanced = (skimage.io.imread(tmp_path / f"{s}.png").astype(int) for s in ("plain", "enhanced_normals"))
    assert np.abs(plain - enhanced).max() <= 2

