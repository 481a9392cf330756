// pvrelief: pass the relief arrays on; choose the shading normal. mix() with a
// weight of exactly 0 or 1 returns one of its arguments unchanged, so the
// detailed normals give the very pixels of VTK's own shading.
reliefMembershipVSOutput = reliefMembership;
reliefScalarsVSOutput = vec3(reliefAlpha, reliefVisibility, reliefCurvature);
normalVCVSOutput = normalMatrix * mix(normalMC, reliefNormal, reliefEnhancedNormals);
