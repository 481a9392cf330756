// Lit-sphere (matcap) lookup (Sloan et al. 2001): the view-space normal picks the
// texel of a picture of a sphere seen from the front, +y up. A normal facing away
// from the viewer has no texel of its own: it takes the rim's, the unlit side.
vec2 reliefLitSphereCoord(vec3 normalVC)
{
  vec3 n = normalize(normalVC);
  vec2 xy = n.xy;
  if (n.z < 0.0)
  {
    float r = length(xy);
    xy = r > 1e-6 ? xy / r : vec2(0.0, -1.0);
  }
  return 0.5 + 0.5 * xy;
}
