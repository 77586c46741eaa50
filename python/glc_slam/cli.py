"""The `glc-slam` command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> int:
    from glc_slam.demo import run_demo

    report = run_demo(Path(args.out), args.width, args.height, args.gaussians, args.repeats)
    print(
        f"rendered {report['gaussians']} Gaussians at {report['width']}x{report['height']} on "
        f"the CPU ({report['threads']} threads): forward {report['forward_ms_median']:.1f} ms, "
        f"backward {report['backward_ms_median']:.1f} ms (median of {args.repeats})"
    )
    print(f"wrote {args.out}/color.png, depth.png, timings.json")
    return 0


def _synth(args: argparse.Namespace) -> int:
    from glc_slam.datasets import Synthetic, write_folder

    sequence = Synthetic(
        seed=args.seed, width=args.width, height=args.height, num_frames=args.frames
    )
    out = write_folder(args.out, sequence, sequence.intrinsics)
    sequence.export_mesh(out / "mesh.ply")
    print(
        f"wrote {len(sequence)} frames ({args.width}x{args.height}) in the generic folder "
        f"format to {out} (rgb/, depth/, intrinsics.json, poses.txt, mesh.ply)"
    )
    return 0


def _run(args: argparse.Namespace) -> int:
    from glc_slam.config import SystemConfig
    from glc_slam.run import default_config_path, run

    overrides = list(args.overrides)
    if args.config and "=" in args.config and not args.config.endswith((".yaml", ".yml")):
        overrides.insert(0, args.config)  # `glc-slam run key=value`: no config file given
        args.config = None
    path = Path(args.config) if args.config else default_config_path()
    if args.data:
        overrides.append(f"data.path={args.data}")
    if args.device:
        overrides.append(f"device={args.device}")
    config = SystemConfig.from_yaml(path, overrides)
    out = Path(args.out or config.output)
    metrics = run(config, out)
    summary = f"{metrics['frames']} frames at {metrics['fps']:.2f} fps"
    if "ate_rmse_m" in metrics:
        summary += f", ATE RMSE {metrics['ate_rmse_m'] * 100:.2f} cm"
    print(f"{summary}; wrote {out}/ (trajectory.txt, metrics.json, map.ply, trajectory.png)")
    return 0


def _info(_: argparse.Namespace) -> int:
    from glc_slam import build_info

    print(json.dumps(build_info(), indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="glc-slam", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="render a procedural Gaussian room to PNG and time it")
    demo.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    demo.add_argument("--width", type=int, default=640)
    demo.add_argument("--height", type=int, default=480)
    demo.add_argument("--gaussians", type=int, default=20000)
    demo.add_argument("--repeats", type=int, default=3)
    demo.set_defaults(func=_demo)
    run = sub.add_parser("run", help="run SLAM on a sequence (default: the synthetic loop)")
    run.add_argument("config", nargs="?", help="YAML config (default: configs/synthetic.yaml)")
    run.add_argument("overrides", nargs="*", help="section.key=value overrides")
    run.add_argument("--data", help="dataset folder (sets data.path)")
    run.add_argument("--out", help="output folder (default: the config's output)")
    run.add_argument("--device", choices=("cpu", "cuda", "auto"))
    run.set_defaults(func=_run)
    synth = sub.add_parser("synth", help="write the synthetic loop sequence as a folder")
    synth.add_argument("--out", required=True, help="output folder")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--width", type=int, default=320)
    synth.add_argument("--height", type=int, default=240)
    synth.add_argument("--frames", type=int, default=120)
    synth.set_defaults(func=_synth)
    info = sub.add_parser("info", help="print what this build contains")
    info.set_defaults(func=_info)
    args = parser.parse_args(argv)
    for name in ("width", "height", "gaussians", "repeats", "frames"):
        if getattr(args, name, 1) <= 0:
            parser.error(f"--{name} must be > 0")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
