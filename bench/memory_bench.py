"""Long-run memory: host RSS and GPU memory while System runs a sequence and one 5x longer.
Not a test.

The sequence is the synthetic loop (configs/synthetic.yaml) driven for --laps laps and
5 x --laps laps (frames of the loop repeated with increasing timestamps: a camera patrolling
the same room). Prints host RSS (resident set, /proc/self/statm) and torch's allocated /
peak GPU memory at fifths of each run, and how much each grew per 100 frames over the
second half of the long run. Frozen submaps leave the GPU, so GPU memory should stay flat;
host memory holds every frozen submap and keyframe.

    python bench/memory_bench.py [--laps 1] [--device cuda] [key=value ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import os

import numpy as np
import torch

from glc_slam import datasets
from glc_slam.app.run import default_config_path
from glc_slam.config import SystemConfig
from glc_slam.slam.system import System

PAGE = os.sysconf("SC_PAGE_SIZE")


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 2**20


def _gpu_mib() -> tuple[float, float]:
    if not torch.cuda.is_available():
        return float("nan"), float("nan")
    return torch.cuda.memory_allocated() / 2**20, torch.cuda.max_memory_allocated() / 2**20


def _frames(config: SystemConfig, laps: int):
    data = config.data
    lap = list(
        datasets.Synthetic(
            seed=data.synthetic_seed,
            width=data.width or 120,
            height=data.height or 90,
            num_frames=data.synthetic_frames,
        )
    )
    for i in range(laps * len(lap)):
        frame = lap[i % len(lap)]
        yield dataclasses.replace(frame, index=i, timestamp=float(i))


def measure(config: SystemConfig, laps: int) -> list[tuple]:
    system = System(config)
    if system.device.type == "cuda":
        torch.cuda.reset_peak_memory_stats()
    samples = []
    for frame in _frames(config, laps):
        system.process(frame)
        samples.append((frame.index, _rss_mib(), *_gpu_mib(), len(system.keyframes)))
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laps", type=int, default=1)
    parser.add_argument("--factor", type=int, default=5)
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    config = SystemConfig.from_yaml(
        default_config_path(), [*args.overrides, f"device={args.device}"]
    )
    name = torch.cuda.get_device_name() if torch.cuda.is_available() else "CPU"
    print(f"device {name}; torch {torch.__version__}; {' '.join(args.overrides)}")
    print("| run | frame | keyframes | host RSS MiB | GPU allocated MiB | GPU peak MiB |")
    print("|---|---|---|---|---|---|")
    for laps in (args.laps, args.factor * args.laps):
        samples = measure(config, laps)
        n = len(samples)
        for k in range(1, 6):
            i, rss, gpu, peak, keyframes = samples[k * n // 5 - 1]
            print(f"| {laps} lap(s) | {i + 1} | {keyframes} | {rss:.0f} | {gpu:.0f} | {peak:.0f} |")
        half = np.array(samples[n // 2 :], dtype=np.float64)
        per100 = 100.0 / max(half[-1, 0] - half[0, 0], 1)
        keyframes, rss, gpu = ((half[-1, c] - half[0, c]) * per100 for c in (4, 1, 2))
        print(
            f"| {laps} lap(s): growth over the second half, per 100 frames | | "
            f"{keyframes:.1f} | {rss:.1f} | {gpu:.1f} | |",
            flush=True,
        )


if __name__ == "__main__":
    main()
