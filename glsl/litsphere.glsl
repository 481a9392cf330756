// Lit-sphere (matcap) lookup (Sloan et al. 2001): the view-space normal picks the
// texel of a picture of a sphere seen from the front, +y up.
vec2 reliefLitSphereCoord(vec3 normalVC)
{
  return 0.5 + 0.5 * normalize(normalVC).xy;
}
