// Feature visualisation (paper 5.3): the convex, inflection and concave lit-spheres
// blended by the memberships, faded to the base lit-sphere as alpha goes to 0:
//   lerp(base, sum m_i rho_i, alpha) = sum (alpha m_i) rho_i + (1 - alpha) base.
// The samplers are declared by VTK from the property's named textures.
// Lookups whose weight is 0 are skipped.
vec3 reliefFeatureColor(vec3 normalVC, vec3 weights)
{
  vec3 rho = vec3(0.0);
  if (weights.x > 0.0) rho += weights.x * reliefLitSphere(reliefLitConvex, normalVC);
  if (weights.y > 0.0) rho += weights.y * reliefLitSphere(reliefLitInflection, normalVC);
  if (weights.z > 0.0) rho += weights.z * reliefLitSphere(reliefLitConcave, normalVC);
  float base = 1.0 - weights.x - weights.y - weights.z;
  if (base > 0.0) rho += base * reliefLitSphere(reliefLitBase, normalVC);
  return rho;
}
