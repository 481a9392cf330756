"""Shaded raster products without VTK: the styles of ``pvrelief.shading`` per cell, seen from above.

The formulas are those of the GLSL blocks in ``glsl/`` (``relief_shade.glsl``
and the files it calls), evaluated in NumPy on each cell of a raster: the view
looks down ``-z``, so view space is world space (``+x`` east/right, ``+y``
north/up). VTK's scene lights are replaced by one fixed directional light
(azimuth and altitude, as in cartographic hill shading) for the Lambertian
styles. Each tile is shaded independently, so tiles can be produced on workers.
:meth:`CellShader.picture` shades the lit-sphere styles on OpenCL where it is
there (``kernels/litsphere_shade.cl``, the same picture to one level).
"""

from __future__ import annotations

import functools

import numpy as np

from pvrelief import arrays, params
from pvrelief.shading.normals import enhanced_shading_normal
from pvrelief.shading.styles import check_color, check_style, effects  # the same styles as the VTK shader

#: The ``relief_*`` arrays that shading reads: the shader's, and the detailed normal.
SHADING_INPUTS = (*(array.name for array in arrays.SHADED), "relief_detail_normal")
# Cells shaded at once by a tile's shading, in NumPy and on OpenCL.
_SHADE_CELLS = 16384
_DEVICE_CELLS = 1 << 18
#: The OpenCL program of the lit-sphere styles (``(filename, options)``), per pixel of a height field seen from
#: above and per cell: one for every style, so that it can be built early.
LITSPHERE_PROGRAM = ("litsphere_shade.cl", ())
_MAX_TERMS = 9  # MAX_TERMS of the kernels: the normal, the weights and three optional terms
_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def light_direction(azimuth=315.0, altitude=45.0) -> np.ndarray:
    """Unit vector towards a light ``azimuth`` degrees clockwise from north (+y), ``altitude`` above the horizon."""
    az, alt = np.radians(float(azimuth)), np.radians(float(altitude))
    return np.array([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)])


def quantise_litsphere(picture) -> np.ndarray:
    """The picture quantised to 8 bits as VTK's texture is (values in [0, 1])."""
    return np.round(np.clip(picture, 0, 1) * 255.0) / 255.0


def litsphere_lookup(picture, normals, *, quantised=False) -> np.ndarray:
    """``reliefLitSphere``: bilinear, edge-clamped texel at ``0.5 + 0.5 n.xy`` of a picture (row 0 at the top);
    normals facing away from the viewer (``n.z < 0``) take the rim's texel in the direction of ``n.xy``.

    The picture ``(h, w, c)`` is quantised to 8 bits as VTK's texture is
    (pass ``quantised=True`` for one already through :func:`quantise_litsphere`:
    callers looking up many blocks quantise once); any number of channels ``c``
    (several pictures stacked are looked up at once).
    """
    texture = picture if quantised else quantise_litsphere(picture)
    h, w, _ = texture.shape
    n = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-30)
    away = n[..., 2] < 0  # facing away from the viewer: the rim's texel (glsl/litsphere.glsl)
    if away.any():
        xy = n[away][:, :2]
        r = np.linalg.norm(xy, axis=-1, keepdims=True)
        n[away, :2] = np.where(r > 1e-6, xy / np.maximum(r, 1e-6), np.array([0.0, -1.0], xy.dtype))
    # texel centres sit at (i + 0.5) / w; v runs upwards, picture rows downwards
    x = np.clip((0.5 + 0.5 * n[..., 0]) * w - 0.5, 0, w - 1)
    y = np.clip((h - 1) - ((0.5 + 0.5 * n[..., 1]) * h - 0.5), 0, h - 1)
    x0, y0 = np.minimum(np.floor(x).astype(np.int64), w - 2), np.minimum(np.floor(y).astype(np.int64), h - 2)
    # in the normals' precision (exact: x - x0 is in [0, 1])
    fx, fy = (x - x0).astype(x.dtype)[..., None], (y - y0).astype(y.dtype)[..., None]
    texels, first = texture.reshape(h * w, -1), y0 * w + x0  # texels by flat index: faster to gather
    top = texels.take(first, axis=0) * (1 - fx) + texels.take(first + 1, axis=0) * fx
    bottom = texels.take(first + w, axis=0) * (1 - fx) + texels.take(first + (w + 1), axis=0) * fx
    return top * (1 - fy) + bottom * fy


def shade_cells(
    products,
    *,
    style=params.STYLE,
    support_length,
    lambda_=params.LAMBDA,
    enhancement=params.ENHANCEMENT,
    base_color=params.BASE_COLOR,
    litspheres=None,
    light=params.LIGHT,
) -> np.ndarray:
    """Shade cells from their ``relief_*`` values: an RGB float array in ``[0, 1]``.

    Parameters
    ----------
    products : dict of numpy.ndarray
        ``relief_membership`` ``(..., 3)``, ``relief_alpha``, ``relief_visibility``,
        ``relief_curvature``, ``relief_normal`` ``(..., 3)`` and
        ``relief_detail_normal`` ``(..., 3)`` (only those the style reads are needed);
        ``relief_base_normal`` (default ``+z``) for ``enhanced_normals``, which
        shades with :func:`pvrelief.shading.normals.enhanced_shading_normal`.
    style : str, default: "combined"
        One of :data:`pvrelief.shading.styles.STYLES` (see :func:`pvrelief.add_relief`).
    support_length : float
        ``L`` of radiance scaling, ``sigma = tanh(-enhancement C L)``.
    lambda_, enhancement, base_color, litspheres
        As in :func:`pvrelief.add_relief`, with its defaults (``lambda_`` 8,
        ``enhancement`` 1).
    light : tuple of float, default: (315.0, 45.0)
        Azimuth (degrees clockwise from north) and altitude of the one
        directional light of the Lambertian styles.

    Returns
    -------
    numpy.ndarray
        ``(..., 3)`` float64 in ``[0, 1]``.

    See Also
    --------
    CellShader : the same, its parameters checked once for many blocks of cells.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading.cells import shade_cells
    >>> flat = {"relief_detail_normal": np.array([[0.0, 0.0, 1.0]])}
    >>> shade_cells(flat, style="plain", support_length=1.0, base_color=(1, 1, 1), light=(0, 90)).round(3)
    array([[1., 1., 1.]])
    """
    shader = CellShader(style=style, support_length=support_length, lambda_=lambda_, enhancement=enhancement,
                        base_color=base_color, litspheres=litspheres, light=light)
    return shader(products)


class CellShader:
    """:func:`shade_cells` with its parameters checked once: call it on any number of blocks of cells.

    The lit-sphere table (the four pictures quantised and stacked) is made on
    the first call and kept (for the default lit-spheres, once per process);
    it is not pickled, so a shader sent to dask workers stays small.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading.cells import CellShader
    >>> shader = CellShader(style="plain", support_length=1.0, base_color=(1, 1, 1), light=(0, 90))
    >>> shader({"relief_detail_normal": np.array([[0.0, 0.0, 1.0]])}).round(3)
    array([[1., 1., 1.]])
    """

    def __init__(self, *, style=params.STYLE, support_length, lambda_=params.LAMBDA, enhancement=params.ENHANCEMENT,
                 base_color=params.BASE_COLOR, litspheres=None, light=params.LIGHT):
        check_style(style)
        self.lambda_ = params.check_non_negative(lambda_, "lambda_")
        self.enhancement = params.check_non_negative(enhancement, "enhancement")
        self.on = effects(style, lambda_=self.lambda_, enhancement=self.enhancement)
        self.base_color = np.asarray(check_color(base_color), dtype=np.float64)
        self.light = light_direction(*params.check_light(light))
        self.support_length = float(support_length)
        self.litspheres = dict(litspheres) if litspheres else None  # the caller's, on top of the defaults
        self._textures = None

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_textures"] = None  # made again where it is used
        return state

    def textures(self) -> list:
        """The quantised lit-sphere textures: one of the four stacked (12 channels), or four (shapes differ)."""
        if self._textures is None:
            self._textures = [_default_texture()] if self.litspheres is None else _litsphere_textures(self.litspheres)
        return self._textures

    def __call__(self, products) -> np.ndarray:
        """Shade cells from their ``relief_*`` values (see :func:`shade_cells`): ``(..., 3)`` float64 in ``[0, 1]``."""
        return self.fragment(self._terms64(products))

    def _terms64(self, products) -> dict:
        """:meth:`vertex_terms` of the products in float64."""
        return self.vertex_terms({name: np.asarray(value, dtype=np.float64) for name, value in products.items()})

    def picture(self, products, *, backend=params.BACKEND) -> np.ndarray:
        """The RGB ``uint8`` picture ``(rows, cols, 3)`` of NumPy products ``(rows, cols[, c])``, a few rows at a time.

        ``products`` as for :meth:`__call__` (the result of :meth:`ReliefJob.run
        <pvrelief.tiled.ReliefJob.run>`, for one); the rows are shaded in blocks
        of about 16k cells, whose temporaries stay in the cache. ``backend``:
        the lit-sphere styles are shaded on OpenCL (``kernels/litsphere_shade.cl``)
        where it is there, in float32, the same picture to one level; the others,
        and ``"numpy"``, as :meth:`__call__` (float64).
        """
        rows, cols = next(iter(products.values())).shape[:2]
        out = np.empty((rows, cols, 3), dtype=np.uint8)
        on_device = self.on["litsphere"] and len(self.textures()) == 1 and on_opencl(backend)
        # on the device, larger blocks: each launch has its cost
        step = max(1, (_DEVICE_CELLS if on_device else _SHADE_CELLS) // max(1, cols))
        for first in range(0, rows, step):
            block = {name: values[first : first + step] for name, values in products.items()}
            if on_device:  # the vertex terms in NumPy (float64, then float32 as the kernel reads them)
                terms, optional = stacked_terms(self._terms64(block))
                out[first : first + step] = opencl_cells(terms, optional, self.textures()[0]).reshape(-1, cols, 3)
            else:
                out[first : first + step] = np.round(self(block) * 255.0).astype(np.uint8)
        return out

    def vertex_terms(self, products) -> dict:
        """The shader's terms per point (``glsl/relief_vs_impl.glsl``), in the products' precision.

        ``normals``, and where the style uses them ``weights`` (the alpha-weighted
        memberships), ``exp_minus_sigma`` (radiance scaling) and ``access``
        (``visibility ** lambda_``). Interpolated between points, as the
        rasteriser does, :meth:`fragment` shades them.
        """
        on, p = self.on, products
        if on["normals"] == "enhanced":  # the base of a height field seen from above is +z
            base = p.get("relief_base_normal", np.array([0.0, 0.0, 1.0]))
            terms = {"normals": enhanced_shading_normal(p["relief_detail_normal"], p["relief_normal"], base)}
        else:
            terms = {"normals": p["relief_detail_normal"]}
        if on["litsphere"]:  # reliefFeatureColor: alpha-weighted memberships, the rest to the base lit-sphere
            terms["weights"] = np.clip(p["relief_alpha"], 0, 1)[..., None] * p["relief_membership"]
        if on["radiance"]:
            terms["exp_minus_sigma"] = np.exp(-np.tanh(-self.enhancement * p["relief_curvature"] * self.support_length))
        if on["accessibility"]:
            terms["access"] = np.clip(p["relief_visibility"], 1e-4, 1.0) ** self.lambda_
        return terms

    def fragment(self, terms) -> np.ndarray:
        """The colour of :meth:`vertex_terms` (``glsl/relief_shade.glsl``): ``(..., 3)`` in ``[0, 1]``."""
        on, normals = self.on, terms["normals"]
        if on["litsphere"]:
            weights = terms["weights"]
            textures = self.textures()
            if len(textures) == 1:  # one lookup of the 4 pictures stacked
                texels = litsphere_lookup(textures[0], normals, quantised=True)
                texels = [texels[..., 3 * k : 3 * k + 3] for k in range(4)]
            else:
                texels = [litsphere_lookup(texture, normals, quantised=True) for texture in textures]
            color = (1.0 - weights.sum(-1, keepdims=True)) * texels[3]
            for k in range(3):
                color += weights[..., k : k + 1] * texels[k]
        else:
            unit = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-30)
            diffuse = np.maximum(unit @ self.light, 0.0)
            color = diffuse[..., None] * self.base_color
        if on["radiance"]:
            color = radiance_scaling(color, terms["exp_minus_sigma"])
        if on["accessibility"]:
            color = accessibility(color, terms["access"], color if on["litsphere"] else self.base_color)
        return np.clip(color, 0.0, 1.0)


def on_opencl(backend) -> bool:
    """Whether ``backend`` (one of :data:`pvrelief.params.BACKENDS`) shades on OpenCL: ``"opencl"``, or ``"auto"``
    where OpenCL is there (without it, silently: the analysis has warned)."""
    from pvrelief._opencl import opencl_available
    from pvrelief._validate import check_choice

    check_choice(backend, "backend", params.BACKENDS)
    return backend == "opencl" or backend == "auto" and opencl_available()


def stacked_terms(terms) -> tuple[np.ndarray, list[int]]:
    """The terms of :meth:`CellShader.vertex_terms` of ``n`` points as the kernels read them: ``(n, channels)``
    float32, the normal and the weights first, and the channels of ``exp_minus_sigma`` and ``access`` (-1 where
    the style has none)."""
    n = len(terms["normals"].reshape(-1, 3))
    columns, optional, start = [], [], 0
    for name in ("normals", "weights", "exp_minus_sigma", "access"):
        if name in terms:
            column = np.asarray(terms[name], dtype=np.float32).reshape(n, -1)
            columns.append(column)
            start += column.shape[1]
        if name in ("exp_minus_sigma", "access"):
            optional.append(start - 1 if name in terms else -1)
    return np.concatenate(columns, axis=1), optional


def opencl_cells(terms, optional, texture) -> np.ndarray:
    """``(n, 3)`` uint8: the lit-sphere shading of each of ``n`` points' :func:`stacked_terms` on OpenCL."""
    rgb = np.empty((len(terms), 3), dtype=np.uint8)
    if len(terms):
        run_litsphere_kernel("cells", (len(terms),), terms, optional, texture, [np.int32(len(terms))], rgb)
    return rgb


def run_litsphere_kernel(name, global_size, terms, optional, texture, extra, out) -> None:
    """Run kernel ``name`` of :data:`LITSPHERE_PROGRAM` over ``global_size`` into the uint8 array ``out``.

    Its arguments: ``terms`` (:func:`stacked_terms`), their channel count, the ``optional`` channels, the
    quantised lit-sphere ``texture`` and its size, then ``extra`` (arrays go to the device), then ``out``.
    The first dimension goes in groups of the device's ``pixel_local_size``, rounded up: the kernel skips the
    items past ``global_size``, which ``extra`` gives it.
    """
    from pvrelief import _opencl as ocl

    kernel = ocl.cl.Kernel(ocl.build_program(*LITSPHERE_PROGRAM), name)  # one per call: threads share none
    group = ocl.device_variant().pixel_local_size
    local_size = (group, *(1 for _ in global_size[1:]))
    global_size = (ocl.round_up(global_size[0], group), *global_size[1:])
    device_out = ocl.host_output(out)
    buffers = [ocl.host_buffer(np.ascontiguousarray(terms, dtype=np.float32)),
               ocl.to_device(np.ascontiguousarray(texture, dtype=np.float32))]
    extra = [ocl.to_device(value) if isinstance(value, np.ndarray) else value for value in extra]
    h, w, _ = texture.shape
    kernel(ocl.get_queue(), global_size, local_size, buffers[0], np.int32(terms.shape[1]),
           *(np.int32(k) for k in optional), buffers[1], np.int32(w), np.int32(h), *extra, device_out).wait()
    ocl.read_back(device_out, out)
    for buffer in (*buffers, *(value for value in extra if isinstance(value, ocl.cl.Buffer)), device_out):
        buffer.release()


@functools.cache
def _default_texture() -> np.ndarray:
    # float32, as VTK's texture: its texels blend in the precision of the normals that look them up
    (texture,) = _litsphere_textures({}, dtype=np.float32)
    texture.flags.writeable = False  # shared by every shader of the process
    return texture


def _litsphere_textures(litspheres, dtype=None) -> list:
    from pvrelief.shading.litspheres import LITSPHERE_KEYS, default_litspheres

    pictures = default_litspheres()
    pictures.update(litspheres)
    pictures = [np.asarray(pictures[key], dtype=dtype) for key in LITSPHERE_KEYS]
    if len({picture.shape for picture in pictures}) == 1:
        return [quantise_litsphere(np.concatenate(pictures, axis=-1))]
    return [quantise_litsphere(picture) for picture in pictures]


def accessibility(color, factor, ambient):
    """``reliefOcclude``: ``color`` less the occluded share ``1 - factor`` of an ambient light's colour, >= 0.

    ``factor`` is ``visibility ** lambda_`` (shape ``(...)``); ``ambient`` (RGB,
    or ``(..., 3)``) is the base colour under a directional light, the colour
    itself with lit-spheres (whose pictures hold their ambient light: the
    paper's product). A difference, not a product, under a light: the
    directional shading keeps its contrast in the cavities (``glsl/accessibility.glsl``).
    """
    occluded = (1.0 - np.asarray(factor, dtype=color.dtype))[..., None] * np.asarray(ambient, dtype=color.dtype)
    return np.maximum(color - occluded, 0.0)


def radiance_scaling(color, exp_minus_sigma):
    """``reliefRadianceScaling``: the warp of Vergne et al. 2010 on the luminance, hue kept."""
    a, e = 0.1, np.asarray(exp_minus_sigma)
    intensity = np.clip(color @ _LUMINANCE, 0.0, 1.0)
    scale = (a * e + intensity * (1 - a - a * e)) / (a + intensity * (e - a - a * e))
    return np.clip(color * scale[..., None], 0.0, 1.0)
