"""The binary glTF export, in each encoding, checked by the Khronos glTF validator and read back by two readers.

The validator (``gltf-validator`` from npm, installed in ``examples/web`` by
``npm ci``, which ``.ci/run`` does) checks the file against glTF 2.0 and its
extensions; the structure checks below repeat what matters by hand.
pygltflib parses the file as glTF defines it (the test decodes the accessors
itself, strides and normalisation included); trimesh is a second reader of
the buffers, strides and node transform.
"""

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pvrelief
from pvrelief import cli
from pvrelief.export import exported_surface, vertex_colors
from pvrelief.gltf import attribute_name, linear_from_srgb, save_glb, srgb_from_linear

pygltflib = pytest.importorskip("pygltflib")

WEB = Path(__file__).resolve().parent.parent / "examples" / "web"
NODE_MODULES = Path(os.environ.get("PVRELIEF_NODE_MODULES", WEB / "node_modules"))
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
NORMALIZER = {5120: 127, 5121: 255, 5122: 32767, 5123: 65535}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
ENCODINGS = ("quantized", "float")
VALIDATE = """
const fs = require("fs");
const validator = require("gltf-validator");
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])), {maxIssues: 100})
  .then((report) => console.log(JSON.stringify(report)), (error) => { console.error(error); process.exit(1); });
"""


def raw_values(gltf, index):
    """An accessor's stored values, read from the binary chunk by its view's offset and stride (as glTF says)."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = np.dtype(COMPONENTS[accessor.componentType]).newbyteorder("<")
    width = WIDTH[accessor.type]
    stride = view.byteStride or dtype.itemsize * width
    data = gltf.binary_blob()[view.byteOffset + (accessor.byteOffset or 0): view.byteOffset + view.byteLength]
    rows = [np.frombuffer(data, dtype, count=width, offset=i * stride) for i in range(accessor.count)]
    values = np.array(rows)
    return values if width > 1 else values[:, 0]


def values(gltf, index):
    """The accessor's values as a reader sees them: normalized integers divided (and signed ones clamped at -1)."""
    accessor = gltf.accessors[index]
    stored = raw_values(gltf, index)
    if accessor.normalized:
        return np.maximum(stored / NORMALIZER[accessor.componentType], -1.0)
    return stored


def node_transform(node):
    """The 4x4 matrix of a node's translation and scale (the quantized positions' dequantisation)."""
    matrix = np.diag([*(node.scale or [1, 1, 1]), 1.0])
    matrix[:3, 3] = node.translation or [0, 0, 0]
    return matrix


@pytest.fixture(scope="module", params=ENCODINGS)
def saved(request, tmp_path_factory, bust_relief):
    path = tmp_path_factory.mktemp("glb") / f"relief-{request.param}.glb"
    save_glb(bust_relief, path, style="combined", view="auto", encoding=request.param)
    return request.param, path


@pytest.fixture(scope="module")
def expected(bust_relief):
    return exported_surface(bust_relief, style="combined", view="auto")


def test_the_file_follows_the_glb_layout(saved):
    encoding, path = saved
    data = path.read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_length, json_type = struct.unpack("<II", data[12:20])
    assert json_type == 0x4E4F534A and json_length % 4 == 0
    document = json.loads(data[20:20 + json_length])
    bin_length, bin_type = struct.unpack("<II", data[20 + json_length:28 + json_length])
    assert bin_type == 0x004E4942 and bin_length % 4 == 0 and bin_length == document["buffers"][0]["byteLength"]
    assert all(view["byteOffset"] % 4 == 0 and view["byteOffset"] + view["byteLength"] <= bin_length
               for view in document["bufferViews"])
    primitive = document["meshes"][0]["primitives"][0]
    attributes = primitive["attributes"]
    # custom attributes start with an underscore (glTF 2.0, 3.7.2.1)
    assert {"POSITION", "NORMAL", "COLOR_0"} <= set(attributes)
    assert all(name in ("POSITION", "NORMAL", "COLOR_0") or name.startswith("_RELIEF_") for name in attributes)
    for name, index in attributes.items():
        accessor = document["accessors"][index]
        view = document["bufferViews"][accessor["bufferView"]]
        element = np.dtype(COMPONENTS[accessor["componentType"]]).itemsize * WIDTH[accessor["type"]]
        stride = view.get("byteStride", element)
        # every vertex element on 4 bytes; the view holds count elements; an attribute's view is an ARRAY_BUFFER
        assert stride % 4 == 0 and stride >= element, (name, view)
        assert view["byteLength"] == stride * accessor["count"] and view["target"] == 34962
    indices = document["accessors"][primitive["indices"]]
    assert document["bufferViews"][indices["bufferView"]]["target"] == 34963 and "byteStride" not in \
        document["bufferViews"][indices["bufferView"]]
    assert indices["componentType"] == 5123  # 5768 points: uint16 indices
    position = document["accessors"][attributes["POSITION"]]
    gltf = pygltflib.GLTF2().load(str(path))
    stored = raw_values(gltf, attributes["POSITION"])
    assert position["min"] == stored.min(axis=0).tolist() and position["max"] == stored.max(axis=0).tolist()
    if encoding == "quantized":
        assert document["extensionsRequired"] == ["KHR_mesh_quantization"]
        assert position["componentType"] == 5122 and position["normalized"]
        assert document["accessors"][attributes["NORMAL"]]["componentType"] == 5120
        assert np.abs(stored).max() == 32767  # the largest extent spans the whole int16 range
    else:
        assert "extensionsRequired" not in document and position["componentType"] == 5126
    assert set(document["extensionsUsed"]) == {"KHR_materials_unlit"} | set(document.get("extensionsRequired", []))
    assert document["materials"][primitive["material"]]["extensions"] == {"KHR_materials_unlit": {}}


needs_validator = pytest.mark.skipif(not (shutil.which("node") and (NODE_MODULES / "gltf-validator").is_dir()),
                                     reason="no node or no gltf-validator (cd examples/web && npm install)")


def validate(path):
    """The Khronos glTF validator's report on a file."""
    run = subprocess.run(["node", "-e", VALIDATE, str(path)], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "NODE_PATH": str(NODE_MODULES)})
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@needs_validator
def test_the_khronos_validator_finds_no_issue(saved):
    encoding, path = saved
    report = validate(path)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, report["issues"]
    assert report["issues"]["numInfos"] == 0 and report["issues"]["numHints"] == 0, report["issues"]
    assert report["info"]["totalVertexCount"] == 5768 and report["info"]["totalTriangleCount"] == 11532
    assert ("KHR_mesh_quantization" in report["info"].get("extensionsRequired", [])) == (encoding == "quantized")


def test_pygltflib_reads_the_geometry_colours_and_every_array(saved, expected, bust_relief):
    encoding, path = saved
    gltf = pygltflib.GLTF2().load(str(path))
    primitive = gltf.meshes[0].primitives[0]
    surface, colors, arrays = expected
    points = np.asarray(surface.points, np.float64)
    transform = node_transform(gltf.nodes[gltf.scenes[0].nodes[0]])
    read = values(gltf, primitive.attributes.POSITION) @ transform[:3, :3].T + transform[:3, 3]
    normals = values(gltf, primitive.attributes.NORMAL)
    if encoding == "quantized":
        step = transform[0, 0] / 32767  # one int16 step in the surface's units (the scale is uniform)
        assert np.abs(read - points).max() <= step / 2 * 1.001
        assert np.abs(read - points).max() > step / 8  # it is quantized: not the float32 values
        assert np.abs(normals - surface.point_data["Normals"]).max() <= 0.5 / 127 + 1e-6
    else:
        np.testing.assert_array_equal(read, points.astype(np.float32))
        np.testing.assert_array_equal(normals, np.asarray(surface.point_data["Normals"], np.float32))
    # COLOR_0 holds linear values; back in sRGB they are the style's colours exactly
    np.testing.assert_array_equal(srgb_from_linear(values(gltf, primitive.attributes.COLOR_0)),
                                  vertex_colors(bust_relief, style="combined", view="auto"))
    triangles = raw_values(gltf, primitive.indices).reshape(-1, 3)
    np.testing.assert_array_equal(triangles, np.asarray(surface.faces).reshape(-1, 4)[:, 1:])
    custom = {name: index for name, index in vars(primitive.attributes).items() if name.startswith("_RELIEF_")}
    assert set(custom) == {attribute_name(name) for name in arrays} and "_RELIEF_CURVATURE" in custom
    for name, array in arrays.items():
        assert gltf.accessors[custom[attribute_name(name)]].name == name
        np.testing.assert_array_equal(raw_values(gltf, custom[attribute_name(name)]).reshape(len(array), -1), array)


def test_trimesh_reads_the_same_surface_colours_and_arrays(saved, expected):
    trimesh = pytest.importorskip("trimesh")
    encoding, path = saved
    scene = trimesh.load(str(path), process=False)
    ((name, mesh),) = scene.geometry.items()
    surface, colors, arrays = expected
    transform, _ = scene.graph[scene.graph.nodes_geometry[0]]
    # trimesh keeps the stored integers: divide them as 'normalized' says, then apply its node transform
    stored = np.asarray(mesh.vertices) / (32767 if encoding == "quantized" else 1)
    read = stored @ transform[:3, :3].T + transform[:3, 3]
    step = transform[0, 0] / 32767 if encoding == "quantized" else 1e-6
    assert np.abs(read - surface.points).max() <= step / 2 * 1.001 + 1e-6
    np.testing.assert_array_equal(mesh.faces, np.asarray(surface.faces).reshape(-1, 4)[:, 1:])
    stored_colors = np.asarray(mesh.visual.vertex_attributes["color"], np.float64)[:, :3]
    linear = stored_colors / 65535 if encoding == "quantized" else stored_colors
    np.testing.assert_array_equal(srgb_from_linear(linear), colors)
    for name, array in arrays.items():
        np.testing.assert_array_equal(np.asarray(mesh.vertex_attributes[attribute_name(name)]).reshape(array.shape),
                                      array)


def test_the_camera_is_the_view_the_colours_were_shaded_for(saved, expected):
    from scipy.spatial.transform import Rotation

    from pvrelief.shading.camera import frame, view_vectors

    gltf = pygltflib.GLTF2().load(str(saved[1]))
    (node,) = [node for node in gltf.nodes if node.camera is not None]
    surface = expected[0]
    side, up = view_vectors("auto", surface, False)
    camera, size = frame(surface.points, side, up)
    rotation = Rotation.from_quat(node.rotation).as_matrix()  # glTF's x, y, z, w
    np.testing.assert_allclose(rotation[:, 2], side, atol=1e-9)  # a glTF camera looks along its -z
    np.testing.assert_allclose(rotation[:, 1], camera["up"], atol=1e-9)
    np.testing.assert_allclose(node.translation, camera["position"])
    orthographic = gltf.cameras[node.camera].orthographic
    assert orthographic.ymag == pytest.approx(camera["parallel_scale"])
    assert orthographic.xmag / orthographic.ymag == pytest.approx(size[0] / size[1])


def test_colours_survive_the_linear_storage_exactly():
    every = np.arange(256, dtype=np.uint8)
    assert (srgb_from_linear(np.round(linear_from_srgb(every) * 65535) / 65535) == every).all()
    assert (srgb_from_linear(linear_from_srgb(every).astype(np.float32)) == every).all()
    # linear is darker than sRGB in the mid-tones (a viewer brightens it back for the screen)
    assert linear_from_srgb(np.uint8(128)) == pytest.approx(0.2158605)


def test_arrays_chooses_the_attributes_and_refuses_unknown_names(tmp_path, bust_relief):
    out = tmp_path / "small.glb"
    save_glb(bust_relief, out, style="plain", arrays=["relief_curvature"])
    attributes = pygltflib.GLTF2().load(str(out)).meshes[0].primitives[0].attributes
    assert [name for name in vars(attributes) if name.startswith("_")] == ["_RELIEF_CURVATURE"]
    save_glb(bust_relief, tmp_path / "none.glb", style="plain", arrays=())
    assert (tmp_path / "none.glb").stat().st_size < out.stat().st_size
    with pytest.raises(ValueError, match="arrays: relief_nothing not among"):
        save_glb(bust_relief, tmp_path / "x.glb", arrays=["relief_nothing"])
    with pytest.raises(TypeError, match="arrays: expected"):
        save_glb(bust_relief, tmp_path / "x.glb", arrays="relief_curvature")
    with pytest.raises(ValueError, match="encoding: expected one of quantized, float, draco"):
        save_glb(bust_relief, tmp_path / "x.glb", encoding="meshopt")
    assert not (tmp_path / "x.glb").exists()


def test_analyze_writes_a_glb_of_a_height_field(tmp_path, capsys):
    z = 0.02 * np.sin(np.add.outer(np.arange(24.0), np.arange(30.0)) / 3)
    np.save(tmp_path / "dem.npy", z)
    out = tmp_path / "dem.glb"
    code = cli.main(["analyze", str(tmp_path / "dem.npy"), "-o", str(out), "--scales", "5", "9", "--directions", "4",
                     "--encoding", "float", "--arrays", "relief_visibility", "relief_curvature", "-q"])
    assert code == 0, capsys.readouterr().err
    gltf = pygltflib.GLTF2().load(str(out))
    primitive = gltf.meshes[0].primitives[0]
    assert gltf.accessors[primitive.attributes.POSITION].count == z.size
    assert gltf.accessors[primitive.attributes.POSITION].componentType == 5126
    assert [name for name in vars(primitive.attributes) if name.startswith("_")] == ["_RELIEF_VISIBILITY",
                                                                                       "_RELIEF_CURVATURE"]
    code = cli.main(["analyze", str(tmp_path / "dem.npy"), "-o", str(tmp_path / "bad.glb"), "--scales", "5", "9",
                     "--directions", "4", "--arrays", "relief_nothing", "-q"])
    assert code == 2 and "--arrays: relief_nothing not among" in capsys.readouterr().err


def test_a_glb_export_never_leaves_a_partial_file_and_keeps_an_earlier_one(tmp_path, monkeypatch):
    grid = pvrelief.height_field(np.zeros((8, 8)))
    out = tmp_path / "x.glb"
    out.write_bytes(b"earlier")
    monkeypatch.setattr("pvrelief.gltf.struct.pack", lambda *a: (_ for _ in ()).throw(OSError(28, "full")))
    with pytest.raises(OSError, match="no space left on device"):
        save_glb(grid, out, style="plain")
    assert out.read_bytes() == b"earlier" and [p.name for p in tmp_path.iterdir()] == ["x.glb"]


# ---------------------------------------------------------------------------------------------------------
# Draco: the validator checks the file around the extension (it does not decode Draco); DracoPy decodes it

@pytest.fixture(scope="module")
def draco_saved(tmp_path_factory, bust_relief):
    pytest.importorskip("DracoPy")
    path = tmp_path_factory.mktemp("glb") / "relief-draco.glb"
    save_glb(bust_relief, path, style="combined", view="auto", encoding="draco")
    return path


def test_a_draco_file_holds_the_extension_and_accessors_without_views(draco_saved, expected):
    document = pygltflib.GLTF2().load(str(draco_saved))
    assert document.extensionsRequired == ["KHR_draco_mesh_compression"]
    primitive = document.meshes[0].primitives[0]
    draco = primitive.extensions["KHR_draco_mesh_compression"]
    view = document.bufferViews[draco["bufferView"]]
    assert view.target is None and view.byteStride is None and view.byteOffset % 4 == 0
    attributes = {name: index for name, index in vars(primitive.attributes).items() if index is not None}
    assert set(draco["attributes"]) == set(attributes) and len(set(draco["attributes"].values())) == len(attributes)
    surface, colors, arrays = expected
    for name, index in attributes.items():
        accessor = document.accessors[index]
        assert accessor.bufferView is None and accessor.count == surface.n_points, name
    assert document.accessors[primitive.indices].count == 3 * surface.n_cells
    assert {attribute_name(name) for name in arrays} | {"POSITION", "NORMAL", "COLOR_0"} == set(attributes)


@needs_validator
def test_the_khronos_validator_finds_no_issue_around_the_draco_extension(draco_saved):
    report = validate(draco_saved)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, report["issues"]
    # what it says: it does not decode Draco, so the extension's buffer view looks unused to it
    assert {message["code"] for message in report["issues"]["messages"]} <= {"UNSUPPORTED_EXTENSION",
                                                                             "UNUSED_OBJECT"}
    assert report["info"]["extensionsRequired"] == ["KHR_draco_mesh_compression"]


def test_dracopy_decodes_the_surface_colours_and_arrays(draco_saved, expected):
    import DracoPy
    from scipy.spatial import cKDTree

    document = pygltflib.GLTF2().load(str(draco_saved))
    primitive = document.meshes[0].primitives[0]
    draco = primitive.extensions["KHR_draco_mesh_compression"]
    view = document.bufferViews[draco["bufferView"]]
    mesh = DracoPy.decode(document.binary_blob()[view.byteOffset: view.byteOffset + view.byteLength])
    surface, colors, arrays = expected
    points = np.asarray(surface.points, np.float64)
    # Draco orders the vertices its own way: match each decoded one to the nearest point of the surface
    distance, order = cKDTree(points).query(np.asarray(mesh.points, np.float64))
    step = np.ptp(points, axis=0).max() / (2**16 - 1)
    assert distance.max() <= np.sqrt(3) * step / 2 * 1.01 and len(set(order)) == surface.n_points
    bounds = document.accessors[primitive.attributes.POSITION]
    assert bounds.min == np.asarray(mesh.points, np.float32).min(axis=0).tolist()

    def decoded(name):
        return np.asarray(mesh.get_attribute_by_unique_id(draco["attributes"][name])["data"])

    np.testing.assert_array_equal(srgb_from_linear(decoded("COLOR_0") / 65535), colors[order])
    for name, array in arrays.items():
        np.testing.assert_array_equal(decoded(attribute_name(name)).reshape(len(array), -1), array[order])
    cosines = (decoded("NORMAL") * surface.point_data["Normals"][order]).sum(axis=1)
    assert np.degrees(np.arccos(np.clip(cosines, -1, 1))).max() < 0.5  # 10 bits a normal

    # the same triangles, each turning the same way
    def canonical(triangles):
        turned = np.array([np.roll(t, -int(np.argmin(t))) for t in triangles])
        return sorted(map(tuple, turned))

    assert canonical(order[np.asarray(mesh.faces)]) == canonical(np.asarray(surface.faces).reshape(-1, 4)[:, 1:])


def test_reading_back_a_glb_that_vtk_cannot_read_says_which_extension_and_what_to_do(saved):
    encoding, path = saved
    if encoding == "float":
        assert pvrelief.read(path).n_points > 0
        return
    with pytest.raises(ValueError, match="requires the glTF extension KHR_.*--encoding float"):
        pvrelief.read(path)
