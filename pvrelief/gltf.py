"""Binary glTF 2.0 (``.glb``): the shaded relief for the 3D web (three.js, model-viewer, Sketchfab) and Blender.

:func:`save_glb` writes one mesh of the detailed surface: ``POSITION``,
``NORMAL`` (the detailed normal), ``COLOR_0`` (the vertex colours of a style
seen from a view, as the PLY export) and every ``relief_*`` point array of up
to three components as an application-specific attribute, ``_RELIEF_CURVATURE``,
``_RELIEF_MEMBERSHIP``, ... (glTF's rule: custom attribute names start with an
underscore), all in one binary buffer, little-endian, each vertex element on
4 bytes as the specification requires.

Encodings (``encoding=``):

``"quantized"`` (the default, for the web)
    ``KHR_mesh_quantization`` (a required extension; three.js, model-viewer,
    Babylon.js, Blender and the glTF validator take it): positions as
    normalized int16 around the surface's centre, with the node's
    ``translation`` (the centre) and uniform ``scale`` (half the largest
    extent) turning them back into the surface's coordinates, so that a
    position is within half a step, ``scale / 32767 / 2``, of the written one
    on every axis; normals as normalized int8 (within ``0.5 / 127`` a
    component). The uniform scale leaves the normals as they are.
``"float"``
    Plain glTF 2.0 without extensions: float32 positions and normals.
``"draco"``
    ``KHR_draco_mesh_compression`` (a required extension; three.js and
    model-viewer decode it with Google's Draco decoder, Blender too), written
    with DracoPy (``pip install DracoPy``): the triangles and the geometry
    compressed, positions on 16 bits of the largest extent (as ``"quantized"``)
    and normals on 10 bits, the colours and the ``relief_*`` arrays kept
    exactly. Draco orders the vertices its own way: the file's vertex ``i`` is
    not the dataset's point ``i``. pygltflib and trimesh do not decode it.

Each way the colours are exact and the ``relief_*`` attributes are exact
float32. ``COLOR_0`` is linear by glTF's rule (a viewer converts it to sRGB
for the screen), so the sRGB colours of the style are stored linearised,
as normalized uint16 (``"quantized"``) or float32 (``"float"``): back in sRGB
and rounded to 8 bits they are the style's colours exactly
(:func:`srgb_from_linear`). The mesh has an unlit material
(``KHR_materials_unlit``, optional: a viewer without it lights the colours
with its own lights), since the colours already hold the shading, and the
scene has an orthographic camera, the view the colours were shaded for, framed
as ``pvrelief render`` frames it (:func:`view_camera`).
"""

from __future__ import annotations

import errno
import json
import os
import struct
from collections.abc import Sequence

import numpy as np

from pvrelief import params
from pvrelief.export import exported_surface
from pvrelief.safeio import atomic_output
from pvrelief.shading.camera import frame, view_vectors
from pvrelief.shading.surface import is_height_field

__all__ = ["ENCODINGS", "attribute_name", "linear_from_srgb", "quantized_positions", "save_glb", "srgb_from_linear",
           "view_camera"]

#: The encodings of :func:`save_glb`.
ENCODINGS = params.GLTF_ENCODINGS

# glTF's constants: component types, buffer-view targets, the triangle mode, the GLB chunk types.
_BYTE, _UNSIGNED_BYTE, _SHORT, _UNSIGNED_SHORT, _UNSIGNED_INT, _FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_COMPONENT_TYPES = {np.dtype(np.int8): _BYTE, np.dtype(np.uint8): _UNSIGNED_BYTE, np.dtype(np.int16): _SHORT,
                    np.dtype(np.uint16): _UNSIGNED_SHORT, np.dtype(np.uint32): _UNSIGNED_INT,
                    np.dtype(np.float32): _FLOAT}
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}
QUANTIZATION, UNLIT, DRACO = "KHR_mesh_quantization", "KHR_materials_unlit", "KHR_draco_mesh_compression"
#: Draco's quantisation: bits of a position (on the largest extent, as the int16 of "quantized") and of a normal.
DRACO_POSITION_BITS, DRACO_NORMAL_BITS = 16, 10
_INT16_MAX, _INT8_MAX, _UINT16_MAX = 32767, 127, 65535


def attribute_name(array: str) -> str:
    """The glTF attribute of a ``relief_*`` array: ``relief_curvature`` -> ``_RELIEF_CURVATURE``."""
    return "_" + array.upper()


def linear_from_srgb(srgb) -> np.ndarray:
    """sRGB values in ``[0, 1]`` (or uint8) to linear ones (IEC 61966-2-1), as float64."""
    srgb = np.asarray(srgb)
    value = srgb / 255.0 if srgb.dtype == np.uint8 else np.asarray(srgb, np.float64)
    return np.where(value <= 0.04045, value / 12.92, ((value + 0.055) / 1.055) ** 2.4)


def srgb_from_linear(linear) -> np.ndarray:
    """Linear values in ``[0, 1]`` to 8-bit sRGB (the inverse of :func:`linear_from_srgb`, rounded): uint8.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.gltf import linear_from_srgb, srgb_from_linear
    >>> colours = np.arange(256, dtype=np.uint8)
    >>> stored = np.round(linear_from_srgb(colours) * 65535) / 65535    # COLOR_0 as normalized uint16
    >>> bool((srgb_from_linear(stored) == colours).all())
    True
    """
    value = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    srgb = np.where(value <= 0.0031308, value * 12.92, 1.055 * value ** (1 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


class _Binary:
    """The binary chunk, its buffer views and accessors, as glTF lays them out."""

    def __init__(self):
        self.blob, self.views, self.accessors = bytearray(), [], []

    def add(self, values, target, *, normalized=False, bounds=False, name=None):
        """Append ``values`` (``(n,)`` or ``(n, c)``) as a buffer view and its accessor; return the accessor's index.

        A vertex attribute whose elements are not a multiple of 4 bytes is
        padded to one (the view's ``byteStride``), as glTF requires.
        """
        values = np.asarray(values)
        components = 1 if values.ndim == 1 else values.shape[1]
        rows = values.reshape(len(values), components)
        element = rows.itemsize * components
        stride = element + (-element % 4) if target == _ARRAY_BUFFER else element
        if stride != element:
            padded = np.zeros((len(rows), stride // rows.itemsize), rows.dtype)
            padded[:, :components] = rows
            data = padded
        else:
            data = rows
        self.blob.extend(b"\0" * (-len(self.blob) % 4))  # every view starts on a 4-byte boundary
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes, "target": target}
        if stride != element:
            view["byteStride"] = stride
        self.views.append(view)
        self.blob.extend(np.ascontiguousarray(data, data.dtype.newbyteorder("<")).tobytes())
        accessor = {"bufferView": len(self.views) - 1, "componentType": _COMPONENT_TYPES[rows.dtype],
                    "count": len(rows), "type": _TYPES[components]}
        if normalized:
            accessor["normalized"] = True
        if bounds:  # required of POSITION: the values as stored (glTF: 'normalized' has no effect on them)
            accessor["min"] = rows.min(axis=0).tolist()
            accessor["max"] = rows.max(axis=0).tolist()
        if name:
            accessor["name"] = name
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def quantized_positions(points):
    """``(q, translation, scale)``: int16 ``q`` with ``points ~ q / 32767 * scale + translation`` (uniform scale)."""
    points = np.asarray(points, np.float64)
    low, high = points.min(axis=0), points.max(axis=0)
    translation = (low + high) / 2
    scale = float((high - low).max() / 2) or 1.0
    q = np.round((points - translation) / scale * _INT16_MAX)
    return np.clip(q, -_INT16_MAX, _INT16_MAX).astype(np.int16), translation, scale


def view_camera(surface, view, grid):
    """The glTF camera node (and camera) of ``view``: the parallel camera of ``pvrelief render``, framed as it is.

    A viewer that takes the file's camera (three.js, Blender) shows the
    surface from the side its colours were shaded for.
    """
    from scipy.spatial.transform import Rotation

    side, up = view_vectors(view, surface, grid)
    camera, size = frame(surface.points, side, up)
    right = np.cross(camera["up"], side)
    rotation = np.stack([right / np.linalg.norm(right), camera["up"], side], axis=1)  # looks along -side
    depth = float(np.linalg.norm(camera["position"] - camera["focal_point"]))
    ymag = float(camera["parallel_scale"])
    node = {"name": f"view {view}", "camera": 0, "translation": np.asarray(camera["position"], float).tolist(),
            "rotation": Rotation.from_matrix(rotation).as_quat().tolist()}  # x, y, z, w, as glTF
    return node, {"name": f"view {view}", "type": "orthographic",
                  "orthographic": {"xmag": ymag * size[0] / size[1], "ymag": ymag, "znear": depth / 100,
                                   "zfar": depth * 2}}


def _check_arrays(arrays, available):
    if arrays is None:
        return list(available)
    if isinstance(arrays, str) or not isinstance(arrays, Sequence):
        raise TypeError(f"arrays: expected None or a sequence of relief_* array names, got {arrays!r}")
    missing = [name for name in arrays if name not in available]
    if missing:
        raise ValueError(f"arrays: {', '.join(map(str, missing))} not among the dataset's arrays of up to three "
                         f"components ({', '.join(available) or 'none'})")
    return list(dict.fromkeys(arrays))


def save_glb(dataset, path, *, style=params.STYLE, view="auto", light=params.LIGHT, encoding="quantized",
             arrays=None, **shader_params) -> None:
    """Write the detailed surface as a binary glTF: vertex colours of ``style`` and the ``relief_*`` arrays.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A relief dataset (a mesh or a height field), combined or not (it is
        analysed and combined with the defaults if needed).
    path : str or os.PathLike
        The ``.glb`` file, complete or not at all (an earlier file is kept if the writing fails).
    style, view, light, **shader_params
        The colours: see :func:`pvrelief.export.vertex_colors`.
    encoding : {"quantized", "float", "draco"}, default: "quantized"
        ``"quantized"``: ``KHR_mesh_quantization`` (int16 positions, int8
        normals), small for the web; ``"float"``: float32 positions and
        normals, no extension required; ``"draco"``: Draco compression
        (needs DracoPy), the smallest. See the module's notes.
    arrays : sequence of str, optional
        The ``relief_*`` arrays written as attributes (float32, exact); by
        default every one of up to three components; ``()`` for none (the
        smallest file).

    Examples
    --------
    >>> import numpy as np, os, tempfile, pvrelief
    >>> from pvrelief.gltf import save_glb
    >>> x, y = np.meshgrid(np.linspace(0, 1, 24), np.linspace(0, 1, 24))
    >>> grid = pvrelief.height_field(0.02 * np.sin(12 * x), spacing=1 / 23)
    >>> path = os.path.join(tempfile.mkdtemp(), "relief.glb")
    >>> save_glb(grid, path, style="plain", arrays=["relief_height"])
    >>> open(path, "rb").read(4)
    b'glTF'
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding: expected one of {', '.join(ENCODINGS)}, got {encoding!r}")
    surface, colors, available = exported_surface(dataset, style=style, view=view, light=light, **shader_params)
    names = _check_arrays(arrays, available)
    normals = np.asarray(surface.point_data["Normals"], np.float64)
    triangles = np.asarray(surface.faces).reshape(-1, 4)[:, 1:]
    camera_node, camera = view_camera(surface, view, is_height_field(dataset))
    binary = _Binary()
    node = {"mesh": 0, "name": "relief"}
    if encoding == "draco":
        attributes, indices, draco = _draco_primitive(binary, surface, normals, colors,
                                                      {name: available[name] for name in names})
    elif encoding == "quantized":
        positions, translation, scale = quantized_positions(surface.points)
        node.update(translation=translation.tolist(), scale=[scale] * 3)
        attributes = {
            "POSITION": binary.add(positions, _ARRAY_BUFFER, normalized=True, bounds=True),
            "NORMAL": binary.add(np.round(normals * _INT8_MAX).astype(np.int8), _ARRAY_BUFFER, normalized=True),
            "COLOR_0": binary.add(np.round(linear_from_srgb(colors) * _UINT16_MAX).astype(np.uint16), _ARRAY_BUFFER,
                                  normalized=True),
        }
    else:
        attributes = {
            "POSITION": binary.add(np.asarray(surface.points, np.float32), _ARRAY_BUFFER, bounds=True),
            "NORMAL": binary.add(normals.astype(np.float32), _ARRAY_BUFFER),
            "COLOR_0": binary.add(linear_from_srgb(colors).astype(np.float32), _ARRAY_BUFFER),
        }
    if encoding != "draco":
        for name in names:
            values = available[name]
            attributes[attribute_name(name)] = binary.add(values[:, 0] if values.shape[1] == 1 else values,
                                                          _ARRAY_BUFFER, name=name)
        indices = binary.add(triangles.ravel().astype(_index_type(surface.n_points)), _ELEMENT_ARRAY_BUFFER)
    binary.blob.extend(b"\0" * (-len(binary.blob) % 4))
    document = {
        "asset": {"version": "2.0", "generator": f"pvrelief ({style} style seen from {view})",
                  "extras": {"pvrelief": {"style": style, "view": view, "encoding": encoding}}},
        "extensionsUsed": [UNLIT] + {"quantized": [QUANTIZATION], "draco": [DRACO]}.get(encoding, []),
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [node, camera_node],
        "cameras": [camera],
        "materials": [{"name": f"relief ({style})", "extensions": {UNLIT: {}},
                       "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0,
                                                "roughnessFactor": 1}}],
        "meshes": [{"name": "relief", "primitives": [{"attributes": attributes, "indices": indices,
                                                      "material": 0, "mode": _TRIANGLES}]}],
        "buffers": [{"byteLength": len(binary.blob)}],
        "bufferViews": binary.views,
        "accessors": binary.accessors,
    }
    if encoding == "quantized":
        document["extensionsRequired"] = [QUANTIZATION]
    elif encoding == "draco":
        document["extensionsRequired"] = [DRACO]
        document["meshes"][0]["primitives"][0]["extensions"] = {DRACO: draco}
    _write(path, document, binary.blob)


def _index_type(n_points):
    return np.uint16 if n_points <= np.iinfo(np.uint16).max else np.uint32  # 65535 is the restart value


def _draco_primitive(binary, surface, normals, colors, arrays):
    """The Draco buffer of the surface as a buffer view; the accessors it decodes to and the primitive's extension.

    The accessors have no buffer view (the decoder fills them); their counts,
    and the bounds of ``POSITION``, are those of the decoded mesh, read back
    from the buffer with DracoPy.
    """
    try:
        import DracoPy
    except ImportError:
        raise ImportError("encoding='draco' needs DracoPy: pip install DracoPy") from None
    first = 10  # the arrays' unique ids; DracoPy numbers positions and normals after them
    generic = {first: np.round(linear_from_srgb(colors) * _UINT16_MAX).astype(np.uint16)}
    for index, values in enumerate(arrays.values(), start=first + 1):
        generic[index] = np.asarray(values, np.float32)
    faces = np.asarray(surface.faces).reshape(-1, 4)[:, 1:].astype(np.uint32)
    data = DracoPy.encode(np.asarray(surface.points, np.float64), faces, quantization_bits=DRACO_POSITION_BITS,
                          compression_level=7, normals=np.asarray(normals, np.float64),
                          normal_quantization_bits=DRACO_NORMAL_BITS, generic_attributes=generic)
    decoded = DracoPy.decode(data)
    ids = {attribute["attribute_type"]: attribute["unique_id"] for attribute in decoded.attributes
           if attribute["attribute_type"] in (0, 1)}  # Draco's POSITION and NORMAL
    binary.views.append({"buffer": 0, "byteOffset": len(binary.blob), "byteLength": len(data)})
    binary.blob.extend(data)
    count = len(decoded.points)

    def accessor(component, components, **more):
        binary.accessors.append({"componentType": component, "count": count, "type": _TYPES[components], **more})
        return len(binary.accessors) - 1

    points = np.asarray(decoded.points, np.float32)
    attributes = {
        "POSITION": accessor(_FLOAT, 3, min=points.min(axis=0).tolist(), max=points.max(axis=0).tolist()),
        "NORMAL": accessor(_FLOAT, 3),
        "COLOR_0": accessor(_UNSIGNED_SHORT, 3, normalized=True),
    }
    draco = {"bufferView": len(binary.views) - 1, "attributes": {"POSITION": ids[0], "NORMAL": ids[1],
                                                                 "COLOR_0": first}}
    for index, (name, values) in enumerate(arrays.items(), start=first + 1):
        attributes[attribute_name(name)] = accessor(_FLOAT, values.shape[1], name=name)
        draco["attributes"][attribute_name(name)] = index
    count = 3 * len(decoded.faces)
    indices = accessor(_COMPONENT_TYPES[np.dtype(_index_type(len(points)))], 1)
    return attributes, indices, draco


def required_extensions(path) -> list[str]:
    """The ``extensionsRequired`` of the glTF file (``.glb`` or ``.gltf``) at ``path``; ``[]`` where it names none
    or is no glTF a reader could take."""
    try:
        with open(path, "rb") as file:
            head = file.read(20)
            if head[:4] == b"glTF" and len(head) == 20:  # a GLB: its first chunk is the JSON document
                length, kind = struct.unpack("<II", head[12:20])
                text = file.read(length) if kind == _JSON else b"{}"
            else:
                text = head + file.read()
        extensions = json.loads(text.decode("utf-8")).get("extensionsRequired", [])
    except (OSError, ValueError, AttributeError, struct.error):
        return []
    return [str(name) for name in extensions] if isinstance(extensions, list) else []


def _write(path, document, blob):
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)  # the JSON chunk is padded with spaces
    total = 12 + 8 + len(text) + 8 + len(blob)
    with atomic_output(path) as partial:  # an earlier file at path is kept if the writing fails
        try:
            with open(partial, "wb") as file:
                file.write(struct.pack("<4sII", b"glTF", 2, total))
                file.write(struct.pack("<II", len(text), _JSON) + text)
                file.write(struct.pack("<II", len(blob), _BIN) + bytes(blob))
        except OSError as error:
            reason = "no space left on device" if error.errno == errno.ENOSPC else str(error.strerror or error).lower()
            raise OSError(f"cannot write {os.fspath(path)!r}: {reason}") from None
