"""The `glc-slam` command."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> int:
    from glc_slam.app.demo import run_demo

    report = run_demo(
        Path(args.out), args.width, args.height, args.gaussians, args.repeats, args.overwrite
    )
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
    from glc_slam.app.run import default_config_path, run
    from glc_slam.app.run_folder import require_run_folder
    from glc_slam.config import SystemConfig

    overrides = list(args.overrides)
    if args.config and "=" in args.config and not args.config.endswith((".yaml", ".yml")):
        overrides.insert(0, args.config)  # `glc-slam run key=value`: no config file given
        args.config = None
    if args.resume:
        out = require_run_folder(args.resume)
        path = out / "config.yaml"
    else:
        path = Path(args.config) if args.config else default_config_path()
    if args.data:
        overrides.append(f"data.path={args.data}")
    if args.device:
        overrides.append(f"device={args.device}")
    if args.record:
        overrides.append(f"data.record={args.record}")
    if args.checkpoint_every is not None:
        overrides.append(f"outputs.checkpoint_every={args.checkpoint_every}")
    config = SystemConfig.from_yaml(path, overrides)
    if args.resume:
        out = Path(args.resume)
    elif args.out:
        out = Path(args.out)
    else:  # the default place never replaces an earlier run: out, out-2, out-3, ...
        from glc_slam.app.run_folder import next_free_folder

        out = next_free_folder(config.output)
    viewer = None
    if args.viz == "rerun":
        from glc_slam.app.viz import RerunViewer

        viewer = RerunViewer(out / "run.rrd", spawn=args.viz_spawn)
    from tqdm.contrib.logging import logging_redirect_tqdm

    # Log lines above the progress bar instead of through it.
    loggers = [logging.getLogger("glc_slam"), logging.getLogger("py.warnings")]
    with logging_redirect_tqdm(loggers=loggers):
        metrics = run(
            config, out, resume=bool(args.resume), viewer=viewer, overwrite=args.overwrite
        )
    summary = f"{metrics['frames']} frames at {metrics['fps']:.2f} fps"
    if metrics.get("ate_rmse_m") is not None:
        summary += f", ATE RMSE {metrics['ate_rmse_m'] * 100:.2f} cm"
    if metrics["skipped_frames"]:
        summary += f", {len(metrics['skipped_frames'])} frames skipped (see metrics.json)"
    print(f"{summary}; wrote {out}/ (report.md, metrics.json, traj_est.txt, point_cloud.ply, ...)")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from glc_slam.app.run import evaluate_run

    metrics = evaluate_run(args.run_dir, render=not args.no_render)
    shown = {k: metrics.get(k) for k in ("frames", "ate_rmse_m", "psnr_db", "depth_l1_m")}
    print(json.dumps({k: v for k, v in shown.items() if v is not None}, indent=2))
    loops = metrics.get("loops", [])
    registered = [lp for lp in loops if lp.get("registered", True)]
    accepted = [lp for lp in registered if lp.get("accepted")]
    if loops:
        print(
            f"loops: {len(loops)} candidates, {len(registered)} registered, "
            f"{len(accepted)} accepted"
        )
    for lp in accepted:
        correction = lp.get("correction_cm")
        moved = (
            f", corrected {correction:.1f} cm / {lp.get('correction_deg', 0.0):.1f} deg"
            if correction is not None
            else ""
        )
        print(
            f"  frame {lp['query_frame']} -> {lp['match_frame']} ({lp.get('kind', '')}, "
            f"{lp.get('registration') or 'pnp'}){moved}"
        )
    print(f"rewrote {args.run_dir}/metrics.json, plots/ and report.md")
    return 0


def _export(args: argparse.Namespace) -> int:
    from glc_slam.app.run_folder import export_point_cloud

    path, count = export_point_cloud(args.run_dir, args.out, overwrite=args.overwrite)
    print(f"wrote {count} Gaussians to {path}")
    return 0


def _inspect(args: argparse.Namespace) -> int:
    from glc_slam import datasets

    options = {"kind": args.kind} if args.kind else {}
    description = datasets.open(args.path, **options).describe()
    if args.json:
        print(json.dumps(description, indent=2))
        return 0
    k = description["intrinsics"]
    width, height = description["size"]
    lines = [
        f"{description['path']}: {description['kind']}, {description['frames']} frames, "
        f"{width}x{height}",
        f"  intrinsics  fx {k['fx']:.2f}  fy {k['fy']:.2f}  cx {k['cx']:.2f}  cy {k['cy']:.2f}",
        f"  depth scale {description['depth_scale'] or 'metres (float)'}",
        f"  ground truth for {description['frames_with_ground_truth']} of "
        f"{description['frames']} frames",
    ]
    for role, topic in description.get("topics_used", {}).items():
        lines.append(f"  {role:<12}{topic}")
    if "calibration" in description:
        lines.append(f"  calibration {description['calibration']}")
    for topic, about in description.get("topics", {}).items():
        lines.append(f"    {topic}  {about['type']}  {about['messages']} messages")
    print("\n".join(lines))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from glc_slam.app import bench_suite

    suite = bench_suite.load_suite(args.suite, args.data_root)
    missing = bench_suite.missing_data(suite)
    if missing and not args.skip_missing:
        hint = f" Data: {suite.download}." if suite.download else ""
        raise FileNotFoundError(
            f"{suite.name}: {len(missing)} dataset folders missing under {args.data_root} "
            f"({', '.join(missing)}); nothing was run.{hint} --skip-missing runs the rest"
        )
    runs = [s for s in suite.runs if not s.data or s.data not in missing]
    kept = bench_suite.Suite(suite.name, suite.download, runs)
    outcomes = bench_suite.run_suite(
        kept, args.out, jobs=args.jobs, ray_address=args.ray or "", progress=sys.stderr
    )
    outcomes += [
        bench_suite.Outcome(s, "missing", error=f"no data at {s.data}")
        for s in suite.runs
        if s not in runs
    ]
    markdown, table = bench_suite.write_tables(suite, outcomes, args.out)
    print(markdown.read_text(), end="")
    failed = [o for o in outcomes if o.status == "failed"]
    print(f"wrote {markdown} and {table}; {len(failed)} of {len(outcomes)} runs failed")
    return 1 if failed else 0


def _info(_: argparse.Namespace) -> int:
    from glc_slam import build_info

    print(json.dumps(build_info(), indent=2))
    return 0


def configure_logging(verbosity: int) -> None:
    """One channel for everything the library reports: the `glc_slam` logger and Python
    warnings (warnings.warn from the loaders and the pose graph) go to stderr in one format.
    verbosity: -1 errors only (-q), 0 warnings (default), 1 info (-v), 2 debug (-vv)."""
    level = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}.get(verbosity, logging.DEBUG)
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("glc-slam %(levelname)s: %(message)s"))
    logging.captureWarnings(False)  # re-installed even if something reset warnings.showwarning
    logging.captureWarnings(True)
    for name in ("glc_slam", "py.warnings"):
        logger = logging.getLogger(name)
        logger.handlers[:] = [h for h in logger.handlers if not isinstance(h, _StderrHandler)]
        logger.addHandler(handler)
        logger.setLevel(level)


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever sys.stderr is when a record comes (not the one at creation)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def _verbosity(argv: list[str]) -> tuple[int, list[str]]:
    """-q/--quiet and -v/--verbose (repeatable, -vv) anywhere on the line, like --debug."""
    verbosity, rest = 0, []
    for arg in argv:
        if arg in ("-q", "--quiet"):
            verbosity = -1
        elif arg == "--verbose" or (arg.startswith("-v") and set(arg[1:]) == {"v"}):
            verbosity = max(verbosity, 0) + (1 if arg == "--verbose" else len(arg) - 1)
        else:
            rest.append(arg)
    return verbosity, rest


def _parser() -> argparse.ArgumentParser:
    """glc-slam's commands and their options."""
    parser = argparse.ArgumentParser(prog="glc-slam", description=__doc__)
    parser.add_argument(
        "--debug", action="store_true", help="show tracebacks of errors (anywhere on the line)"
    )
    parser.add_argument("-v", "--verbose", action="count", help="more messages (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="errors only")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="render a procedural Gaussian room to PNG and time it")
    demo.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    demo.add_argument("--width", type=int, default=640)
    demo.add_argument("--height", type=int, default=480)
    demo.add_argument("--gaussians", type=int, default=20000)
    demo.add_argument("--repeats", type=int, default=3)
    demo.add_argument("--overwrite", action="store_true", help="replace an earlier demo's files")
    demo.set_defaults(func=_demo)
    run = sub.add_parser("run", help="run SLAM on a sequence (default: the synthetic loop)")
    run.add_argument("config", nargs="?", help="YAML config (default: configs/synthetic.yaml)")
    run.add_argument("overrides", nargs="*", help="section.key=value overrides")
    run.add_argument("--data", help="dataset folder or ROS bag (sets data.path)")
    run.add_argument(
        "--record", metavar="DIR", help="a live camera's frames into DIR too (data.record)"
    )
    run.add_argument(
        "--out", help="output folder (default: the config's output, or output-2, ... if used)"
    )
    run.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    run.add_argument("--device", choices=("cpu", "cuda", "auto"))
    run.add_argument("--checkpoint-every", type=int, help="frames between checkpoints")
    run.add_argument(
        "--resume", metavar="RUN_DIR", help="continue a killed run from its checkpoint"
    )
    run.add_argument("--viz", choices=("rerun",), help="stream to a rerun viewer / RUN_DIR/run.rrd")
    run.add_argument("--viz-spawn", action="store_true", help="open the rerun viewer window")
    run.set_defaults(func=_run)
    evaluate = sub.add_parser("eval", help="recompute the metrics, plots and report of a run")
    evaluate.add_argument("run_dir")
    evaluate.add_argument("--no-render", action="store_true", help="trajectory metrics only")
    evaluate.set_defaults(func=_eval)
    export = sub.add_parser("export", help="merge a run's submaps into one 3DGS PLY")
    export.add_argument("run_dir")
    export.add_argument("--out", help="PLY path (default RUN_DIR/point_cloud.ply)")
    export.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    export.set_defaults(func=_export)
    synth = sub.add_parser("synth", help="write the synthetic loop sequence as a folder")
    synth.add_argument("--out", required=True, help="output folder")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--width", type=int, default=320)
    synth.add_argument("--height", type=int, default=240)
    synth.add_argument("--frames", type=int, default=120)
    synth.set_defaults(func=_synth)
    inspect = sub.add_parser(
        "inspect", help="what a dataset path holds (kind, frames, size, intrinsics, topics)"
    )
    inspect.add_argument("path", help="a dataset folder or a ROS bag")
    inspect.add_argument("--kind", help="the dataset kind (detected when omitted)")
    inspect.add_argument("--json", action="store_true", help="print it as JSON")
    inspect.set_defaults(func=_inspect)
    bench = sub.add_parser("bench", help="run a benchmark suite and write its tables")
    bench.add_argument("suite", help="suite file (configs/suites/NAME.yaml, or its name)")
    bench.add_argument("--data-root", required=True, help="the datasets' parent folder")
    bench.add_argument("--out", required=True, help="run folders and tables go here")
    bench.add_argument("--jobs", type=int, default=1, help="runs at a time (one per GPU)")
    bench.add_argument("--ray", metavar="ADDRESS", help="Ray tasks: auto, an address, or local")
    bench.add_argument(
        "--skip-missing", action="store_true", help="run what is there when data is missing"
    )
    bench.set_defaults(func=_bench)
    info = sub.add_parser("info", help="print what this build contains")
    info.set_defaults(func=_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 done, 1 an error (one line on stderr; --debug: the traceback), 2 bad
    command-line usage (argparse)."""
    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    verbosity, argv = _verbosity(argv)
    configure_logging(verbosity)
    args, rest = parser.parse_known_args([a for a in argv if a != "--debug"])
    # Overrides (section.key=value) may come anywhere after `run`, also after its options.
    if args.command == "run":
        args.overrides = list(args.overrides) + [a for a in rest if _is_override(a)]
        rest = [a for a in rest if not _is_override(a)]
    if rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if (
        args.command == "run"
        and args.resume
        and (args.config or args.overrides or args.data or args.record)
    ):
        parser.error("--resume RUN_DIR takes the run's own config.yaml; drop the others")
    for name in ("width", "height", "gaussians", "repeats", "frames", "jobs"):
        if getattr(args, name, 1) <= 0:
            parser.error(f"--{name} must be > 0")
    if debug:
        return args.func(args)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("glc-slam: interrupted", file=sys.stderr)
        return 130
    except SystemExit:
        raise
    except Exception as error:  # noqa: BLE001 - one clear line instead of a traceback
        message = str(error).strip().splitlines()[0] if str(error).strip() else ""
        print(f"glc-slam: error: {message or type(error).__name__}", file=sys.stderr)
        print("(run with --debug for the traceback)", file=sys.stderr)
        return 1


def _is_override(argument: str) -> bool:
    return not argument.startswith("-") and "=" in argument


if __name__ == "__main__":
    sys.exit(main())
