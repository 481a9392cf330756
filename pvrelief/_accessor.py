"""The ``relief`` dataset accessor: ``dataset.relief.analyze(...)`` and friends.

Thin by design: each method calls the public function of the same name with
the dataset as first argument, so the two spellings can never drift apart.
"""

from __future__ import annotations

import pyvista as pv


class ReliefAccessor:
    """Relief analysis and shading on any PyVista dataset, as ``dataset.relief``."""

    def __init__(self, dataset: pv.DataSet):
        self._dataset = dataset

    def analyze(self, **kwargs):
        """Fit the multi-direction, multi-scale cubics; see :func:`pvrelief.analyze`."""
        from pvrelief.analysis import analyze

        return analyze(self._dataset, **kwargs)

    def combine(self, **kwargs):
        """Combine the fits into features, curvatures, visibility and normals; see :func:`pvrelief.combine`."""
        from pvrelief.combine import combine

        return combine(self._dataset, **kwargs)

    def decompose(self, **kwargs):
        """Split a detailed mesh into a smooth base and relief heights; see :func:`pvrelief.decompose`."""
        from pvrelief.decompose import decompose

        return decompose(self._dataset, **kwargs)

    def deform(self, points):
        """Re-express the relief on moved base points, without a new analysis; see :func:`pvrelief.deform`."""
        from pvrelief.deform import deform

        return deform(self._dataset, points)

    def plot(self, **kwargs):
        """Show the dataset with illustrative relief shading; see :func:`pvrelief.add_relief`."""
        from pvrelief.shading.api import plot

        return plot(self._dataset, **kwargs)

    def explore(self, **kwargs):
        """Explore the dataset in a Jupyter notebook (the trame viewer); see :func:`pvrelief.show`."""
        from pvrelief.viewer import app

        return app.show(self._dataset, **kwargs)


# Accessors came with PyVista 0.48; older ones (those that ParaView's VTK can
# carry, see the README) run pvrelief through its functions only.
if hasattr(pv, "register_dataset_accessor"):
    pv.register_dataset_accessor("relief", pv.DataSet)(ReliefAccessor)
