"""A scan that arrives as points: meshed on reading, then analysed and shaded as any scan.

    python examples/point_cloud.py [CLOUD.ply|.xyz|.xyzn|.e57|.pts] [--method poisson|ball-pivoting]

With a file, it reads the cloud with ``pvrelief.read`` (meshed by Open3D,
normals estimated where the file has none) and writes ``point_cloud.png``.

With no argument it makes a cloud of the built-in tablet as a scanner would:
points drawn over its surface, without normals, written as
``tablet-points.xyz``. It reads that file back, meshes it, and writes
``point_cloud.png``: the tablet's own mesh (left) and the mesh of its points
(right), both at the defaults. It also prints how far the points' memberships
are from the mesh's (mean absolute difference, at the cloud's points).

Needs the ``points`` extra: ``pip install "pvrelief[points]"``. Set
``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run on a coarse tablet (the tests do).
"""

import argparse
import os

import numpy as np

import pvrelief
from pvrelief.points import sample_surface, values_at
from pvrelief.shading.picture import picture, save_picture

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"


def relief_of(mesh):
    """Decompose, analyse and combine at the defaults."""
    return pvrelief.workflow.relief(mesh, keep_fits=False)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cloud", nargs="?", help="a point cloud file (default: the tablet, sampled)")
    parser.add_argument("--method", default="poisson", choices=("poisson", "ball-pivoting"))
    args = parser.parse_args()

    if args.cloud is not None:
        scan = relief_of(pvrelief.read(args.cloud, mesh_from_points=args.method))
        save_picture(picture(scan, size=(800, 600)), "point_cloud.png")
        print(f"{args.cloud}: meshed into {scan.n_points:,} points; wrote point_cloud.png")
        return

    tablet = pvrelief.datasets.load_tablet(resolution=(128, 64) if SMALL else (256, 128), detailed=True)
    tablet = tablet.triangulate()
    # A scanner's cloud: four points per vertex of the mesh, drawn over its area; the normals are not kept.
    points, _ = sample_surface(tablet, 4 * tablet.n_points, np.asarray(tablet.point_normals))
    np.savetxt("tablet-points.xyz", points, fmt="%.6f")
    meshed = pvrelief.read("tablet-points.xyz", mesh_from_points=args.method)

    original, from_points = relief_of(tablet), relief_of(meshed)
    difference = np.abs(values_at(original, points, "relief_membership")
                        - values_at(from_points, points, "relief_membership")).mean()
    print(f"tablet: {tablet.n_points:,} vertices; cloud: {len(points):,} points meshed ({args.method}) into "
          f"{meshed.n_points:,} vertices; memberships {difference:.3f} from the mesh's (mean absolute)")

    size = (400, 300) if SMALL else (800, 600)
    left = picture(original, size=size, view="+z")
    right = picture(from_points, size=size, view="+z")
    save_picture(np.concatenate([left[..., :3], right[..., :3]], axis=1), "point_cloud.png")
    print("wrote tablet-points.xyz and point_cloud.png (left: the mesh, right: its points meshed)")


if __name__ == "__main__":
    main()
