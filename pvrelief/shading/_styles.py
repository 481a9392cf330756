"""The shading styles and default parameters, shared by the VTK shader and the per-cell shading of rasters.

Kept free of VTK so that Dask workers shading rasters never load VTK's rendering modules.
"""

# style -> (reflectance, accessibility on, radiance scaling on, shading normals)
STYLES = {
    "plain": ("lambert", False, False, "detail"),
    "features": ("litsphere", False, False, "detail"),
    "accessibility": ("lambert", True, False, "detail"),
    "radiance_scaling": ("lambert", False, True, "detail"),
    "enhanced_normals": ("lambert", False, False, "enhanced"),
    "combined": ("litsphere", True, True, "detail"),
}

DEFAULT_PARAMS = {
    "lambda_": 8.0,  # as in the paper's Figure 9
    "enhancement": 0.5,
    "base_color": (0.86, 0.86, 0.84),
    "reflectance": None,  # None: the style's choice
    "normals": None,  # None: the style's choice
}
