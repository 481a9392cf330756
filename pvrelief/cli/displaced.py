"""``--displacement``: ``render`` and ``analyze`` of a base mesh with a displacement map, analysed per texel."""

from __future__ import annotations

import argparse
from pathlib import Path

from pvrelief.cli.options import UsageError, check_output, given, parameters


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def add_displacement_options(parser):
    """``--displacement``, ``--strength`` and ``--midlevel`` (Blender's Displace modifier)."""
    group = parser.add_argument_group("displacement map (a base mesh with texture coordinates)")
    group.add_argument("--displacement", default=None, metavar="IMAGE",
                       help="the displacement map of INPUT, a base mesh with texture coordinates (.obj, ...): an 8- "
                       "or 16-bit grey .png, a .tif or an OpenEXR .exr; the relief is analysed per texel and shaded "
                       "per pixel through the texture")
    group.add_argument("--strength", type=_finite, default=1.0, metavar="S",
                       help="with --displacement: the displacement (value - midlevel) * S along the normal, in the "
                       "mesh's unit, as Blender's Displace modifier (default: %(default)s)")
    group.add_argument("--midlevel", type=_finite, default=0.5, metavar="M",
                       help="with --displacement: the value of no displacement, in [0, 1] for an 8- or 16-bit image "
                       "(default: %(default)s)")
    return group


def _relief(source, args, log):
    from pvrelief.displacement import analyze_texels
    from pvrelief.io import read_textured_mesh

    if given(args, "relief_scale"):
        raise UsageError("--relief-scale: a displacement map's heights are the relief already")
    if not Path(source).exists():
        raise UsageError(f"{source}: no such file")
    start = log.step()
    try:
        base = read_textured_mesh(source)
    except ValueError as error:
        raise UsageError(str(error)) from None
    log.done(start, f"read {source}: base mesh, {base.n_points:,} points")
    analysis, combination = parameters(args)
    start = log.step(f"analyze: per texel of {args.displacement}")
    try:
        relief = analyze_texels(base, args.displacement, strength=args.strength, midlevel=args.midlevel,
                                analysis=analysis, combination=combination, backend=args.backend,
                                progress_bar=not log.quiet)
    except (ValueError, TypeError) as error:
        raise UsageError(str(error)) from None
    rows, cols = (int(v) for v in relief.field_data["relief_texels_shape"])
    k, points = (int(v) for v in relief.field_data["relief_texels_lattice"])
    log.done(start, f"analyze: {cols} x {rows} texels, a dense mesh of {points:,} points")
    return relief


def render_one(source, output, args, log):
    """``pvrelief render BASE --displacement IMAGE``: the base shaded per pixel through the texture maps."""
    from pvrelief.shading.picture import picture, save_picture

    if args.products is not None:
        raise UsageError("--products: GeoTIFF products need a raster; with --displacement, write the texture maps "
                         "with pvrelief analyze BASE --displacement IMAGE -o FOLDER")
    if getattr(args, "color_by", None) is not None:
        raise UsageError("--color-by: with --displacement the arrays are texture maps; write them with "
                         "pvrelief analyze BASE --displacement IMAGE -o FOLDER")
    relief = _relief(source, args, log)
    start = log.step()
    drawn = picture(relief, style=args.style, size=args.size, view=args.view, light=getattr(args, "light", None),
                    background=getattr(args, "background", "white"), lambda_=args.lambda_,
                    enhancement=args.enhancement)
    save_picture(drawn, output)
    log.done(start, "render: %s style per pixel, %d x %d pixels" % (args.style, drawn.shape[1], drawn.shape[0]))
    print(f"wrote {output}")


def analyze(args, log):
    """``pvrelief analyze BASE --displacement IMAGE -o OUT``: ``.glb``, ``.obj``, ``.vtp`` or a folder of PNG maps."""
    from pvrelief.displacement import export
    from pvrelief.export import save_vtk

    output = Path(args.output)
    suffix = output.suffix.lower()
    if suffix not in (".glb", ".obj", ".vtp", ""):
        raise UsageError(f"{args.output}: with --displacement, the output is a .glb or .obj (the base with its "
                         f"texture maps), a .vtp, or a folder for the maps as PNG images")
    if suffix:
        check_output(args.output, [args.input, args.displacement])
    elif output.exists() and not output.is_dir():
        raise UsageError(f"{args.output}: is a file; name a folder for the texture maps")
    relief = _relief(args.input, args, log)
    start = log.step()
    options = {"style": args.style, "view": args.view}
    if suffix == ".glb":
        export.save_textured_glb(relief, output, **options)
        written = [str(output)]
    elif suffix == ".obj":
        written = list(export.save_textured_obj(relief, output, **options).values())
    elif suffix == ".vtp":
        save_vtk(relief, output)
        written = [str(output)]
    else:
        written = list(export.save_texture_maps(relief, output, prefix=Path(args.input).stem, **options).values())
    log.done(start, f"save {args.output}")
    for path in written:
        print(f"wrote {path}")
