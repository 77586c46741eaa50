"""Map quality against speed: every shipped setting on every shared real sequence, in one
process on one machine. Not a test.

For each (sequence, setting) the first `--warmup` frames run once as a throwaway run (CUDA
context, kernels, allocator growth paid before the measured run), then the whole sequence
runs through glc_slam.app.run with its full evaluation (no mesh). One Markdown row each:

- fps on-line: frames / wall time of the frame loop (what a live camera sees);
- fps with refinement: frames / (frame loop + System.finish(): the last loop search and
  mapping.final_iterations), and the refinement's seconds;
- ATE RMSE; PSNR / SSIM / depth L1 at keyframes (what the papers report: the views the map was
  fitted to) and at held-out frames (every 5th non-keyframe, never mapped, rendered from its
  estimated pose); depth L1 over all pixels with input depth (uncovered ones count as their
  whole depth, as the peers count them) / over covered pixels, and the coverage;
- the Gaussian count and the peak GPU memory.
A second table gives each run's milliseconds per frame by stage.

    python bench/quality_speed.py --data-root ../shared/data --device cuda
    python bench/quality_speed.py --data-root ../shared/data --only tum --settings realtime
    python bench/quality_speed.py --data-root ../shared/data --only tum --settings realtime \
        --variant "final500:mapping.final_iterations=500"

--variant LABEL:OVERRIDES adds, for every setting run, one more run with those overrides
(separated by spaces or commas) on top, labelled SETTING+LABEL.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import torch

from glc_slam.app.run import run
from glc_slam.config import SystemConfig

REPO = Path(__file__).resolve().parents[1]

# sequence -> (folder under --data-root, overrides for every setting, setting -> config)
SEQUENCES = {
    "tum": (
        "tum_fr3_teddy_0-199/rgbd_dataset_freiburg3_teddy",
        [],
        {"accuracy": "configs/tum/fr1_desk.yaml", "realtime": "configs/tum/realtime.yaml"},
    ),
    "7scenes": (
        "7scenes_redkitchen_150-199",
        ["data.width=640", "data.height=480"],
        {
            "accuracy": "configs/sevenscenes/redkitchen_accuracy.yaml",
            "realtime": "configs/sevenscenes/redkitchen.yaml",
        },
    ),
    "replica": (
        "replica_room0_first20",
        [],
        {
            "accuracy": "configs/replica/room0.yaml",
            "realtime": "configs/replica/room0_realtime.yaml",
        },
    ),
}
# No mesh (the real clips have no ground-truth mesh) and no side-by-side images: the bench
# times the SLAM and scores the renders.
BENCH_OVERRIDES = ["outputs.mesh_voxel_size=0", "outputs.renders=0"]
STAGES = ("tracking", "keyframe_check", "seeding", "mapping", "freeze_refinement", "loop_closure")


def _cm(value) -> str:
    return "" if value is None else f"{100 * value:.2f}"


def _num(value, digits=2) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def measure(config_path: Path, overrides: list[str], warmup: int) -> dict:
    config = SystemConfig.from_yaml(config_path, overrides)
    if warmup > 0:
        warm = config.with_overrides([f"data.max_frames={warmup}", "mapping.final_iterations=0"])
        run(warm, Path(tempfile.mkdtemp(prefix="glc_slam_warmup_")), progress=None)
    if config.device != "cpu" and torch.cuda.is_available():
        torch.cuda.synchronize()
    return run(config, Path(tempfile.mkdtemp(prefix="glc_slam_quality_")), progress=None)


def row(sequence: str, setting: str, m: dict) -> str:
    depth_kf = f"{_cm(m.get('depth_l1_m'))} / {_cm(m.get('depth_l1_covered_m'))}"
    depth_ho = f"{_cm(m.get('heldout_depth_l1_m'))} / {_cm(m.get('heldout_depth_l1_covered_m'))}"
    cells = [
        sequence,
        setting,
        _num(m["fps"], 1),
        _num(m.get("fps_with_refinement"), 1),
        _num(m.get("refinement_s"), 1),
        _cm(m.get("ate_rmse_m")),
        _num(m.get("psnr_db")),
        _num(m.get("ssim"), 3),
        depth_kf,
        _num(m.get("depth_coverage"), 3),
        _num(m.get("heldout_psnr_db")),
        _num(m.get("heldout_ssim"), 3),
        depth_ho,
        _num(m.get("heldout_depth_coverage"), 3),
        str(m.get("gaussians", "")),
        _num(m.get("peak_gpu_memory_mib"), 0),
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| sequence | setting | fps on-line | fps with refinement | refinement s | ATE cm "
    "| PSNR kf | SSIM kf | depth L1 kf cm (all / covered) | coverage kf | PSNR held-out "
    "| SSIM held-out | depth L1 held-out cm (all / covered) | coverage held-out | Gaussians "
    "| peak GPU MiB |\n" + "|---" * 16 + "|"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-root", type=Path, required=True, help="holds the shared clips")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--only", default="", help="comma-separated sequences: tum,7scenes,replica")
    parser.add_argument("--settings", default="", help="comma-separated: accuracy,realtime")
    parser.add_argument("--warmup", type=int, default=20, help="frames of a throwaway run first")
    parser.add_argument(
        "--variant",
        action="append",
        default=[],
        help="LABEL:key=value key=value ... : each setting once more with these overrides",
    )
    parser.add_argument("overrides", nargs="*", help="section.key=value for every run")
    args = parser.parse_intermixed_args()
    only = [s for s in args.only.split(",") if s] or list(SEQUENCES)
    unknown = sorted(set(only) - set(SEQUENCES))
    if unknown:
        parser.error(f"--only: unknown sequences {unknown} (known: {', '.join(SEQUENCES)})")
    settings = [s for s in args.settings.split(",") if s]
    variants = [("", [])]
    for text in args.variant:
        label, _, overrides = text.partition(":")
        if not label or not overrides.strip():
            parser.error(f"--variant {text!r}: give LABEL:key=value [key=value ...]")
        variants.append(("+" + label, re.split(r"[,\s]+", overrides.strip())))
    device = args.device
    name = torch.cuda.get_device_name() if device != "cpu" and torch.cuda.is_available() else "CPU"
    print(f"device: {name}; torch {torch.__version__}", flush=True)
    results = []
    for sequence in only:
        folder, common, configs = SEQUENCES[sequence]
        data = args.data_root / folder
        if not data.is_dir():
            print(f"{sequence}: {data} not found, skipped", flush=True)
            continue
        for setting, config_path in configs.items():
            if settings and setting not in settings:
                continue
            for label, extra in variants:
                overrides = [
                    f"data.path={data}",
                    f"device={device}",
                    *common,
                    *BENCH_OVERRIDES,
                    *args.overrides,
                    *extra,
                ]
                start = time.perf_counter()
                metrics = measure(REPO / config_path, overrides, args.warmup)
                results.append((sequence, setting + label, metrics))
                seconds = time.perf_counter() - start
                print(f"{sequence} {setting}{label}: {seconds:.0f} s", flush=True)
                print(HEADER + "\n" + row(sequence, setting + label, metrics), flush=True)
    print("\n" + HEADER)
    for sequence, setting, metrics in results:
        print(row(sequence, setting, metrics))
    print("\n| sequence | setting | " + " | ".join(f"{s} ms" for s in STAGES) + " |")
    print("|---|---|" + "---|" * len(STAGES))
    for sequence, setting, metrics in results:
        per_frame = metrics["seconds_per_frame"]
        cells = " | ".join(f"{1000 * per_frame.get(s, 0.0):.1f}" for s in STAGES)
        print(f"| {sequence} | {setting} | {cells} |")


if __name__ == "__main__":
    main()
