// pvrelief: the relief point arrays, mapped by name onto vertex attributes.
in vec3 reliefMembership;   // relief_membership: convex, inflection, concave
in float reliefAlpha;       // relief_alpha: 0 falls back to the base reflectance
in float reliefVisibility;  // relief_visibility
in float reliefCurvature;   // relief_curvature: C_alpha, 1/length, < 0 on convexities
in vec3 reliefNormal;       // relief_normal: the enhanced normal N_alpha, model coordinates
// Per-vertex results, so that a fragment interpolates five numbers and evaluates
// no transcendental function: the lit-sphere weights (alpha times the memberships;
// the base lit-sphere gets the rest) and the two factors below.
out vec3 reliefWeightsVSOutput;
out vec2 reliefFactorsVSOutput;  // accessibility factor, e^-sigma of radiance scaling
