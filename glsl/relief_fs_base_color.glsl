// pvrelief: the base colour is a custom uniform, so that changing it does not
// modify the vtkProperty (which would make VTK rebuild the shader source).
diffuseColor = diffuseIntensity * reliefBaseColor;
