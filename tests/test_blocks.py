"""Large meshes in bounded memory: block-by-block analysis and combination, the walks' vertex sets and order,
the automatic filter's sample, the compact topology, pictures drawn in pieces, the stiffness as its upper
triangle, PLY triangles read as they are."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import pyvista as pv
import scipy.sparse as sp

import pvrelief
from pvrelief import arrays, workflow
from pvrelief._opencl import opencl_available
from pvrelief.analysis import opencl, reference
from pvrelief.analysis.inputs import prepare, tangent_frame
from pvrelief.analysis.topology import build_topology
from pvrelief.blocks import relief_bands, relief_blocks
from pvrelief.combine.reference import filter_sample
from pvrelief.params import FEATURE_FILTER_SAMPLE, GRID_FILTER_SAMPLE, AnalysisParameters, CombineParameters

needs_opencl = pytest.mark.skipif(not opencl_available(), reason="no OpenCL")
combine_reference = sys.modules["pvrelief.combine.reference"]  # (pvrelief.combine is also the function)


@pytest.fixture(scope="module")
def lumpy():
    """A closed lumpy sphere, decomposed: about 10,000 vertices."""
    sphere = pv.Sphere(theta_resolution=50, phi_resolution=50).subdivide(1)
    x, y, z = sphere.points.T
    sphere.points = sphere.points * (1 + 0.03 * np.sin(12 * x) * np.cos(9 * y))[:, None]
    return pvrelief.decompose(sphere, scale=0.08)


@pytest.mark.parametrize("feature_filter", ["auto", None, (0.01, 0.05)])
def test_blocks_give_the_combination_of_the_whole_analysis_point_for_point(lumpy, backend, feature_filter,
                                                                          monkeypatch):
    # a sample smaller than the mesh, blocks smaller than both: every path of relief_blocks is taken
    monkeypatch.setattr(combine_reference, "FEATURE_FILTER_SAMPLE", 700)
    analysis = AnalysisParameters(scales=(9, 15), directions=4)
    combination = CombineParameters(feature_filter=feature_filter)
    whole = workflow.relief(lumpy, analysis=analysis, combination=combination, backend=backend, keep_fits=True)
    blocks = relief_blocks(lumpy, analysis, combination, backend=backend, block=1000)
    assert "relief_fits" not in blocks.point_data
    for name in whole.point_data.keys():
        if name != "relief_fits":
            np.testing.assert_array_equal(blocks.point_data[name], whole.point_data[name], err_msg=name)
    for name in whole.field_data.keys():
        np.testing.assert_array_equal(blocks.field_data[name], whole.field_data[name], err_msg=name)
    assert blocks.n_points == whole.n_points and np.array_equal(blocks.regular_faces, whole.regular_faces)
    assert "relief_fits" not in lumpy.point_data and "relief_membership" not in lumpy.point_data  # untouched


@pytest.fixture(scope="module")
def hills():
    """A height field with a hole and a lopsided edge: every kernel of the grid fits, about 6,000 cells."""
    y, x = np.mgrid[0:70, 0:90] * 0.1
    height = 0.3 * np.sin(2 * x) * np.cos(3 * y) + 0.05 * np.sin(11 * x + 7 * y)
    height[30:36, 40:47] = np.nan  # nodata
    return pvrelief.height_field(height, spacing=(0.1, 0.1), nodata=np.nan)


@needs_opencl
@pytest.mark.parametrize("feature_filter", ["auto", None, (0.01, 0.05)])
def test_bands_give_the_combination_of_the_whole_analysis_cell_for_cell(hills, feature_filter, monkeypatch):
    # a sample smaller than the grid, bands smaller than both, the last one shorter: every path of relief_bands
    monkeypatch.setattr(combine_reference, "FEATURE_FILTER_SAMPLE", 1500)
    monkeypatch.setattr(combine_reference, "GRID_FILTER_SAMPLE", 1000)
    analysis = AnalysisParameters(scales=(9, 15), directions=4)
    combination = CombineParameters(feature_filter=feature_filter)
    whole = workflow.relief(hills, analysis=analysis, combination=combination, backend="opencl", keep_fits=True)
    bands = relief_bands(hills, analysis, combination, band=1000)
    assert "relief_fits" not in bands.point_data
    assert list(bands.point_data.keys()) == [name for name in whole.point_data.keys() if name != "relief_fits"]
    for name in bands.point_data.keys():
        np.testing.assert_array_equal(bands.point_data[name], whole.point_data[name], err_msg=name)
    for name in whole.field_data.keys():
        np.testing.assert_array_equal(bands.field_data[name], whole.field_data[name], err_msg=name)
    assert "relief_membership" not in hills.point_data  # untouched


@needs_opencl
def test_a_raster_picture_without_fits_goes_band_by_band(hills, monkeypatch):
    import pvrelief.blocks

    calls = []
    original = pvrelief.blocks.relief_bands
    monkeypatch.setattr(workflow, "relief_bands", lambda *a, **k: calls.append(1) or original(*a, **k))
    seen = []
    out = workflow.relief(hills, scales=(9, 15), directions=4, keep_fits=False,
                          progress=lambda done, total: seen.append((done, total)))
    assert calls == [1] and "relief_fits" not in out.point_data and "relief_membership" in out.point_data
    assert seen[-1] == (2.0, 2) and all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))
    numpy = workflow.relief(hills, scales=(9, 15), directions=4, keep_fits=False, backend="numpy")
    assert calls == [1] and "relief_membership" in numpy.point_data  # the NumPy reference: the whole analysis


def test_a_picture_without_fits_goes_block_by_block(lumpy, monkeypatch):
    import pvrelief.blocks

    calls = []
    original = pvrelief.blocks.relief_blocks
    monkeypatch.setattr(workflow, "relief_blocks", lambda *a, **k: calls.append(1) or original(*a, **k))
    monkeypatch.setattr(opencl, "_CHUNK_ITEMS", 4096)  # launches of 1,024 vertices
    seen = []
    out = workflow.relief(lumpy, scales=(9, 15), directions=4, keep_fits=False,
                          progress=lambda done, total: seen.append((done, total)))
    assert calls == [1] and "relief_fits" not in out.point_data and "relief_membership" in out.point_data
    assert seen[-1] == (2.0, 2) and all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))
    if opencl_available():  # the fits report as they go, launch by launch
        assert len([done for done, _ in seen if done < 1]) >= 8
    kept = workflow.relief(lumpy, scales=(9, 15), directions=4, keep_fits=True)
    assert calls == [1] and "relief_fits" in kept.point_data  # the fits kept: the whole analysis


def test_the_list_holding_a_scan_is_emptied_and_the_scan_decomposed():
    holder = [pv.Sphere(theta_resolution=30, phi_resolution=30)]
    out = workflow.relief(holder, scales=(9,), directions=4, keep_fits=False)
    assert holder == [] and "relief_height" in out.point_data and "relief_membership" in out.point_data
    with pytest.raises(TypeError, match="a list holding one"):
        workflow.relief([], scales=(9,))


def test_the_filter_sample_is_fixed_stratified_and_everything_when_small():
    assert np.array_equal(filter_sample(1000), np.arange(1000))
    n = 3 * FEATURE_FILTER_SAMPLE + 17
    sample = filter_sample(n)
    assert len(sample) == FEATURE_FILTER_SAMPLE and np.array_equal(sample, filter_sample(n))
    assert np.all(np.diff(sample) > 0) and sample[0] >= 0 and sample[-1] < n
    # one in each run of n / FEATURE_FILTER_SAMPLE point numbers
    runs = np.arange(FEATURE_FILTER_SAMPLE + 1) * n // FEATURE_FILTER_SAMPLE
    assert np.all((sample >= runs[:-1]) & (sample < runs[1:]))


def test_a_height_fields_filter_sample_is_strips_of_whole_rows_one_in_each_run_of_rows():
    from pvrelief.combine.reference import FILTER_STRIPS, filter_strips

    ny, nx = 1000, 1000
    strips = filter_strips(ny, nx)
    assert strips == filter_strips(ny, nx) and len(strips) == FILTER_STRIPS
    heights = {stop - first for first, stop in strips}
    assert heights == {GRID_FILTER_SAMPLE // nx // FILTER_STRIPS}  # 2 rows each
    runs = np.arange(FILTER_STRIPS + 1) * ny // FILTER_STRIPS
    firsts, stops = np.array(strips).T
    assert np.all((firsts >= runs[:-1]) & (stops <= runs[1:]))
    sample = filter_sample(ny * nx, nx)
    rows = np.unique(sample // nx)
    assert len(sample) == len(rows) * nx == sum(stop - first for first, stop in strips) * nx  # whole rows
    assert GRID_FILTER_SAMPLE - FILTER_STRIPS * nx < len(sample) <= GRID_FILTER_SAMPLE
    assert np.array_equal(filter_sample(300 * 500, 500), np.arange(300 * 500))  # within FEATURE_FILTER_SAMPLE: all
    long_rows = filter_strips(10, 10 * GRID_FILTER_SAMPLE)  # a row longer than the sample: one row
    assert len(long_rows) == 1 and long_rows[0][1] - long_rows[0][0] == 1


@needs_opencl
@pytest.mark.parametrize("sample", [1500, 10**6])
def test_bands_fit_every_cell_once_and_the_samples_rows_once_more(hills, sample, monkeypatch):
    from pvrelief.analysis import opencl as analysis_opencl
    from pvrelief.combine.reference import filter_strips

    monkeypatch.setattr(combine_reference, "FEATURE_FILTER_SAMPLE", sample)
    monkeypatch.setattr(combine_reference, "GRID_FILTER_SAMPLE", 1000)
    fitted = []
    original = analysis_opencl.GridFits.fit

    def counted(self, window=None, **kwargs):
        fitted.append((window[0].stop - window[0].start) * (window[1].stop - window[1].start))
        return original(self, window, **kwargs)

    monkeypatch.setattr(analysis_opencl.GridFits, "fit", counted)
    relief_bands(hills, AnalysisParameters(scales=(9, 15), directions=4), CombineParameters(feature_filter="auto"),
                 band=1000)
    ny, nx = 70, 90
    rows = sum(stop - first for first, stop in filter_strips(ny, nx)) if sample < ny * nx else 0
    assert sum(fitted) == ny * nx + rows * nx  # a raster within the sample: fitted once, in one band


def test_the_automatic_thresholds_are_read_on_the_sample(lumpy, monkeypatch):
    """Above the sample size the thresholds are the quantiles of the sample's points, the same on both backends."""
    monkeypatch.setattr(combine_reference, "FEATURE_FILTER_SAMPLE", 2000)
    analysis = pvrelief.analyze(lumpy, scales=(9, 15), directions=4)
    from pvrelief.combine.inputs import read_analysis
    from pvrelief.combine.reference import NumpyPrepared, auto_feature_filter
    from pvrelief.params import FEATURE_FILTER_QUANTILES

    data = read_analysis(analysis)
    prepared = NumpyPrepared(data)
    rows = filter_sample(analysis.n_points)
    assert len(rows) == 2000
    expected = auto_feature_filter(prepared.sums["filter"][rows], prepared.sums["w_feature"][rows], 4)
    assert prepared.auto_feature_filter() == expected
    everything = auto_feature_filter(prepared.sums["filter"], prepared.sums["w_feature"], 4)
    assert expected != everything and np.allclose(expected, everything, rtol=0.2)  # a sample, close to the whole
    assert FEATURE_FILTER_QUANTILES == (0.4, 0.8)
    if opencl_available():
        from pvrelief.combine.opencl import OpenCLPrepared

        np.testing.assert_allclose(OpenCLPrepared(data).auto_feature_filter(data), expected, rtol=1e-5)


def _walks(mesh, walks_of):
    relief = prepare(mesh)
    frame = tangent_frame(relief.base_normal)
    dt = relief.mean_edge_length / 2
    return walks_of.MeshWalks(relief, frame, (9, 15), 4, dt), walks_of.fit_mesh(relief, frame, (9, 15), 4, dt)


@pytest.mark.parametrize("walks_of", [reference, pytest.param(opencl, marks=needs_opencl)])
def test_the_walks_fit_any_vertex_set_as_the_whole_analysis_does(lumpy, walks_of):
    walks, whole = _walks(lumpy, walks_of)
    rng = np.random.default_rng(3)
    some = rng.choice(lumpy.n_points, 300, replace=False)  # any order, scattered
    np.testing.assert_array_equal(walks.fit(some), whole[some])
    np.testing.assert_array_equal(walks.fit(range(200, 900)), whole[200:900])
    assert walks.fit(np.zeros(0, dtype=int)).shape == (0, 4, 2, 5)
    with pytest.raises(ValueError, match="within"):
        walks.fit([lumpy.n_points])


@needs_opencl
def test_the_walks_order_is_spatial_and_the_fits_do_not_depend_on_it(lumpy):
    walks, whole = _walks(lumpy, opencl)
    order = walks.order
    assert np.array_equal(np.sort(order), np.arange(lumpy.n_points))
    points = np.asarray(lumpy.points)
    # consecutive vertices of the walks' order are far nearer each other than in the mesh's own numbering
    step_order = np.linalg.norm(np.diff(points[order], axis=0), axis=1).mean()
    shuffled = np.random.default_rng(0).permutation(lumpy.n_points)
    assert step_order < 0.2 * np.linalg.norm(np.diff(points[shuffled], axis=0), axis=1).mean()
    np.testing.assert_array_equal(walks.fit(order[1000:3000]), whole[order[1000:3000]])
    # the NumPy reference, which walks the mesh as numbered, agrees
    np.testing.assert_allclose(np.nan_to_num(whole), np.nan_to_num(_walks(lumpy, reference)[1]), atol=1e-3)


def _brute_topology(triangles, n):
    """Neighbours by a dictionary of directed edges: the definition of MeshTopology."""
    edges = {}
    for t, tri in enumerate(triangles):
        for s in range(3):
            a, b = tri[s], tri[(s + 1) % 3]
            edges.setdefault((min(a, b), max(a, b)), []).append((t, s))
    neighbours = np.full((len(triangles), 3), -1)
    for sides in edges.values():
        if len(sides) == 2:
            (t, s), (u, r) = sides
            neighbours[t, s], neighbours[u, r] = 4 * u + r, 4 * t + s
    ring = [[] for _ in range(n)]
    for t, tri in enumerate(triangles):
        for v in tri:
            ring[v].append(t)
    return neighbours, ring


def test_topology_matches_its_definition_on_borders_and_non_manifold_edges():
    mesh = pv.Plane(i_resolution=6, j_resolution=5).triangulate()
    tris = np.asarray(mesh.regular_faces)
    extra = np.array([[0, 1, 40], [1, 0, 41], [3, 3, 4]])  # a third and fourth triangle on edge (0, 1); degenerate
    tris = np.r_[tris, extra]
    topology = build_topology(tris, 42)
    kept = tris[:-1]  # the degenerate one is dropped
    neighbours, ring = _brute_topology(kept, 42)
    assert np.array_equal(topology.triangles, kept) and np.array_equal(topology.neighbours, neighbours)
    for v in range(42):
        assert list(topology.ring_triangles[topology.ring_start[v]:topology.ring_start[v + 1]]) == ring[v]
    assert not topology.closed and topology.consistent
    flipped = kept.copy()
    flipped[5] = flipped[5, ::-1]
    assert not build_topology(flipped, 42).consistent
    sphere = build_topology(np.asarray(pv.Sphere().regular_faces), pv.Sphere().n_points)
    assert sphere.closed and sphere.consistent


def test_a_large_mesh_is_drawn_in_pieces_into_the_same_picture(lumpy, monkeypatch):
    from pvrelief.shading import surface
    from pvrelief.shading.picture import picture

    relief = workflow.relief(lumpy, scales=(9, 15), directions=4, keep_fits=False)
    for style in ("combined", "enhanced_normals"):
        whole = picture(relief, style=style, size=(300, 280), view="iso")
        monkeypatch.setattr(surface, "PIECE_FROM", 1000)
        monkeypatch.setattr(surface, "PIECE_TRIANGLES", 3000)
        assert len(surface.piece_ranges(relief)) == -(-relief.n_cells // 3000)
        pieces = picture(relief, style=style, size=(300, 280), view="iso")
        monkeypatch.undo()
        assert pieces.shape == whole.shape and (whole != 255).any()  # something is drawn
        np.testing.assert_array_equal(pieces, whole)
    # a piece: its triangles alone with the points they use, the values of the whole surface there
    piece = surface.relief_surface(relief, triangles=slice(100, 400), length=1.0)
    full = surface.relief_surface(relief)
    assert piece.n_cells == 300 and piece.n_points < 400
    used = np.unique(np.asarray(relief.regular_faces)[100:400])
    np.testing.assert_array_equal(piece.points, full.points[used])
    for name in surface.COMBINED_ARRAYS:
        np.testing.assert_array_equal(piece.point_data[name], full.point_data[name][used])


def test_the_stiffness_as_its_upper_triangle_is_the_whole_matrix():
    from pvrelief._sparse import SymmetricSplit, galerkin

    rng = np.random.default_rng(2)
    n = 2000
    rows, cols = rng.integers(0, n, 12000), rng.integers(0, n, 12000)
    upper = rows < cols
    U = sp.csr_matrix((rng.random(upper.sum()) - 0.5, (rows[upper], cols[upper])), shape=(n, n))
    U.sum_duplicates()
    d = rng.random(n) + 1
    A = (U + U.T + sp.diags(d)).tocsr()
    split = SymmetricSplit(U, d)
    x, v = rng.random((n, 3)), rng.random(n)
    np.testing.assert_allclose(split @ x, A @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(split.product(v, out=np.empty(n)), A @ v, rtol=1e-12, atol=1e-12)
    squared = A.copy()
    squared.data **= 2
    np.testing.assert_allclose(split.squared_product(v), squared @ v, rtol=1e-12)
    basis = sp.random(n, 40, density=0.1, format="csr", random_state=3)
    np.testing.assert_allclose(split.galerkin(basis).toarray(), galerkin(basis, A).toarray(), rtol=1e-10, atol=1e-12)
    index = np.sort(rng.choice(n, 1500, replace=False))
    assert abs(split.restricted(index).full() - A[index][:, index]).max() == 0
    assert abs(split.full() - A).max() == 0


def test_ply_triangles_are_read_as_they_are_and_repeats_found_by_hash(tmp_path):
    import pvrelief.io as io

    mesh = pv.Sphere()
    path = tmp_path / "sphere.ply"
    mesh.save(path)
    read = pvrelief.read(path)
    polys = read.GetPolys()
    assert polys.IsHomogeneous() == 3 and polys.GetConnectivityArray().GetDataTypeAsString() == "int"
    np.testing.assert_array_equal(read.regular_faces, mesh.regular_faces)
    # above 2**21 points a triangle's indices no longer pack into 64 bits: repeats are found by hashing
    rng = np.random.default_rng(5)
    corners = np.sort(rng.integers(0, 10**7, (5000, 3)), axis=1)
    corners = np.r_[corners, corners[[7, 99, 7]], corners[:2]]
    assert np.array_equal(np.sort(io._repeated_rows(corners, 10**7)), [5000, 5001, 5002, 5003, 5004])
    assert len(io._repeated_rows(corners[:5000], 10**7)) == 0
    shuffled = np.take_along_axis(corners, np.argsort(rng.random(corners.shape), axis=1), axis=1)  # any order
    assert io._may_repeat_rows(shuffled, 10**7) and not io._may_repeat_rows(shuffled[:5000], 10**7)


def test_combined_arrays_of_blocks_are_float32_and_complete(lumpy):
    out = relief_blocks(lumpy, AnalysisParameters(scales=(9,), directions=4), CombineParameters(), block=777)
    for array in arrays.COMBINED:
        values = out.point_data[array.name]
        assert values.dtype == np.float32 and len(values) == lumpy.n_points and np.all(np.isfinite(values))


def test_the_decomposition_reports_each_step_of_its_solve(monkeypatch):
    """The progress of a large scan's decomposition moves through its solve (the patches, their solve, each
    smoothing step), not only at its ends."""
    decompose_module = sys.modules["pvrelief.decompose"]
    monkeypatch.setattr(decompose_module, "_COARSE_FROM", 0.0)  # the patch solve, as on a fine scan
    seen = []
    pvrelief.decompose(pv.Sphere(theta_resolution=40, phi_resolution=40), scale=0.2,
                       progress=lambda done, total: seen.append((done, total)))
    total = seen[-1][1]
    assert [done for done, _ in seen] == list(range(1, total + 1)) and total >= 8
    seen.clear()
    monkeypatch.setattr(decompose_module, "_COARSE_FROM", np.inf)  # the vertex solve: its steps at once
    pvrelief.decompose(pv.Sphere(theta_resolution=40, phi_resolution=40), scale=0.2,
                       progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (total, total) and all(b > a for (a, _), (b, _) in zip(seen, seen[1:]))


@needs_opencl
@pytest.mark.parametrize("holes", [False, True])
def test_a_bands_valid_fits_are_counted_on_the_general_kernels_cells_alone(holes):
    """GridFits.count_valid reads the fits of the cells near an edge or nodata only (the others are whole slices on
    data): the count of valid_fits, for every window, with holes or without."""
    from pvrelief.analysis.api import valid_fits
    from pvrelief.analysis.inputs import ReliefGrid

    y, x = np.mgrid[0:60, 0:75] * 0.5
    height = np.sin(x) * np.cos(0.7 * y)
    valid = np.ones(height.shape, dtype=bool)
    if holes:
        valid[20:26, 30:41] = False
        valid[50:, :9] = False
    fitter = opencl.GridFits(ReliefGrid(height, valid, 0.5, 0.5), (5, 9, 15), 4, 0.5)
    for window in [None, (slice(0, 60), slice(0, 75)), (slice(10, 30), slice(0, 75)), (slice(45, 60), slice(5, 70))]:
        fits = fitter.fit(window)
        counted = fitter.count_valid(fits, window)
        assert counted == valid_fits(fits) and counted[0] < counted[1]  # every window reaches an edge
