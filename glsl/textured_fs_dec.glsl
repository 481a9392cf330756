// pvrelief, per-pixel relief: the relief terms of a fragment, read from the texel maps in main()
// (glsl/textured_fs_normal.glsl) rather than interpolated from the vertices, so that
// relief_shade.glsl shades every pixel from its own texels.
vec3 reliefWeightsVSOutput;   // lit-sphere weights: convex, inflection, concave
vec2 reliefFactorsVSOutput;   // accessibility factor, e^-sigma
