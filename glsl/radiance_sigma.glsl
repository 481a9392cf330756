// Radiance scaling (paper 5.4): the scaling strength sigma in [-1, 1] from the
// curvature, made independent of the model's size by the support length L.
// relief_curvature is negative on convexities, where sigma is positive.
float reliefSigma(float curvature, float enhancement, float supportLength)
{
  return tanh(-enhancement * curvature * supportLength);
}
