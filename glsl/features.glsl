// Feature visualisation (paper 5.3): the convex, inflection and concave lit-spheres
// blended by the memberships, faded to the base lit-sphere as alpha goes to 0:
//   lerp(base, sum m_i rho_i, alpha) = sum (alpha m_i) rho_i + (1 - alpha) base.
// The four RGB lit-spheres are packed into three RGBA textures (convex.rgb
// inflection.r | inflection.gb concave.rg | concave.b base.rgb): filtering is per
// channel, so this is exact, and it saves a texture fetch per fragment.
// The samplers are declared by VTK from the property's named textures.
vec3 reliefFeatureColor(vec3 normalVC, vec3 weights)
{
  vec2 uv = reliefLitSphereCoord(normalVC);
  vec4 a = texture(reliefLitSpheresA, uv);
  vec4 b = texture(reliefLitSpheresB, uv);
  vec4 c = texture(reliefLitSpheresC, uv);
  float base = 1.0 - weights.x - weights.y - weights.z;
  return weights.x * a.rgb + weights.y * vec3(a.a, b.rg) + weights.z * vec3(b.ba, c.r) + base * c.gba;
}
