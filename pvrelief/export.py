"""Exports that other programs open: PLY with the shading as vertex colours and the relief arrays as scalars.

MeshLab, CloudCompare, GigaMesh, Blender and Sketchfab read a PLY's per-vertex
``red green blue``. The ``relief_*`` arrays are float vertex properties named
``scalar_relief_...``: CloudCompare loads the properties whose name holds
"scal" as scalar fields (dropping the ``scalar_`` prefix, as it writes its
own), from its command line or its import dialog; MeshLab reads one scalar,
``quality``, which holds :data:`QUALITY`.

:func:`save_vtk` writes the VTK XML files of PyVista and ParaView (``.vtp``,
``.vti``) so that a failed write (a full disk) is an error, never a truncated file;
:func:`saved_data` is what ``pvrelief analyze`` saves of a relief.
"""

from __future__ import annotations

import errno
import os

import numpy as np

from pvrelief import params
from pvrelief.arrays import component_names
from pvrelief.safeio import atomic_output
from pvrelief.shading.camera import view_vectors
from pvrelief.shading.cells import shade_cells
from pvrelief.shading.surface import ensure_combined, is_height_field, relief_surface

# Arrays of more components than this (the fits, the frames) stay out of a PLY: no viewer reads them.
_MAX_COMPONENTS = 3
#: The array written once more as ``quality``, MeshLab's per-vertex scalar (signed: < 0 on convexities).
QUALITY = "relief_curvature"


def vertex_colors(dataset, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params) -> np.ndarray:
    """The colour of each vertex of the drawn surface in ``style``, seen from a named view: ``(n, 3)`` uint8.

    The shading is that of :func:`pvrelief.add_relief` evaluated per vertex
    (the formulas of the GLSL, as :func:`pvrelief.shading.cells.shade_cells`), with
    normals in the camera's frame of ``view`` (:mod:`pvrelief.shading.camera`)
    and one directional light ``light`` (azimuth clockwise from the picture's
    up, altitude towards the viewer) for the Lambertian styles.
    """
    if style != "plain":
        dataset = ensure_combined(dataset)
    return _surface_colors(dataset, relief_surface(dataset), style=style, view=view, light=light, **shader_params)


def _surface_colors(dataset, surface, *, style, view, light, **shader_params) -> np.ndarray:
    """:func:`vertex_colors` of ``dataset`` on its drawn ``surface``, already built."""
    side, up = view_vectors(view, surface, is_height_field(dataset))
    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    rotation = np.stack([right, np.cross(side, right), side])  # world -> view (x right, y up, z to the viewer)
    data = surface.point_data
    detail_normal = np.asarray(data["Normals"], np.float64) @ rotation.T
    products = {
        "relief_detail_normal": detail_normal,
        # the drawn relief_normal is already the enhanced style's normal: no base to add
        "relief_normal": np.asarray(data["relief_normal"], np.float64) @ rotation.T,
        "relief_base_normal": detail_normal,
        **{name: np.asarray(data[name], np.float64)
           for name in ("relief_membership", "relief_alpha", "relief_visibility", "relief_curvature")},
    }
    length = float(surface.field_data["relief_support_length"][0])
    rgb = shade_cells(products, style=style, support_length=length, light=light, **shader_params)
    return np.round(rgb * 255.0).astype(np.uint8)


def exported_surface(dataset, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params):
    """What the exports write: the drawn surface, its vertex colours and the ``relief_*`` arrays that fit.

    Returns ``(surface, colors, arrays)``: the detailed surface (``b + h n`` of a
    scan, the warped height field) with its ``Normals``, the ``(n, 3)`` uint8
    colours of ``style`` seen from ``view`` (:func:`vertex_colors`), and each
    ``relief_*`` point array of up to three components as ``(n, c)`` float32.
    """
    if style != "plain":
        dataset = ensure_combined(dataset)
    surface = relief_surface(dataset)
    colors = _surface_colors(dataset, surface, style=style, view=view, light=light, **shader_params)
    arrays = {}
    for name in dataset.point_data.keys():
        if name.startswith("relief_"):
            values = np.asarray(dataset.point_data[name], dtype=np.float32).reshape(surface.n_points, -1)
            if values.shape[1] <= _MAX_COMPONENTS:
                arrays[name] = values
    return surface, colors, arrays


def save_ply(dataset, path, *, style=params.STYLE, view="auto", light=params.LIGHT, **shader_params) -> None:
    """Write the detailed surface as a binary PLY: vertex colours of ``style`` and the ``relief_*`` arrays.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A relief dataset (a mesh or a height field), combined or not (it is
        analysed and combined with the defaults if needed).
    path : str or os.PathLike
        The ``.ply`` file to write, complete or not at all: an ``OSError``
        naming it if the writing fails (``no space left on device``, ...), an
        earlier file at ``path`` kept.
    style, view, light, **shader_params
        The colours: see :func:`vertex_colors`.

    Notes
    -----
    Vertices carry ``x y z`` (the scan's own surface, ``b + h n``, or the warped
    height field), ``nx ny nz`` (the detailed normal), ``red green blue``, one
    float property per component of every ``relief_*`` point array of up to
    three components, named ``scalar_`` and the component's name as a GeoTIFF band's
    (:func:`pvrelief.arrays.component_names`: ``scalar_relief_curvature``,
    ``scalar_relief_normal_x`` ... for vectors, ``scalar_relief_membership_convexity`` ...),
    and ``quality``, a copy of :data:`QUALITY` (when the dataset has it); faces are
    triangles. The prefix also keeps a reader from taking the file for a decomposed
    relief dataset (its points are the detailed surface, not a base under ``relief_height``).

    Examples
    --------
    >>> import numpy as np, pyvista as pv, pvrelief, tempfile, os
    >>> from pvrelief.export import save_ply
    >>> x, y = np.meshgrid(np.linspace(0, 1, 32), np.linspace(0, 1, 32))
    >>> grid = pvrelief.height_field(0.02 * np.sin(12 * x), spacing=1 / 31)
    >>> path = os.path.join(tempfile.mkdtemp(), "relief.ply")
    >>> save_ply(grid, path, style="plain")
    >>> pv.read(path)["RGB"].shape
    (1024, 3)
    """
    surface, colors, arrays = exported_surface(dataset, style=style, view=view, light=light, **shader_params)
    n = surface.n_points
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
              ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    columns = [*np.asarray(surface.points, np.float32).T, *np.asarray(surface.point_data["Normals"], np.float32).T,
               *colors.T]
    for name, values in arrays.items():
        fields += [(f"scalar_{field}", "<f4") for field in component_names(name, values.shape[1])]
        columns += list(values.T)
    if QUALITY in arrays:
        fields.append(("quality", "<f4"))
        columns.append(arrays[QUALITY].ravel())
    vertices = np.empty(n, dtype=fields)
    for (name, _), column in zip(fields, columns):
        vertices[name] = column
    triangles = np.asarray(surface.faces).reshape(-1, 4)
    faces = np.empty(len(triangles), dtype=[("count", "u1"), ("index", "<i4", (3,))])
    faces["count"] = 3
    faces["index"] = triangles[:, 1:]
    ply_type = {"<f4": "float", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", "comment made by pvrelief: vertex colours of the "
              f"{style} style seen from {view}", f"element vertex {n}"]
    header += [f"property {ply_type[kind]} {name}" for name, kind in fields]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    with atomic_output(path) as partial:  # an earlier file at path is kept if the writing fails
        try:
            with open(partial, "wb") as file:
                file.write(("\n".join(header) + "\n").encode("ascii"))
                file.write(vertices.tobytes())
                file.write(faces.tobytes())
        except OSError as error:
            reason = "no space left on device" if error.errno == errno.ENOSPC else str(error.strerror or error).lower()
            raise OSError(f"cannot write {os.fspath(path)!r}: {reason}") from None


# VTK writers' error codes: below the first of VTK's own, a system errno.
_VTK_FIRST_ERROR_CODE = 20000
_VTK_OUT_OF_DISK_SPACE = 20007


def save_vtk(dataset, path) -> None:
    """Save a mesh as ``.vtp`` or a height field as ``.vti`` (VTK XML, zlib-compressed), complete or not at all.

    The file is written under a hidden name beside ``path``, read back and
    compared with ``dataset`` (points, cells, arrays), and only then renamed
    onto ``path`` (:func:`pvrelief.safeio.atomic_output`). The data are
    appended raw: VTK's inline (base64) mode corrupts memory when the disk
    fills up, the appended one reports it.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
    path : str or os.PathLike
        The file to write.

    Raises
    ------
    TypeError
        If ``dataset`` is neither.
    OSError
        Naming ``path``, if the writing fails (``no space left on device``, ...)
        or the file does not read back whole; an earlier file at ``path`` is kept.

    Examples
    --------
    >>> import os, tempfile
    >>> import pyvista as pv
    >>> from pvrelief.export import save_vtk
    >>> path = os.path.join(tempfile.mkdtemp(), "sphere.vtp")
    >>> save_vtk(pv.Sphere(), path)
    >>> pv.read(path).n_points
    842
    """
    import pyvista as pv

    if not isinstance(dataset, (pv.PolyData, pv.ImageData)):
        raise TypeError(f"dataset must be a pyvista.PolyData or pyvista.ImageData, got {type(dataset).__name__}")
    with atomic_output(path) as partial:
        _write_xml(dataset, partial, path)
        _check_xml(dataset, partial, path)


def _xml_classes(dataset):
    import pyvista as pv
    from vtkmodules.vtkIOXML import (
        vtkXMLImageDataReader,
        vtkXMLImageDataWriter,
        vtkXMLPolyDataReader,
        vtkXMLPolyDataWriter,
    )

    if isinstance(dataset, pv.PolyData):
        return vtkXMLPolyDataWriter, vtkXMLPolyDataReader
    return vtkXMLImageDataWriter, vtkXMLImageDataReader


def _write_xml(dataset, partial, path) -> None:
    """Write ``dataset`` to ``partial`` with VTK's XML writer; a failure (which VTK only returns) raises ``OSError``."""
    writer = _xml_classes(dataset)[0]()
    writer.SetFileName(os.fspath(partial))
    writer.SetInputData(dataset)
    writer.SetCompressorTypeToZLib()
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()
    written = writer.Write()
    code = writer.GetErrorCode()
    if written != 1 or code:
        if 0 < code < _VTK_FIRST_ERROR_CODE:
            reason = os.strerror(code).lower()
        elif code == _VTK_OUT_OF_DISK_SPACE:
            reason = "no space left on device"
        else:
            reason = f"the VTK writer failed (error code {code})"
        raise OSError(f"cannot write {os.fspath(path)!r}: {reason}")


def _check_xml(dataset, partial, path) -> None:
    """Read ``partial`` back: its points, cells and arrays must be those of ``dataset``, else ``OSError``."""
    import pyvista as pv

    reader = _xml_classes(dataset)[1]()
    reader.SetFileName(os.fspath(partial))
    reader.Update()
    back = pv.wrap(reader.GetOutput())

    def layout(data):
        return (data.n_points, data.n_cells, sorted(data.point_data.keys()), sorted(data.cell_data.keys()),
                sorted(data.field_data.keys()))

    if reader.GetErrorCode() or back is None or layout(back) != layout(dataset):
        raise OSError(f"cannot write {os.fspath(path)!r}: the file written does not read back whole")


def saved_data(dataset, *, geometry="scan", fits=False, scan=None):
    """What ``analyze`` saves of a combined relief dataset (a new dataset; ``dataset`` is untouched).

    ``geometry="scan"`` puts a mesh's points on its detailed surface (the points
    of ``scan``, the mesh that was decomposed, or else ``b + h n_B``) and drops
    ``relief_height``, which that surface already holds; ``"base"`` keeps the
    decomposition's base and heights. The fits, only needed to combine again,
    are kept when ``fits``.
    """
    import pyvista as pv

    out = dataset.copy(deep=False)
    if not fits:
        out.point_data.pop("relief_fits", None)
    if geometry == "scan" and not isinstance(dataset, pv.ImageData) and "relief_height" in dataset.point_data:
        same = scan is not None and scan.n_points == dataset.n_points and "relief_height" not in scan.point_data
        out.points = scan.points if same else relief_surface(dataset).points
        out.point_data.pop("relief_height")
    return out
