"""Run the legibility suite: every method on every case, each at its best setting, scored by held-out AUC.

Usage::

    python benchmarks/legibility/run.py --bench-data ../shared/bench-data [--split tune|held-out|all]
        [--cases NAME ...] [--size 256|512] [--seed 0] [--out DIR] [--render-options "OPTIONS" ...]
        [--methods SUBSTRING ...]

Methods:

- ``pvrelief default``: ``python -m pvrelief render CASE`` with every default, as a user runs it
  (a height field as an ``.npz``, resampled onto the grid through its footprint, as
  bench_legibility does; a scan as a ``.ply`` with ``--view`` and ``--size`` fixed, so that its
  camera is the case's); ``pvrelief render K``: the same with each ``--render-options`` set;
- height fields: RVT (optional ``rvt-py``) openness positive and negative as one two-channel
  picture and each alone, sky-view factor, SLRM, MSRM, local dominance, the three-direction
  hillshade; VTK plain and SSAO; all from straight above, one pixel per cell;
- scans: VTK plain and SSAO, PyVista's mean and Gaussian curvature as colour maps, with the case's
  front camera.

Every competitor's scale is tried at 0.5, 1, 2, 4 and 8 feature widths (colour maps: at three
clipping percentiles) and the best is reported, an upper bound for it; pvrelief's default is one
setting. The score is ``bench_legibility.legibility_auc`` against the case's mask; on earthworks
also against the convex and the concave masks alone (the other kind's pixels made like the rest).
Scan pictures are scored on the object only: the background's pixels are given values drawn from
the object's non-feature pixels, so that they neither help nor hinder.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import bench_legibility as bench  # noqa: E402
import cases as suite  # noqa: E402

TRIED = (0.5, 1.0, 2.0, 4.0, 8.0)
CLIPS = (90.0, 98.0, 99.5)


# -- scoring ---------------------------------------------------------------------------------------


def neutralised(picture, hide, like, seed=0):
    """``picture`` with the pixels of ``hide`` given values drawn from the pixels of ``like``."""
    values = bench._finite(picture).copy()
    rng = np.random.default_rng(seed)
    source = values[like]
    values[hide] = source[rng.integers(len(source), size=int(hide.sum()))]
    return values


def scores(picture, case, mask, valid=None):
    """``{"all": AUC, "convex": ..., "concave": ...}`` of ``picture`` (``valid``: the object's pixels)."""
    values = bench._finite(picture)
    if valid is not None:
        values = neutralised(values, ~valid, valid & ~mask)
    result = {"all": bench.legibility_auc(values, mask)}
    if case.convex is not None:
        rest = ~case.convex & ~case.concave
        result["convex"] = bench.legibility_auc(neutralised(values, case.concave, rest, 1), case.convex)
        result["concave"] = bench.legibility_auc(neutralised(values, case.convex, rest, 2), case.concave)
    return result


# -- height fields ---------------------------------------------------------------------------------


def rvt_pictures(case):
    """RVT's pictures of the case's raster at the tried scales, ``{method: [(setting, picture)]}``; None without RVT."""
    try:
        import rvt.vis
    except ImportError:
        return None
    height, spacing, unit = case.height, case.spacing, case.unit
    out = {}

    def add(name, setting, picture):
        out.setdefault(name, []).append((setting, picture))

    for k in TRIED:
        length = k * case.feature_width
        cells = max(int(round(length / spacing)), 2)
        setting = f"radius {cells * spacing:.3g} {unit}"
        plus = rvt.vis.sky_view_factor(height, spacing, compute_svf=True, compute_opns=True, svf_n_dir=16,
                                       svf_r_max=cells)
        minus = rvt.vis.sky_view_factor(-height, spacing, compute_svf=False, compute_opns=True, svf_n_dir=16,
                                        svf_r_max=cells)
        add("RVT openness 2-channel", setting, np.stack([plus["opns"], minus["opns"]], axis=-1))
        add("RVT openness +", setting, plus["opns"])
        add("RVT openness -", setting, minus["opns"])
        add("RVT sky-view factor", setting, plus["svf"])
        slrm_cells = min(max(cells, 10), 50)  # RVT takes 10 to 50 cells
        slrm_setting = f"radius {slrm_cells * spacing:.3g} {unit}"
        if slrm_setting not in [s for s, _ in out.get("RVT SLRM", [])]:
            add("RVT SLRM", slrm_setting, rvt.vis.slrm(height, radius_cell=slrm_cells))
        if length > 2 * spacing:
            add("RVT MSRM", f"features {spacing:.3g} to {length:.3g} {unit}",
                rvt.vis.msrm(height, spacing, feature_min=spacing, feature_max=length, scaling_factor=2))
        low = max(cells // 2, 1)
        observer = 4 * case.feature_depth
        add("RVT local dominance", f"radii {low * spacing:.3g}-{cells * spacing:.3g} {unit}, observer {observer:g}",
            rvt.vis.local_dominance(height, min_rad=low, max_rad=max(cells, low + 1), observer_height=observer))
    bands = [rvt.vis.hillshade(height, spacing, spacing, sun_azimuth=a, sun_elevation=bench.HILLSHADE_ELEVATION)
             for a in bench.HILLSHADE_AZIMUTHS]
    add("RVT multi-hillshade", "azimuths 315, 22.5, 90 as RGB", np.stack(bands, axis=-1))
    return out


def vtk_height_pictures(case, path):
    """VTK's smooth shading of the height field from above, plain and with SSAO at the tried radii."""
    import pvrelief
    from pvrelief import params

    dataset = pvrelief.read(path)
    surface = dataset.warp_by_scalar("relief_height").extract_surface(algorithm="dataset_surface")
    surface = surface.compute_normals(cell_normals=False, split_vertices=False)
    shape = case.height.shape
    z_range = (float(case.height.min()), float(case.height.max()))
    out = {}
    for name, radius in [("VTK plain", None)] + [("VTK SSAO", k * case.feature_width) for k in TRIED]:
        plotter = bench._plotter(shape)
        try:
            plotter.add_mesh(surface, color=params.BASE_COLOR, smooth_shading=True)
            bench._top_view(plotter, shape, case.spacing, z_range)
            if radius is not None:
                plotter.enable_ssao(radius=radius, bias=0.0125 * case.feature_depth, kernel_size=64, blur=True)
            picture = plotter.screenshot(return_img=True)
        finally:
            plotter.close()
        out.setdefault(name, []).append(("" if radius is None else f"radius {radius:g} {case.unit}", picture))
    return out


def height_field_methods(case, work, render_options):
    path = work / f"{case.name}.npz"
    np.savez(path, elevation=case.height, dx=case.spacing, dy=case.spacing)
    methods = {}
    picture, _, _ = bench.cli_picture(path, work / f"{case.name}_pvrelief_default_cli.png", case.height.shape)
    methods["pvrelief default"] = [("defaults", picture)]
    for k, options in enumerate(render_options, start=1):
        picture, _, _ = bench.cli_picture(path, work / f"{case.name}_pvrelief_render_{k}_cli.png",
                                          case.height.shape, shlex.split(options))
        methods[f"pvrelief render {k}"] = [(options, picture)]
    methods.update(vtk_height_pictures(case, path))
    rvt = rvt_pictures(case)
    if rvt is None:
        print("  RVT is missing (pip install --no-deps rvt-py): its methods are not scored")
    else:
        methods.update(rvt)
    return methods, None, case.mask


# -- scans -----------------------------------------------------------------------------------------


def scan_camera(case):
    """The case's front camera, as ``pvrelief render --view V --size W H`` frames the scan."""
    from pvrelief.shading.camera import frame, view_vectors

    side, up = view_vectors(case.camera["view"], case.mesh)
    camera, size = frame(case.mesh.points, side, up, case.camera["size"])
    return camera, size


def _scan_plotter(case, background="white"):
    import pyvista as pv

    from pvrelief.shading.camera import apply_camera

    camera, size = scan_camera(case)
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    plotter.background_color = background

    def aim():
        apply_camera(plotter, camera)

    return plotter, aim


def scan_masks(case):
    """(feature mask, object mask) of the case's front picture, drawn with the case's camera, unlit."""
    plotter, aim = _scan_plotter(case, "black")
    try:
        plotter.add_mesh(case.mesh, scalars="feature", cmap="gray", clim=[0.0, 1.0], lighting=False,
                         show_scalar_bar=False)
        aim()
        feature = plotter.screenshot(return_img=True)[..., 0] / 255.0
    finally:
        plotter.close()
    plotter, aim = _scan_plotter(case, "black")
    try:
        plotter.add_mesh(case.mesh, color="white", lighting=False)
        aim()
        inside = plotter.screenshot(return_img=True)[..., 0] > 127
    finally:
        plotter.close()
    return (feature > 0.3) & inside, inside


def scan_methods(case, work, render_options):
    import pyvista as pv

    from pvrelief import params

    path = work / f"{case.name}.ply"
    case.mesh.save(path)
    mask, inside = scan_masks(case)
    methods = {}
    view, (width, height) = case.camera["view"], case.camera["size"]
    for k, options in [(0, "")] + list(enumerate(render_options, start=1)):
        name = "pvrelief default" if k == 0 else f"pvrelief render {k}"
        out = work / f"{case.name}_{name.replace(' ', '_')}_cli.png"
        command = [sys.executable, "-m", "pvrelief", "render", str(path), "-o", str(out), "-q", f"--view={view}",
                   "--size", str(width), str(height), *shlex.split(options)]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        import skimage.io

        picture = skimage.io.imread(out)[..., :3]
        if picture.shape[:2] != mask.shape:
            raise RuntimeError(f"the CLI's picture is {picture.shape[:2]}, the mask {mask.shape}")
        methods[name] = [("defaults" if k == 0 else options, picture)]
    # The CLI's object against the mask's: the same camera, or the scores mean nothing.
    cli = methods["pvrelief default"][0][1]
    drawn = np.any(cli != cli[0, 0], axis=2)
    overlap = (drawn & inside).sum() / max((drawn | inside).sum(), 1)
    print(f"  alignment: the CLI's object and the mask's overlap {overlap:.3f} (intersection over union)")
    surface = case.mesh.compute_normals(cell_normals=False, split_vertices=False, auto_orient_normals=True)
    for name, radius in [("VTK plain", None)] + [("VTK SSAO", k * case.feature_width) for k in TRIED]:
        plotter, aim = _scan_plotter(case)
        try:
            plotter.add_mesh(surface, color=params.BASE_COLOR, smooth_shading=True)
            aim()
            if radius is not None:
                plotter.enable_ssao(radius=radius, bias=0.0125 * case.feature_depth, kernel_size=64, blur=True)
            picture = plotter.screenshot(return_img=True)
        finally:
            plotter.close()
        methods.setdefault(name, []).append(("" if radius is None else f"radius {radius:.3g}", picture))
    for kind in ("mean", "gaussian"):
        values = np.asarray(surface.curvature(kind), dtype=np.float64)
        mesh = pv.PolyData(surface.points, faces=surface.faces)
        mesh.point_data["curvature"] = values
        for clip in CLIPS:
            limit = float(np.percentile(np.abs(values), clip))
            plotter, aim = _scan_plotter(case)
            try:
                plotter.add_mesh(mesh, scalars="curvature", cmap="coolwarm", clim=[-limit, limit],
                                 show_scalar_bar=False, smooth_shading=True)
                aim()
                picture = plotter.screenshot(return_img=True)
            finally:
                plotter.close()
            methods.setdefault(f"PyVista {kind} curvature", []).append((f"clipped at |c| {clip:g}th pct", picture))
    return methods, inside, mask


# -- the run ---------------------------------------------------------------------------------------


def run_case(case, work, render_options, only=None):
    start = time.perf_counter()
    if case.mesh is not None:
        methods, inside, mask = scan_methods(case, work, render_options)
    else:
        methods, inside, mask = height_field_methods(case, work, render_options)
    if only:
        methods = {name: options for name, options in methods.items()
                   if name.startswith("pvrelief") or any(word.lower() in name.lower() for word in only)}
    rows = []
    for name, options in methods.items():
        tried = [(setting, picture, scores(picture, case, mask, inside)) for setting, picture in options]
        setting, picture, score = max(tried, key=lambda t: t[2]["all"])
        rows.append({"method": name, "setting": setting, "picture": picture, "score": score,
                     "tried": [(s, sc["all"]) for s, _, sc in tried]})
    return rows, mask, inside, time.perf_counter() - start


def _shown(picture):
    """A picture for a person: two channels (openness + and -) as red and cyan."""
    values = np.asarray(picture)
    if values.ndim == 3 and values.shape[2] == 2:
        return np.concatenate([values, values[..., 1:]], axis=2)
    return values


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bench-data", default=None, metavar="DIR",
                        help="folder of TM1_564_146.npy, jacksboro_fault_dem.npz, igea.ply, nefertiti.obj "
                        "(without it, only the synthetic cases run)")
    parser.add_argument("--cases", nargs="+", default=None, metavar="NAME", help=f"of {list(suite.CASES)}")
    parser.add_argument("--split", choices=("tune", "held-out", "all"), default="all")
    parser.add_argument("--size", type=int, default=256,
                        help="256: the small variants (DEM windows of 256 cells, coarse inscriptions, scan "
                        "pictures 600 px high); 512: the full ones")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, metavar="DIR", help="write each case's pictures and contact sheet")
    parser.add_argument("--render-options", action="append", default=[], metavar="OPTIONS",
                        help="also score 'pvrelief render CASE OPTIONS' (repeat for more)")
    parser.add_argument("--methods", nargs="+", default=None, metavar="WORD",
                        help="score only the competitors whose name holds one of these words (pvrelief always)")
    args = parser.parse_args(argv)
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    names = suite.select(args.cases, args.split)
    if args.bench_data is None:
        skipped = [name for name in names if suite.CASES[name][2]]
        if skipped:
            print(f"no --bench-data: skipping {skipped}")
        names = [name for name in names if not suite.CASES[name][2]]
    table = []
    total = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        for name in names:
            case = suite.make(name, seed=args.seed, size=args.size, bench_data=args.bench_data)
            work = Path(args.out) / name if args.out else Path(scratch)
            work.mkdir(parents=True, exist_ok=True)
            print(f"{name} ({case.split}): {case.description}")
            rows, mask, inside, seconds = run_case(case, work, args.render_options, args.methods)
            print(f"  {len(rows)} methods in {seconds:.0f} s; mask {mask.mean():.1%} of the picture")
            for row in rows:
                table.append((case, row))
            if args.out:
                best = {row["method"]: row for row in rows}
                titles = {m: f"{m}: {r['score']['all']:.3f}" + (f"\n{r['setting']}" if r["setting"] not in
                                                                   ("", "defaults") else "") for m, r in best.items()}
                # the sheet's backdrop: the heights, or a scan's plain picture (pvrelief's when --methods drops it)
                plain = best.get("VTK plain", best["pvrelief default"])
                shown = case.height if case.height is not None else plain["picture"]
                bench.save_pictures(work, {m: _shown(r["picture"]) for m, r in best.items()}, titles, shown, mask)
    earthworks = any(case.convex is not None for case, _ in table)
    print(f"\n{'case':<22} {'split':<8} {'method':<24} {'AUC':>6}" + ("  convex concave" if earthworks else "")
          + "  best setting")
    for case, row in table:
        score = row["score"]
        extra = f"  {score['convex']:6.3f} {score['concave']:7.3f}" if "convex" in score else (
            "  " + " " * 14 if earthworks else "")
        print(f"{case.name:<22} {case.split:<8} {row['method']:<24} {score['all']:6.3f}{extra}  {row['setting']}")
    for split in ("tune", "held-out"):
        chosen = [(case, row) for case, row in table if case.split == split]
        if not chosen:
            continue
        means = {}
        for case, row in chosen:
            means.setdefault(row["method"], []).append(row["score"]["all"])
        count = len({case.name for case, _ in chosen})
        print(f"\n{split}: mean AUC over {count} cases (methods on every case)")
        for method in sorted(means, key=lambda m: -np.mean(means[m])):
            if len(means[method]) == count:
                print(f"  {method:<24} {np.mean(means[method]):6.3f}")
        wins = sum(max(chosen_rows, key=lambda r: r["score"]["all"])["method"] == "pvrelief default"
                   for chosen_rows in [[row for c, row in chosen if c.name == n] for n in
                                       dict.fromkeys(c.name for c, _ in chosen)])
        print(f"  pvrelief default is best on {wins} of {count}")
    print("\nsettings tried:")
    for case, row in table:
        if len(row["tried"]) > 1:
            print(f"  {case.name} / {row['method']}: " + ", ".join(f"{s} {v:.3f}" for s, v in row["tried"]))
    print(f"\ntotal: {time.perf_counter() - total:.0f} s")


if __name__ == "__main__":
    main()
