"""Tracking side by side: glc_slam's Gauss-Newton tracker, the paper's render tracker and
Open3D's frame-to-frame hybrid RGB-D odometry on the same frames in one run. Prints, per
sequence and method, the ATE RMSE (rigidly aligned), the per-frame relative pose error
(median and mean translation in cm, rotation in degrees) and milliseconds of tracking per
frame, as a Markdown table. Not a test.

The two glc_slam methods run the whole System (the tracker needs the map that mapping
builds); loop closure is off so that the numbers are the tracker's (--loop-closure keeps it
on). "tracking ms" is the mean over the frames, "median frame ms" the whole System's median
time per frame (Open3D: its odometry call); fps = 1000 / that. Open3D (optional,
`pip install '.[bench]'`, needs Debian's libusb-1.0-0) runs `compute_rgbd_odometry` with
`RGBDOdometryJacobianFromHybridTerm` and default options, chained, as in
../shared/data/README.md.

    python bench/tracking_bench.py --device cuda --width 640 --height 480

With --save DIR every run's trajectory, ground truth and timing go to DIR/*.npz, and
`--report DIR` prints the table from them (for a GPU machine without evo: run there with
--save, report here).
    python bench/tracking_bench.py --sequences 7scenes --methods gauss_newton open3d \
        --set tracking.gauss_newton.photometric_weight=0.5
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from glc_slam.app.run import open_sequence
from glc_slam.config import SystemConfig
from glc_slam.slam.system import System

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
SHARED = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
SEQUENCES = {  # config, folder under --data-root
    "7scenes": (CONFIGS / "sevenscenes/redkitchen.yaml", "7scenes_redkitchen_150-199"),
    "replica": (CONFIGS / "replica/room0.yaml", "replica_room0_first20"),
    "tum": (CONFIGS / "tum/fr1_desk.yaml", "tum_fr3_teddy_0-199"),
    "synthetic": (CONFIGS / "synthetic.yaml", None),
}


def relative_errors(est: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per consecutive pair: translation (m) and rotation (deg) of gt_rel^-1 est_rel."""
    t_err, r_err = [], []
    for i in range(1, len(est)):
        e = np.linalg.inv(est[i - 1]) @ est[i]
        g = np.linalg.inv(gt[i - 1]) @ gt[i]
        d = np.linalg.inv(g) @ e
        t_err.append(np.linalg.norm(d[:3, 3]))
        cos = np.clip((np.trace(d[:3, :3]) - 1) / 2, -1.0, 1.0)
        r_err.append(np.degrees(np.arccos(cos)))
    return np.asarray(t_err), np.asarray(r_err)


STAGE_SECONDS: dict = {}  # stage -> seconds per frame of the last glc_slam run


def run_glc(config: SystemConfig, method: str, loop_closure: bool):
    STAGE_SECONDS.clear()
    config = config.with_overrides(
        [f"tracking.method={method}", f"loop.enabled={str(loop_closure).lower()}"]
    )
    sequence = open_sequence(config)
    system = System(config)
    frames, tracking_s, total_s = [], [], []
    for position in range(len(sequence)):
        frame = sequence[position]
        result = system.process(frame)
        if result.skipped:
            continue
        frames.append(position)
        if "tracking" in result.timings:
            tracking_s.append(result.timings["tracking"])
        total_s.append(result.timings.get("total", 0.0))
        for stage, value in result.timings.items():
            STAGE_SECONDS.setdefault(stage, []).append(value)
    trajectory = system.finish().trajectory
    # Frame time: the median, so that the first frames' one-off start-up (CUDA context, kernel
    # loading, allocator growth) does not count; tracking: the mean.
    mean_tracking = float(np.mean(tracking_s)) if tracking_s else 0.0
    return trajectory, frames, mean_tracking, float(np.median(total_s))


def run_open3d(config: SystemConfig):
    import open3d as o3d

    sequence = open_sequence(config)
    frames, poses, seconds = [], [], []
    previous = None
    for position in range(len(sequence)):
        frame = sequence[position]
        k = frame.intrinsics
        intrinsic = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        color = o3d.geometry.Image(np.ascontiguousarray((frame.rgb * 255).astype(np.uint8)))
        depth = o3d.geometry.Image(np.ascontiguousarray(frame.depth.astype(np.float32)))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, depth, depth_scale=1.0, depth_trunc=10.0, convert_rgb_to_intensity=True
        )
        if previous is None:
            world_from_cam = frame.world_from_cam if frame.world_from_cam is not None else np.eye(4)
        else:
            start = time.perf_counter()
            ok, prev_from_cur, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
                rgbd,
                previous,
                intrinsic,
                np.eye(4),
                o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm(),
                o3d.pipelines.odometry.OdometryOption(),
            )
            seconds.append(time.perf_counter() - start)
            world_from_cam = poses[-1] @ (prev_from_cur if ok else np.eye(4))
        previous = rgbd
        frames.append(position)
        poses.append(world_from_cam)
    return np.stack(poses), frames, float(np.mean(seconds)), float(np.mean(seconds))


def print_header(card: str) -> None:
    print(f"device: {card}")
    print(
        "| sequence | size | method | ATE cm | RPE t median cm | RPE t mean cm "
        "| RPE rot median deg | tracking ms/frame | median frame ms (fps) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")


def print_row(name, size, method, trajectory, truth, seconds, frame_seconds) -> None:
    from glc_slam.evaluation import ate_rmse

    t_err, r_err = relative_errors(trajectory, truth)
    print(
        f"| {name} | {size} | {method} | {100 * ate_rmse(trajectory, truth):.2f} "
        f"| {100 * np.median(t_err):.2f} | {100 * np.mean(t_err):.2f} "
        f"| {np.median(r_err):.3f} | {1000 * seconds:.1f} "
        f"| {1000 * frame_seconds:.1f} ({1 / max(frame_seconds, 1e-9):.1f}) |",
        flush=True,
    )


def report(folder: Path) -> None:
    files = sorted(folder.glob("*.npz"))
    card = str(np.load(files[0])["card"]) if files else "?"
    print_header(card)
    for path in files:
        d = np.load(path)
        print_row(
            str(d["name"]),
            str(d["size"]),
            str(d["method"]),
            d["trajectory"],
            d["truth"],
            float(d["seconds"]),
            float(d["frame_seconds"]),
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--width", type=int, default=0, help="resize (0 = the config's)")
    parser.add_argument("--height", type=int, default=0)
    parser.add_argument("--data-root", type=Path, default=SHARED, help="the shared clips")
    parser.add_argument("--sequences", nargs="*", default=["7scenes", "replica", "synthetic"])
    parser.add_argument(
        "--methods",
        nargs="*",
        default=["gauss_newton", "render", "open3d"],
        choices=("gauss_newton", "render", "open3d"),
    )
    parser.add_argument(
        "--loop-closure", action="store_true", help="keep loop closure on (off by default)"
    )
    parser.add_argument("--save", type=Path, help="write each run to this folder (.npz)")
    parser.add_argument("--report", type=Path, help="print the table of a --save folder")
    parser.add_argument("--tag", default="", help="appended to the method's name (variants)")
    parser.add_argument("--set", nargs="*", default=[], help="section.key=value for glc_slam")
    args = parser.parse_intermixed_args()
    if args.report:
        report(args.report)
        return
    device = args.device
    card = torch.cuda.get_device_name() if device != "cpu" and torch.cuda.is_available() else "CPU"
    print_header(card)
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
    for name in args.sequences:
        config_path, folder = SEQUENCES[name]
        data = None if folder is None else args.data_root / folder
        overrides = [f"device={device}", *args.set]
        if data is not None:
            if not data.is_dir():
                print(f"| {name} | - | (no data at {data}) | | | | | |")
                continue
            overrides.append(f"data.path={data}")
        if args.width and args.height:
            overrides += [f"data.width={args.width}", f"data.height={args.height}"]
        config = SystemConfig.from_yaml(config_path, overrides)
        gt = open_sequence(config).ground_truth()
        for method in args.methods:
            if method == "open3d":
                try:
                    trajectory, frames, seconds, frame_seconds = run_open3d(config)
                except ImportError as error:
                    print(f"| {name} | | open3d | (not installed: {error}) | | | | |")
                    continue
            else:
                trajectory, frames, seconds, frame_seconds = run_glc(
                    config, method, args.loop_closure
                )
            truth = gt[frames]
            label = f"{method}{'_' + args.tag if args.tag else ''}"
            size = f"{config.data.width}x{config.data.height}" if config.data.width else "native"
            if args.save:
                np.savez(
                    args.save / f"{name}_{label}.npz",
                    name=name,
                    size=size,
                    method=label,
                    trajectory=trajectory,
                    truth=truth,
                    seconds=seconds,
                    frame_seconds=frame_seconds,
                    card=card,
                )
            if method != "open3d":
                stages = ", ".join(
                    f"{k} {1000 * sum(v) / len(frames):.1f}" for k, v in STAGE_SECONDS.items()
                )
                print(f"<!-- {name} {label}: ms per frame (mean over all frames): {stages} -->")
            try:
                print_row(name, size, label, trajectory, truth, seconds, frame_seconds)
            except ImportError as error:  # no evo here: report elsewhere from --save
                print(f"| {name} | {size} | {label} | (no evo: {error}) | | | | |", flush=True)


if __name__ == "__main__":
    main()
