"""The binary glTF export read back by two independent readers: pygltflib (the file as glTF defines it) and trimesh."""

import json
import struct

import numpy as np
import pytest

import pvrelief
from pvrelief import cli
from pvrelief.export import exported_surface, vertex_colors
from pvrelief.gltf import attribute_name, save_glb

pygltflib = pytest.importorskip("pygltflib")

COMPONENTS = {5126: np.float32, 5121: np.uint8, 5125: np.uint32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def accessor_values(gltf, index):
    """An accessor's values, read from the binary chunk by the bufferView's offsets as pygltflib parses them."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    data = gltf.binary_blob()[view.byteOffset: view.byteOffset + view.byteLength]
    values = np.frombuffer(data, dtype=np.dtype(COMPONENTS[accessor.componentType]).newbyteorder("<"))
    return values.reshape(accessor.count, WIDTH[accessor.type]) if WIDTH[accessor.type] > 1 else values


@pytest.fixture(scope="module")
def saved(tmp_path_factory, bust_relief):
    path = tmp_path_factory.mktemp("glb") / "relief.glb"
    save_glb(bust_relief, path, style="combined", view="auto")
    return path


def test_the_file_follows_the_glb_layout(saved):
    data = saved.read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_length, json_type = struct.unpack("<II", data[12:20])
    assert json_type == 0x4E4F534A and json_length % 4 == 0
    document = json.loads(data[20:20 + json_length])
    bin_length, bin_type = struct.unpack("<II", data[20 + json_length:28 + json_length])
    assert bin_type == 0x004E4942 and bin_length % 4 == 0 and bin_length == document["buffers"][0]["byteLength"]
    assert all(view["byteOffset"] % 4 == 0 and view["byteOffset"] + view["byteLength"] <= bin_length
               for view in document["bufferViews"])
    # custom attributes start with an underscore (glTF 2.0, 3.7.2.1); POSITION has its bounds
    attributes = document["meshes"][0]["primitives"][0]["attributes"]
    assert {"POSITION", "NORMAL", "COLOR_0"} <= set(attributes)
    assert all(name in ("POSITION", "NORMAL", "COLOR_0") or name.startswith("_RELIEF_") for name in attributes)
    position = document["accessors"][attributes["POSITION"]]
    assert "min" in position and "max" in position


def test_pygltflib_reads_the_geometry_colours_and_every_array_exactly(saved, bust_relief):
    gltf = pygltflib.GLTF2().load(str(saved))
    primitive = gltf.meshes[0].primitives[0]
    surface, colors, arrays = exported_surface(bust_relief, style="combined", view="auto")
    # float32, as written: exactly the surface's values in that precision
    np.testing.assert_array_equal(accessor_values(gltf, primitive.attributes.POSITION),
                                  np.asarray(surface.points, np.float32))
    np.testing.assert_array_equal(accessor_values(gltf, primitive.attributes.NORMAL),
                                  np.asarray(surface.point_data["Normals"], np.float32))
    np.testing.assert_array_equal(accessor_values(gltf, primitive.attributes.COLOR_0),
                                  vertex_colors(bust_relief, style="combined", view="auto"))
    assert gltf.accessors[primitive.attributes.COLOR_0].normalized
    triangles = accessor_values(gltf, primitive.indices).reshape(-1, 3)
    np.testing.assert_array_equal(triangles, np.asarray(surface.faces).reshape(-1, 4)[:, 1:])
    custom = {name: index for name, index in vars(primitive.attributes).items() if name.startswith("_RELIEF_")}
    assert set(custom) == {attribute_name(name) for name in arrays} and "_RELIEF_CURVATURE" in custom
    for name, values in arrays.items():
        read = accessor_values(gltf, custom[attribute_name(name)]).reshape(len(values), -1)
        np.testing.assert_array_equal(read, values)


def test_trimesh_reads_the_same_surface_and_colours(saved, bust_relief):
    trimesh = pytest.importorskip("trimesh")
    scene = trimesh.load(str(saved), process=False)
    (mesh,) = scene.geometry.values()
    surface, colors, _ = exported_surface(bust_relief, style="combined", view="auto")
    np.testing.assert_allclose(mesh.vertices, surface.points, rtol=1e-6)
    np.testing.assert_array_equal(mesh.faces, np.asarray(surface.faces).reshape(-1, 4)[:, 1:])
    np.testing.assert_array_equal(np.asarray(mesh.visual.vertex_colors)[:, :3], colors)


def test_analyze_writes_a_glb_of_a_height_field(tmp_path, capsys):
    z = 0.02 * np.sin(np.add.outer(np.arange(24.0), np.arange(30.0)) / 3)
    np.save(tmp_path / "dem.npy", z)
    out = tmp_path / "dem.glb"
    code = cli.main(["analyze", str(tmp_path / "dem.npy"), "-o", str(out), "--scales", "5", "9", "--directions", "4",
                     "-q"])
    assert code == 0, capsys.readouterr().err
    gltf = pygltflib.GLTF2().load(str(out))
    assert gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].count == z.size


def test_a_glb_export_never_leaves_a_partial_file_and_keeps_an_earlier_one(tmp_path, monkeypatch):
    grid = pvrelief.height_field(np.zeros((8, 8)))
    out = tmp_path / "x.glb"
    out.write_bytes(b"earlier")
    monkeypatch.setattr("pvrelief.gltf.struct.pack", lambda *a: (_ for _ in ()).throw(OSError(28, "full")))
    with pytest.raises(OSError, match="no space left on device"):
        save_glb(grid, out, style="plain")
    assert out.read_bytes() == b"earlier" and [p.name for p in tmp_path.iterdir()] == ["x.glb"]
