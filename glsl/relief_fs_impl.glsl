// pvrelief: relief shading on top of VTK's lighting.
gl_FragData[0].rgb = reliefShade(gl_FragData[0].rgb, normalVCVSOutput);
