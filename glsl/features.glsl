// Feature visualisation (paper 5.3): one lit-sphere per feature type blended by
// the memberships, then faded to the base lit-sphere as alpha goes to 0.
// The samplers are declared by VTK from the property's named textures.
vec3 reliefFeatureColor(vec3 normalVC, vec3 membership, float alpha)
{
  vec3 rho = membership.x * reliefLitSphere(reliefLitConvex, normalVC)
    + membership.y * reliefLitSphere(reliefLitInflection, normalVC)
    + membership.z * reliefLitSphere(reliefLitConcave, normalVC);
  return mix(reliefLitSphere(reliefLitBase, normalVC), rho, clamp(alpha, 0.0, 1.0));
}
