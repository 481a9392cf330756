// Lit-sphere (matcap) lookup: the view-space normal picks the texel of a picture
// of a sphere seen from the front, +y up (Sloan et al. 2001).
vec3 reliefLitSphere(sampler2D litSphere, vec3 normalVC)
{
  return texture(litSphere, 0.5 + 0.5 * normalize(normalVC).xy).rgb;
}
