"""SLAM per-frame cost: runs glc_slam.app.run on a config and prints per-stage milliseconds per
frame, frames per second, peak memory and the ATE as one Markdown row. Not a test.

Stage times are wall-clock with the CUDA queue drained at each stage boundary (System._clock),
averaged over all frames (a stage that runs only on keyframes is amortised over every frame).
With --warmup N the first N frames are run once beforehand in the same process (a throwaway
run: CUDA context, kernel loading, cuDNN's algorithm search and the allocator's growth are then
paid before the measured run, as in a live system that has been up for a few seconds); the
one-off cost is printed separately.

    python bench/slam_bench.py configs/sevenscenes/redkitchen.yaml --device cuda \
        data.width=640 data.height=480
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from glc_slam.app.run import run
from glc_slam.app.run_folder import read_timings
from glc_slam.config import SystemConfig

STAGES = ("tracking", "keyframe_check", "seeding", "mapping", "loop_closure", "total")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path)
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--out", type=Path, default=None, help="keep the run folder here")
    parser.add_argument("--warmup", type=int, default=0, help="frames of a throwaway run first")
    parser.add_argument("overrides", nargs="*", help="section.key=value")
    args = parser.parse_intermixed_args()
    config = SystemConfig.from_yaml(args.config, [*args.overrides, f"device={args.device}"])
    if args.warmup > 0:
        warm = config.with_overrides([f"data.max_frames={args.warmup}"])
        start = time.perf_counter()
        run(warm, Path(tempfile.mkdtemp(prefix="glc_slam_warmup_")), progress=None)
        print(f"warm-up run: {args.warmup} frames in {time.perf_counter() - start:.1f} s")
    out = args.out or Path(tempfile.mkdtemp(prefix="glc_slam_bench_"))
    metrics = run(config, out, progress=None)
    device = metrics["device"]
    if device.startswith("cuda"):
        device = torch.cuda.get_device_name()
    per_frame = metrics["seconds_per_frame"]
    ms = " | ".join(f"{1000 * per_frame.get(s, 0.0):.1f}" for s in STAGES)
    memory = metrics.get("peak_gpu_memory_mib", metrics["peak_host_memory_mib"])
    ate = metrics.get("ate_rmse_m", float("nan")) * 100
    print(f"device: {device}; torch {torch.__version__}; run folder {out}")
    rows = read_timings(out)
    totals = sorted(1000 * row.get("total", 0.0) for row in rows)
    keyframes = [row for row in rows if row.get("keyframe")]
    print(
        f"median frame {totals[len(totals) // 2]:.1f} ms; per keyframe (frame: mapping / loop "
        "closure ms): "
        + ", ".join(
            f"{int(r['frame'])}: {1000 * r.get('mapping', 0):.0f} / "
            f"{1000 * r.get('loop_closure', 0):.0f}"
            for r in keyframes
        )
    )
    header = ["config", "frames", *(f"{s} ms" for s in STAGES)]
    header += ["fps", "peak MiB", "ATE cm", "keyframes", "Gaussians"]
    print("| " + " | ".join(header) + " |")
    print(
        f"| {args.config} {config.data.width}x{config.data.height} | {metrics['frames']} | {ms} | "
        f"{metrics['fps']:.2f} | {memory:.0f} | {ate:.2f} | "
        f"{metrics['keyframes']} | {metrics['gaussians']} |"
    )


if __name__ == "__main__":
    main()
