"""The table of relief arrays (pvrelief.arrays): everything that lists arrays follows it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import pvrelief
from pvrelief import arrays
from pvrelief._resources import read_resource
from pvrelief.combine.inputs import read_analysis
from pvrelief.combine.opencl import build_options
from pvrelief.combine.reference import NumpyPrepared

ROOT = Path(__file__).resolve().parents[1]


def tiny_analysis(n=5, directions=2, scales=(5, 9)):
    mesh = pvrelief.height_field(np.zeros((n, n)))
    mesh.point_data["relief_fits"] = np.tile([0.0, 0.1, -0.5, 0.2, 0.1], (n * n, directions * len(scales))).astype(
        np.float32)
    mesh.point_data["relief_frame"] = np.tile([1.0, 0, 0], (n * n, 1))
    mesh.point_data["relief_base_normal"] = np.tile([0, 0, 1.0], (n * n, 1))
    mesh.field_data["relief_scales"] = np.array(scales, np.int32)
    mesh.field_data["relief_directions"] = np.array([directions], np.int32)
    mesh.field_data["relief_spacing"] = np.array([0.1])
    return mesh


def test_numpy_reference_returns_the_table_s_arrays():
    prepared = NumpyPrepared(read_analysis(tiny_analysis()))
    outputs = prepared.combine(pvrelief.params.CombineParameters(feature_filter=None).for_scales(2))
    assert list(outputs) == [a.name for a in arrays.COMBINED]
    for array in arrays.COMBINED:
        assert outputs[array.name].dtype == np.dtype(array.dtype)
        assert outputs[array.name].shape[1:] == (() if array.components == 1 else (array.n_components(2),))


def test_kernel_writes_every_output_slot_once():
    source = read_resource("kernels", "combine.cl")
    written = re.findall(r"(?:SCALAR|VECTOR)\((RELIEF_OUT_\w+)\)", source)
    assert sorted(written) == sorted(a.macro for a in arrays.COMBINED)
    options = build_options(8, 3)
    for array in arrays.COMBINED:
        assert sum(option.startswith(f"-D{array.macro}=") for option in options) == 1


def test_output_layout_tiles_the_buffer():
    n, n_pad, S = 13, 16, 3
    layout = arrays.output_layout(n, n_pad, S)
    spans = sorted(layout.values())
    assert spans[0][0] == 0
    end = 0
    for (offset, length), name in zip(spans, layout):
        assert offset >= end
        end = offset + length
    assert end <= arrays.output_size(n, n_pad, S)
    assert sum(length for _, length in spans) == sum(n * a.n_components(S) for a in arrays.COMBINED)


def test_shader_declares_what_the_actor_maps():
    from pvrelief.shading import _glsl

    vertex = _glsl.compose(*_glsl.RELIEF_REPLACEMENTS[0][3])
    for array in arrays.SHADED:
        assert re.search(rf"\bin (float|vec\d) {array.attribute};", vertex), array.name
    # the per-cell shading reads the same arrays, plus the detailed normal
    cells = pytest.importorskip("pvrelief.shading.cells")
    assert set(cells.SHADING_INPUTS) == {a.name for a in arrays.SHADED} | {"relief_detail_normal"}


def test_readme_table_is_generated_from_the_table():
    table = arrays.markdown_table("combine")
    assert table in (ROOT / "README.md").read_text(encoding="utf-8"), f"paste into the README:\n{table}"


def test_product_bands_follow_the_table(tmp_path):
    """The default GeoTIFF products are the table's one-value and labelled combined arrays, named by its labels."""
    rasterio = pytest.importorskip("rasterio")
    from pvrelief.raster import DEFAULT_PRODUCTS, write_products

    combined = pvrelief.combine(tiny_analysis(), backend="numpy")
    write_products(combined, tmp_path / "products.tif")
    with rasterio.open(tmp_path / "products.tif") as f:
        names = f.descriptions
    expected = [name for a in arrays.PRODUCTS for name in arrays.component_names(a.name, a.n_components(2))]
    assert list(names) == expected and "relief_membership_inflection" in names
    assert "relief_normal" not in dict(DEFAULT_PRODUCTS) and "relief_visibility" in dict(DEFAULT_PRODUCTS)
