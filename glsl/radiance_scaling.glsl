// Radiance scaling (Vergne et al. 2010; paper 5.4). The scale factor
//   S(I, sigma) = (a e^-sigma + I (1 - a - a e^-sigma)) / (a + I (e^-sigma - a - a e^-sigma))
// is 1 at sigma = 0, e^-sigma for a dark (I = 0) and e^sigma for a bright (I = 1)
// fragment: with sigma > 0 (convexities) contrast grows, with sigma < 0 it shrinks.
// The colour keeps its hue: the factor is computed from its luminance.
float reliefScaleFactor(float intensity, float sigma)
{
  const float a = 0.1;
  float e = exp(-sigma);
  return (a * e + intensity * (1.0 - a - a * e)) / (a + intensity * (e - a - a * e));
}

vec3 reliefRadianceScaling(vec3 color, float curvature, float enhancement, float supportLength)
{
  // relief_curvature is negative on convexities; sigma is positive there.
  float sigma = tanh(-enhancement * curvature * supportLength);
  float intensity = clamp(dot(color, vec3(0.2126, 0.7152, 0.0722)), 0.0, 1.0);
  return clamp(color * reliefScaleFactor(intensity, sigma), 0.0, 1.0);
}
