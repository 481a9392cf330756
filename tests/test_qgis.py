"""The QGIS Processing provider: its parameters are the command's options, and QGIS writes what the command writes.

The first tests need no QGIS (:mod:`pvrelief.qgis_algorithms`, the provider's options and work). The
others run QGIS's own programs: ``qgis_process``, through the launcher of an environment made by
``scripts/qgis-env.sh``, and QGIS's Python API with the plugin as QGIS loads it. They need QGIS
(``apt-get install qgis python3-qgis``) and are skipped only without it. CI (``.ci/run``) installs QGIS
and makes the environment (``PVRELIEF_QGIS_ENV``, the plugin in the profile of
``QGIS_CUSTOM_CONFIG_PATH``); without ``PVRELIEF_QGIS_ENV`` the tests make one in a temporary folder.
"""

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
laspy = pytest.importorskip("laspy")

from pvrelief import cli, params, qgis_algorithms  # noqa: E402
from pvrelief.cli.options import parameters  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
QGIS_PROCESS = shutil.which("qgis_process.bin") or shutil.which("qgis_process")
needs_qgis = pytest.mark.skipif(QGIS_PROCESS is None, reason="QGIS's qgis_process is not installed")
HOLE = (slice(20, 26), slice(30, 38))  # the DEM's cells without data
# The options given in QGIS and on the command line: the same settings.
RENDER = {"SCALES": "5 9", "DIRECTIONS": 4, "STYLE": "features", "VERTICAL_SCALE": "2", "LIGHT": "300 40",
          "SCALE_WEIGHTS": "1 0.5"}
RENDER_CLI = ["--scales", "5", "9", "--directions", "4", "--style", "features", "--vertical-scale", "2", "--light",
              "300", "40", "--scale-weights", "1", "0.5"]
ANALYZE = {"SCALES": "5 9", "DIRECTIONS": 4, "GAMMA": 2.0, "FEATURE_FILTER": "0.01 0.5"}
ANALYZE_CLI = ["--scales", "5", "9", "--directions", "4", "--gamma", "2", "--feature-filter", "0.01", "0.5"]


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """A 60 x 70 DEM in UTM 33N, 2 m cells, with a block of cells without data (-9999)."""
    path = tmp_path_factory.mktemp("dem") / "dem.tif"
    y, x = np.mgrid[0:60, 0:70]
    z = (5.0 * np.sin(x / 4.0) * np.cos(y / 5.0) + 0.3 * np.sin(x / 1.7 + y / 2.3) + 120.0).astype(np.float32)
    z[HOLE] = -9999.0
    with rasterio.open(path, "w", driver="GTiff", width=70, height=60, count=1, dtype="float32", crs="EPSG:32633",
                       transform=rasterio.Affine(2.0, 0.0, 500000.0, 0.0, -2.0, 4000120.0), nodata=-9999.0) as f:
        f.write(z, 1)
    return path


@pytest.fixture(scope="module")
def laz(tmp_path_factory):
    """A 100 x 80 m LAZ tile in UTM 33N: 16,000 ground points on a wavy surface."""
    import pyproj

    path = tmp_path_factory.mktemp("laz") / "tile.laz"
    rng = np.random.default_rng(3)
    x, y = rng.uniform(500000, 500100, 16000), rng.uniform(4000000, 4000080, 16000)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales, header.offsets = [0.001] * 3, [500000.0, 4000000.0, 0.0]
    header.add_crs(pyproj.CRS.from_epsg(32633))
    cloud = laspy.LasData(header)
    cloud.x, cloud.y, cloud.z = x, y, 4.0 * np.sin(x / 9.0) * np.cos(y / 7.0) + 300.0
    cloud.write(str(path))
    return path


def command(*argv):
    """Run the ``pvrelief`` command (in this process); return its output's path."""
    assert cli.main([*argv, "-q"]) == 0
    return Path(argv[argv.index("-o") + 1])


# -- without QGIS: the options are the command's ---------------------------------------------------


def test_parameters_are_the_commands_options():
    # what render and analyze take on the command line for a raster, but their outputs' and a mesh's
    parser = cli.build_parser()
    subparsers = next(a for a in parser._actions if a.dest == "command").choices
    left_out = {"size", "view", "background", "color_by", "products", "output", "geometry", "fits", "quiet", "help",
                "encoding", "arrays", "mesh_from_points", "displacement", "strength", "midlevel",  # a .glb's, a scan's
                "mosaic"}  # several LiDAR tiles as one: a layer is one input
    for algorithm in qgis_algorithms.ALGORITHMS:
        expected = {a.dest: a for a in subparsers[algorithm]._actions if a.option_strings and a.dest not in left_out}
        if algorithm == "analyze":
            del expected["style"]  # the colours of a .ply or .glb
        found = {option.dest: option for option in qgis_algorithms.options(algorithm)}
        assert set(found) == set(expected), algorithm
        for dest, action in expected.items():
            option = found[dest]
            assert option.flag in action.option_strings
            assert option.choices == (None if action.choices is None else tuple(action.choices))
            if option.kind in ("int", "float", "enum") and dest != "light":
                assert option.default == action.default, dest
        # every parameter of the analysis and of the combination that a raster takes
        assert set(params.ANALYSIS_FIELDS) - {"spacing", "relief_scale"} <= set(found)
        assert set(params.COMBINE_FIELDS) <= set(found)
    # the light of a .tif picture (the command's default is VTK's light kit, which a .tif picture does not use)
    assert [o.default for o in qgis_algorithms.options("render") if o.dest == "light"] == ["315 45"]


def test_values_give_the_commands_parameters(dem):
    given = qgis_algorithms.arguments("render", {**RENDER, "STYLE": 1, "CELL_SIZE": 2.0, "CLASSES": None})
    parsed = cli.build_parser().parse_args(["render", str(dem), *RENDER_CLI, "--cell-size", "2"])
    assert parameters(given) == parameters(parsed)
    assert (given.style, given.light, given.lambda_) == (parsed.style, list(parsed.light), parsed.lambda_)
    # bad values fail as the command's options do, naming the parameter
    for values, message in (({"SCALES": "4 9"}, r"Scales \(SCALES\): scales are odd sample counts"),
                            ({"STYLE": "glossy"}, r"Style \(STYLE\): invalid choice: 'glossy'"),
                            ({"VERTICAL_SCALE": "-1"}, r"Vertical scale \(VERTICAL_SCALE\)"),
                            ({"SCALE": "9"}, "unknown parameters SCALE")):
        with pytest.raises(ValueError, match=message):
            qgis_algorithms.arguments("render", values)


def test_run_writes_the_commands_picture_and_stops_when_asked(dem, tmp_path):
    args = qgis_algorithms.arguments("render", RENDER)
    seen = []
    out = qgis_algorithms.run("render", dem, tmp_path / "run.tif", args, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen) and len(seen) > 3
    expected = command("render", str(dem), "-o", str(tmp_path / "cli.tif"), *RENDER_CLI)
    with rasterio.open(out) as a, rasterio.open(expected) as b:
        np.testing.assert_array_equal(a.read(), b.read())
    # asked to stop at the first report after the start: nothing written, nothing left beside it
    before = sorted(os.listdir(tmp_path))
    reports = []
    with pytest.raises(qgis_algorithms.Cancelled, match="nothing was written"):
        qgis_algorithms.run("render", dem, tmp_path / "stopped.tif", args, progress=reports.append,
                            canceled=lambda: len(reports) > 1)
    assert reports == [0.0, 0.05] and sorted(os.listdir(tmp_path)) == before


def test_provider_says_where_it_belongs_outside_qgis():
    import importlib.util
    import sys

    if "qgis" in sys.modules or importlib.util.find_spec("qgis") is not None:
        pytest.skip("QGIS's Python modules are importable here")
    with pytest.raises(ImportError, match="QGIS plugin's provider: install it with scripts/qgis-env.sh"):
        importlib.import_module("pvrelief.qgis_provider")


# -- in QGIS ------------------------------------------------------------------------------------


class Qgis:
    """QGIS's programs with the environment of ``scripts/qgis-env.sh``, and the profile the plugin is in."""

    def __init__(self, env, environ):
        # QGIS's Python, without this process's Python settings (its packages are the environment's)
        environ = {k: v for k, v in environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        self.env, self.environ = Path(env), environ
        root = environ.get("QGIS_CUSTOM_CONFIG_PATH") or \
            Path(environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") / "QGIS" / "QGIS3"
        self.plugins = Path(root) / "profiles" / "default" / "python" / "plugins"

    def process(self, *argv, check=True):
        run = subprocess.run([str(self.env / "bin" / "qgis_process"), *map(str, argv)], capture_output=True,
                             text=True, env=self.environ, timeout=300)
        if check:
            assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
        return run

    def run(self, algorithm, **values):
        """``qgis_process --json run pvrelief:ALGORITHM -- NAME=VALUE ...``: its results."""
        argv = []
        for name, value in values.items():
            argv += [f"{name}={v}" for v in (value if isinstance(value, list) else [value])]
        run = self.process("--json", "run", f"pvrelief:{algorithm}", "--", *argv)
        return json.loads(run.stdout[run.stdout.index("{"):])["results"]

    def python(self, script, *argv):
        """Run ``script`` in QGIS's Python with the environment (offscreen); return its last line, as JSON."""
        environ = {**self.environ, "QT_QPA_PLATFORM": "offscreen", "PVRELIEF_QGIS_PLUGINS": str(self.plugins)}
        run = subprocess.run([str(self.env / "bin" / "python"), "-c", script, *map(str, argv)], capture_output=True,
                             text=True, env=environ, timeout=300)
        assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
        return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def qgis(tmp_path_factory):
    environ = dict(os.environ)
    env = environ.get("PVRELIEF_QGIS_ENV")
    if not env:  # make one, with the plugin in a profile of its own
        folder = tmp_path_factory.mktemp("qgis")
        env, environ["QGIS_CUSTOM_CONFIG_PATH"] = folder / "env", str(folder / "config")
        made = subprocess.run(["bash", str(ROOT / "scripts" / "qgis-env.sh"), str(env)], capture_output=True,
                              text=True, env=environ, timeout=1200)
        assert made.returncode == 0, (made.stdout + made.stderr)[-3000:]
    return Qgis(env, environ)


@needs_qgis
def test_provider_listed_with_the_commands_options(qgis):
    listed = qgis.process("list").stdout
    assert "\tpvrelief:render\tRelief picture" in listed and "\tpvrelief:analyze\tRelief products" in listed
    helped = qgis.process("help", "pvrelief:render").stdout
    for option in qgis_algorithms.options("render"):
        assert f"\n{option.name}: {option.label}" in helped
        assert f"(pvrelief command: {option.flag})" in helped


@needs_qgis
@pytest.mark.parametrize("kind", ["dem", "laz"])
def test_render_in_qgis_process_is_the_commands_picture(qgis, kind, dem, laz, tmp_path):
    source, given, extra = (dem, "INPUT", []) if kind == "dem" else (laz, "POINT_CLOUD", ["--cell-size", "2"])
    values = {given: source, **RENDER, **({"CELL_SIZE": 2} if extra else {})}
    results = qgis.run("render", **values, OUTPUT=tmp_path / "qgis.tif")
    assert results == {"OUTPUT": str(tmp_path / "qgis.tif")}
    expected = command("render", str(source), "-o", str(tmp_path / "cli.tif"), *RENDER_CLI, *extra)
    with rasterio.open(results["OUTPUT"]) as a, rasterio.open(expected) as b:
        assert a.crs == b.crs and a.crs.to_epsg() == 32633 and a.transform == b.transform
        assert a.count == 4 and a.dtypes[0] == "uint8" and a.profile["tiled"] and a.overviews(1) == b.overviews(1)
        assert a.nodata is None and b.nodata is None  # no data: transparent
        picture = a.read()
        np.testing.assert_array_equal(picture, b.read())
    if kind == "dem":  # transparent exactly where the DEM has no data
        missing = np.zeros(picture.shape[1:], dtype=bool)
        missing[HOLE] = True
        np.testing.assert_array_equal(picture[3] == 0, missing)
    assert len(np.unique(picture[:3].reshape(3, -1), axis=1)[0]) > 50  # shaded, not flat


@needs_qgis
@pytest.mark.parametrize("kind", ["dem", "laz"])
def test_products_in_qgis_process_are_the_commands(qgis, kind, dem, laz, tmp_path):
    source, given, extra = (dem, "INPUT", []) if kind == "dem" else (laz, "POINT_CLOUD", ["--cell-size", "2"])
    chosen = ["relief_visibility", "relief_membership"] if kind == "dem" else None
    values = {given: source, **ANALYZE, **({"CELL_SIZE": 2} if extra else {})}
    if chosen:
        values["PRODUCTS"] = chosen
    results = qgis.run("analyze", **values, OUTPUT=tmp_path / "qgis.tif")
    expected = command("analyze", str(source), "-o", str(tmp_path / "cli.tif"), *ANALYZE_CLI, *extra)
    with rasterio.open(results["OUTPUT"]) as a, rasterio.open(expected) as b:
        assert a.crs == b.crs and a.crs.to_epsg() == 32633 and a.transform == b.transform
        assert math.isnan(a.nodata) and math.isnan(b.nodata) and a.dtypes[0] == "float32"
        bands = {name: k for k, name in enumerate(b.descriptions)}
        if chosen is None:
            assert a.descriptions == b.descriptions
        else:  # the products chosen, in the command's order, a band per component
            assert a.descriptions == ("relief_membership_convexity", "relief_membership_inflection",
                                      "relief_membership_concavity", "relief_visibility")
        ours, theirs = a.read(), b.read()
    for k, name in enumerate(a.descriptions):
        np.testing.assert_array_equal(ours[k], theirs[bands[name]], err_msg=name)
    if kind == "dem":
        assert np.isnan(ours[:, HOLE[0], HOLE[1]]).all() and np.isfinite(ours[:, :10, :10]).all()


@needs_qgis
def test_bad_parameters_refused_in_qgis_process(qgis, dem, laz, tmp_path):
    for values, message in (([f"INPUT={dem}", f"POINT_CLOUD={laz}"], "not both"),
                            ([f"INPUT={dem}", "SCALES=4 9"], "Scales (SCALES): scales are odd sample counts >= 5"),
                            ([f"INPUT={dem}", f"OUTPUT={dem}"], "refusing to overwrite it")):
        run = qgis.process("run", "pvrelief:render", "--", *values, *([] if "OUTPUT" in values[-1] else
                                                                      [f"OUTPUT={tmp_path / 'x.tif'}"]), check=False)
        assert run.returncode != 0 and message in run.stdout + run.stderr, (run.stdout + run.stderr)[-2000:]
    assert not (tmp_path / "x.tif").exists()


# Runs in QGIS's Python with the plugin loaded as QGIS loads it: cancelled after the first progress report
# past the reading, then complete, the output opened as a QGIS layer; then the products as the GUI runs them
# (processing.runAndLoadResults), loaded into the project.
API_SCRIPT = r"""
import json, os, sys
from qgis.core import QgsApplication, QgsProcessingContext, QgsProcessingFeedback, QgsProject, QgsRasterLayer
app = QgsApplication([], False)
app.initQgis()
sys.path.append(os.path.join(QgsApplication.pkgDataPath(), "python", "plugins"))  # QGIS's processing plugin
from processing.core.Processing import Processing
Processing.initialize()
import processing
sys.path.insert(0, os.environ["PVRELIEF_QGIS_PLUGINS"])
import pvrelief_processing
plugin = pvrelief_processing.classFactory(None)
plugin.initProcessing()
dem, folder = sys.argv[1:3]
options = {"INPUT": dem, "SCALES": "5 9", "DIRECTIONS": 8, "BACKEND": "numpy"}


class Feedback(QgsProcessingFeedback):
    def __init__(self, cancel):
        super().__init__()
        self.seen, self.errors, self.stop = [], [], cancel
        self.progressChanged.connect(self.progressed)

    def progressed(self, percent):
        self.seen.append(percent)
        if self.stop and percent > 5:  # the work has started: the analysis reports
            self.cancel()

    def reportError(self, error, fatal=False):
        self.errors.append(error)


def layer_facts(layer):
    provider = layer.dataProvider()
    return dict(valid=layer.isValid(), crs=layer.crs().authid(), bands=layer.bandCount(),
                size=[layer.width(), layer.height()], has_nodata=provider.sourceHasNoDataValue(1),
                nodata=str(provider.sourceNoDataValue(1)), renderer=type(layer.renderer()).__name__)


results = {}
render = QgsApplication.processingRegistry().algorithmById("pvrelief:render")
for name, cancel in (("cancelled", True), ("render", False)):
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    feedback = Feedback(cancel)
    output = os.path.join(folder, name + ".tif")
    got, ok = render.run({**options, "OUTPUT": output}, context, feedback)
    results[name] = {"ok": ok, "results": got, "seen": feedback.seen, "errors": feedback.errors,
                     "files": sorted(os.listdir(folder))}
    if ok:
        results[name].update(layer_facts(QgsRasterLayer(output, name)))
feedback = Feedback(False)
got = processing.runAndLoadResults("pvrelief:analyze", {**options, "OUTPUT": os.path.join(folder, "products.tif")},
                                   feedback=feedback)
loaded = [layer for layer in QgsProject.instance().mapLayers().values() if layer.source() == got["OUTPUT"]]
results["analyze"] = {"seen": feedback.seen, "loaded": [layer.name() for layer in loaded], **layer_facts(loaded[0])}
print(json.dumps(results))
"""


@needs_qgis
def test_cancel_and_layers_through_qgis_api(qgis, dem, tmp_path):
    results = qgis.python(API_SCRIPT, dem, tmp_path)
    stopped = results["cancelled"]
    # stopped during the analysis (after the reading's 5 %, long before the end), and nothing written
    assert not stopped["ok"] and stopped["results"] == {} and stopped["files"] == []
    assert any("cancelled: nothing was written" in e for e in stopped["errors"])
    assert 5 < stopped["seen"][-1] < 50
    render, analyze = results["render"], results["analyze"]
    assert render["ok"] and render["seen"][-1] == 100 and render["files"] == ["render.tif"]
    assert render["valid"] and render["crs"] == "EPSG:32633" and render["bands"] == 4 and render["size"] == [70, 60]
    # the products loaded into the project in their CRS, NaN their nodata, drawn as one grey band
    assert analyze["loaded"] == ["Relief products"] and analyze["seen"][-1] == 100
    assert analyze["valid"] and analyze["crs"] == "EPSG:32633" and analyze["size"] == [70, 60]
    assert analyze["bands"] == sum(len(bands) for _, bands in qgis_algorithms.product_arrays())
    assert analyze["has_nodata"] and analyze["nodata"] == "nan" and analyze["renderer"] == "QgsSingleBandGrayRenderer"
