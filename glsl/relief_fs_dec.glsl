// pvrelief: the relief arrays, interpolated over each triangle.
in vec3 reliefMembershipVSOutput;
in vec3 reliefScalarsVSOutput;  // alpha, visibility, curvature
