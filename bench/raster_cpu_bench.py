"""CPU rasterizer timings: forward, backward (all gradients) and pose-only backward at 640x480
on the procedural room (glc_slam.scenes). Prints a Markdown table; not a test.

    .venv/bin/python bench/raster_cpu_bench.py [--repeats 5] [--sizes 10000 50000]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch

from glc_slam.ops.render import rasterize
from glc_slam.scenes import room_camera, room_scene


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def bench(count: int, width: int, height: int, repeats: int) -> dict:
    cam_from_world, K = room_camera(width, height)
    scene = room_scene(count, seed=0, clear_of=cam_from_world)
    params = {k: v.clone().requires_grad_(True) for k, v in scene.items()}
    pose = cam_from_world.clone().requires_grad_(True)

    def forward(tensors, view):
        return rasterize(**tensors, cam_from_world=view, K=K, width=width, height=height)

    def loss(out):
        return out.color.sum() + out.depth.sum() + out.alpha.sum()

    with torch.no_grad():
        fwd = _median_ms(lambda: forward(scene, cam_from_world), repeats)
        instances_probe = forward(scene, cam_from_world)
    full = _median_ms(lambda: loss(forward(params, pose)).backward(), repeats)
    pose_only = _median_ms(lambda: loss(forward(scene, pose)).backward(), repeats)
    return dict(
        count=count,
        fwd=fwd,
        fwd_bwd=full,
        fwd_bwd_pose=pose_only,
        coverage=float(instances_probe.alpha.mean()),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10000, 50000])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args()
    cpu = platform.processor() or platform.machine()
    print(
        f"CPU backend, {args.width}x{args.height}, {os.cpu_count()} cores ({cpu}), "
        f"torch threads {torch.get_num_threads()}, median of {args.repeats}"
    )
    print("| Gaussians | forward ms | backward ms | fwd+bwd ms | pose-only bwd ms | mean alpha |")
    print("|---|---|---|---|---|---|")
    for count in args.sizes:
        r = bench(count, args.width, args.height, args.repeats)
        print(
            f"| {count} | {r['fwd']:.1f} | {r['fwd_bwd'] - r['fwd']:.1f} | {r['fwd_bwd']:.1f} "
            f"| {r['fwd_bwd_pose'] - r['fwd']:.1f} | {r['coverage']:.3f} |"
        )


if __name__ == "__main__":
    main()
