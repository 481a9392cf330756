"""A textured relief written out: its texture maps as PNG images, and the base with them as glTF and OBJ.

:func:`save_texture_maps` writes the maps Blender, three.js and other glTF
viewers read (:data:`MAPS`): the colours of a style seen from a view
(``-color.png``, sRGB, what an unlit material shows), the memberships as RGB
(convexity, inflection, concavity), the detail normal as an object-space
normal map (``0.5 + 0.5 n``), the visibility (16-bit grey), the curvature
(16-bit grey around 32768, its scale in the manifest and the PNG's text) and
the alpha; ``-textures.json`` lists them with their encodings, and
:func:`read_texture_maps` reads them back. A texel outside every chart (and
its gutter) is transparent in the colour and membership images.

:func:`save_textured_glb` writes a binary glTF 2.0 of the base with
``TEXCOORD_0`` and an unlit material whose base colour texture is the style's
colours (the other maps ride along as images named in the material's
``extras``); :func:`save_textured_obj` an OBJ, its MTL (``map_Kd``) and the
colour image.
"""

from __future__ import annotations

import io
import json
import os
import struct
from pathlib import Path

import numpy as np

from pvrelief import params
from pvrelief.displacement.analysis import texel_maps
from pvrelief.gltf import view_camera
from pvrelief.safeio import atomic_output
from pvrelief.shading.camera import view_vectors
from pvrelief.shading.cells import shade_cells
from pvrelief.shading.normals import enhanced_shading_normal
from pvrelief.shading.surface import support_length
from pvrelief.shading.texels import is_textured

#: The images of :func:`save_texture_maps`: name -> (what it holds, how).
MAPS = {
    "color": "the colours of the style seen from the view, RGBA 8 bits (sRGB; alpha 0 outside the charts)",
    "membership": "convexity, inflection and concavity memberships as R, G, B, 8 bits (alpha 0 outside the charts)",
    "normal": "the detail normal in the mesh's coordinates, 0.5 + 0.5 n as R, G, B, 8 bits",
    "visibility": "the accessibility in [0, 1], 16-bit grey",
    "curvature": "the radiance-scaling curvature, 16-bit grey: 32768 + 32767 c / scale (scale in the manifest)",
    "alpha": "the weight of the relief against the base in [0, 1], 8-bit grey",
}


def _check(textured):
    if not is_textured(textured):
        raise TypeError("textured must be a textured relief made by pvrelief.displacement.analyze_texels, got "
                        f"{type(textured).__name__}")


def texel_colors(textured, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params) -> np.ndarray:
    """The colour of every texel in ``style``, seen from a named view: ``(rows, cols, 4)`` uint8 (sRGB, alpha 0
    outside the charts).

    The shading of :func:`pvrelief.add_relief` per texel, as the PLY and glTF
    exports colour vertices (:func:`pvrelief.export.vertex_colors`): normals in
    the camera's frame of ``view`` and one directional light ``light`` for the
    Lambertian styles.
    """
    _check(textured)
    maps = texel_maps(textured)
    rows, cols = maps["mask"].shape
    side, up = view_vectors(view, textured, False)
    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    rotation = np.stack([right, np.cross(side, right), side])  # world -> view
    flat = {name: np.asarray(maps[name], np.float64).reshape(rows * cols, -1) for name in maps}
    detail = flat["detail_normal"]
    shading = enhanced_shading_normal(detail, flat["normal"], flat["base_normal"])
    products = {"relief_detail_normal": detail @ rotation.T, "relief_normal": shading @ rotation.T,
                "relief_base_normal": detail @ rotation.T}
    for name in ("membership", "alpha", "visibility", "curvature"):
        products["relief_" + name] = flat[name][:, 0] if flat[name].shape[1] == 1 else flat[name]
    length = support_length(textured, float(textured.length))
    rgb = shade_cells(products, style=style, support_length=length, light=light, **shader_params)
    rgba = np.empty((rows * cols, 4), np.uint8)
    rgba[:, :3] = np.round(np.clip(rgb, 0, 1) * 255.0)
    rgba[:, 3] = np.where(flat["mask"][:, 0] > 0, 255, 0)
    return rgba.reshape(rows, cols, 4)


def map_images(textured, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params):
    """The images of :data:`MAPS` as arrays (row 0 at the top), and the curvature's scale: ``(images, scale)``."""
    _check(textured)
    maps = texel_maps(textured)
    covered = np.where(maps["mask"] > 0, 255, 0).astype(np.uint8)
    membership = np.dstack([_bytes(maps["membership"]), covered])
    normal = _bytes(0.5 + 0.5 * maps["detail_normal"])
    visibility = np.round(np.clip(maps["visibility"], 0, 1) * 65535).astype(np.uint16)
    curvature = maps["curvature"]
    scale = float(np.max(np.abs(curvature))) or 1.0
    curvature16 = np.clip(np.round(32768 + 32767 * curvature / scale), 0, 65535).astype(np.uint16)
    images = {"color": texel_colors(textured, style=style, view=view, light=light, **shader_params),
              "membership": membership, "normal": normal, "visibility": visibility, "curvature": curvature16,
              "alpha": _bytes(maps["alpha"])}
    return images, scale


def _bytes(values) -> np.ndarray:
    return np.round(np.clip(values, 0, 1) * 255.0).astype(np.uint8)


def _png(image, text=None) -> bytes:
    from PIL import Image, PngImagePlugin

    info = PngImagePlugin.PngInfo()
    for key, value in (text or {}).items():
        info.add_text(key, value)
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buffer, format="PNG", pnginfo=info)
    return buffer.getvalue()


def _write_bytes(path, data: bytes) -> None:
    with atomic_output(path) as partial:
        with open(partial, "wb") as stream:
            stream.write(data)


def save_texture_maps(textured, folder, *, prefix="relief", style=params.STYLE, view="auto", light=params.LIGHT,
                      **shader_params) -> dict:
    """Write the texture maps of a textured relief as PNG images into ``folder``: ``{name: path}``.

    Parameters
    ----------
    textured : pyvista.PolyData
        Made by :func:`pvrelief.displacement.analyze_texels`.
    folder : str or os.PathLike
        Made if missing. Files are ``PREFIX-NAME.png`` for each name of
        :data:`MAPS` and ``PREFIX-textures.json``, the manifest.
    prefix : str, default: "relief"
    style, view, light, **shader_params
        The colours of ``-color.png``: see :func:`texel_colors`.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from pvrelief.displacement import analyze_texels
    >>> from pvrelief.displacement.export import read_texture_maps, save_texture_maps
    >>> from pvrelief.displacement.samples import load_textured_plane
    >>> y, x = np.mgrid[0:32, 0:32] / 32
    >>> relief = analyze_texels(load_textured_plane(), 0.5 + 0.5 * np.sin(9 * x), strength=0.05, directions=4,
    ...                         backend="numpy")
    >>> paths = save_texture_maps(relief, tempfile.mkdtemp())
    >>> sorted(os.path.basename(p) for p in paths.values())[:2]
    ['relief-alpha.png', 'relief-color.png']
    >>> read_texture_maps(paths["manifest"])["membership"].shape
    (32, 32, 3)
    """
    folder = Path(os.fspath(folder))
    if not isinstance(prefix, str) or not prefix or any(c in prefix for c in "/\\"):
        raise ValueError(f"prefix must be a file name's start (no folder), got {prefix!r}")
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"folder {str(folder)!r} is a file, not a folder")
    images, scale = map_images(textured, style=style, view=view, light=light, **shader_params)
    folder.mkdir(parents=True, exist_ok=True)
    paths, entries = {}, {}
    for name, image in images.items():
        path = folder / f"{prefix}-{name}.png"
        text = {"pvrelief": MAPS[name]}
        if name == "curvature":
            text["pvrelief:scale"] = repr(scale)
        _write_bytes(path, _png(image, text))
        paths[name] = str(path)
        entries[name] = {"file": path.name, "meaning": MAPS[name], **({"scale": scale} if name == "curvature" else {})}
    rows, cols = images["normal"].shape[:2]
    manifest = {"pvrelief": "texture maps of a relief analysed per texel", "size": [cols, rows], "style": style,
                "view": view, "displacement": [float(v) for v in np.ravel(textured.field_data["relief_displacement"])]
                if "relief_displacement" in textured.field_data else None, "maps": entries}
    paths["manifest"] = str(folder / f"{prefix}-textures.json")
    _write_bytes(paths["manifest"], json.dumps(manifest, indent=2).encode("utf-8"))
    return paths


def read_texture_maps(manifest) -> dict:
    """The maps written by :func:`save_texture_maps`, decoded: ``{name: (rows, cols[, c]) float64}`` (``color``
    as uint8 RGBA), from the path of their ``-textures.json``."""
    from PIL import Image

    path = Path(os.fspath(manifest))
    try:
        entries = json.loads(path.read_text(encoding="utf-8"))["maps"]
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"manifest {str(path)!r}: not a manifest of pvrelief's texture maps ({error})") from None
    out = {}
    for name, entry in entries.items():
        with Image.open(path.parent / entry["file"]) as image:
            pixels = np.asarray(image)
        if name == "color":
            out[name] = pixels
        elif name == "membership":
            out[name] = pixels[..., :3] / 255.0
        elif name == "normal":
            out[name] = pixels / 255.0 * 2 - 1
        elif name == "visibility":
            out[name] = pixels / 65535.0
        elif name == "curvature":
            out[name] = (pixels.astype(np.float64) - 32768) / 32767 * float(entry["scale"])
        else:
            out[name] = pixels / 255.0
    return out


# ----------------------------------------------------------------------------- glTF and OBJ

_FLOAT, _UNSIGNED_INT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
UNLIT = "KHR_materials_unlit"


def _mesh_arrays(textured):
    points = np.asarray(textured.points, np.float32)
    triangles = np.asarray(textured.regular_faces, np.uint32).reshape(-1, 3)
    uv = np.asarray(textured.point_data.active_texture_coordinates, np.float64)
    normals = np.asarray(textured.point_data["Normals"], np.float32)
    return points, triangles, uv, normals


def save_textured_glb(textured, path, *, style=params.STYLE, view="auto", light=params.LIGHT,
                      **shader_params) -> None:
    """Write the base of a textured relief as a binary glTF 2.0 with its maps as PNG textures.

    The mesh has ``POSITION``, ``NORMAL`` (the base's), ``TEXCOORD_0`` (glTF's
    ``v`` runs down the image: ``1 - v``) and an unlit material
    (``KHR_materials_unlit``) whose ``baseColorTexture`` is :func:`texel_colors`
    (the colours hold the shading); the membership, normal, visibility,
    curvature and alpha images are in the file too, as textures named in the
    material's ``extras.pvrelief`` (with the curvature's scale). An
    orthographic camera shows the view the colours were shaded for.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from pvrelief.displacement import analyze_texels
    >>> from pvrelief.displacement.export import save_textured_glb
    >>> from pvrelief.displacement.samples import load_textured_plane
    >>> y, x = np.mgrid[0:32, 0:32] / 32
    >>> relief = analyze_texels(load_textured_plane(), 0.5 + 0.5 * np.sin(9 * x), strength=0.05, directions=4,
    ...                         backend="numpy")
    >>> path = os.path.join(tempfile.mkdtemp(), "relief.glb")
    >>> save_textured_glb(relief, path, style="features")
    >>> open(path, "rb").read(4)
    b'glTF'
    """
    _check(textured)
    images, scale = map_images(textured, style=style, view=view, light=light, **shader_params)
    points, triangles, uv, normals = _mesh_arrays(textured)
    blob, views, accessors = bytearray(), [], []

    def add(data: bytes, target=None):
        blob.extend(b"\0" * (-len(blob) % 4))
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        blob.extend(data)
        return len(views) - 1

    def accessor(values, kind, target, component=_FLOAT, bounds=False):
        values = np.ascontiguousarray(values)
        entry = {"bufferView": add(values.astype(values.dtype.newbyteorder("<")).tobytes(), target),
                 "componentType": component, "count": len(values), "type": kind}
        if bounds:
            entry["min"], entry["max"] = values.min(axis=0).tolist(), values.max(axis=0).tolist()
        accessors.append(entry)
        return len(accessors) - 1

    attributes = {
        "POSITION": accessor(points, "VEC3", _ARRAY_BUFFER, bounds=True),
        "NORMAL": accessor(normals, "VEC3", _ARRAY_BUFFER),
        "TEXCOORD_0": accessor(np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype(np.float32), "VEC2",
                               _ARRAY_BUFFER),
    }
    indices = accessor(triangles.ravel(), "SCALAR", _ELEMENT_ARRAY_BUFFER, component=_UNSIGNED_INT)
    gltf_images, textures = [], []
    for name, image in images.items():
        gltf_images.append({"name": name, "mimeType": "image/png", "bufferView": add(_png(image))})
        textures.append({"source": len(gltf_images) - 1, "sampler": 0, "name": name})
    names = list(images)
    camera_node, camera = view_camera(textured, view, False)
    document = {
        "asset": {"version": "2.0", "generator": f"pvrelief (texture maps, {style} style seen from {view})"},
        "extensionsUsed": [UNLIT],
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "name": "relief"}, camera_node],
        "cameras": [camera],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}],
        "images": gltf_images,
        "textures": textures,
        "materials": [{"name": f"relief ({style})", "extensions": {UNLIT: {}},
                       "pbrMetallicRoughness": {"baseColorTexture": {"index": names.index("color")},
                                                "metallicFactor": 0, "roughnessFactor": 1},
                       "extras": {"pvrelief": {**{name: names.index(name) for name in names if name != "color"},
                                               "curvature_scale": scale}}}],
        "meshes": [{"name": "relief", "primitives": [{"attributes": attributes, "indices": indices, "material": 0,
                                                      "mode": 4}]}],
        "buffers": [{"byteLength": 0}],
        "bufferViews": views,
        "accessors": accessors,
    }
    blob.extend(b"\0" * (-len(blob) % 4))
    document["buffers"][0]["byteLength"] = len(blob)
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(blob)
    _write_bytes(path, struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<II", len(text), 0x4E4F534A) + text
                 + struct.pack("<II", len(blob), 0x004E4942) + bytes(blob))


def save_textured_obj(textured, path, *, style=params.STYLE, view="auto", light=params.LIGHT,
                      **shader_params) -> dict:
    """Write the base of a textured relief as an OBJ with its material: ``{"obj", "mtl", "color"}`` paths.

    ``path`` (``.obj``) gets the drawn base's points (``v``: one per position and texture coordinate), their texture
    coordinates (``vt``, ``v`` upwards as OBJ has them) and normals (``vn``);
    beside it ``STEM.mtl`` (an unlit-looking material: ``map_Kd`` the colours,
    no specular) and ``STEM-color.png`` (:func:`texel_colors`).
    """
    _check(textured)
    path = Path(os.fspath(path))
    if path.suffix.lower() != ".obj":
        raise ValueError(f"path must name a .obj file, got {str(path)!r}")
    color = texel_colors(textured, style=style, view=view, light=light, **shader_params)
    points, triangles, uv, normals = _mesh_arrays(textured)
    stem = path.stem
    mtl, picture = path.with_suffix(".mtl"), path.with_name(f"{stem}-color.png")
    lines = [f"# pvrelief: texture maps, {style} style seen from {view}", f"mtllib {mtl.name}", "usemtl relief"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in points]
    lines += [f"vt {u:.9g} {v:.9g}" for u, v in uv]
    lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in normals]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in tri) for tri in triangles]
    _write_bytes(picture, _png(color))
    _write_bytes(mtl, (f"newmtl relief\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {picture.name}\n").encode())
    _write_bytes(path, ("\n".join(lines) + "\n").encode("ascii"))
    return {"obj": str(path), "mtl": str(mtl), "color": str(picture)}


__all__ = ["MAPS", "map_images", "read_texture_maps", "save_texture_maps", "save_textured_glb", "save_textured_obj",
           "texel_colors"]
