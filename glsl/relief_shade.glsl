// pvrelief: the relief shading of one fragment, applied to the colour that VTK's
// lighting computed with the scene's lights. Each effect has an on/off uniform and,
// when off, leaves the colour exactly as it was.
vec3 reliefShade(vec3 lit, vec3 normalVC)
{
  vec3 color = lit;
  if (reliefLitSphereWeight > 0.0)
  {
    color = mix(color, reliefFeatureColor(normalVC, reliefWeightsVSOutput), reliefLitSphereWeight);
  }
  if (reliefRadianceScalingOn > 0.0)
  {
    color = reliefRadianceScaling(color, reliefFactorsVSOutput.y);
  }
  if (reliefAccessibilityOn > 0.0)
  {
    // The occluded ambient light: the base colour under the scene's lights (VTK's
    // lighting here has no ambient term of its own), the colour itself with a
    // lit-sphere (whose picture holds its ambient light): there, the paper's product.
    color = reliefOcclude(color, reliefFactorsVSOutput.x, mix(reliefBaseColor, color, reliefLitSphereWeight));
  }
  return color;
}
