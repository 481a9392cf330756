// Accessibility (paper 5.2): the factor visibility ** lambda of a vertex. Flat
// ground has visibility 1 and a factor 1 for every lambda; lambda = 0 gives exactly 1.
float reliefAccessibility(float visibility, float lambda)
{
  return pow(clamp(visibility, 1e-4, 1.0), lambda);
}

// The shading darkened by the occluded share (1 - factor) of an ambient light
// that gives the colour ``ambient``, never below 0. Subtracted rather than
// multiplied, as ambient occlusion darkens the ambient term only: a factor on the
// whole colour would scale down the directional shading, and with it the detail,
// in every cavity (on a DEM, in every valley), where a difference keeps each
// slope's contrast.
vec3 reliefOcclude(vec3 color, float factor, vec3 ambient)
{
  return max(color - (1.0 - factor) * ambient, 0.0);
}
