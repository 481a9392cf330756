// pvrelief: per-vertex relief terms; the shading normal. mix() with a weight of
// exactly 0 or 1 returns one of its arguments unchanged, so the detailed normals
// give the very pixels of VTK's own shading.
reliefWeightsVSOutput = clamp(reliefAlpha, 0.0, 1.0) * reliefMembership;
reliefFactorsVSOutput = vec2(
  reliefAccessibility(reliefVisibility, reliefLambda),
  exp(-reliefSigma(reliefCurvature, reliefEnhancement, reliefSupportLength)));
normalVCVSOutput = normalMatrix * mix(normalMC, reliefNormal, reliefEnhancedNormals);
