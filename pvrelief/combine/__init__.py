"""combine(): per-cubic features combined over directions and scales, then filtered.

Laid out as :mod:`pvrelief.analysis`: :mod:`~pvrelief.combine.api` (the public
function and its cache), :mod:`~pvrelief.combine.inputs` (the analysis read from
a dataset), :mod:`~pvrelief.combine.reference` (NumPy) and
:mod:`~pvrelief.combine.opencl` (``kernels/combine.cl``); the parameters are
checked by :mod:`pvrelief.params`, the output arrays listed in :mod:`pvrelief.arrays`.

The work is split in two (docs/math.md sections 4-6):

1. *prepare*, once per analysis: the features of every cubic and their weighted
   sums over the directions of each scale, which do not depend on any user
   parameter. The result stays resident (on the OpenCL device, or as NumPy
   arrays) in a small cache keyed on the analysis's arrays;
2. *combine*, per call: the feature filter, the sum over scales with the user's
   weights, the radiance-scaling exponent and the normal slerp. On OpenCL this is
   one kernel launch and one copy back, cheap enough for a slider.
"""

from pvrelief.combine.api import OUTPUT_ARRAYS, clear_cache, combine

__all__ = ["OUTPUT_ARRAYS", "clear_cache", "combine"]
