"""`glc-slam run`: a whole sequence through System, with progress and the standard outputs.

Writes into the output folder: config.yaml (resolved), trajectory.txt (TUM, estimate),
trajectory_gt.txt (TUM, when ground truth exists), metrics.json (ATE, frames per second,
per-stage timings, peak memory, keyframes, submaps), map.ply (all submaps as one 3DGS PLY)
and trajectory.png.
"""

from __future__ import annotations

import dataclasses
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

from glc_slam.config import SystemConfig

CONFIG_DIR = Path(__file__).parent / "configs"


def default_config_path() -> Path:
    for candidate in (
        CONFIG_DIR / "synthetic.yaml",
        Path(__file__).parents[2] / "configs" / "synthetic.yaml",
    ):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError("the built-in configs/synthetic.yaml was not installed with glc_slam")


def open_sequence(config: SystemConfig):
    from glc_slam import datasets

    data = config.data
    options = dict(stride=data.stride, max_frames=data.max_frames or None)
    if data.width and data.height:
        options["resize"] = (data.width, data.height)
    if data.kind == "synthetic":
        width, height = data.width or 120, data.height or 90
        options.pop("resize", None)
        return datasets.Synthetic(
            seed=data.synthetic_seed,
            width=width,
            height=height,
            num_frames=data.synthetic_frames,
            **options,
        )
    if not data.path:
        raise ValueError("data.path is empty: pass --data PATH or set data.path in the config")
    if data.kind == "tum" and data.crop_edge:
        options["crop_edge"] = data.crop_edge
    return datasets.open(data.path, kind=None if data.kind == "auto" else data.kind, **options)


def run(config: SystemConfig, out_dir: Path, progress=sys.stderr) -> dict:
    from glc_slam.evaluation import ate_rmse, plot_trajectory
    from glc_slam.io.ply import write_gaussians_ply
    from glc_slam.io.tum import write_tum
    from glc_slam.system import System

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    config.write(out_dir / "config.yaml")
    sequence = open_sequence(config)
    system = System(config)
    if system.device.type == "cuda":
        torch.cuda.reset_peak_memory_stats()
    gt = sequence.ground_truth()
    stage_totals: dict[str, float] = {}
    start = time.perf_counter()
    running_ate = float("nan")
    total = len(sequence)
    for i, frame in enumerate(sequence):
        result = system.process(frame)
        for stage, seconds in result.timings.items():
            stage_totals[stage] = stage_totals.get(stage, 0.0) + seconds
        elapsed = time.perf_counter() - start
        if gt is not None and i >= 2 and (i % 10 == 0 or i == total - 1):
            running_ate = ate_rmse(system.trajectory(), gt[: i + 1])
        if progress is not None:
            bar = "#" * int(30 * (i + 1) / total)
            ate = f" ATE {running_ate * 100:.2f} cm" if np.isfinite(running_ate) else ""
            progress.write(f"\r[{bar:<30}] {i + 1}/{total} {(i + 1) / elapsed:.2f} fps{ate}  ")
            progress.flush()
    if progress is not None:
        progress.write("\n")
    wall = time.perf_counter() - start
    output = system.finish()

    write_tum(out_dir / "trajectory.txt", output.timestamps, output.trajectory)
    metrics = {
        "frames": total,
        "wall_time_s": wall,
        "fps": total / wall,
        "seconds_per_frame": {k: v / total for k, v in stage_totals.items()},
        "keyframes": len(output.keyframe_frames),
        "submaps": len(output.submaps),
        "gaussians": int(sum(s.count for s in output.submaps)),
        "device": str(system.device),
        "peak_host_memory_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    metrics["loops"] = [dataclasses.asdict(loop) for loop in output.loops]
    if system.device.type == "cuda":
        metrics["peak_gpu_memory_mib"] = torch.cuda.max_memory_allocated() / 2**20
    if gt is not None:
        write_tum(out_dir / "trajectory_gt.txt", output.timestamps, gt)
        metrics["ate_rmse_m"] = ate_rmse(output.trajectory, gt)
        metrics["ate_rmse_unaligned_m"] = ate_rmse(output.trajectory, gt, align=False)
        accepted = [(lp.query_frame, lp.match_frame) for lp in output.loops if lp.accepted]
        plot_trajectory(
            out_dir / "trajectory.png", output.trajectory, gt, title=str(sequence), loops=accepted
        )
    gaussians = {
        k: torch.cat([s.tensors[k] for s in output.submaps]) for k in output.submaps[0].tensors
    }
    write_gaussians_ply(out_dir / "map.ply", **gaussians)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics
