"""The viewer's logic without any web code: one dataset, its analysis, a plotter and the parameters.

A :class:`ReliefSession` is what the trame application drives. It is kept apart
from the web page so that it can be tested directly: a change of a combine
parameter re-runs :func:`pvrelief.combine` on the cached analysis and writes the
new arrays into the drawn surface; a change of a shader parameter only calls
:func:`pvrelief.set_relief_params`; neither rebuilds the shader. A large
surface also gets a coarse copy, drawn instead of it for the quick pictures
sent while a slider moves (:meth:`ReliefSession.set_coarse`), and a surface of
millions of triangles is drawn as pieces of it (:attr:`ReliefSession.pieces`),
so that its full picture can be drawn one piece at a time
(:meth:`ReliefSession.piece_alone`) while the page is still served between pieces.

Threads: :meth:`ReliefSession.prepare` (decompose, analyse, first combine, coarse copy) does
no rendering and may run in a worker thread; everything that touches the
plotter runs in the thread that renders.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pyvista as pv

from pvrelief import arrays, params, workflow
from pvrelief._validate import check_choice
from pvrelief.datasets import load_tablet
from pvrelief.io import read
from pvrelief.shading import ReliefActor, litsphere, set_camera
from pvrelief.shading.api import add_relief, set_relief_params
from pvrelief.shading.camera import view_vectors
from pvrelief.shading.colormap import array_title, color_map
from pvrelief.shading.litspheres import LITSPHERE_KEYS
from pvrelief.shading.styles import check_style
from pvrelief.shading.surface import (
    COMBINED_ARRAYS,
    detailed_outline,
    drawn_arrays,
    is_height_field,
    relief_surface,
    shaded_arrays,
    shared_pieces,
)

#: Parameters of :func:`pvrelief.combine`: changing one re-runs the combination.
COMBINE_PARAMS = ("scale_weights", "feature_filter", "gamma", "beta")
#: Parameters of the shader: changing one only re-renders.
SHADER_PARAMS = ("style", "lambda_", "enhancement", "litspheres")

#: Lit-sphere sets offered by the viewer (convex, inflection, concave, base).
LITSPHERE_SETS = {
    "warm and cool": None,  # the package's defaults
    "clay": (
        ((0.95, 0.72, 0.52), (0.45, 0.22, 0.12), 0.25),
        ((0.78, 0.62, 0.50), (0.34, 0.24, 0.18), 0.0),
        ((0.42, 0.30, 0.24), (0.10, 0.05, 0.03), 0.0),
        ((0.85, 0.74, 0.64), (0.40, 0.32, 0.26), 0.0),
    ),
    "grey": (
        ((1.0, 1.0, 1.0), (0.45, 0.45, 0.45), 0.3),
        ((0.75, 0.75, 0.75), (0.30, 0.30, 0.30), 0.0),
        ((0.35, 0.35, 0.35), (0.03, 0.03, 0.03), 0.0),
        ((0.85, 0.85, 0.85), (0.40, 0.40, 0.40), 0.0),
    ),
    "bronze": (
        ((1.0, 0.85, 0.45), (0.45, 0.30, 0.08), 0.6),
        ((0.62, 0.50, 0.30), (0.22, 0.16, 0.08), 0.0),
        ((0.22, 0.32, 0.26), (0.03, 0.06, 0.05), 0.0),
        ((0.70, 0.58, 0.38), (0.28, 0.20, 0.10), 0.0),
    ),
}

#: Surfaces with at least this many points get a coarse copy for quick pictures.
COARSE_MIN_POINTS = 50_000
#: Fraction of the triangles the coarse copy keeps ...
COARSE_FRACTION = 0.25
#: ... and the most it keeps: a quick picture of a scan of millions of points costs what one of igea does. Above
#: :data:`CLUSTER_FROM` triangles the copy is made by clustering the points on a grid (vtkQuadricClustering: one
#: pass), not by collapsing edges one at a time (quadric decimation: minutes and gigabytes there).
COARSE_MAX_TRIANGLES = 200_000
CLUSTER_FROM = 2_000_000
#: A drawn surface of more triangles than this is drawn as pieces of at most this many (:attr:`ReliefSession.pieces`):
#: 0.1-0.2 s each in llvmpipe at 1060 x 816 pixels, the longest a slider's move waits while a full picture is drawn
#: (half as many triangles: 0.09 s, but the whole picture 1.4 times as long, each render's own cost counting twice).
PIECE_TRIANGLES = 1 << 20

#: What the viewer's "colour by" picker shows instead of the shading.
SHADING = "shading"
_COMPONENT_NAMES = {array.name: array.labels for array in arrays.ARRAYS.values() if array.labels}
# Arrays not worth colour-mapping (hundreds of components, or unit vectors of the input).
_NOT_MAPPED = ("relief_fits", "relief_frame")


def litsphere_set(name: str) -> dict:
    """The four lit-sphere pictures of one of :data:`LITSPHERE_SETS`, keyed for ``set_relief_params``."""
    check_choice(name, "litsphere_set", tuple(LITSPHERE_SETS))
    spec = LITSPHERE_SETS[name]
    if spec is None:
        return {key: None for key in LITSPHERE_KEYS}  # None: the default picture
    return {key: litsphere(light, dark, highlight=h, size=128) for key, (light, dark, h) in zip(LITSPHERE_KEYS, spec)}


def load_input(source) -> pv.DataSet:
    """A dataset from a path (through :func:`pvrelief.read`), a dataset, or ``None`` (the built-in tablet)."""
    if source is None:
        return load_tablet()
    if isinstance(source, (str, os.PathLike)):
        return read(source)
    if isinstance(source, pv.DataSet):
        return source
    raise TypeError(f"dataset must be a pyvista dataset, a path or None, got {type(source).__name__}")


class Progress:
    """What the worker is doing, read by the page: a stage, a fraction in [0, 1] or None, and timing."""

    def __init__(self):
        self._lock = threading.Lock()
        self.stage = "waiting"
        self.fraction = None
        self.started = time.perf_counter()
        self.done = False
        self.error = None

    def set(self, stage, fraction=None):
        with self._lock:
            self.stage, self.fraction = stage, fraction

    def snapshot(self) -> dict:
        with self._lock:
            return {
                "stage": self.stage,
                "fraction": self.fraction,
                "elapsed": time.perf_counter() - self.started,
                "done": self.done,
                "error": self.error,
            }


class ReliefSession:
    """One dataset explored in one plotter.

    Parameters
    ----------
    dataset : pyvista.DataSet
        A relief dataset (``relief_height``; see the README's input contract),
        an analysis (``relief_fits``), or a detailed mesh without ``relief_height``,
        which is split by :func:`pvrelief.decompose` first.
    analysis : pvrelief.params.AnalysisParameters, optional
        The analysis's parameters (not used when the dataset is already analysed).
    combination : pvrelief.params.CombineParameters, optional
        The combination's first parameters (the sliders then change them).
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        Backend of the analysis and of the combination.
    """

    def __init__(self, dataset, *, analysis=None, combination=None, backend=params.BACKEND):
        if not isinstance(dataset, pv.DataSet):
            raise TypeError(f"dataset must be a pyvista.DataSet, got {type(dataset).__name__}")
        self.dataset = dataset
        self.backend = params.check_backend(backend)
        self.analysis_parameters, combination = params.parameters(analysis, combination)
        self.scale_labels = _scale_labels(dataset, self.analysis_parameters)
        combination = combination.for_scales(len(self.scale_labels))
        self.params = {
            **{name: getattr(combination, name) for name in COMBINE_PARAMS},
            "style": params.STYLE,
            "lambda_": params.LAMBDA,
            "enhancement": params.ENHANCEMENT,
            "litspheres": "warm and cool",
        }
        self.array = SHADING
        self.progress = Progress()
        self.analysis = None
        self.combined = None
        self.plotter = None
        self.actor = None
        self._fitted_camera = None  # the camera fit_view set, while the user has not moved it
        self._fitted_aspect = None  # the view's width / height it was set for
        self._view_vectors = None  # (drawn surface, its auto view's side and up): found once per surface
        self._colour_mesh = None
        self._colour_actor = None
        self._coarse = None  # (coarse surface, index of its points' nearest drawn points)
        self.coarse_actor = None
        self.pieces = []  # the actors that draw a large surface's pieces, in order (then the actor is never drawn)
        self._coarse_analysis = None  # the analysis at the coarse copy's points: quick combinations
        self._coarse_at = None  # the surface's points, normals and heights there (the same for every combination)
        self._stale = False  # the surface's combination waits for the parameters (the coarse copy has them)
        self.combine_count = 0  # how often combine ran (the page shows it, tests read it)
        self.combine_seconds = 0.0

    # ------------------------------------------------------------------ worker side (no rendering)

    def prepare(self) -> None:
        """Decompose if needed, analyse and combine once; safe to run in a worker thread."""
        progress = self.progress
        todo = workflow.stages(self.dataset)
        label = {
            "decompose": "splitting the surface into base and relief (decompose)",
            "analyze": f"analysing {self.dataset.n_points:,} points at scales "
                       f"{', '.join(self.scale_labels) if all(self.scale_labels) else 'of automatic lengths'}",
            "combine": "combining scales",
        }

        def report(done, total):
            stage = todo[min(int(done), total - 1)]
            # the combination reports no steps of its own
            progress.set(label[stage], None if stage == "combine" else done / total)

        try:
            self.combined = self._combine(on_progress=report)
            self.analysis = self.combined  # it carries the fits: later combinations start from it
            if self.combined.n_points >= COARSE_MIN_POINTS:
                progress.set("simplifying a copy for quick pictures", None)
                self._coarse = _coarse_copy(_drawn(self.combined))
                self._coarse_analysis = _subset(self.analysis, self._coarse[1])
                self._coarse_at = None  # of the copy before, if any: gathered again at the first quick picture
            progress.set("ready", 1.0)
        except Exception as error:  # shown in the page; the server keeps running
            progress.error = f"{type(error).__name__}: {error}"
            progress.set("failed", None)
            raise
        finally:
            progress.done = True

    def _combine(self, p=None, on_progress=None, of=None):
        """The workflow on the analysis (the dataset before the first combination) with the parameters ``p``.

        ``of``: another analysis (the coarse copy's), combined with the surface's thresholds of an automatic
        feature filter, so that its points get the values of the surface's.
        """
        p = self.params if p is None else p
        start = time.perf_counter()
        combination = {name: p[name] for name in COMBINE_PARAMS}
        if of is not None and combination["feature_filter"] == "auto" and self.combined is not None:
            field = self.combined.field_data
            if "relief_feature_filter" in field:
                combination["feature_filter"] = tuple(float(v) for v in np.ravel(field["relief_feature_filter"]))
        combined = workflow.relief(
            of if of is not None else self.dataset if self.analysis is None else self.analysis,
            analysis=self.analysis_parameters,
            combination=params.CombineParameters(**combination),
            backend=self.backend,
            progress=on_progress,
        )
        self.combine_seconds = time.perf_counter() - start
        self.combine_count += 1
        return combined

    def refresh(self) -> bool:
        """Combine the surface with the current parameters if only its coarse copy has them; return whether it ran.

        While a slider moves, a large surface's combination is left for when it
        rests: the quick pictures draw the coarse copy, combined alone
        (:meth:`set_params`). Everything that reads the surface's arrays calls
        this first.
        """
        return self._stale and self.take_combination(self.combine_at_rest())

    @property
    def stale(self) -> bool:
        """Whether only the coarse copy has the current combine parameters (see :meth:`refresh`)."""
        return self._stale

    def combine_at_rest(self):
        """The surface's combination with the current parameters and its drawn values, for :meth:`take_combination`.

        NumPy and OpenCL only, no VTK: a worker thread runs it while the page
        still gets quick pictures of the next slider moves.
        """
        p = dict(self.params)
        combined = self._combine(p)
        return p, combined, _drawn_values(combined, self.actor.relief_surface.n_points)

    def take_combination(self, made) -> bool:
        """Draw a combination of :meth:`combine_at_rest` unless the parameters changed since; return whether drawn."""
        p, combined, drawn = made
        if not self._stale or any(not _same(p[name], self.params[name]) for name in COMBINE_PARAMS):
            return False
        self.combined, self._stale = combined, False
        self._write_arrays(drawn)
        return True

    @property
    def ready(self) -> bool:
        """Whether the analysis and the first combination are done."""
        return self.combined is not None

    # ------------------------------------------------------------------ render side

    def attach(self, plotter) -> None:
        """Draw the dataset in ``plotter``: plain shading now, the relief once :meth:`prepare` is done."""
        self.plotter = plotter
        # A browser sizes the window to its view (after the first fit): refit, unless the camera was moved.
        plotter.render_window.AddObserver("WindowResizeEvent", self._refit_on_resize)
        if self.combined is not None:
            self.show_relief()
        else:  # the surface as it is (a scan, a height field) while the analysis runs
            try:
                self.actor = add_relief(plotter, self.dataset, style="plain", name="relief")
            except (TypeError, ValueError):  # not drawable before decomposition (a point cloud)
                return
            self.fit_view()

    def fit_view(self) -> None:
        """Frame the whole surface with the camera of every picture (``pvrelief render``'s ``auto``)."""
        if self.plotter is not None and self.actor is not None:
            surface, grid = self.actor.relief_surface, is_height_field(self.dataset)
            if self._view_vectors is None or self._view_vectors[0] is not surface:
                self._view_vectors = (surface, view_vectors("auto", surface, grid))
            set_camera(self.plotter, surface, "auto", grid=grid, vectors=self._view_vectors[1])
            self._fitted_camera, self._fitted_aspect = self._camera(), self._aspect()

    def _camera(self):
        camera = self.plotter.camera
        return (*camera.position, *camera.focal_point, *camera.up, camera.parallel_scale)

    def _aspect(self) -> float:
        width, height = self.plotter.window_size
        return width / max(height, 1)

    def _refit_on_resize(self, *_):
        """Frame the surface again for a window of another shape, unless the camera was moved.

        The quick pictures shrink the window to a part of its size and back:
        the same shape, the same framing (to a pixel's rounding), nothing to redo.
        """
        if self._fitted_camera is None or self._camera() != self._fitted_camera:
            return
        if abs(self._aspect() / self._fitted_aspect - 1) > 0.01:
            self.fit_view()

    def show_relief(self) -> None:
        """Replace the plain preview by the relief actor (after :meth:`prepare`)."""
        first = self.actor is None
        shader_kwargs = self._shader_kwargs(self.params)  # draws the lit-spheres: once for both actors
        self.actor = add_relief(
            self.plotter, self.combined, name="relief", reset_camera=False, **shader_kwargs
        )
        if first:
            self.fit_view()
        if self._coarse is not None:
            self.coarse_actor = add_relief(
                self.plotter, self._coarse_dataset(), name="relief_coarse", reset_camera=False, **shader_kwargs,
            )
            self.coarse_actor.visibility = False
            coarse, drawn = self.coarse_actor.relief_surface, self.actor.relief_surface
            for name in COMBINED_ARRAYS:  # the surface's drawn values at its points (shaded once, not twice)
                coarse.point_data[name] = np.asarray(drawn.point_data[name])[self._coarse[1]]
        for piece in self.pieces:
            self.plotter.remove_actor(piece, render=False)
        self.pieces = []
        surface = self.actor.relief_surface
        if isinstance(self.actor, ReliefActor) and surface.n_cells > PIECE_TRIANGLES:
            # Drawn as its pieces from now on; the actor is not drawn, its surface holds the arrays they share.
            for k, piece in enumerate(shared_pieces(surface, PIECE_TRIANGLES)):
                self.pieces.append(ReliefActor(self.combined, surface=piece, **shader_kwargs))
                self.plotter.add_actor(self.pieces[-1], name=f"relief_piece_{k}", reset_camera=False)
            self.actor.visibility = False
        if self.array != SHADING:
            self._show_array()

    def set_coarse(self, coarse: bool) -> bool:
        """Draw the coarse copy of a large surface (quick pictures) or the surface; return whether it is drawn.

        Only the shading has a coarse copy: a colour map always draws the surface.
        """
        coarse = bool(coarse) and self.coarse_actor is not None and self.array == SHADING
        if not coarse:
            self.refresh()
        if self.coarse_actor is not None:
            self.coarse_actor.visibility = coarse
            if self.array == SHADING:
                self._show_surface(not coarse)
        return coarse

    def _show_surface(self, visible: bool) -> None:
        """Show or hide the surface: its pieces, when it has some."""
        for actor in self.pieces or [self.actor]:
            actor.visibility = visible

    @property
    def piecewise(self) -> bool:
        """Whether the full picture is drawn a piece at a time (:meth:`piece_alone`): a large surface, shaded."""
        return bool(self.pieces) and self.array == SHADING

    @contextlib.contextmanager
    def piece_alone(self, k: int):
        """Within: a render draws piece ``k`` of the surface alone, over the picture so far unless ``k`` is 0.

        One render within for each of :attr:`pieces` in order, with the same
        camera and window size, leaves the picture of the whole surface in the
        window, pixel for pixel: a piece's depth test against those before it
        is the test the whole surface's triangles pass in one render. Outside,
        a render draws the whole surface (as its pieces), erasing first.

        Parameters
        ----------
        k : int
            Which of :attr:`pieces`; the full picture (``set_coarse(False)``) is expected.
        """
        for j, piece in enumerate(self.pieces):
            piece.visibility = j == k
        self.plotter.renderer.SetErase(k == 0)
        try:
            yield
        finally:
            self.plotter.renderer.SetErase(True)
            self._show_surface(True)

    def _coarse_dataset(self) -> pv.PolyData:
        """The coarse surface with the drawn surface's shading arrays at its points (nearest drawn point)."""
        coarse, index = self._coarse
        drawn = self.actor.relief_surface
        out = pv.PolyData(coarse.points, faces=coarse.faces)
        out.point_data["relief_detail_normal"] = np.asarray(drawn.point_data["Normals"])[index]
        for name in COMBINED_ARRAYS:
            out.point_data[name] = np.asarray(drawn.point_data[name])[index]
        for name in ("relief_scales", "relief_spacing"):  # the length of radiance scaling
            if name in self.combined.field_data:
                out.field_data[name] = self.combined.field_data[name]
        return out

    def set_params(self, *, quick=False, **changes) -> set:
        """Apply parameter changes; return what was redone (``{"combine", "shader"}`` or a part of it).

        Parameters
        ----------
        quick : bool, default: False
            A quick picture (the coarse copy) follows: a large surface's
            combination waits for :meth:`refresh`, its coarse copy alone is
            combined now.
        **changes
            Any of :data:`COMBINE_PARAMS` and :data:`SHADER_PARAMS`.
            ``feature_filter`` is ``None`` or ``(low, high)``; ``litspheres``
            names one of :data:`LITSPHERE_SETS`.
        """
        unknown = set(changes) - set(COMBINE_PARAMS) - set(SHADER_PARAMS)
        if unknown:
            raise TypeError(f"unknown viewer parameter(s): {', '.join(sorted(unknown))}")
        changes = {k: v for k, v in self._checked(changes).items() if not _same(v, self.params[k])}
        done = set()
        if not changes:
            return done
        params = {**self.params, **changes}
        if self.analysis is not None and any(k in COMBINE_PARAMS for k in changes):
            if quick and self.coarse_actor is not None and self.array == SHADING:  # a quick picture: the copy alone
                coarse = self._combine(params, of=self._coarse_analysis)  # may raise: then nothing changes
                self._show_coarse_combination(coarse)
                self._stale = True
            else:
                self.combined = self._combine(params)  # may raise: the parameters change only once it succeeded
                self._stale = False
                self._update_arrays()
            done.add("combine")
        self.params = params
        shader = {k: v for k, v in changes.items() if k in SHADER_PARAMS}
        if shader and self.actor is not None and self.combined is not None:
            kwargs = self._shader_kwargs(shader)
            for actor in (self.actor, self.coarse_actor, *self.pieces):
                if actor is not None:
                    set_relief_params(actor, **kwargs)
            done.add("shader")
        return done

    def _checked(self, changes):
        out = dict(changes)
        combine = {name: out[name] for name in COMBINE_PARAMS if name in out}
        if combine:  # the combination's own checks, on the values a page sent
            checked = params.CombineParameters(**combine)
            if "scale_weights" in combine:
                checked.for_scales(len(self.scale_labels))
            out.update({name: getattr(checked, name) for name in combine})
        for name in ("lambda_", "enhancement"):
            if name in out:
                out[name] = params.check_non_negative(out[name], name)
        if "style" in out:
            check_style(out["style"])
        if "litspheres" in out:
            check_choice(out["litspheres"], "litspheres", tuple(LITSPHERE_SETS))
        return out

    @staticmethod
    def _shader_kwargs(params):
        kwargs = {k: params[k] for k in SHADER_PARAMS if k in params}
        if "litspheres" in kwargs:
            kwargs["litspheres"] = litsphere_set(kwargs["litspheres"])
        return kwargs

    def _show_coarse_combination(self, combined) -> None:
        """Draw a combination of the coarse analysis on the coarse copy (its points are the surface's, at index)."""
        index, coarse = self._coarse[1], self.coarse_actor.relief_surface
        if self._coarse_at is None:  # gathered once: a gather of scattered points of millions takes 10-20 ms an array
            self._coarse_at = pv.PolyData(np.asarray(self.combined.points)[index])
            for name in ("relief_detail_normal", "relief_base_normal", "relief_height"):
                if name in self.combined.point_data:
                    self._coarse_at.point_data[name] = np.asarray(self.combined.point_data[name])[index]
        at = self._coarse_at  # the surface's normals there, and the new arrays
        for name in COMBINED_ARRAYS:
            at.point_data[name] = combined.point_data[name]
        values = drawn_arrays(at, np.arange(len(index)))
        if values is None:  # without the surface's normals: those of the coarse copy as drawn
            detail = np.asarray(coarse.point_data["Normals"], dtype=np.float64)
            values = shaded_arrays(combined, detail, np.array([0.0, 0.0, 1.0]), names=COMBINED_ARRAYS)
        for name in COMBINED_ARRAYS:
            coarse.point_data[name] = values[name]

    def _update_arrays(self) -> None:
        """Write the new combination into the drawn surface (same size: no new actor, no new shader)."""
        if self.actor is None or self.combined is None:
            return
        self._write_arrays(_drawn_values(self.combined, self.actor.relief_surface.n_points))

    def _write_arrays(self, drawn) -> None:
        """Put :func:`_drawn_values` into the drawn surface and its coarse copy (the VTK side: the main thread)."""
        surface = self.actor.relief_surface
        for name in COMBINED_ARRAYS:
            # In place: the pieces draw these very arrays (a new one would be shared again, and a piece not drawn
            # since would keep the old one's vertex buffer, of hundreds of MB on a large surface, alive).
            surface.point_data[name][:] = drawn[name]
        if self.coarse_actor is not None:
            index, coarse = self._coarse[1], self.coarse_actor.relief_surface
            for name in COMBINED_ARRAYS:
                coarse.point_data[name] = drawn[name][index]
        if self.array != SHADING:
            self._show_array()

    # ------------------------------------------------------------------ colour mapping

    def arrays(self) -> list[str]:
        """The ``relief_*`` point arrays that can be colour-mapped, one entry per component."""
        self.refresh()
        data = self.combined if self.combined is not None else self.dataset
        names = []
        for name in sorted(data.point_data.keys()):
            if not name.startswith("relief_") or name in _NOT_MAPPED:
                continue
            values = data.point_data[name]
            if not np.issubdtype(values.dtype, np.number):
                continue
            components = 1 if values.ndim == 1 else values.shape[1]
            if components == 1:
                names.append(name)
            elif components <= 8:
                labels = _COMPONENT_NAMES.get(name) or [str(i) for i in range(components)]
                names.extend(f"{name} [{label}]" for label in labels)
        return names

    def _values(self, entry):
        self.refresh()
        data = self.combined if self.combined is not None else self.dataset
        name, _, label = entry.partition(" [")
        values = np.asarray(data.point_data[name], dtype=np.float64)
        if label:
            labels = _COMPONENT_NAMES.get(name) or [str(i) for i in range(values.shape[1])]
            values = values[:, labels.index(label.rstrip("]"))]
        return values

    def set_array(self, entry) -> None:
        """Colour-map one of :meth:`arrays` (with a scalar bar), or go back to the shading with ``"shading"``."""
        if entry != SHADING and entry not in self.arrays():
            raise ValueError(f"array must be 'shading' or one of {self.arrays()}, got {entry!r}")
        self.array = entry
        if self.plotter is None or self.actor is None:
            return
        if entry == SHADING:
            self._show_surface(True)
            if self._colour_actor is not None:
                self._colour_actor.visibility = False
            if len(self.plotter.scalar_bars):
                self.plotter.remove_scalar_bar(render=False)
            return
        self._show_array()

    def _show_array(self):
        values = self._values(self.array)
        cmap, (low, high) = color_map(values)
        surface = self.actor.relief_surface
        if self._colour_mesh is None or self._colour_mesh.n_points != surface.n_points:
            self._colour_mesh = pv.PolyData(surface.points, faces=surface.faces)
            self._colour_mesh.point_data["value"] = values
            self._colour_actor = self.plotter.add_mesh(
                self._colour_mesh, scalars="value", cmap=cmap, clim=(low, high), name="colour",
                smooth_shading=True, show_scalar_bar=False, reset_camera=False, nan_color="grey",
            )
        else:
            self._colour_mesh.point_data["value"] = values
            self._colour_actor.mapper.scalar_range = (low, high)
            self._colour_actor.mapper.lookup_table.cmap = cmap
        if len(self.plotter.scalar_bars):
            self.plotter.remove_scalar_bar(render=False)
        self.plotter.add_scalar_bar(title=array_title(self.array), mapper=self._colour_actor.mapper, vertical=True,
                                    position_x=0.88, position_y=0.2, height=0.6, width=0.06,
                                    color="black", title_font_size=14, label_font_size=12, n_labels=5, fmt="%.3g")
        self._colour_actor.visibility = True
        self._show_surface(False)

    # ------------------------------------------------------------------ export

    def export_png(self) -> bytes:
        """The current view as PNG bytes (of the surface, never of its coarse copy)."""
        self.set_coarse(False)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "view.png"
            self.plotter.render()
            self.plotter.screenshot(str(path))
            return path.read_bytes()

    def export_surface(self) -> pv.PolyData:
        """The drawn surface with the current point and field arrays (all but ``relief_fits``)."""
        self.refresh()
        data = self.combined if self.combined is not None else self.dataset
        surface = self.actor.relief_surface if self.actor is not None else None
        if surface is None:
            raise ValueError("nothing is drawn yet")
        out = pv.PolyData(np.asarray(surface.points), faces=surface.faces)
        for name in data.point_data.keys():
            if name != "relief_fits" and len(data.point_data[name]) == out.n_points:
                out.point_data[name] = data.point_data[name]
        for name in data.field_data.keys():
            out.field_data[name] = data.field_data[name]
        if is_height_field(self.dataset):
            out.field_data["relief_grid_dimensions"] = np.asarray(self.dataset.dimensions, dtype=np.int32)
        return out

    def export_vtp(self) -> bytes:
        """:meth:`export_surface` as the bytes of a ``.vtp`` file."""
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "relief.vtp"
            self.export_surface().save(str(path))
            return path.read_bytes()


def _drawn_values(combined, n: int) -> dict:
    """What the drawn surface of ``n`` points shows of ``combined`` (the enhanced style's normal, not the combined
    one; see :func:`~pvrelief.shading.surface.relief_surface`), float32, in blocks of points on every core."""
    from pvrelief._sparse import pool

    if n != combined.n_points or not n or drawn_arrays(combined, np.arange(1)) is None:
        # (a dataset without its normals, or a height field with holes: drawn whole)
        surface = relief_surface(combined)
        return {name: np.ascontiguousarray(surface.point_data[name], dtype=np.float32) for name in COMBINED_ARRAYS}
    drawn = {name: np.empty((n, components) if components > 1 else (n,), dtype=np.float32)
             for name, components in COMBINED_ARRAYS.items()}

    def block(first):  # (NumPy lets go of the GIL in its loops: the blocks run side by side)
        rows = np.arange(first, min(first + _DRAWN_BLOCK, n))
        values = drawn_arrays(combined, rows)
        for name in COMBINED_ARRAYS:
            drawn[name][rows[0] : rows[-1] + 1] = values[name]

    list(pool().map(block, range(0, n, _DRAWN_BLOCK)))
    return drawn


# Points per block of _drawn_values.
_DRAWN_BLOCK = 1 << 18


def _coarse_copy(surface):
    """A simplified copy of a drawn surface and, for each of its points, the nearest point of the surface.

    :data:`COARSE_FRACTION` of its triangles, at most :data:`COARSE_MAX_TRIANGLES`.
    """
    from scipy.spatial import cKDTree

    triangles = surface.n_cells
    target = min(COARSE_FRACTION * triangles, COARSE_MAX_TRIANGLES)
    shape = pv.PolyData()
    shape.points = surface.points
    shape.SetPolys(surface.GetPolys())  # shared, not copied
    if triangles < CLUSTER_FROM:
        coarse = shape.decimate(1.0 - target / max(triangles, 1))
    else:
        coarse = _clustered(shape, target)
    index = cKDTree(np.asarray(surface.points)).query(np.asarray(coarse.points))[1]
    return coarse, index


def _clustered(surface, triangles):
    """About ``triangles`` triangles of ``surface`` by clustering its points on a grid (vtkQuadricClustering).

    A surface of area ``A`` crosses about ``A / s^2`` cells of side ``s``, each
    giving about two triangles: ``s = sqrt(2 A / triangles)``.
    """
    from vtkmodules.vtkFiltersCore import vtkQuadricClustering

    from pvrelief._mesh import face_normals

    points = np.asarray(surface.points)
    faces = np.asarray(surface.regular_faces)
    area = 0.0
    for first in range(0, len(faces), 1 << 20):
        doubled = face_normals(points, faces[first:first + (1 << 20)])
        area += 0.5 * float(np.sum(np.sqrt(np.einsum("ij,ij->i", doubled, doubled))))
    side = np.sqrt(2.0 * area / max(triangles, 1))
    lo, hi = points.min(axis=0), points.max(axis=0)
    divisions = np.maximum(np.ceil((hi - lo) / max(side, 1e-300)), 1).astype(int)
    clustering = vtkQuadricClustering()
    clustering.SetInputData(surface)
    clustering.SetNumberOfDivisions(*(int(d) for d in divisions))
    clustering.AutoAdjustNumberOfDivisionsOff()
    clustering.UseInputPointsOn()  # its points are points of the surface
    clustering.Update()
    return pv.wrap(clustering.GetOutput())


def _subset(analysis, index) -> pv.PolyData:
    """The analysis (its fits, frame, base normals and field arrays) at the points ``index`` alone."""
    out = pv.PolyData(np.asarray(analysis.points)[index])
    for name in ("relief_fits", "relief_frame", "relief_base_normal"):
        out.point_data[name] = np.asarray(analysis.point_data[name])[index]
    for name in analysis.field_data.keys():
        out.field_data[name] = analysis.field_data[name]
    return out


def _drawn(dataset) -> pv.PolyData:
    """The points and triangles of a dataset's drawn (detailed) surface, without the shading arrays."""
    if is_height_field(dataset):
        return relief_surface(dataset)
    return detailed_outline(dataset)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return bool(np.array_equal(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)))


def _scale_labels(dataset, analysis: params.AnalysisParameters) -> list[str]:
    """What the page says of each scale: its length (an analysis's, or given), its sample count, or nothing yet
    (lengths chosen by the analysis)."""
    field = dataset.field_data
    if "relief_fits" in dataset.point_data and "relief_scales" in field:
        counts = np.asarray(field["relief_scales"]).ravel()
        if "relief_scale_lengths" in field:
            lengths = np.asarray(field["relief_scale_lengths"]).ravel()
        else:
            lengths = (counts - 1) * float(np.asarray(field.get("relief_spacing", [np.nan])).ravel()[0])
        return [f"{length:.3g} long" for length in lengths]
    if analysis.scales is not None:
        return [f"{n} samples" for n in analysis.scales]
    if analysis.scale_lengths != "auto":
        return [f"{length:g} long" for length in analysis.scale_lengths]
    return [""] * analysis.n_scales
