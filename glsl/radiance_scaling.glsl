// Radiance scaling (Vergne et al. 2010; paper 5.4). The scale factor, with e = e^-sigma,
//   S(I) = (a e + I (1 - a - a e)) / (a + I (e - a - a e)),   a = 0.1,
// is 1 for sigma = 0, e^-sigma for a dark (I = 0) and e^sigma for a bright (I = 1)
// fragment: where sigma > 0 (convexities) contrast grows, where sigma < 0 it shrinks.
// The colour keeps its hue: the factor is computed from its luminance.
vec3 reliefRadianceScaling(vec3 color, float expMinusSigma)
{
  const float a = 0.1;
  float e = expMinusSigma;
  float intensity = clamp(dot(color, vec3(0.2126, 0.7152, 0.0722)), 0.0, 1.0);
  float scale = (a * e + intensity * (1.0 - a - a * e)) / (a + intensity * (e - a - a * e));
  return clamp(color * scale, 0.0, 1.0);
}
