"""A validating PLY reader: the header is checked against the file before anything is allocated.

VTK's ``vtkPLYReader`` trusts the file: a truncated or corrupt binary PLY
crashes the process (segmentation fault, double free) and a header claiming
10^9 vertices makes it allocate tens of gigabytes. :func:`read_ply` parses the
header itself, bounds every element count by what the file's size can hold,
reads the data with NumPy (binary) or from its tokens (ASCII), checks every
face index, and raises ``ValueError`` naming the defect.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

__all__ = ["read_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_FACE_LISTS = ("vertex_indices", "vertex_index")
_END_HEADER = re.compile(rb"^end_header[ \t]*\r?$", re.MULTILINE)


@dataclass
class _Property:
    name: str
    dtype: np.dtype
    count_dtype: np.dtype | None = None  # a list property: the type of its length

    @property
    def min_size(self) -> int:
        """Bytes of the smallest record of this property (an empty list: its length alone)."""
        return self.count_dtype.itemsize if self.count_dtype is not None else self.dtype.itemsize


@dataclass
class _Element:
    name: str
    count: int
    properties: list = field(default_factory=list)


def _header(data: bytes, path: str):
    """(format, elements, offset of the body) of a PLY file's bytes."""
    if not data.startswith(b"ply"):
        raise ValueError(f"{path!r} is not a PLY file (no 'ply' signature)")
    found = _END_HEADER.search(data)  # a line of its own: a comment may name it
    end = found.start() if found else -1
    if end < 0:
        raise ValueError(f"PLY file {path!r} has no 'end_header' line (truncated or corrupt header)")
    body = data.find(b"\n", end) + 1 or len(data)
    fmt, seen, elements = None, False, []
    for number, raw in enumerate(data[:end].decode("ascii", "replace").splitlines()[1:], start=2):
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        where = f"PLY file {path!r}, header line {number}"
        try:
            if words[0] == "format":
                if words[1] not in _FORMATS:
                    raise ValueError(f"{where}: unknown format {words[1]!r}")
                fmt, seen = _FORMATS[words[1]], True
            elif words[0] == "element":
                try:
                    count = int(words[2])
                except ValueError:
                    raise ValueError(f"{where}: element count {words[2]!r} is not a whole number") from None
                if count < 0:
                    raise ValueError(f"{where}: negative element count {count}")
                elements.append(_Element(words[1], count))
            elif words[0] == "property":
                if not elements:
                    raise ValueError(f"{where}: a property before any element")
                if words[1] == "list":
                    prop = _Property(words[4], np.dtype(_TYPES[words[3]]), np.dtype(_TYPES[words[2]]))
                else:
                    prop = _Property(words[2], np.dtype(_TYPES[words[1]]))
                elements[-1].properties.append(prop)
            else:
                raise ValueError(f"{where}: unknown keyword {words[0]!r}")
        except (IndexError, KeyError) as error:
            raise ValueError(f"{where}: cannot parse {raw.strip()!r} ({type(error).__name__}: {error})") from None
    if not seen:
        raise ValueError(f"PLY file {path!r}: the header has no 'format' line")
    return fmt, elements, body


def _bound_counts(elements, available: int, binary: bool, path: str):
    """Refuse counts the file cannot hold, before anything is allocated."""
    need = 0
    for element in elements:
        # binary: the smallest record's bytes; ASCII: a character and a separator per value at least
        per_record = sum(p.min_size for p in element.properties) if binary else 2 * len(element.properties)
        need += element.count * per_record
        if need > available:
            raise ValueError(
                f"PLY file {path!r}: the header claims {element.count:,} {element.name} records, more than "
                f"its {available:,} bytes of data can hold (truncated or corrupt file)"
            )


def _read_binary(data: bytes, offset: int, elements, order: str, path: str) -> dict:
    values = {}
    for element in elements:
        props = element.properties
        if element.count == 0:
            values[element.name] = {}
            continue
        if all(p.count_dtype is None for p in props):
            dtype = np.dtype([(p.name, p.dtype.newbyteorder(order)) for p in props])
            end = offset + element.count * dtype.itemsize
            if end > len(data):
                raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
            records = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
            values[element.name] = {p.name: records[p.name] for p in props}
            offset = end
            continue
        # lists: first assume every list has the first record's length (triangles), then check
        fixed = _fixed_lists(data, offset, element, order)
        if fixed is None and sum(p.count_dtype is not None for p in props) == 1:
            fixed = _list_runs(data, offset, element, order, path)
        if fixed is not None:
            values[element.name], offset = fixed
        else:
            values[element.name], offset = _variable_lists(data, offset, element, order, path)
    left = data[offset:]
    if left.strip(b" \t\r\n\0"):  # the records must end where the file does: else the header misdescribes them
        raise ValueError(f"PLY file {path!r}: {len(left):,} bytes after the records its header describes "
                         f"(a header that does not match the data: corrupt file)")
    return values


def _fixed_lists(data, offset, element, order):
    fields, position = [], offset
    for p in element.properties:
        if p.count_dtype is None:
            fields.append((p.name, p.dtype.newbyteorder(order)))
            position += p.dtype.itemsize
            continue
        if position + p.count_dtype.itemsize > len(data):
            return None
        n = int(np.frombuffer(data, p.count_dtype.newbyteorder(order), 1, position)[0])
        if n < 0:
            return None  # the record-by-record reader names the defect
        fields.append((p.name + "\0n", p.count_dtype.newbyteorder(order)))
        fields.append((p.name, p.dtype.newbyteorder(order), (n,)))
        position += p.count_dtype.itemsize + n * p.dtype.itemsize
    dtype = np.dtype(fields)
    end = offset + element.count * dtype.itemsize
    if end > len(data):
        return None
    records = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
    for p in element.properties:
        if p.count_dtype is not None and not np.all(records[p.name + "\0n"] == records[p.name].shape[-1]):
            return None
    return {p.name: records[p.name] for p in element.properties}, end


@dataclass
class _ListRuns:
    """A list property read as runs of records of one list length, in file order: ``(length, values)`` pairs,
    ``values`` of shape ``(records, length)``."""

    runs: list


def _list_runs(data, offset, element, order, path):
    """Read the records of an element with one list property, a run of records of one list length at a time.

    A mesh's faces come in long runs of one length (triangles, a few quads where
    a scan was cut): each run is a strided view of the file's bytes, found by
    reading the lengths its records would have, so that 50 million faces are not
    read one by one (nor held as 50 million small arrays).
    """
    props = element.properties
    at = next(i for i, p in enumerate(props) if p.count_dtype is not None)
    listed = props[at]
    before = sum(p.dtype.itemsize for p in props[:at])
    head = before + listed.count_dtype.itemsize
    after = sum(p.dtype.itemsize for p in props[at + 1 :])
    length_type, item = listed.count_dtype.newbyteorder(order), listed.dtype.newbyteorder(order)
    runs, columns = [], {p.name: [] for p in props if p is not listed}
    done, window = 0, 256
    while done < element.count:
        if offset + head > len(data):
            raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
        n = int(np.frombuffer(data, length_type, 1, offset + before)[0])
        if n < 0:
            raise ValueError(f"PLY file {path!r}: a {element.name} record has a list of length {n}")
        size = head + n * item.itemsize + after
        todo = min(window, element.count - done, (len(data) - offset) // size)
        if todo == 0:
            raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
        lengths = np.ndarray((todo,), length_type, buffer=data, offset=offset + before, strides=(size,))
        same = lengths == n
        run = todo if same.all() else int(np.argmin(same))
        runs.append((n, np.ndarray((run, n), item, buffer=data, offset=offset + head, strides=(size, item.itemsize))))
        position = offset
        for p in props:  # the other properties' columns of the run
            if p is listed:
                position += head - before + n * item.itemsize
                continue
            dtype = p.dtype.newbyteorder(order)
            columns[p.name].append(np.ndarray((run,), dtype, buffer=data, offset=position, strides=(size,)))
            position += dtype.itemsize
        offset += run * size
        done += run
        window = min(2 * window, 1 << 20) if run == todo else 256  # long runs read in growing windows
    out = {name: np.concatenate(parts) for name, parts in columns.items()}
    out[listed.name] = _ListRuns(runs)
    return out, offset


def _variable_lists(data, offset, element, order, path):
    out = {p.name: [] for p in element.properties}
    for _ in range(element.count):
        for p in element.properties:
            if p.count_dtype is None:
                size, n, dtype = p.dtype.itemsize, None, p.dtype
            else:
                if offset + p.count_dtype.itemsize > len(data):
                    raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
                n = int(np.frombuffer(data, p.count_dtype.newbyteorder(order), 1, offset)[0])
                if n < 0:
                    raise ValueError(f"PLY file {path!r}: a {element.name} record has a list of length {n}")
                offset += p.count_dtype.itemsize
                size, dtype = n * p.dtype.itemsize, p.dtype
            if offset + size > len(data):
                raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
            value = np.frombuffer(data, dtype.newbyteorder(order), 1 if n is None else n, offset)
            out[p.name].append(value[0] if n is None else value)
            offset += size
    return {name: (np.array(v) if element.properties[i].count_dtype is None else v)
            for i, (name, v) in enumerate(out.items())}, offset


def _read_ascii(data: bytes, offset: int, elements, path: str) -> dict:
    tokens = data[offset:].split()
    position, values = 0, {}
    for element in elements:
        props = element.properties
        if all(p.count_dtype is None for p in props):
            n = element.count * len(props)
            if position + n > len(tokens):
                raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
            table = _numbers(tokens[position : position + n], path, element.name).reshape(element.count, len(props))
            values[element.name] = {p.name: table[:, i].astype(p.dtype) for i, p in enumerate(props)}
            position += n
            continue
        out = {p.name: [] for p in props}
        for _ in range(element.count):
            for p in props:
                if position >= len(tokens):
                    raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
                if p.count_dtype is None:
                    out[p.name].append(_numbers(tokens[position : position + 1], path, element.name)[0])
                    position += 1
                    continue
                length = _numbers(tokens[position : position + 1], path, element.name)[0]
                if not (np.isfinite(length) and length == int(length)):
                    raise ValueError(f"PLY file {path!r}: a {element.name} record has a list length {length:g}, "
                                     "not a whole number")
                n = int(length)
                if n < 0 or position + 1 + n > len(tokens):
                    raise ValueError(f"PLY file {path!r} is truncated or corrupt in its {element.name} records")
                out[p.name].append(_numbers(tokens[position + 1 : position + 1 + n], path, element.name))
                position += 1 + n
        values[element.name] = {p.name: (np.array(out[p.name], dtype=p.dtype) if p.count_dtype is None else out[p.name])
                                for p in props}
    return values


def _numbers(tokens, path, name):
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        raise ValueError(f"PLY file {path!r}: a {name} record holds a value that is not a number") from None


def _indices(values, path: str) -> np.ndarray:
    """Face indices as int64: whole numbers only (an ASCII file's are read as floats, to see them)."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        bad = ~(np.isfinite(values) & (values == np.round(values)))
        if bad.any():
            raise ValueError(f"PLY file {path!r}: a face refers to vertex {values[bad][0]:g}, not a whole number")
    return values.astype(np.int64)


def _regular_faces(lists, n_points: int, path: str) -> np.ndarray:
    """Face lists of one length as an ``(m, k)`` array of indices (int32 below 2**31 vertices), checked."""
    values = np.asarray(lists).reshape(len(lists), -1)
    if values.dtype.kind == "f":
        values = _indices(values, path)
    if values.size and (values.min() < 0 or values.max() >= n_points):
        bad = int(values[(values < 0) | (values >= n_points)][0])
        raise ValueError(f"PLY file {path!r}: a face refers to vertex {bad}, but the file has "
                         f"{n_points:,} vertices")
    return np.ascontiguousarray(values, dtype=np.int32 if n_points < 2**31 else np.int64)


def _faces(lists, n_points: int, path: str) -> np.ndarray:
    """VTK's flat cell array of the face lists, every index checked against the vertices."""
    if isinstance(lists, np.ndarray):  # all lists of one length
        keep = _regular_faces(lists, n_points, path)
        if keep.shape[1] < 3:
            _warn_short_faces(len(keep), path)
            keep = keep[:0]
        return np.c_[np.full(len(keep), keep.shape[1]), keep].ravel()
    if isinstance(lists, _ListRuns):  # runs of one length each, in order
        runs = [(n, _regular_faces(values, n_points, path)) for n, values in lists.runs if values.size]
        _warn_short_faces(sum(len(faces) for n, faces in runs if n < 3), path)
        runs = [(n, faces) for n, faces in runs if n >= 3]
        cells = np.empty(sum(len(faces) * (n + 1) for n, faces in runs), np.int64)
        start = 0
        for n, faces in runs:
            block = cells[start : start + len(faces) * (n + 1)].reshape(len(faces), n + 1)
            block[:, 0], block[:, 1:] = n, faces
            start += block.size
        return cells
    cells = []
    for face in lists:
        face = _indices(face, path)
        if len(face) and (face.min() < 0 or face.max() >= n_points):
            bad = int(face[(face < 0) | (face >= n_points)][0])
            raise ValueError(f"PLY file {path!r}: a face refers to vertex {bad}, but the file has "
                             f"{n_points:,} vertices")
        if len(face) >= 3:
            cells.append(np.r_[len(face), face])
    _warn_short_faces(len(lists) - len(cells), path)
    return np.concatenate(cells) if cells else np.empty(0, np.int64)


def _warn_short_faces(count: int, path: str) -> None:
    if count:
        warnings.warn(f"PLY file {path!r}: {count:,} face records of fewer than 3 vertices skipped", RuntimeWarning,
                      stacklevel=4)


def read_ply(path) -> pv.PolyData:
    """Read a PLY mesh (ASCII or binary), checking it against its header first.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.ply`` file.

    Returns
    -------
    pyvista.PolyData
        Points (``x``, ``y``, ``z``) and polygonal faces (``vertex_indices``
        lists of 3 or more). Vertex normals ``nx, ny, nz`` become ``Normals``,
        colours ``red, green, blue[, alpha]`` become ``RGB`` / ``RGBA``, other
        scalar vertex properties point arrays of their own name.

    Raises
    ------
    ValueError
        Naming the path and the defect: no PLY header, a count the file's size
        cannot hold, truncated data, a face index out of range, values that are
        not numbers.

    Examples
    --------
    >>> import os, tempfile
    >>> import pyvista as pv
    >>> from pvrelief.ply import read_ply
    >>> path = os.path.join(tempfile.mkdtemp(), "sphere.ply")
    >>> pv.Sphere().save(path)
    >>> read_ply(path).n_cells
    1680
    >>> with open(path, "r+b") as stream:
    ...     _ = stream.truncate(os.path.getsize(path) // 2)
    >>> read_ply(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: PLY file ...: the header claims 1,680 face records, more than its ... bytes of data can hold ...
    """
    import pyvista as pv

    path = os.fspath(path)
    with open(path, "rb") as stream:
        data = stream.read()
    order, elements, body = _header(data, path)
    _bound_counts(elements, len(data) - body, order is not None, path)
    values = _read_binary(data, body, elements, order, path) if order else _read_ascii(data, body, elements, path)
    vertices = values.get("vertex")
    if vertices is None or not {"x", "y", "z"} <= set(vertices):
        raise ValueError(f"PLY file {path!r} has no vertex element with x, y, z")
    points = np.column_stack([np.asarray(vertices[c]) for c in "xyz"])
    points = points.astype(np.float64 if points.dtype == np.float64 else np.float32)
    faces = values.get("face", {})
    name = next((name for name in _FACE_LISTS if name in faces), None)
    kind = next((p for e in elements if e.name == "face" for p in e.properties if p.name == name), None)
    if kind is not None and kind.count_dtype is not None and kind.dtype.kind == "f":
        raise ValueError(f"PLY file {path!r}: face property {name!r} is a list of {kind.dtype}; expected integer "
                         "vertex indices")
    lists = faces[name] if name is not None else None
    del values, faces
    if isinstance(lists, np.ndarray) and len(lists) and np.asarray(lists).reshape(len(lists), -1).shape[1] >= 3:
        # one length (triangles): the connectivity as it is, without offsets (VTK's fixed-size cells)
        mesh = pv.PolyData.from_regular_faces(points, _regular_faces(lists, len(points), path))
    else:
        cells = _faces(lists, len(points), path) if lists is not None else np.empty(0, np.int64)
        mesh = pv.PolyData(points, faces=cells) if len(cells) else pv.PolyData(points)
    del lists, data
    names = set(vertices) - set("xyz")
    if {"nx", "ny", "nz"} <= names:
        mesh.point_data["Normals"] = np.column_stack([vertices[c] for c in ("nx", "ny", "nz")]).astype(np.float32)
        names -= {"nx", "ny", "nz"}
    colour = [c for c in ("red", "green", "blue", "alpha") if c in names]
    if len(colour) >= 3 and colour[:3] == ["red", "green", "blue"]:
        mesh.point_data["RGBA" if len(colour) == 4 else "RGB"] = np.column_stack([vertices[c] for c in colour])
        names -= set(colour)
    for name in sorted(names):
        if isinstance(vertices[name], np.ndarray) and vertices[name].ndim == 1:
            mesh.point_data[name] = np.ascontiguousarray(vertices[name])
    return mesh
