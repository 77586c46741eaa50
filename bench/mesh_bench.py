"""TSDF fusion benchmark: glc_slam.evaluation.tsdf_volume (each frame visits only the sub-grid
it can update) against the plain fusion over every voxel (glc_slam.evaluation.tsdf_reference)
on the same frames of the synthetic room, in the same process; then the mesh of both
(surface_of_volume) and its accuracy / precision against the scene's ground-truth mesh.
Not a test.

    python bench/mesh_bench.py [--voxel-size 0.02] [--frames 20] [--width 160 --height 120]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from glc_slam import datasets
from glc_slam.evaluation import mesh_metrics, tsdf_volume
from glc_slam.evaluation.mesh import surface_of_volume
from glc_slam.evaluation.tsdf_reference import reference_tsdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voxel-size", type=float, default=0.02)
    parser.add_argument("--frames", type=int, default=20, help="every other frame of 2x this")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    args = parser.parse_args()
    seq = datasets.Synthetic(
        seed=0, width=args.width, height=args.height, num_frames=2 * args.frames
    )
    frames = [seq[i] for i in range(0, 2 * args.frames, 2)]
    poses = [f.world_from_cam for f in frames]
    gt = seq.mesh()

    start = time.perf_counter()
    tsdf, weight, lo = tsdf_volume(frames, poses, voxel_size=args.voxel_size)
    seconds = time.perf_counter() - start
    start = time.perf_counter()
    ref_tsdf, ref_weight = reference_tsdf(frames, poses, args.voxel_size, lo, tsdf.shape)
    ref_seconds = time.perf_counter() - start
    differ = int(((weight != ref_weight) | (np.abs(tsdf - ref_tsdf) > 1e-4)).sum())
    print(
        f"{len(frames)} frames at {args.width}x{args.height}, grid {list(tsdf.shape)} "
        f"({tsdf.size / 1e6:.1f} M voxels of {args.voxel_size} m), "
        f"{int((ref_weight > 0).sum())} observed; voxels that differ: {differ}"
    )
    print("| fusion | seconds | ratio | mesh accuracy cm | precision at 3 cm | faces |")
    print("|---|---|---|---|---|---|")
    for name, (t, w, s) in (
        ("full grid (reference)", (ref_tsdf, ref_weight, ref_seconds)),
        ("tsdf_volume", (tsdf, weight, seconds)),
    ):
        vertices, faces = surface_of_volume(t, w, args.voxel_size, lo)
        m = mesh_metrics(vertices, faces, *gt, threshold=0.03, samples=100_000)
        print(
            f"| {name} | {s:.2f} | {s / ref_seconds:.3f} | {100 * m['accuracy']:.2f} | "
            f"{m['precision']:.3f} | {len(faces)} |"
        )


if __name__ == "__main__":
    main()
