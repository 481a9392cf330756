// pvrelief: the relief point arrays, mapped by name onto vertex attributes.
in vec3 reliefMembership;   // relief_membership: convex, inflection, concave
in float reliefAlpha;       // relief_alpha: 0 falls back to the base reflectance
in float reliefVisibility;  // relief_visibility
in float reliefCurvature;   // relief_curvature: C_alpha, 1/length, < 0 on convexities
in vec3 reliefNormal;       // relief_normal: the enhanced normal N_alpha, model coordinates
out vec3 reliefMembershipVSOutput;
out vec3 reliefScalarsVSOutput;  // alpha, visibility, curvature
