"""QGIS Processing provider: pvrelief in QGIS's Processing toolbox.

This module is loaded by QGIS, not imported by Python programs (outside QGIS's
Python it raises ``ImportError``): ``scripts/qgis-env.sh DIR`` makes an
environment of QGIS's own Python with pvrelief, and installs the plugin
``pvrelief_processing`` into QGIS's profile, which puts the environment on
the path and registers :class:`ReliefProvider`. The README's QGIS section
says how to use it in the GUI and from ``qgis_process``.

Two algorithms (:mod:`pvrelief.qgis_algorithms` holds their options and work):

- ``pvrelief:render``, *Relief picture*: what ``pvrelief render DEM -o x.tif``
  writes, a shaded RGBA Cloud-Optimised GeoTIFF, one pixel per cell, in the
  input's CRS, transparent where the input has no data;
- ``pvrelief:analyze``, *Relief products*: what ``pvrelief analyze DEM -o x.tif``
  writes, float32 bands (``relief_visibility``, ``relief_curvature``, the
  memberships, ...), NaN where the input has no data.

The input is a raster layer (GDAL reads its file) or a LAS/LAZ file; the other
parameters are the command's options (:func:`pvrelief.qgis_algorithms.options`).
Progress goes to QGIS's feedback, and *Cancel* stops the work at the next
progress report, leaving no output file.
"""

try:
    from qgis.core import (
        NULL,
        QgsApplication,
        QgsProcessingAlgorithm,
        QgsProcessingException,
        QgsProcessingLayerPostProcessorInterface,
        QgsProcessingParameterBoolean,
        QgsProcessingParameterDefinition,
        QgsProcessingParameterEnum,
        QgsProcessingParameterFile,
        QgsProcessingParameterNumber,
        QgsProcessingParameterRasterDestination,
        QgsProcessingParameterRasterLayer,
        QgsProcessingParameterString,
        QgsProcessingProvider,
        QgsProviderRegistry,
        QgsSingleBandGrayRenderer,
    )
except ImportError as error:  # plain Python: say what this file is for
    raise ImportError(
        "pvrelief.qgis_provider is a QGIS plugin's provider: install it with scripts/qgis-env.sh and use it from "
        "QGIS's Processing toolbox or qgis_process; in Python use pvrelief.qgis_algorithms or the pvrelief command"
    ) from error

from pvrelief import __version__, qgis_algorithms

#: The parameters of the input: a raster layer, or a point cloud file.
INPUT, POINT_CLOUD, PRODUCTS, OUTPUT = "INPUT", "POINT_CLOUD", "PRODUCTS", "OUTPUT"
_POINT_CLOUDS = "LAS/LAZ point clouds (*.las *.laz *.LAS *.LAZ)"


def _unset(parameters, name) -> bool:
    value = parameters.get(name)
    return value is None or value == NULL or (isinstance(value, str) and not value.strip())


class ReliefAlgorithm(QgsProcessingAlgorithm):
    """What the two algorithms share: the input, the command's options, the work and its feedback."""

    algorithm = ""  # "render" or "analyze" (pvrelief.qgis_algorithms.ALGORITHMS)
    title = ""
    output_title = ""
    summary = ""

    def __init__(self):
        super().__init__()
        self._options = qgis_algorithms.options(self.algorithm)

    def createInstance(self):
        return type(self)()

    def name(self):
        return self.algorithm

    def displayName(self):
        return self.title

    def shortHelpString(self):
        return self.summary

    def initAlgorithm(self, config=None):
        self.addParameter(QgsProcessingParameterRasterLayer(INPUT, "Elevation raster", optional=True))
        self.addParameter(QgsProcessingParameterFile(POINT_CLOUD, "or a LiDAR point cloud (LAS/LAZ)", optional=True,
                                                     fileFilter=_POINT_CLOUDS))
        for option in self._options:
            self.addParameter(_parameter(option))
        self._add_extra_parameters()
        self.addParameter(QgsProcessingParameterRasterDestination(OUTPUT, self.output_title))

    def _add_extra_parameters(self):
        pass

    def checkParameterValues(self, parameters, context):
        given = [name for name in (INPUT, POINT_CLOUD) if not _unset(parameters, name)]
        if len(given) != 1:
            return False, "Give either an elevation raster (INPUT) or a point cloud file (POINT_CLOUD), not " + \
                ("both" if given else "neither")
        return super().checkParameterValues(parameters, context)

    def _source(self, parameters, context) -> str:
        if not _unset(parameters, POINT_CLOUD):
            return self.parameterAsFile(parameters, POINT_CLOUD, context)
        layer = self.parameterAsRasterLayer(parameters, INPUT, context)
        if layer is None:
            raise QgsProcessingException("INPUT: not a raster layer")
        if layer.providerType() != "gdal":
            raise QgsProcessingException(f"{layer.name()}: a {layer.providerType()} layer; pvrelief reads raster "
                                         f"files (GDAL layers)")
        parts = QgsProviderRegistry.instance().decodeUri("gdal", layer.source())
        if not parts.get("path") or parts.get("layerName"):
            raise QgsProcessingException(f"{layer.name()}: {layer.source()} is not a raster file that GDAL opens "
                                         f"by its path")
        return parts["path"]

    def _values(self, parameters, context) -> dict:
        values = {}
        for option in self._options:
            if _unset(parameters, option.name):
                continue
            if option.kind == "enum":
                values[option.name] = self.parameterAsEnumString(parameters, option.name, context)
            elif option.kind == "bool":
                values[option.name] = self.parameterAsBoolean(parameters, option.name, context)
            elif option.kind == "int":
                values[option.name] = self.parameterAsInt(parameters, option.name, context)
            elif option.kind == "float":
                values[option.name] = self.parameterAsDouble(parameters, option.name, context)
            else:
                values[option.name] = self.parameterAsString(parameters, option.name, context)
        return values

    def _arrays(self, parameters, context):
        return None

    def processAlgorithm(self, parameters, context, feedback):
        source = self._source(parameters, context)
        output = self.parameterAsOutputLayer(parameters, OUTPUT, context)
        try:
            args = qgis_algorithms.arguments(self.algorithm, self._values(parameters, context))
            qgis_algorithms.run(self.algorithm, source, output, args, arrays=self._arrays(parameters, context),
                                progress=lambda fraction: feedback.setProgress(100.0 * fraction),
                                canceled=feedback.isCanceled, log=feedback.pushInfo)
        except qgis_algorithms.Cancelled as stop:
            raise QgsProcessingException(str(stop)) from None
        except (ValueError, TypeError, OSError) as error:
            raise QgsProcessingException(" ".join(str(error).split())) from None
        self._style(output, context)
        return {OUTPUT: output}

    def _style(self, output, context):
        pass


class RenderAlgorithm(ReliefAlgorithm):
    algorithm = "render"
    title = "Relief picture (shaded GeoTIFF)"
    output_title = "Relief picture"
    summary = ("Analyses the relief of an elevation raster (or a LiDAR point cloud, gridded) and shades it: an RGBA "
               "Cloud-Optimised GeoTIFF with one pixel per cell, in the input's CRS, transparent where there is no "
               "data. The same picture as 'pvrelief render DEM -o picture.tif' with the same options.")


class ProductsAlgorithm(ReliefAlgorithm):
    algorithm = "analyze"
    title = "Relief products (float32 bands)"
    output_title = "Relief products"
    summary = ("Analyses the relief of an elevation raster (or a LiDAR point cloud, gridded) and writes the chosen "
               "products as float32 bands (relief_visibility, relief_curvature, the convexity, inflection and "
               "concavity memberships, ...), in the input's CRS, NaN where there is no data. The same file as "
               "'pvrelief analyze DEM -o products.tif' with the same options (all products by default).")

    def _add_extra_parameters(self):
        products = qgis_algorithms.product_arrays()
        names = [name for name, _ in products]
        parameter = QgsProcessingParameterEnum(PRODUCTS, "Products (bands)", options=names, allowMultiple=True,
                                               defaultValue=names, optional=True, usesStaticStrings=True)
        parameter.setHelp("the relief_* arrays written, a band each (a band per component: relief_membership gives "
                          "relief_membership_convexity, _inflection and _concavity); none chosen: all, in this order")
        self.addParameter(parameter)

    def _arrays(self, parameters, context):
        if _unset(parameters, PRODUCTS):
            return None
        chosen = self.parameterAsEnumStrings(parameters, PRODUCTS, context)
        order = [name for name, _ in qgis_algorithms.product_arrays()]
        return [name for name in order if name in chosen] or None

    def _style(self, output, context):
        # The products open as a grey band (the first), not as an RGB composite of the first three.
        if context.willLoadLayerOnCompletion(output):
            # QGIS holds the post-processor by a pointer and calls it once this algorithm (a copy) is gone: keep it
            styler = _STYLERS[output] = _FirstBandGrey()
            context.layerToLoadOnCompletionDetails(output).setPostProcessor(styler)


_STYLERS = {}  # by output path: the post-processors of the layers QGIS loads when an algorithm is done


class _FirstBandGrey(QgsProcessingLayerPostProcessorInterface):
    def postProcessLayer(self, layer, context, feedback):
        layer.setRenderer(QgsSingleBandGrayRenderer(layer.dataProvider(), 1))
        layer.setDefaultContrastEnhancement()  # QGIS's stretch of a grey band (a cumulative cut, 2 to 98 %)
        layer.triggerRepaint()


def _parameter(option):
    """The QGIS parameter of one of the command's options (:class:`pvrelief.qgis_algorithms.Option`)."""
    if option.kind == "enum":
        parameter = QgsProcessingParameterEnum(option.name, option.label, options=list(option.choices),
                                               defaultValue=option.default, optional=option.optional,
                                               usesStaticStrings=True)
    elif option.kind == "bool":
        parameter = QgsProcessingParameterBoolean(option.name, option.label, defaultValue=bool(option.default),
                                                  optional=True)
    elif option.kind in ("int", "float"):
        kind = QgsProcessingParameterNumber.Integer if option.kind == "int" else QgsProcessingParameterNumber.Double
        parameter = QgsProcessingParameterNumber(option.name, option.label, type=kind, defaultValue=option.default,
                                                 optional=option.optional)
    else:
        label = f"{option.label} (values separated by spaces)" if option.several else option.label
        parameter = QgsProcessingParameterString(option.name, label, defaultValue=option.default,
                                                 optional=option.optional)
    parameter.setHelp(f"{option.help} (pvrelief command: {option.flag})")
    if option.advanced:
        parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
    return parameter


class ReliefProvider(QgsProcessingProvider):
    """The ``pvrelief`` provider of the Processing toolbox: :class:`RenderAlgorithm` and :class:`ProductsAlgorithm`."""

    def id(self):
        return "pvrelief"

    def name(self):
        return "pvrelief"

    def longName(self):
        return f"pvrelief {__version__}: surface relief analysis and illustrative shading"

    def versionInfo(self):
        return __version__

    def loadAlgorithms(self):
        self.addAlgorithm(RenderAlgorithm())
        self.addAlgorithm(ProductsAlgorithm())

    def supportsNonFileBasedOutput(self):
        return False

    def supportedOutputRasterLayerExtensions(self):
        return ["tif"]

    def defaultRasterFileExtension(self):
        return "tif"


class ReliefPlugin:
    """The QGIS plugin: registers :class:`ReliefProvider` (in the GUI and in ``qgis_process``)."""

    def __init__(self, iface=None):
        self.iface = iface
        self.provider = None

    def initProcessing(self):
        if self.provider is None:
            self.provider = ReliefProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):
        self.initProcessing()

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None


def classFactory(iface):
    """The plugin, for QGIS's plugin loader."""
    return ReliefPlugin(iface)


__all__ = ["ProductsAlgorithm", "ReliefPlugin", "ReliefProvider", "RenderAlgorithm", "classFactory"]
