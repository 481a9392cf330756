"""Binary glTF 2.0 (``.glb``): the shaded relief for the 3D web (three.js, model-viewer, Sketchfab) and Blender.

:func:`save_glb` writes one mesh of the detailed surface: ``POSITION``,
``NORMAL`` (the detailed normal), ``COLOR_0`` (the vertex colours of a style
seen from a view, as the PLY export) and every ``relief_*`` point array of up
to three components as an application-specific attribute, ``_RELIEF_CURVATURE``,
``_RELIEF_MEMBERSHIP``, ... (glTF's rule: custom attribute names start with an
underscore), all in one binary buffer, little-endian and 4-byte aligned as the
specification requires.
"""

from __future__ import annotations

import errno
import json
import os
import struct

import numpy as np

from pvrelief import params
from pvrelief.export import exported_surface
from pvrelief.safeio import atomic_output

__all__ = ["attribute_name", "save_glb"]

# glTF's constants: component types, buffer-view targets, the triangle mode, the GLB chunk types.
_FLOAT, _UNSIGNED_BYTE, _UNSIGNED_INT = 5126, 5121, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def attribute_name(array: str) -> str:
    """The glTF attribute of a ``relief_*`` array: ``relief_curvature`` -> ``_RELIEF_CURVATURE``."""
    return "_" + array.upper()


def save_glb(dataset, path, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params) -> None:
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

    Examples
    --------
    >>> import numpy as np, os, tempfile, pvrelief
    >>> from pvrelief.gltf import save_glb
    >>> x, y = np.meshgrid(np.linspace(0, 1, 24), np.linspace(0, 1, 24))
    >>> grid = pvrelief.height_field(0.02 * np.sin(12 * x), spacing=1 / 23)
    >>> path = os.path.join(tempfile.mkdtemp(), "relief.glb")
    >>> save_glb(grid, path, style="plain")
    >>> open(path, "rb").read(4)
    b'glTF'
    """
    surface, colors, arrays = exported_surface(dataset, style=style, view=view, light=light, **shader_params)
    points = np.asarray(surface.points, np.float32)
    normals = np.asarray(surface.point_data["Normals"], np.float32)
    triangles = np.asarray(surface.faces).reshape(-1, 4)[:, 1:].astype(np.uint32)
    blob, views, accessors = bytearray(), [], []

    def add(values, component, target, *, normalized=False, bounds=False):
        """Append ``values`` as a buffer view and its accessor; return the accessor's index."""
        values = np.ascontiguousarray(values)
        blob.extend(b"\0" * (-len(blob) % 4))  # every view starts on a 4-byte boundary
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": values.nbytes, "target": target})
        blob.extend(values.astype(values.dtype.newbyteorder("<"), copy=False).tobytes())
        components = 1 if values.ndim == 1 else values.shape[1]
        accessor = {"bufferView": len(views) - 1, "componentType": component, "count": len(values),
                    "type": _TYPES[components]}
        if normalized:
            accessor["normalized"] = True
        if bounds:  # required of POSITION
            accessor["min"] = values.reshape(len(values), -1).min(axis=0).tolist()
            accessor["max"] = values.reshape(len(values), -1).max(axis=0).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    attributes = {
        "POSITION": add(points, _FLOAT, _ARRAY_BUFFER, bounds=True),
        "NORMAL": add(normals, _FLOAT, _ARRAY_BUFFER),
        "COLOR_0": add(colors, _UNSIGNED_BYTE, _ARRAY_BUFFER, normalized=True),
    }
    for name, values in arrays.items():
        attributes[attribute_name(name)] = add(values[:, 0] if values.shape[1] == 1 else values, _FLOAT,
                                               _ARRAY_BUFFER)
    indices = add(triangles.ravel(), _UNSIGNED_INT, _ELEMENT_ARRAY_BUFFER)
    blob.extend(b"\0" * (-len(blob) % 4))
    document = {
        "asset": {"version": "2.0", "generator": f"pvrelief ({style} style seen from {view})"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "relief"}],
        "meshes": [{"name": "relief", "primitives": [{"attributes": attributes, "indices": indices,
                                                      "mode": _TRIANGLES}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
    }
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
