"""The single-piece commands: ``demo``, ``render``, ``analyze`` and ``view``."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from pvrelief import params, workflow
from pvrelief._opencl import warm_up
from pvrelief.cli import displaced
from pvrelief.cli.options import (
    Log,
    PictureSizeAction,
    UsageError,
    add_analysis_options,
    add_backend_option,
    add_combine_options,
    add_input_options,
    add_mesh_from_points_option,
    add_relief_scale_option,
    add_shading_options,
    add_vertical_scale_option,
    analysed_scales_text,
    check_output,
    check_scale_weights,
    given,
    input_options,
    parameters,
    positive_int,
    scale_lengths_text,
    wrap,
)
from pvrelief.formats import reads_height_field
from pvrelief.grids import is_image
from pvrelief.io import read, read_grid
from pvrelief.safeio import check_distinct
from pvrelief.shading.camera import DEFAULT_LONG_SIDE, VIEWS
from pvrelief.shading.cells import LITSPHERE_PROGRAM
from pvrelief.shading.picture import PICTURE_SUFFIXES, color_by_values, drawn_top_down, picture, save_picture
from pvrelief.shading.styles import STYLES, check_color


def _resolution(text):
    value = positive_int(text)
    if value < 32:
        raise argparse.ArgumentTypeError(f"the tablet needs at least 32 vertices along its width, got {text!r}")
    return value


def _add_picture_options(parser):
    group = add_shading_options(parser)
    group.add_argument(
        "--size", action=PictureSizeAction, nargs=2, default=None, metavar=("W", "H"),
        help=f"picture size in pixels (default: {DEFAULT_LONG_SIDE} on the longer side, the object's aspect)",
    )
    group.add_argument(
        "--view", choices=VIEWS, default="auto",
        help="side the camera looks from; auto: a slab or height field face on, "
        "a bust from the front (up: its longest axis) (default: %(default)s)",
    )


def add_commands(commands, common):
    """Add ``demo``, ``render``, ``analyze`` and ``view`` to the subparsers ``commands``."""
    demo = commands.add_parser(
        "demo", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="shade the built-in engraved tablet (no input, no download)",
        description=wrap("Build the built-in sample (a stone tablet with an engraved inscription, "
        "pvrelief.datasets.load_tablet), analyse it, combine the fits and write a shaded picture."),
        epilog="examples:\n  pvrelief demo\n  pvrelief demo -o tablet.png --style features",
    )
    demo.add_argument("-o", "--output", default="pvrelief-demo.png", metavar="FILE",
                      help="picture to write (default: %(default)s)")
    demo.add_argument("--resolution", type=_resolution, default=256, metavar="NX",
                      help="tablet vertices along its width, at least 32 (default: %(default)s)")
    add_backend_option(demo, help="analysis backend (default: %(default)s)")
    add_combine_options(demo)
    _add_picture_options(demo)

    render = commands.add_parser(
        "render", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and write a shaded picture",
        description=wrap("Read a mesh (.ply, .obj, .stl, .vtp, ...) or an elevation raster "
        "(.tif, .asc, .img, .vrt and whatever else GDAL reads, .npy, .npz, .png) or a LiDAR point cloud "
        "(.las, .laz, gridded) or a scan as points (a .ply without faces, .e57, .xyz: meshed), split a mesh "
        "without relief_height into base and relief "
        "(pvrelief.decompose), analyse, combine and write a shaded picture. For a raster or a point "
        "cloud, a .tif picture is a Cloud-Optimised GeoTIFF over the input (one pixel per cell, seen from "
        "above, RGBA: cells without data are transparent)."),
        epilog="examples:\n"
        "  pvrelief render scan.ply\n"
        "  pvrelief render scan.ply --relief-scale 0.5 --style features -o scan.png\n"
        "  pvrelief render dem.tif --scales 9 15 25 --size 1600 1200\n"
        "  pvrelief render dem.tif -o dem-relief.tif --products dem-products.tif   (COG + float32 products)\n"
        "  pvrelief render tile.laz --cell-size 0.5 -o tile.png\n"
        "  pvrelief render tiles/ --mosaic -o tiles.tif   (a folder of .laz tiles, one picture)\n"
        "  pvrelief render analysed.vtp      (reuses saved relief_fits)\n"
        "  pvrelief render base.obj --displacement disp.png --strength 0.1   (per texel, shaded per pixel)",
    )
    render.add_argument("input", metavar="INPUT", nargs="+",
                        help="mesh or raster files, or folders of them: one picture each (with --mosaic: LiDAR "
                        "tiles, one picture of them all)")
    render.add_argument("--mosaic", action="store_true",
                        help="grid the .las/.laz point clouds given (files, or folders of them) as one mosaic of "
                        "all their points, without seams at the tiles' borders, and render it as one picture")
    render.add_argument("-o", "--output", default=None, metavar="OUT.png|FOLDER",
                        help="picture to write, or an existing folder to write it to (with several inputs, "
                        "the folder; default: INPUT's name + '-relief.png' in the current folder, with its "
                        "suffix too, as 'scan-tif-relief.png', where another input of the same name lies "
                        "beside it)")
    render.add_argument("--products", default=None, metavar="OUT.tif",
                        help="raster or point cloud: also write the analysis products (relief_visibility, "
                        "relief_curvature, memberships, ...) as one float32 GeoTIFF, a band each")
    render.add_argument("--light", type=float, nargs=2, default=None, metavar=("AZIMUTH", "ALTITUDE"),
                        help="one directional light for the Lambertian styles, degrees: azimuth clockwise from "
                        "the picture's up (north for a raster), altitude above the picture, e.g. 315 45 for a "
                        "hillshade (default: VTK's light kit; %s for a .tif picture)"
                        % " ".join(f"{v:g}" for v in params.LIGHT))
    render.add_argument("--background", default="white", metavar="COLOR",
                        help="background colour: a name, #rrggbb or 'r,g,b' in [0, 1] (default: %(default)s)")
    render.add_argument("--color-by", default=None, metavar="ARRAY",
                        help="draw the point array ARRAY (NAME or NAME:COMPONENT, e.g. relief_curvature, "
                        "relief_membership:2) colour-mapped with a titled scalar bar, diverging and centred on 0 "
                        "for signed values, instead of the shading")
    add_mesh_from_points_option(add_input_options(render))
    add_relief_scale_option(add_analysis_options(render))
    add_combine_options(render)
    _add_picture_options(render)
    displaced.add_displacement_options(render)

    analyze = commands.add_parser(
        "analyze", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="analyse a mesh or raster and save the relief arrays",
        description=wrap("Read, decompose (a mesh without relief_height), analyse and combine, and save "
        "the dataset with the relief_* arrays: .vtp for a mesh, .vti for a height field "
        "(open it with pyvista.read or in ParaView), or .tif for a height field: the products as one "
        "float32 GeoTIFF over the input, a band each, NaN (nodata) where the input has no data."),
        epilog="examples:\n  pvrelief analyze scan.ply -o scan.vtp\n  pvrelief analyze dem.tif -o dem.vti\n"
        "  pvrelief analyze dem.asc -o dem-products.tif\n  pvrelief analyze tile.laz -o tile.vti --classes 2\n"
        "  pvrelief analyze tiles/ -o mosaic-products.tif   (a folder of .laz tiles: one mosaic)",
    )
    analyze.add_argument("input", metavar="INPUT", nargs="+",
                         help="mesh or raster file; or LiDAR: a .las/.laz point cloud (of any size), a folder of "
                         "them or several of them, gridded as one mosaic")
    analyze.add_argument("-o", "--output", required=True, metavar="OUT.vtp|OUT.vti|OUT.tif|OUT.ply|OUT.glb",
                         help="file to write: .vtp for a mesh, .vti (compressed VTK XML) or .tif (GeoTIFF "
                         "products) for a raster, or, for either, the detailed surface with vertex colours of "
                         "--style and the relief_* arrays: .ply (vertex properties, for MeshLab, CloudCompare, "
                         "Blender or Sketchfab) or .glb (binary glTF, attributes _RELIEF_..., for three.js, "
                         "model-viewer and Blender)")
    saved = analyze.add_argument_group("saved data")
    saved.add_argument("--geometry", choices=("scan", "base"), default="scan",
                       help="a mesh's points: the scan's own surface, or the smooth base of the decomposition "
                       "with relief_height over it (default: %(default)s)")
    saved.add_argument("--fits", action="store_true",
                       help="keep relief_fits (large: 5 floats per scale, direction and point), needed to "
                       "combine again with other parameters later")
    saved.add_argument("--style", choices=STYLES, default=params.STYLE,
                       help="with .ply and .glb: the style of the vertex colours (default: %(default)s)")
    saved.add_argument("--view", choices=VIEWS, default="auto",
                       help="with .ply and .glb: the side the colours are seen from (default: %(default)s)")
    saved.add_argument("--encoding", choices=params.GLTF_ENCODINGS, default="quantized",
                       help="with .glb: quantized (KHR_mesh_quantization: int16 positions, int8 normals, small for "
                       "the web), float (float32, no extension required) or draco (KHR_draco_mesh_compression, the "
                       "smallest; needs DracoPy) (default: %(default)s)")
    saved.add_argument("--arrays", nargs="+", metavar="ARRAY",
                       help="with .glb: the relief_* arrays written as attributes, or 'none' (default: every array "
                       "of up to three components)")
    add_mesh_from_points_option(add_input_options(analyze))
    add_relief_scale_option(add_analysis_options(analyze))
    add_combine_options(analyze)
    displaced.add_displacement_options(analyze)

    view = commands.add_parser(
        "view", parents=[common], formatter_class=argparse.RawDescriptionHelpFormatter,
        help="explore a dataset in the browser (trame viewer)",
        description=wrap("Serve an interactive viewer of INPUT (styles and parameters live) on a local web port."),
        epilog="examples:\n  pvrelief view scan.vtp\n  pvrelief view dem.tif --port 8080",
    )
    view.add_argument("input", metavar="INPUT", help="mesh, raster, or a saved analysis (.vtp, .vti)")
    view.add_argument("--host", default="127.0.0.1", help="address to listen on (default: %(default)s)")
    view.add_argument("--port", type=int, default=0, metavar="N",
                      help="port to listen on; 0 picks a free one (default: %(default)s)")
    add_vertical_scale_option(view)


# -- steps ------------------------------------------------------------------------------------


def _read(path, log, options=None, *, grid=False):
    """Read INPUT: a file, or point clouds (a folder, a list) as one mosaic; a height field as a
    :class:`pvrelief.grids.Grid` if ``grid``."""
    paths = path if isinstance(path, list) else [path]
    for each in paths:
        if not Path(each).exists():
            raise UsageError(f"{each}: no such file")
    start = log.step()
    dataset = (read_grid if grid else read)(path, **(options or {}))
    kind = "height field %d x %d" % dataset.dimensions[:2] if is_image(dataset) else "mesh"
    name = path if not isinstance(path, list) else f"{len(path)} inputs ({path[0]}, ...)"
    log.done(start, f"read {name}: {kind}, {dataset.n_points:,} points")
    return dataset


def _one_input(inputs):
    """The INPUT arguments as :func:`pvrelief.read` takes them: a path, or a list of point clouds (a mosaic)."""
    if len(inputs) == 1:
        return inputs[0]
    from pvrelief.lidar_stream import SUFFIXES

    for path in inputs:
        if Path(path).is_file() and Path(path).suffix.lower() not in SUFFIXES:
            raise UsageError(f"{path}: several inputs are gridded as one mosaic of point clouds, and this is "
                             "no .las/.laz file")
    return list(inputs)


def _read_for_relief(path, args, log, *, grid=False):
    """Read INPUT (``grid``: see :func:`_read`); options that do not fit the analysis to come fail before the
    reading, or before the analysis."""
    if isinstance(path, list) or Path(path).suffix.lower() not in (".vtp", ".vti", ".vtk"):  # no saved fits
        check_scale_weights(args, parameters(args)[0].n_scales)
    dataset = _read(path, log, input_options(args), grid=grid)
    _check_saved_analysis(dataset, path, args)
    return dataset


def _check_saved_analysis(dataset, path, args):
    """Refuse analysis options given for a saved analysis (``relief_fits``) that differ from it: it cannot change."""
    if workflow.stages(dataset) != ("combine",):
        return
    field = dataset.field_data

    def saved(name, convert):
        return convert(np.ravel(field[name])) if name in field else None

    what = {  # dest: option, the saved value, how the analysis is described
        "scales": ("--scales", saved("relief_scales", lambda v: tuple(int(s) for s in v)),
                   lambda v: f"at scales ({', '.join(map(str, v))}); --scales cannot change them"),
        "scale_lengths": ("--scale-lengths", saved("relief_scale_lengths", lambda v: tuple(float(s) for s in v)),
                          lambda v: f"at scale lengths ({', '.join(f'{s:.4g}' for s in v)}); --scale-lengths cannot "
                          f"change them"),
        "directions": ("--directions", saved("relief_directions", lambda v: int(v[0])),
                       lambda v: f"in {v} directions; --directions cannot change them"),
        "vertical_scale": ("--vertical-scale", saved("relief_vertical_scale", lambda v: float(v[0])),
                           lambda v: f"at vertical scale {v:g}; --vertical-scale cannot change it"),
        "relief_scale": ("--relief-scale", None, lambda v: "of a relief already split from its base; "
                         "--relief-scale cannot change it"),
    }
    for dest, (option, value, analysis) in what.items():
        if not given(args, dest):
            continue
        asked = getattr(args, dest)
        if dest in ("scales", "scale_lengths") and asked != "auto":
            asked = tuple(sorted(asked))
        same = asked == value if dest != "scale_lengths" else (
            asked == "auto" or (value is not None and len(asked) == len(value) and np.allclose(asked, value)))
        if dest == "relief_scale" or value is None or not same:
            described = analysis(value) if value is not None or dest == "relief_scale" else \
                f"saved; {option} cannot change it"
            raise UsageError(f"{path} is an analysis {described}: analyse the relief dataset again")


def _relief(dataset, args, log, *, keep_fits=False):
    """Decompose (a mesh without heights), analyse and combine (pvrelief.workflow.relief), reusing saved arrays.

    The fits are dropped once combined unless ``keep_fits``: the pictures and products do without them.
    ``dataset`` may be a list holding the dataset, which is emptied: the caller then keeps no reference to it,
    and a scan goes once decomposed.
    """
    if isinstance(dataset, list):
        dataset = dataset.pop()
    saved = "relief_fits" in dataset.point_data and "relief_scales" in dataset.field_data
    check_scale_weights(args, len(dataset.field_data["relief_scales"]) if saved else parameters(args)[0].n_scales)
    todo = workflow.stages(dataset)
    scale = "default" if args.relief_scale is None else f"{args.relief_scale:g}"
    announce = {
        "decompose": f"decompose: base and relief, relief scale {scale}",
        "analyze": f"analyze: {dataset.n_points:,} points, {args.directions} directions, "
                   + (f"scales of {' '.join(map(str, args.scales))} samples" if args.scales else
                      f"scale lengths {scale_lengths_text(args.scale_lengths)}"),
        "combine": None,
    }
    current = {"stage": -1, "start": 0.0}

    def progress(done, total):
        # a stage is done when the count passes its end; the next one is announced then
        stage = min(int(done), total)
        while current["stage"] < stage:
            if current["stage"] >= 0:
                log.done(current["start"], f"{todo[current['stage']]}: done")
            current["stage"] += 1
            if current["stage"] < total:
                current["start"] = log.step(announce[todo[current["stage"]]])

    progress(0, len(todo))
    analysis, combination = parameters(args)
    holder = [dataset]
    del dataset  # the list holds the only reference: workflow.relief lets the scan go once decomposed
    result = workflow.relief(holder, analysis=analysis, combination=combination, backend=args.backend,
                             progress=progress, progress_bar=not log.quiet, keep_fits=keep_fits)
    if "analyze" in todo:
        automatic = args.scales is None and args.scale_lengths == "auto"
        log.note(f"scales: {analysed_scales_text(result.field_data, automatic=automatic)}")
    return result


def _render(dataset, output, args, log):
    start = log.step()
    if is_image(dataset) and Path(output).suffix.lower() in (".tif", ".tiff"):
        from pvrelief.shading.georeferenced import write_picture

        if "relief_crs" not in dataset.field_data:
            warnings.warn(f"{output}: the raster has no CRS, nor the GeoTIFF: its cells are placed on the raster's "
                          f"own grid (the centre of its south-west cell at 0, 0)")
        write_picture(dataset, output, style=args.style, light=tuple(getattr(args, "light", None) or params.LIGHT),
                      lambda_=args.lambda_, enhancement=args.enhancement)
        log.done(start, "render: %s style, Cloud-Optimised GeoTIFF of %d x %d cells" % (args.style,
                                                                                       *dataset.dimensions[:2]))
        return
    color_by = getattr(args, "color_by", None)
    if color_by is not None:
        try:
            color_by_values(dataset, color_by)  # a missing array fails here, in one line
        except ValueError as error:
            raise UsageError(str(error)) from None  # "color_by:" reads "--color-by:" (cli._command_words)
    drawn = picture(dataset, style=args.style, size=args.size, view=args.view, light=getattr(args, "light", None),
                    background=getattr(args, "background", "white"), color_by=color_by, lambda_=args.lambda_,
                    enhancement=args.enhancement)
    if drawn.shape[2] == 4 and not drawn[..., 3].any():  # a raster's cells are drawn where 3 neighbours hold data
        valid = int(np.count_nonzero(dataset.point_data["relief_valid"]))
        raise UsageError(f"nothing to draw: no cell of the raster has three valid neighbours to be drawn with (it "
                         f"holds {valid:,} valid cell{'s' if valid != 1 else ''})")
    save_picture(drawn, output)
    log.done(start, "render: %s style, %d x %d pixels" % (args.style, drawn.shape[1], drawn.shape[0]))


def _check_products_path(path, inputs=()):
    if Path(path).suffix.lower() not in (".tif", ".tiff"):
        raise UsageError(f"{path}: the products must be a .tif GeoTIFF")
    check_output(path, inputs)


def _write_products(dataset, path, log):
    from pvrelief.raster import write_products

    if not is_image(dataset):
        raise UsageError(f"{path}: GeoTIFF products need a raster or point-cloud input, not a mesh")
    start = log.step()
    write_products(dataset, path)
    log.done(start, f"products: {path}")
    print(f"wrote {path}")


def _check_picture_path(path, inputs=()):
    if Path(path).suffix.lower() not in PICTURE_SUFFIXES:
        raise UsageError(f"{path}: the picture must be a .png, .jpg, .tif or .bmp file")
    check_output(path, inputs)


# -- commands -----------------------------------------------------------------------------------


def _demo(args, log):
    _check_picture_path(args.output)
    from pvrelief import datasets

    start = log.step()
    try:
        tablet = datasets.load_tablet(resolution=args.resolution)
    except ValueError as error:
        raise UsageError(f"--resolution: {error}") from None
    log.done(start, f"sample tablet: {tablet.n_points:,} points")
    args.scales, args.directions, args.relief_scale = params.SCALES, params.DIRECTIONS, None
    args.scale_lengths = params.SCALE_LENGTHS
    args.vertical_scale = params.VERTICAL_SCALE
    tablet = _relief(tablet, args, log)
    _render(tablet, args.output, args, log)
    print(f"wrote {args.output}")


def _render_command(args, log):
    if args.mosaic:  # the point clouds given, one mosaic: one input
        from pvrelief.lidar_stream import SUFFIXES

        for path in args.input:
            if not Path(path).exists():
                raise UsageError(f"{path}: no such file")
            if Path(path).is_file() and Path(path).suffix.lower() not in SUFFIXES:
                raise UsageError(f"{path}: --mosaic grids .las/.laz point clouds (files, or folders of them) as "
                                 f"one mosaic, and this is not a .las/.laz point cloud")
        inputs, several = [args.input[0] if len(args.input) == 1 else list(args.input)], False
        outputs = [_into_folder(args.output, mosaic_picture_name(args.input))]
        files = list(args.input)
    else:
        inputs = files = _expand_inputs(args.input)
        several = len(args.input) > 1 or Path(args.input[0]).is_dir()
        if several and args.products is not None:
            raise UsageError("--products: one input at a time")
        outputs = _picture_outputs(inputs, args.output, several)
    for source, output in zip(inputs, outputs):
        _check_picture_path(output, files)
    if args.products is not None:
        _check_products_path(args.products, files)
    check_distinct(outputs + ([args.products] if args.products is not None else []))  # none replaces another
    args.background = _check_color(args.background)
    if args.light is not None:  # before the analysis, not after it
        try:
            args.light = params.check_light(args.light)
        except ValueError as error:
            raise UsageError(f"--light: {error}") from None
    _warn_of_options_without_effect(args)
    if not several:
        _render_one(inputs[0], outputs[0], args, log)
        return
    from pvrelief._progress import progress

    quiet = Log(True)
    with progress(len(inputs), "render", bar=not log.quiet) as bar:
        for k, (source, output) in enumerate(zip(inputs, outputs), 1):
            start = time.perf_counter()
            _render_one(source, output, args, quiet)
            if not log.quiet:
                _write_line(f"[{k}/{len(inputs)}] {source} -> {output} ({time.perf_counter() - start:.1f} s)")
            bar.update(1)


def _warn_of_options_without_effect(args):
    """Say so when ``--light`` or ``--beta`` changes nothing in the picture of the style chosen."""
    style = STYLES[args.style]
    if args.light is not None and style.reflectance == "litsphere":
        lit = ", ".join(name for name, other in STYLES.items() if other.reflectance == "lambert")
        warnings.warn(f"--light changes nothing in the {args.style} style, whose lit-spheres hold their own light "
                      f"(it lights the {lit} styles)")
    if args.beta != params.BETA and style.normals != "enhanced" and args.products is None:
        warnings.warn(f"--beta changes nothing in the {args.style} style: only the enhanced_normals style draws the "
                      f"turned normal (relief_normal)")


def _write_line(message):
    """A line on stderr that a progress bar on the terminal keeps below it."""
    from tqdm import tqdm

    tqdm.write(message, file=sys.stderr)


def _render_one(source, output, args, log):
    if args.displacement is not None:  # a base mesh and its displacement map, shaded per pixel
        displaced.render_one(source, output, args, log)
        return
    # held in a list, which _relief empties: the scan can go
    dataset = [_read_for_relief(source, args, log, grid=_drawn_without_vtk(source, output, args))]
    if args.products is not None and not is_image(dataset[0]):
        raise UsageError(f"--products: {source} is a mesh; GeoTIFF products need a raster or point cloud")
    color_by = getattr(args, "color_by", None) or ""
    if is_image(dataset[0]) and _top_down(args) and args.backend != "numpy":
        warm_up(lambda: [LITSPHERE_PROGRAM])  # the picture's kernel, built while the analysis runs
    dataset = _relief(dataset, args, log, keep_fits=color_by.partition(":")[0] == "relief_fits")
    _render(dataset, output, args, log)
    print(f"wrote {output}")
    if args.products is not None:
        _write_products(dataset, args.products, log)


def _drawn_without_vtk(source, output, args) -> bool:
    """Whether INPUT is a raster file whose picture is drawn seen from above in a lit-sphere style
    (:mod:`pvrelief.shading.topdown`), analysed band by band on OpenCL: then it is read as a
    :class:`pvrelief.grids.Grid`, and neither PyVista nor VTK is imported (a quarter of the time of a DEM's job)."""
    from pvrelief._opencl import opencl_available

    return (not isinstance(source, list) and reads_height_field(source) and Path(source).is_file()
            and Path(output).suffix.lower() not in (".tif", ".tiff") and args.products is None and _top_down(args)
            and args.backend != "numpy" and opencl_available())


def _top_down(args) -> bool:
    """Whether the picture of a raster is drawn per pixel (:func:`pvrelief.shading.picture.drawn_top_down`)."""
    return drawn_top_down(style=args.style, view=args.view, background=args.background,
                          color_by=getattr(args, "color_by", None) or None)


def _expand_inputs(paths):
    """The input files: each path, or the readable files of each folder (sorted)."""
    from pvrelief.io import readable_suffixes

    readable = None  # (PyVista's table of readers: only for a folder)
    files = []
    for path in map(Path, paths):
        if path.is_dir():
            readable = readable_suffixes() if readable is None else readable
            found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in readable)
            if not found:
                raise UsageError(f"{path}: no mesh or raster files in this folder")
            files += [str(p) for p in found]
        elif not path.exists():
            raise UsageError(f"{path}: no such file")
        else:
            files.append(str(path))
    return files


def _picture_outputs(inputs, output, several):
    """One picture path per input; two inputs never write the same picture."""
    if not several:
        return [_into_folder(output, default_picture_name(inputs[0]))]
    folder = Path(output or ".")
    if output is not None and not folder.is_dir():
        raise UsageError(f"{output}: with several inputs, -o names an existing folder")
    outputs = [str(folder / default_picture_name(source)) for source in inputs]
    seen = {}
    for source, out in zip(inputs, outputs):
        if out in seen:
            raise UsageError(f"{seen[out]} and {source} would both write {out}: render them into different folders")
        seen[out] = source
    return outputs


def _into_folder(output, name) -> str:
    """The picture's path: ``output``, ``name`` in the folder ``output`` names, or ``name`` without it."""
    if output is None:
        return name
    return str(Path(output) / name) if Path(output).is_dir() else output


def mosaic_picture_name(inputs) -> str:
    """``tiles-relief.png`` for a folder ``tiles``; ``first-mosaic-relief.png`` for files ``first.laz ...``."""
    first = Path(inputs[0])
    if len(inputs) == 1:
        return f"{first.name if first.is_dir() else first.stem}-relief.png"
    return f"{first.stem}-mosaic-relief.png"


def default_picture_name(source) -> str:
    """``scan-relief.png`` for ``scan.ply``; ``scan-tif-relief.png`` when a ``scan.npy`` (any other
    readable file of the same name) lies beside it, so that the two never overwrite each other."""
    path = Path(source)
    twins = [p for p in path.parent.glob(path.stem + ".*") if p.is_file() and p.stem == path.stem and p != path]
    if twins:
        return f"{path.stem}-{path.suffix.lstrip('.').lower()}-relief.png"
    return f"{path.stem}-relief.png"


def _check_color(text):
    """``--background``: a colour name, #rrggbb or r,g,b in [0, 1] (pvrelief.shading.styles.check_color)."""
    if text == "white":  # the default: no need to load PyVista's plotting (and matplotlib) to check it
        return text
    value = text
    if "," in text:
        try:
            value = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise UsageError(f"--background: expected a colour name, #rrggbb or r,g,b, got {text!r}") from None
    try:
        return check_color(value, "--background")
    except (ValueError, TypeError) as error:
        raise UsageError(str(error)) from None


def _analyze_command(args, log):
    if args.displacement is not None:  # a base mesh and its displacement map: texture maps
        if len(args.input) != 1:
            raise UsageError("--displacement: one base mesh at a time")
        args.input = args.input[0]
        displaced.analyze(args, log)
        return
    suffix = Path(args.output).suffix.lower()
    if suffix not in (".vtp", ".vti", ".tif", ".tiff", ".ply", ".glb"):
        raise UsageError(f"{args.output}: the output must be a .vtp (mesh), .vti or .tif (height field), .ply or "
                         f".glb file")
    check_output(args.output, args.input)
    source = _one_input(args.input)
    name = " ".join(args.input)
    # A raster is known by its suffix: complain before reading it.
    raster = isinstance(source, list) or Path(source).is_dir() or reads_height_field(source)
    if raster and suffix == ".vtp":
        raise UsageError(f"{args.output}: {name} is a raster (a height field), save it as .vti or .tif")
    dataset = _read_for_relief(source, args, log)
    grid = is_image(dataset)
    if suffix not in (".ply", ".glb") and grid == (suffix == ".vtp"):
        kind, expected = ("a height field", ".vti or .tif") if grid else ("a mesh", ".vtp")
        raise UsageError(f"{args.output}: {name} is {kind}, save it as {expected}")
    scan = dataset
    dataset = _relief(dataset, args, log, keep_fits=args.fits)
    if suffix in (".tif", ".tiff"):
        _write_products(dataset, args.output, log)
        return
    start = log.step()
    if suffix == ".ply":
        from pvrelief.export import save_ply

        save_ply(dataset, args.output, style=args.style, view=args.view)
    elif suffix == ".glb":
        from pvrelief.gltf import save_glb

        arrays = None if args.arrays is None else [] if args.arrays == ["none"] else args.arrays
        try:
            save_glb(dataset, args.output, style=args.style, view=args.view, encoding=args.encoding, arrays=arrays)
        except ValueError as error:
            raise UsageError(f"--{error}") from None
        except ImportError as error:
            raise UsageError(f"--encoding draco: {error}") from None
    else:
        from pvrelief.export import save_vtk, saved_data

        save_vtk(saved_data(dataset, geometry=args.geometry, fits=args.fits, scan=scan), args.output)
    log.done(start, f"save {args.output}")
    print(f"wrote {args.output}")


def _view_command(args, log):
    if not Path(args.input).exists():
        raise UsageError(f"{args.input}: no such file")
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be between 0 and 65535, got {args.port}")
    try:
        from pvrelief import viewer
    except ImportError as error:
        raise UsageError(f"the viewer is not available ({error}); install pvrelief with its viewer extra") from None
    viewer.serve(args.input, host=args.host, port=args.port, vertical_scale=args.vertical_scale)
    # SIGINT and SIGTERM end the program in interrupt's handlers; a server stopped otherwise ends it as interrupted
    raise KeyboardInterrupt


COMMANDS = {"demo": _demo, "render": _render_command, "analyze": _analyze_command, "view": _view_command}
