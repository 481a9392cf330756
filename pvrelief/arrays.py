"""The table of the ``relief_*`` arrays: what each holds and where it comes from.

Everything that lists relief arrays derives its list from :data:`ARRAYS`:

- :func:`pvrelief.combine`'s outputs (:data:`COMBINED`), the output slots of
  ``kernels/combine.cl`` (:func:`kernel_options`, :func:`output_layout`) and the
  NumPy reference's dictionary;
- the vertex attributes of the shader (``glsl/relief_vs_dec.glsl`` declares
  :func:`shader_declarations`) and the arrays a drawn surface carries, with
  their fall-back values (:data:`SHADED`);
- the channels of :func:`pvrelief.tiled.relief_arrays` (:data:`TILED`);
- the README's table of combined arrays (:func:`markdown_table`).

Adding a combined array is one :class:`ReliefArray` entry here, its NumPy
formula in ``pvrelief/combine/reference.py``, its kernel formula (one store to
``RELIEF_OUT_<NAME>``) in ``kernels/combine.cl``, and a test.

Examples
--------
>>> from pvrelief import arrays
>>> arrays.ARRAYS["relief_membership"].components
3
>>> [a.name for a in arrays.SHADED][:2]
['relief_membership', 'relief_normal']
"""

from __future__ import annotations

from dataclasses import dataclass

#: ``components`` of the arrays with one value per scale.
PER_SCALE = "S"


@dataclass(frozen=True)
class ReliefArray:
    """One ``relief_*`` point array.

    Attributes
    ----------
    name : str
        The point array's name.
    components : int or "S"
        Values per point (``"S"``: one per scale).
    stage : str
        The function that writes it: ``"decompose"``, ``"analyze"`` or ``"combine"``.
    meaning : str
        What it holds (the README's wording, Markdown).
    dtype : str
        The NumPy dtype of the stored array.
    attribute : str or None
        The GLSL vertex attribute the shader reads it through.
    fallback : float, tuple or None
        The value a drawn surface takes where the array is absent (``None``:
        the detailed normal).
    tiled : bool
        A channel of :func:`pvrelief.tiled.relief_arrays`.
    labels : tuple of str or None
        Names of the components, as menus and band descriptions show them.
    """

    name: str
    components: int | str
    stage: str
    meaning: str
    dtype: str = "float32"
    attribute: str | None = None
    fallback: float | tuple | None = 0.0
    tiled: bool = False
    labels: tuple | None = None

    @property
    def macro(self) -> str:
        """The kernel's name of the array's output slot: ``RELIEF_OUT_<NAME>``."""
        return "RELIEF_OUT_" + self.name.removeprefix("relief_").upper()

    def n_components(self, n_scales: int) -> int:
        """Values per point for an analysis of ``n_scales`` scales."""
        return n_scales if self.components == PER_SCALE else int(self.components)

    def shape(self) -> str:
        """The README's spelling of the shape: ``(n,)``, ``(n, 3)``, ``(n, S)``."""
        return "(n,)" if self.components == 1 else f"(n, {self.components})"


_TABLE = (
    ReliefArray("relief_detail_normal", 3, "analyze", "unit normal of the detailed surface (a height field's: "
                "of its heights less the landform)", tiled=True),
    ReliefArray(
        "relief_membership", 3, "combine",
        "convexity, inflection, concavity memberships at the vertex; they sum to 1 (drives the feature lit-spheres)",
        attribute="reliefMembership", fallback=(0.0, 1.0, 0.0), tiled=True,
        labels=("convexity", "inflection", "concavity"),
    ),
    ReliefArray(
        "relief_normal", 3, "combine", "enhanced normal `N_alpha = slerp(n_B, N, beta alpha)`",
        attribute="reliefNormal", fallback=None, tiled=True,
    ),
    ReliefArray(
        "relief_curvature", 1, "combine",
        "radiance-scaling curvature `C_alpha` (eq. 12 with `gamma`), in the relief's own unit; < 0 on "
        "convexities",
        attribute="reliefCurvature", fallback=0.0, tiled=True,
    ),
    ReliefArray(
        "relief_mean_curvature", 1, "combine", "`kappa(0)`, combined with weights `1 - eta`",
        tiled=True,
    ),
    ReliefArray(
        "relief_feature_curvature", 1, "combine",
        "`m_o kappa(t_o)`: the curvature of the nearest convexity or concavity times its membership "
        "(docs/math.md 6.2)",
        tiled=True,
    ),
    ReliefArray(
        "relief_visibility", 1, "combine",
        "accessibility `V_alpha` in `[0, 1]` (eq. 10): 1 on open ground, towards 0 in narrow pits",
        attribute="reliefVisibility", fallback=1.0, tiled=True,
    ),
    ReliefArray(
        "relief_height_fit", 1, "combine", "the fitted height `h(0)`, smoothed across directions and scales",
        tiled=True,
    ),
    ReliefArray(
        "relief_inflection_distance", 1, "combine", "`1 - d_inf`: 1 on an inflection, 0 a support away from one",
        tiled=True,
    ),
    ReliefArray(
        "relief_alpha", 1, "combine",
        "`mean_j(alpha_j psi_j) c`, the weight of the features' colours against the base: the scale weights "
        "times the feature filter `psi_j` (1 without one, docs/math.md 6.4), faded with the fits' weight `c` "
        "towards borders and holes (6.3)",
        attribute="reliefAlpha", fallback=0.0, tiled=True,
    ),
    ReliefArray(
        "relief_scale_weight", PER_SCALE, "combine", "normalised `alpha_j W_j`: which scale dominates where",
        tiled=True,
    ),
)

#: Every relief array by name, in the table's order.
ARRAYS = {array.name: array for array in _TABLE}
#: The point arrays :func:`pvrelief.combine` adds.
COMBINED = tuple(a for a in _TABLE if a.stage == "combine")
#: The arrays the shader reads as vertex attributes.
SHADED = tuple(a for a in _TABLE if a.attribute)
#: The channels of :func:`pvrelief.tiled.relief_arrays`.
TILED = tuple(a for a in _TABLE if a.tiled)
#: The products written as GeoTIFF bands by default: the combined arrays of one value per point, and
#: those whose components have names (the memberships).
PRODUCTS = tuple(a for a in COMBINED if a.components == 1 or a.labels)


def component_names(name: str, n_components: int) -> tuple[str, ...]:
    """The names of a point array's components as GeoTIFF bands and PLY properties.

    One component: the array's name. Otherwise ``name_label`` with the
    table's labels (``relief_membership_convexity``), ``name_x`` ... for
    vectors (``*_normal``, ``*_frame``), else ``name_0`` ...

    Examples
    --------
    >>> from pvrelief.arrays import component_names
    >>> component_names("relief_membership", 3)[0], component_names("relief_normal", 3)[2]
    ('relief_membership_convexity', 'relief_normal_z')
    """
    if n_components == 1:
        return (name,)
    labels = ARRAYS[name].labels if name in ARRAYS else None
    if labels is None and name.endswith(("normal", "frame")) and n_components <= 3:
        labels = "xyz"
    if labels is None or len(labels) != n_components:
        labels = [str(k) for k in range(n_components)]
    return tuple(f"{name}_{label}" for label in labels)

# every combined array is written by relief_combine in kernels/combine.cl (to RELIEF_OUT_<NAME>)
_KERNEL_SCALARS = tuple(a for a in COMBINED if a.components == 1)
_KERNEL_VECTORS = tuple(a for a in COMBINED if a.components != 1)


def output_layout(n: int, n_padded: int, n_scales: int) -> dict[str, tuple[int, int]]:
    """Where ``relief_combine`` writes each array in its output buffer: ``name -> (offset, length)`` in floats.

    The scalars come first, each over ``n_padded`` lanes (whole vectors of
    lanes), then the vectors, each ``(n, c)`` interleaved. The total is
    :func:`output_size`.
    """
    layout, offset = {}, 0
    for array in _KERNEL_SCALARS:
        layout[array.name] = (offset, n)
        offset += n_padded
    for array in _KERNEL_VECTORS:
        length = n * array.n_components(n_scales)
        layout[array.name] = (offset, length)
        offset += length
    return layout


def output_size(n: int, n_padded: int, n_scales: int) -> int:
    """Floats in the output buffer of ``relief_combine``."""
    vectors = sum(a.n_components(n_scales) for a in _KERNEL_VECTORS)
    return len(_KERNEL_SCALARS) * n_padded + vectors * n


def kernel_options(n_scales: int) -> tuple[str, ...]:
    """The ``-D`` options naming the output slots of ``relief_combine``.

    ``RELIEF_N_SCALARS`` sections of ``n_pad`` floats, ``RELIEF_OUT_<NAME>`` the
    section of a scalar, or for a vector its offset in units of ``n`` floats
    after the scalar sections.
    """
    options = [f"-DRELIEF_N_SCALARS={len(_KERNEL_SCALARS)}"]
    options += [f"-D{a.macro}={k}" for k, a in enumerate(_KERNEL_SCALARS)]
    offset = 0
    for array in _KERNEL_VECTORS:
        options.append(f"-D{array.macro}={offset}")
        offset += array.n_components(n_scales)
    return tuple(options)


_GLSL_TYPES = {1: "float", 2: "vec2", 3: "vec3", 4: "vec4"}


def shader_declarations() -> str:
    """The GLSL declarations of the vertex attributes of :data:`SHADED`, one line each."""
    return "".join(f"in {_GLSL_TYPES[a.components]} {a.attribute};  // {a.name}\n" for a in SHADED)


def markdown_table(stage: str = "combine") -> str:
    """The README's table of the point arrays that ``stage`` adds."""
    rows = ["| array | shape | meaning |", "|---|---|---|"]
    rows += [f"| `{a.name}` | `{a.shape()}` | {a.meaning} |" for a in _TABLE if a.stage == stage]
    return "\n".join(rows) + "\n"
