"""Mesh scans sampled as point clouds and compare their relief with the mesh's: quality, time and memory.

Usage::

    python benchmarks/bench_points.py MESH [MESH ...] [--methods ball-pivoting poisson] [--seed 0]

For each mesh (e.g. igea.ply, nefertiti.obj) and method, the mesh is sampled
as a scanner would measure it: as many points as it has vertices, uniformly
over its area, with the mesh's normals interpolated ("file") or none
("estimated"). :func:`pvrelief.points.mesh_from_points` meshes the cloud;
both the mesh and the meshed cloud are analysed with the defaults (at the
mesh's own sample spacing, so that both see features of the same lengths),
and the memberships of the meshed cloud, interpolated at the closest points
of its surface to the mesh's vertices, are compared with the mesh's: once with
the meshed cloud's own automatic vertical scale and feature filter, once with
the mesh's (the same analysis of another surface). Prints, per case, the
meshing time, the growth of the process's peak memory during the meshing, the
vertex count and open edges, and the mean absolute differences of the
memberships.
"""

from __future__ import annotations

import argparse
import resource
import time
import warnings

import numpy as np

import pvrelief
from pvrelief.points import METHODS, mesh_from_points, sample_surface, values_at


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("meshes", nargs="+")
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    for path in args.meshes:
        mesh = pvrelief.read(path)
        reference = pvrelief.workflow.relief(mesh, keep_fits=False)
        spacing = float(reference.field_data["relief_spacing"][0])
        field = reference.field_data
        same = {"vertical_scale": float(field["relief_vertical_scale"][0])}
        if "relief_feature_filter" in field:
            same["feature_filter"] = tuple(float(v) for v in np.ravel(field["relief_feature_filter"]))
        cloud, normals = sample_surface(mesh, mesh.n_points, reference["relief_detail_normal"], seed=args.seed)
        for method in args.methods:
            for given in (True, False):
                before = peak_mb()
                start = time.perf_counter()
                meshed = mesh_from_points(cloud, normals if given else None, method=method)
                seconds = time.perf_counter() - start
                grown = peak_mb() - before
                differences = []
                for options in ({}, same):
                    relief = pvrelief.workflow.relief(meshed, spacing=spacing, keep_fits=False, **options)
                    differences.append(np.abs(values_at(relief, np.asarray(mesh.points), "relief_membership")
                                              - reference["relief_membership"]).mean())
                print(f"{path}: {len(cloud):,} points, {method}, normals {'file' if given else 'estimated'}: "
                      f"{seconds:.2f} s, peak memory +{grown:.0f} MB (process {peak_mb():.0f} MB), "
                      f"{meshed.n_points:,} vertices, open edges {meshed.n_open_edges:,}; "
                      f"memberships vs the mesh, mean absolute: {differences[0]:.4f} (its own automatic vertical "
                      f"scale and feature filter), {differences[1]:.4f} (the mesh's)", flush=True)


if __name__ == "__main__":
    main()
