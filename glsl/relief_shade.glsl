// pvrelief: the whole relief shading of one fragment, applied to the colour that
// VTK's lighting computed with the scene's lights. Each effect is switched off by
// its uniform (weight 0, lambda 0, enhancement 0) and then leaves the colour as is.
vec3 reliefShade(vec3 lit, vec3 normalVC)
{
  vec3 color = lit;
  float alpha = reliefScalarsVSOutput.x;
  if (reliefLitSphereWeight > 0.0)
  {
    vec3 features = reliefFeatureColor(normalVC, reliefMembershipVSOutput, alpha);
    color = mix(color, features, reliefLitSphereWeight);
  }
  if (reliefEnhancement != 0.0)
  {
    color = reliefRadianceScaling(color, reliefScalarsVSOutput.z, reliefEnhancement, reliefSupportLength);
  }
  if (reliefLambda != 0.0)
  {
    color = reliefAccessibility(color, reliefScalarsVSOutput.y, reliefLambda);
  }
  return color;
}
