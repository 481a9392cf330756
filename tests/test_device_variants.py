"""Kernel variants: chosen from what the device reports, and every variant gives the NumPy reference's numbers.

PoCL runs each variant on this machine's CPU, so that the variant a GPU gets
(two lanes, groups of 64) is tested here, not written blind.
"""

import numpy as np
import pytest
from conftest import planar_mesh
from test_combine import fabricated

import pvrelief
from pvrelief import _opencl as opencl
from pvrelief import params
from pvrelief._opencl import CPU_VARIANT, DeviceProfile, KernelVariant, kernel_variant
from pvrelief.combine.inputs import read_analysis
from pvrelief.combine.opencl import OpenCLPrepared
from pvrelief.combine.reference import NumpyPrepared

needs_opencl = pytest.mark.skipif(not opencl.opencl_available(), reason="no OpenCL device")
# 16 lanes on a CPU without AVX-512: clang's notes on the vectors' calling convention, not errors
pytestmark = pytest.mark.filterwarnings("ignore::pyopencl.CompilerWarning")


def profile(*, cpu=False, width=1, group=1024):
    return DeviceProfile(name="test device", is_cpu=cpu, float_vector_width=width, local_memory=48 << 10,
                         max_work_group_size=group, compute_units=16)


def test_a_cpu_gets_the_pocl_variant_whatever_its_vector_width():
    for width in (1, 4, 8, 16):
        assert kernel_variant(profile(cpu=True, width=width)) == CPU_VARIANT
    assert CPU_VARIANT == KernelVariant(lanes=8, combine_local_size=16, mesh_local_size=8, grid_local_size=16,
                                        pixel_local_size=256)


@pytest.mark.parametrize("width, lanes", [(1, 2), (2, 2), (3, 4), (4, 4), (8, 8), (16, 16), (32, 16)])
def test_other_devices_get_vectors_of_their_preferred_width(width, lanes):
    assert kernel_variant(profile(width=width)).lanes == lanes


def test_groups_fit_the_device():
    assert kernel_variant(profile()).combine_local_size == 64
    small = kernel_variant(profile(group=32))
    assert small.combine_local_size == small.mesh_local_size == small.grid_local_size == small.pixel_local_size == 32


@pytest.mark.parametrize("bad", [{"lanes": 3}, {"lanes": 32}, {"combine_local_size": 0}, {"mesh_local_size": 1.5},
                                 {"grid_local_size": -1}, {"pixel_local_size": True}])
def test_a_variant_refuses_layouts_the_kernels_do_not_have(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        KernelVariant(**bad)


@needs_opencl
def test_the_device_profile_is_the_devices_own_report():
    device = opencl.get_context().devices[0]
    report = opencl.device_profile()
    assert report.float_vector_width == device.preferred_vector_width_float
    assert report.max_work_group_size == device.max_work_group_size
    assert opencl.device_variant() == kernel_variant(report)


VARIANTS = [KernelVariant(lanes=2, combine_local_size=64), KernelVariant(lanes=4, combine_local_size=5),
            KernelVariant(lanes=16, combine_local_size=8)]


@needs_opencl
@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: f"lanes{v.lanes}-group{v.combine_local_size}")
def test_every_combination_variant_gives_the_reference_numbers(variant):
    # 1001 points: the last block of every lane count is partly padding
    data = read_analysis(fabricated(n=1001, seed=3))
    checked = params.CombineParameters(scale_weights=(1.0, 0.4, 2.0), gamma=1.5, beta=1.2,
                                        feature_filter=(0.01, 0.3)).for_scales(3)
    expected = NumpyPrepared(data).combine(checked, data)
    default = OpenCLPrepared(data, CPU_VARIANT).combine(checked, data)
    prepared = OpenCLPrepared(data, variant)
    for call in ("direct", "preparing", "prepared"):  # the three kernels
        result = prepared.combine(checked, data)
        for name, values in expected.items():
            scale = max(1.0, float(np.abs(values).max()))
            np.testing.assert_allclose(result[name] / scale, values / scale, atol=1e-4, err_msg=f"{name}, {call}")
            np.testing.assert_allclose(result[name], default[name], rtol=1e-5, atol=1e-6, err_msg=f"{name}, {call}")
    default_filter = OpenCLPrepared(data, CPU_VARIANT).auto_feature_filter(data)
    np.testing.assert_allclose(prepared.auto_feature_filter(), default_filter, rtol=1e-6)


@needs_opencl
@pytest.mark.parametrize("lanes", opencl.LANE_COUNTS)
def test_the_feature_header_gives_the_numpy_features_at_every_lane_count(lanes):
    from test_features import check_header_features

    check_header_features(lanes)


@needs_opencl
def test_the_mesh_walks_give_the_same_fits_in_groups_of_a_gpu(monkeypatch):
    from test_analysis import wavy_relief

    mesh = planar_mesh(24, holes=[(0.4, 0.5, 0.1)], seed=4)
    mesh.point_data["relief_height"] = wavy_relief(mesh)
    expected = pvrelief.analyze(mesh, scales=(5, 9), directions=4, backend="opencl")["relief_fits"]
    monkeypatch.setattr(opencl, "device_variant", lambda: KernelVariant(lanes=2, combine_local_size=64,
                                                                        mesh_local_size=64))
    result = pvrelief.analyze(mesh, scales=(5, 9), directions=4, backend="opencl")["relief_fits"]
    np.testing.assert_array_equal(result, expected)


def _height_field(ny, nx):
    y, x = np.mgrid[0:ny, 0:nx] * 0.25
    heights = 0.3 * np.sin(1.3 * x) * np.cos(0.9 * y) + 0.05 * np.random.default_rng(ny).standard_normal((ny, nx))
    heights[ny // 3, nx // 2] = np.nan  # a void: the general kernel's blocks around it
    return pvrelief.height_field(heights, spacing=0.25, nodata=np.nan)


def _picture(grid):
    from pvrelief.shading.topdown import top_down_picture

    return top_down_picture(grid, size=(97, 61), centre=grid.center[:2], parallel_scale=0.55 * grid.bounds[3],
                            backend="opencl")


@needs_opencl
@pytest.mark.parametrize("group", [1, 5, 64])
def test_a_height_field_s_fits_and_picture_are_the_same_in_groups_of_any_size(monkeypatch, group):
    grid = _height_field(45, 67)
    expected = pvrelief.workflow.relief(grid, scales=(5, 9), directions=4, backend="opencl", keep_fits=True)
    monkeypatch.setattr(opencl, "device_variant", lambda: KernelVariant(grid_local_size=group,
                                                                        pixel_local_size=group))
    result = pvrelief.workflow.relief(grid, scales=(5, 9), directions=4, backend="opencl", keep_fits=True)
    np.testing.assert_array_equal(result["relief_fits"], expected["relief_fits"])
    np.testing.assert_array_equal(_picture(result), _picture(expected))


@needs_opencl
def test_the_kernels_groups_do_not_follow_the_rasters_dimensions(monkeypatch):
    """PoCL compiles a kernel for each group size it runs: a size left to the runtime follows the work's, and
    each raster of new dimensions cost seconds of compiling."""
    launches = set()
    call = opencl.cl.Kernel.__call__

    def recorded(kernel, queue, global_size, local_size, *args, **kwargs):
        launches.add((kernel.function_name, None if local_size is None else tuple(local_size)))
        return call(kernel, queue, global_size, local_size, *args, **kwargs)

    monkeypatch.setattr(opencl.cl.Kernel, "__call__", recorded)
    groups = []
    for shape in ((45, 67), (38, 91)):
        launches.clear()
        _picture(pvrelief.workflow.relief(_height_field(*shape), scales=(5, 9), directions=4, backend="opencl"))
        groups.append(set(launches))
    assert {name for name, _ in groups[0]} >= {"grid_fast", "grid_general", "top_down"}
    assert all(local is not None for name, local in groups[0])
    assert groups[0] == groups[1]


class _Device:
    def __init__(self, name):
        self.name = name


def test_the_first_device_that_builds_kernels_is_chosen(monkeypatch):
    """A PoCL whose LLVM does not know the CPU fails every build: the next device is used instead."""
    built_on = []

    class Context:
        def __init__(self, devices):
            self.devices = devices

    class Program:
        def __init__(self, context, source):
            self.context = context

        def build(self, options=None):
            name = self.context.devices[0].name
            built_on.append(name)
            if name == "old pocl":
                raise opencl.cl.RuntimeError("clBuildProgram failed:\nerror: unknown target CPU 'generic'")
            return self

    monkeypatch.setattr(opencl.cl, "Context", Context)
    monkeypatch.setattr(opencl.cl, "Program", Program)
    monkeypatch.setenv(opencl.KERNEL_CACHE_VARIABLE, "off")  # (these devices have no driver to key a binary by)
    chosen = opencl._first_working_context([_Device("old pocl"), _Device("new pocl")])
    assert chosen.devices[0].name == "new pocl" and built_on == ["old pocl", "new pocl"]
    with pytest.raises(opencl.OpenCLUnavailable, match="unknown target CPU.*pocl-opencl-icd"):
        opencl._first_working_context([_Device("old pocl")])
    with pytest.raises(opencl.OpenCLUnavailable, match="no OpenCL device found"):
        opencl._first_working_context([])


@needs_opencl
def test_one_mesh_program_serves_scans_of_every_sample_count(monkeypatch):
    """A scan's sample counts follow its size, and building the walks' kernel takes seconds: the counts are the
    kernel's arguments, not its build options."""
    from test_analysis import wavy_relief

    built = set()
    build = opencl.build_program

    def recorded(filename, options=()):
        built.add((filename, tuple(options)))
        return build(filename, options)

    monkeypatch.setattr(opencl, "build_program", recorded)
    mesh = planar_mesh(16, seed=2)
    mesh.point_data["relief_height"] = wavy_relief(mesh)
    for scales in ((5, 9), (7, 13), (9, 21)):
        pvrelief.analyze(mesh, scales=scales, directions=4, backend="opencl")
    assert len({options for filename, options in built if filename == "mesh_walk.cl"}) == 1


_TWICE = "__kernel void twice(__global float *a) { a[get_global_id(0)] = 2.0f * get_global_id(0) + %s; }"


def _run_twice(program) -> np.ndarray:
    out = np.empty(64, dtype=np.float32)
    buffer = opencl.host_output(out)
    program.twice(opencl.get_queue(), (64,), (16,), buffer).wait()
    opencl.read_back(buffer, out)
    return out


@needs_opencl
def test_a_programs_binary_is_kept_and_the_next_build_starts_from_it(tmp_path, monkeypatch):
    """A program built from source leaves its binary in the cache folder; the next build of the same source and
    options is made from it (a program without source), and computes the same; a damaged binary is built anew and
    replaced; other options are another binary; ``off`` keeps none."""
    import pyopencl as cl

    monkeypatch.setenv(opencl.KERNEL_CACHE_VARIABLE, str(tmp_path))
    context = opencl.get_context()
    source = _TWICE % f"{np.random.default_rng().integers(1 << 20)}.0f"  # new to PoCL's cache too
    first = opencl._build(context, source, ["-cl-mad-enable"])
    kept = list(tmp_path.iterdir())
    assert len(kept) == 1 and kept[0] == opencl.kept_binary_path(context, source, ["-cl-mad-enable"])
    assert first.get_info(cl.program_info.SOURCE)
    again = opencl._build(context, source, ["-cl-mad-enable"])
    assert again.get_info(cl.program_info.SOURCE) == ""  # made from the binary
    np.testing.assert_array_equal(_run_twice(again), _run_twice(first))

    kept[0].write_bytes(b"not a binary")
    rebuilt = opencl._build(context, source, ["-cl-mad-enable"])
    assert rebuilt.get_info(cl.program_info.SOURCE) and kept[0].read_bytes() != b"not a binary"
    assert opencl._build(context, source, ["-cl-mad-enable"]).get_info(cl.program_info.SOURCE) == ""
    np.testing.assert_array_equal(_run_twice(rebuilt), _run_twice(first))

    opencl._build(context, source, ["-cl-fast-relaxed-math"])
    assert len(list(tmp_path.iterdir())) == 2 and not list(tmp_path.glob(".*"))  # no partial file left

    monkeypatch.setenv(opencl.KERNEL_CACHE_VARIABLE, "off")
    assert opencl.kept_binary_path(context, source, []) is None
    assert opencl._build(context, source, []).get_info(cl.program_info.SOURCE)
    assert len(list(tmp_path.iterdir())) == 2
