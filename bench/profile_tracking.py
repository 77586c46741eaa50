"""torch.profiler over tracked frames: where a SLAM frame's time goes (kernel launches, CPU vs
GPU time). Not a test.

Runs CONFIG for --warmup frames, then profiles the next --frames frames and prints the stage
timings per frame and the top operators by CPU and by GPU time.

    python bench/profile_tracking.py configs/sevenscenes/redkitchen.yaml --device cuda \
        data.path=PATH data.width=640 data.height=480 loop.enabled=false
"""

from __future__ import annotations

import argparse

import torch
from torch.profiler import ProfilerActivity, profile

from glc_slam.config import SystemConfig
from glc_slam.run import open_sequence
from glc_slam.system import System


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--warmup", type=int, default=12)
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    config = SystemConfig.from_yaml(args.config, [*args.overrides, f"device={args.device}"])
    sequence = open_sequence(config)
    system = System(config)
    for i in range(args.warmup):
        system.process(sequence[i])
    activities = [ProfilerActivity.CPU]
    if system.device.type == "cuda":
        torch.cuda.synchronize()
        activities.append(ProfilerActivity.CUDA)
    with profile(activities=activities) as prof:
        for i in range(args.warmup, args.warmup + args.frames):
            result = system.process(sequence[i])
            ms = {k: round(v * 1000, 1) for k, v in result.timings.items()}
            print(f"frame {i}: keyframe={result.is_keyframe} {ms}")
    table = prof.key_averages()
    print(table.table(sort_by="cpu_time_total", row_limit=25, max_name_column_width=50))
    if system.device.type == "cuda":
        print(table.table(sort_by="cuda_time_total", row_limit=15, max_name_column_width=50))


if __name__ == "__main__":
    main()
