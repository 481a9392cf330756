// Accessibility (paper 5.2): the shading is multiplied by the visibility raised
// to lambda. Flat ground has visibility 1 and keeps its colour for every lambda;
// lambda = 0 gives exactly 1.
float reliefAccessibility(float visibility, float lambda)
{
  return pow(clamp(visibility, 1e-4, 1.0), lambda);
}
