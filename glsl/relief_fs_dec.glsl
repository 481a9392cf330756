// pvrelief: the per-vertex relief terms, interpolated over each triangle.
in vec3 reliefWeightsVSOutput;   // lit-sphere weights: convex, inflection, concave
in vec2 reliefFactorsVSOutput;   // accessibility factor, e^-sigma
