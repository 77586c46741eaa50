"""Cost of the mesh metrics' two new steps on a run's mesh: culling the ground-truth mesh to
the ground-truth views, and the mesh depth L1 over random views. Not a test.

    .venv/bin/python bench/mesh_depth_bench.py RUN_DIR [--views 1000]

RUN_DIR: a run of the synthetic scene (its config.yaml's data section opens the scene)."""

from __future__ import annotations

import argparse
import time

from glc_slam.app.run import open_sequence
from glc_slam.config import SystemConfig
from glc_slam.evaluation import mesh_depth_l1
from glc_slam.evaluation.mesh_depth import cull_to_views
from glc_slam.io.mesh import read_mesh_ply


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--views", type=int, default=1000)
    args = parser.parse_args()
    config = SystemConfig.from_yaml(f"{args.run_dir}/config.yaml")
    sequence = open_sequence(config)
    vertices, faces = read_mesh_ply(f"{args.run_dir}/mesh.ply")
    gt_vertices, gt_faces = sequence.mesh()
    intrinsics = sequence[0].intrinsics
    start = time.perf_counter()
    seen = cull_to_views(
        gt_vertices,
        gt_faces,
        sequence.ground_truth(),
        intrinsics.K,
        intrinsics.width,
        intrinsics.height,
    )
    culling = time.perf_counter() - start
    start = time.perf_counter()
    result = mesh_depth_l1(vertices, faces, gt_vertices, seen, views=args.views)
    depth = time.perf_counter() - start
    print(f"mesh {len(faces)} faces; ground truth {len(seen)} of {len(gt_faces)} faces seen")
    print(
        f"culling {culling:.2f} s over {len(sequence)} views at "
        f"{intrinsics.width}x{intrinsics.height}"
    )
    print(
        f"mesh depth L1 {result['depth_l1'] * 100:.2f} cm over {result['views']} views "
        f"(coverage {result['coverage']:.2f}): {depth:.1f} s"
    )


if __name__ == "__main__":
    main()
