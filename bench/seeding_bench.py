"""Seeding cost per keyframe: glc_slam.slam.mapping.seed_gaussians on Replica frames at their
native 1200x680 (or any dataset folder glc_slam.datasets.open reads), as SLAM calls it: the
first keyframe seeds an empty submap with seeding.first_points candidates, each later one
seeds points_per_keyframe candidates where the submap's render (CPU rasterizer, not timed)
leaves a gap. Poses are the ground truth, so the map does not depend on tracking. Prints one
Markdown row per keyframe (median milliseconds over the repeats) and the Gaussians added;
then the first keyframe's candidate draw alone (the partial shuffle against a full
torch.randperm), and the neighbourhood fit alone on the covariances seeding produced in one pass:
glc_slam.ops.sym3_eigen against np.linalg.eigh, their times and how far the Gaussian
covariances V diag(lambda) V^T they give differ. Not a test.

    python bench/seeding_bench.py PATH/replica_room0_first20 [--keyframes 0,5,10,15] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from glc_slam import datasets
from glc_slam.config import SeedingConfig
from glc_slam.ops.render import rasterize
from glc_slam.slam import mapping
from glc_slam.slam.gaussians import Submap
from glc_slam.slam.mapping import seed_gaussians


def seed_sequence(frames, config: SeedingConfig) -> tuple[list[float], list[int]]:
    """One pass: each frame seeded into one submap in turn -> (milliseconds, added) per frame."""
    submap = Submap(0, 0, "cpu")
    generator = torch.Generator().manual_seed(0)
    millis, added = [], []
    for keyframe_id, frame in enumerate(frames):
        world_from_cam, K = frame.world_from_cam, frame.intrinsics.K
        rgb, depth = torch.from_numpy(frame.rgb), torch.from_numpy(frame.depth)
        out = None
        if submap.count:
            cam_from_world = torch.from_numpy(np.linalg.inv(world_from_cam)).float()
            with torch.no_grad():
                out = rasterize(
                    **submap.render_args(),
                    cam_from_world=cam_from_world,
                    K=K,
                    width=frame.width,
                    height=frame.height,
                )
        budget = config.first_points if keyframe_id == 0 else config.points_per_keyframe
        start = time.perf_counter()
        count = seed_gaussians(
            submap,
            rgb,
            depth,
            K,
            world_from_cam,
            out,
            config,
            budget,
            keyframe_id,
            generator,
        )
        millis.append((time.perf_counter() - start) * 1e3)
        added.append(count)
    return millis, added


def seeding_covariances(frames, config: SeedingConfig) -> np.ndarray:
    """The (M, 3, 3) neighbourhood covariances one pass hands to the eigen-decomposition."""
    recorded, solver = [], mapping.symmetric_eigen_3x3

    def recording(matrices):
        recorded.append(np.array(matrices))
        return solver(matrices)

    mapping.symmetric_eigen_3x3 = recording
    try:
        seed_sequence(frames, config)
    finally:
        mapping.symmetric_eigen_3x3 = solver
    return np.concatenate(recorded)


def best_ms(function, argument, repeats: int) -> tuple[float, tuple]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function(argument)
        times.append((time.perf_counter() - start) * 1e3)
    return min(times), result


def print_draw_times(frame, config: SeedingConfig, repeats: int) -> None:
    """The first keyframe's candidate draw alone: seeding.first_points of its valid pixels,
    by mapping._sample_indices and by a full torch.randperm (before)."""
    if not hasattr(mapping, "_sample_indices"):
        print("this glc_slam draws candidates with torch.randperm; no draw comparison")
        return
    candidates = int(mapping.densification_mask(None, torch.from_numpy(frame.depth), config).sum())
    size = min(config.first_points, candidates)
    generator = torch.Generator().manual_seed(0)
    partial_ms, _ = best_ms(
        lambda n: mapping._sample_indices(n, size, generator), candidates, repeats
    )
    full_ms, _ = best_ms(
        lambda n: torch.randperm(n, generator=generator)[:size], candidates, repeats
    )
    print(
        f"candidate draw, {size} of {candidates} (best of {repeats}): partial shuffle "
        f"{partial_ms:.2f} ms, torch.randperm {full_ms:.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", help="a dataset folder (Replica, 7-Scenes, TUM, ...)")
    parser.add_argument("--keyframes", default="0,5,10,15", help="frame indices, in order")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sequence = datasets.open(args.path)
    indices = [int(i) for i in args.keyframes.split(",")]
    frames = [sequence[i] for i in indices]
    config = SeedingConfig()
    runs = [seed_sequence(frames, config) for _ in range(args.repeats)]
    first_added = runs[0][1]
    if any(added != first_added for _, added in runs):
        raise SystemExit(f"the repeats added different counts: {[a for _, a in runs]}")
    height, width = frames[0].depth.shape
    print(f"{args.path} at {width}x{height}, torch threads {torch.get_num_threads()}")
    print(f"| keyframe | frame | added | ms (median of {args.repeats}) |")
    print("|---|---|---|---|")
    total = 0.0
    for k, index in enumerate(indices):
        ms = statistics.median(run[0][k] for run in runs)
        total += ms
        print(f"| {k} | {index} | {first_added[k]} | {ms:.1f} |")
    print(f"| all | | {sum(first_added)} | {total:.1f} |")

    print_draw_times(frames[0], config, max(args.repeats, 10))
    if not hasattr(mapping, "symmetric_eigen_3x3"):  # older code (a baseline)
        print("this glc_slam fits neighbourhoods with np.linalg.eigh itself; no fit comparison")
        return
    covariances = seeding_covariances(frames, config)
    solver = mapping.symmetric_eigen_3x3
    closed_ms, (values, vectors) = best_ms(solver, covariances, args.repeats)
    lapack_ms, (ref_values, ref_vectors) = best_ms(np.linalg.eigh, covariances, args.repeats)
    fitted = np.einsum("mij,mj,mkj->mik", vectors, values, vectors)
    reference = np.einsum("mij,mj,mkj->mik", ref_vectors, ref_values, ref_vectors)
    scale = np.abs(reference).max((1, 2))
    relative = (np.abs(fitted - reference).max((1, 2)) / np.where(scale > 0, scale, 1)).max()
    print(
        f"fits of {len(covariances)} neighbourhoods (best of {args.repeats}): "
        f"sym3_eigen {closed_ms:.1f} ms, np.linalg.eigh {lapack_ms:.1f} ms; "
        f"V diag(lambda) V^T differ by at most {relative:.1e} relative"
    )


if __name__ == "__main__":
    main()
