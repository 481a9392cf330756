// pvrelief: the relief point arrays are mapped by name onto vertex attributes, declared
// just before this file from pvrelief/arrays.py (reliefMembership, reliefAlpha, ...).
// Per-vertex results, so that a fragment interpolates five numbers and evaluates
// no transcendental function: the lit-sphere weights (alpha times the memberships;
// the base lit-sphere gets the rest) and the two factors below.
out vec3 reliefWeightsVSOutput;
out vec2 reliefFactorsVSOutput;  // accessibility factor, e^-sigma of radiance scaling
