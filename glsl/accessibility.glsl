// Accessibility (paper 5.2): darken by the visibility raised to lambda.
// Flat ground has visibility 1 and keeps its colour for every lambda.
vec3 reliefAccessibility(vec3 color, float visibility, float lambda)
{
  return color * pow(clamp(visibility, 1e-4, 1.0), lambda);
}
