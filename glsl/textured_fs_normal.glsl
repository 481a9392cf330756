// pvrelief, per-pixel relief: the texel maps at this fragment's texture coordinates (linear filtering):
//   reliefTexelsA: detail normal (model coordinates), alpha
//   reliefTexelsB: the enhanced style's shading normal (model coordinates), visibility
//   reliefTexelsC: memberships (convex, inflection, concave), curvature
// The shading normal replaces the base's interpolated normal; the lit-sphere weights and the
// two factors are those of relief_vs_impl.glsl, per pixel.
vec4 reliefTexelA = texture(reliefTexelsA, tcoordVCVSOutput);
vec4 reliefTexelB = texture(reliefTexelsB, tcoordVCVSOutput);
vec4 reliefTexelC = texture(reliefTexelsC, tcoordVCVSOutput);
normalVCVSOutput = normalize(normalMatrix * mix(reliefTexelA.xyz, reliefTexelB.xyz, reliefEnhancedNormals));
if (gl_FrontFacing == false) { normalVCVSOutput = -normalVCVSOutput; }
reliefWeightsVSOutput = clamp(reliefTexelA.w, 0.0, 1.0) * reliefTexelC.xyz;
reliefFactorsVSOutput = vec2(
  reliefAccessibility(reliefTexelB.w, reliefLambda),
  exp(-reliefSigma(reliefTexelC.w, reliefEnhancement, reliefSupportLength)));
