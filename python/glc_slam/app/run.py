"""`glc-slam run` and `glc-slam eval`: a whole sequence through System, with progress,
checkpoints (glc_slam.app.checkpoint), and the run folder described in
glc_slam.app.run_folder.

A frame that cannot be read (a corrupt or missing image) is skipped and logged with its
index, as are the frames System.process refuses (duplicate or decreasing timestamps); the
run goes on. Every `outputs.checkpoint_every` frames the whole System state is written to
checkpoint.pt; `resume=True` continues from it.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import resource
import shutil
import sys
import time
from contextlib import closing
from pathlib import Path

import numpy as np
import torch

from glc_slam.app import run_folder as rf
from glc_slam.app.checkpoint import Progress, config_differences, load_checkpoint, save_checkpoint
from glc_slam.config import SystemConfig, default_config_path  # noqa: F401 (re-exported)
from glc_slam.datasets.prefetch import read_ahead
from glc_slam.evaluation.guarded import (
    guarded,
    jsonable,
    running_ate,
    trajectory_metrics,
    valid_ground_truth,
)

log = logging.getLogger("glc_slam")
SPILL_DIR = rf.SPILL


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
            revisit_yaw_deg=data.synthetic_revisit_yaw_deg,
            revisit_height=data.synthetic_revisit_height,
            **options,
        )
    if data.kind == "realsense":
        from glc_slam.datasets.realsense import RealSense

        return RealSense(
            serial=data.camera_serial,
            width=data.camera_width,
            height=data.camera_height,
            fps=data.camera_fps,
            playback=data.playback,
            record=data.record,
            max_frames=data.max_frames,
        )
    if not data.path:
        raise ValueError("data.path is empty: pass --data PATH or set data.path in the config")
    if data.kind == "tum" and data.crop_edge:
        options["crop_edge"] = data.crop_edge
    topics = ("color_topic", "depth_topic", "camera_info_topic", "pose_topic", "pose_frames")
    named = {name: getattr(data, name) for name in topics if getattr(data, name)}
    if named:  # read by the ROS bag reader only
        kind = datasets.detect(data.path) if data.kind == "auto" else data.kind
        if kind != "rosbag":
            raise ValueError(f"data.{next(iter(named))} is for ROS bags; {data.path} is {kind}")
        options.update(named)
    return datasets.open(data.path, kind=None if data.kind == "auto" else data.kind, **options)


def _recorded_sequence(config: SystemConfig):
    """The frames a finished run was made from, read again: its dataset, or for a live
    camera the folder it recorded (data.record)."""
    if config.data.kind != "realsense":
        return open_sequence(config)
    if not config.data.record:
        raise ValueError(
            "this was a live RealSense run without data.record: its frames were not kept "
            "(glc-slam eval --no-render recomputes what needs no frames)"
        )
    from glc_slam import datasets

    return datasets.open(config.data.record, kind="folder")


def _load_frame(sequence, position: int):
    try:
        return sequence[position], None
    except (OSError, ValueError) as error:  # corrupt/missing file: DatasetError, PIL errors
        return None, f"{type(error).__name__}: {error}"


def run(
    config: SystemConfig,
    out_dir: Path,
    progress=sys.stderr,
    resume: bool = False,
    viewer=None,
    stop_after: int | None = None,
    overwrite: bool = False,
) -> dict:
    """Runs the sequence of `config` and writes the run folder `out_dir`; returns the metrics.
    resume: continue from out_dir/checkpoint.pt (config must be the run's). viewer: an object
    with log_frame(frame, result, system) (glc_slam.app.viz). stop_after: return after this many
    frames without writing outputs (what a kill does; for tests). out_dir must be new or empty,
    or a run folder to resume or (overwrite) to replace (run_folder.prepare_run_folder); it is
    locked for the run (a second run into it is refused)."""
    if config.data.gt_mesh and not Path(config.data.gt_mesh).is_file():
        # Found missing before the run, not when its metrics are computed at the end.
        raise FileNotFoundError(f"data.gt_mesh: mesh file not found: {config.data.gt_mesh}")
    if config.data.gt_mesh:
        from glc_slam.io.mesh import check_ply_header

        check_ply_header(config.data.gt_mesh)  # not a PLY, or a damaged one: before the run
    weights = config.loop.netvlad_checkpoint
    if config.loop.enabled and weights and not Path(weights).is_file():
        raise FileNotFoundError(f"loop.netvlad_checkpoint: file not found: {weights}")
    if not resume:
        # config.yaml names the data absolutely: resume and eval work from any directory.
        data = config.data
        absolute = {
            key: str(Path(value).resolve())
            for key, value in (
                ("path", data.path), ("gt_mesh", data.gt_mesh), ("playback", data.playback)
            )
            if value and Path(value).exists()
        }  # fmt: skip
        if data.record:  # not there yet: the camera's frames go there
            absolute["record"] = str(Path(data.record).resolve())
        config = dataclasses.replace(config, data=dataclasses.replace(config.data, **absolute))
    # The data is opened before the folder is touched: an --overwrite removes the old run
    # only for a new one whose dataset can be read.
    if resume and config.data.kind == "realsense":
        raise ValueError(
            "a live RealSense run cannot be resumed (the camera's frames are gone): run its "
            "recording (data.record) offline as a folder dataset"
        )
    sequence = open_sequence(config)
    created = not Path(out_dir).exists()
    try:
        out_dir, lock = rf.prepare_run_folder(out_dir, config.data.path, resume, overwrite)
    except BaseException:
        if sequence.live:
            sequence.close()  # the camera stops
        raise
    started: list[bool] = []  # set once the first frame has gone through the System
    try:
        return _run_locked(config, sequence, out_dir, progress, resume, viewer, stop_after, started)
    except BaseException:
        if not resume and not started:
            # A run that fails before its first frame leaves nothing (a retry into the same
            # --out is not refused as "holds a run"), and gives back a run it was to replace.
            rf.remove_run_files(out_dir)
            rf.restore_staged(out_dir)
        raise
    finally:
        lock.release()
        if created and out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()


def _run_locked(
    config, sequence, out_dir: Path, progress, resume: bool, viewer, stop_after, started
) -> dict:
    """run() with the sequence open and the run folder prepared and locked: open the run (a
    new System, or the checkpoint's) -> stream the frames through it (checkpoints) -> finish
    and write the outputs, then the evaluation. Appends to `started` when the first frame
    has been processed."""
    system, done = _open_run(config, sequence, out_dir, resume)
    if system.device.type == "cuda":
        torch.cuda.reset_peak_memory_stats()
    stream = _FrameStream(system, done, sequence, out_dir, progress, viewer)
    if not stream.run(stop_after, started):
        return {}  # stopped after stop_after frames, as a kill would
    if not done.kept:
        raise RuntimeError(f"{sequence}: no frame could be processed (see the skipped frames)")
    metrics = {"frames_dropped": sequence.dropped} if sequence.live else {}
    if sequence.live and config.data.record:  # the evaluation reads the frames from there
        sequence = _recorded_sequence(config)
    return _finish_and_write(config, sequence, out_dir, system, done, viewer, stream.gt, metrics)


def _open_run(config, sequence, out_dir: Path, resume: bool):
    """-> (System, Progress): the checkpoint's (its config must be the run's), or new ones
    (config.yaml and the manifest written: a run folder from here on)."""
    from glc_slam.slam.system import System

    if resume:
        system, done = load_checkpoint(out_dir, out_dir / SPILL_DIR, len(sequence))
        changed = config_differences(system.config.to_dict(), config.to_dict())
        if changed:
            raise ValueError(
                f"{out_dir / rf.CONFIG} differs from the configuration the checkpoint was "
                f"written with ({'; '.join(changed[:5])}); resume continues a run unchanged: "
                "undo the edit, or start a new run"
            )
        log.info("resuming %s at frame %d of %d", out_dir, done.next_position, len(sequence))
    else:
        config.write(out_dir / rf.CONFIG)
        rf.write_manifest(out_dir)  # a run folder from here on (--overwrite, --resume)
        system, done = System(config, spill_dir=out_dir / SPILL_DIR), Progress()
    return system, done


class _FrameStream:
    """The frame loop of a run: frames read ahead, through the System, each kept or skipped
    into the Progress, a checkpoint every outputs.checkpoint_every frames, a progress bar
    with the running ATE."""

    def __init__(self, system, done: Progress, sequence, out_dir: Path, progress, viewer):
        self.system, self.done, self.sequence = system, done, sequence
        self.out_dir, self.viewer = out_dir, viewer
        self.gt = sequence.ground_truth()
        self.gt_valid = valid_ground_truth(self.gt) if self.gt is not None else None
        self.bar = None
        if progress is not None:
            from tqdm import tqdm

            total = None if sequence.live else len(sequence)
            self.bar = tqdm(total=total, initial=done.next_position, file=progress, unit="frame")

    def _frames(self):
        """(position, (Frame or None, error or None)) in order: a dataset's read ahead, a
        live camera's as they come."""
        if self.sequence.live:
            return self._live_frames()
        return read_ahead(
            lambda position: _load_frame(self.sequence, position),
            range(self.done.next_position, len(self.sequence)),
            self.system.config.data.prefetch,
        )

    def _live_frames(self):
        """A live camera's frames until it ends or Ctrl-C: the first Ctrl-C stops the stream
        at the next frame (the frame being processed completes, then the run is finished
        and written); a second one interrupts at once."""
        import signal
        import threading

        stop = []
        handler = None
        if threading.current_thread() is threading.main_thread():

            def on_interrupt(signum, stack):
                if stop:
                    raise KeyboardInterrupt
                stop.append(True)
                log.warning("Ctrl-C: stopping after this frame (again: at once)")

            handler = signal.signal(signal.SIGINT, on_interrupt)
        frames = self.sequence.frames()
        try:
            for frame in frames:
                yield frame.index, (frame, None)
                if stop:
                    log.warning("stopped by Ctrl-C after %d frames", frame.index + 1)
                    return
        finally:
            frames.close()  # the camera stops, the recording is completed
            if handler is not None:
                signal.signal(signal.SIGINT, handler)

    def run(self, stop_after: int | None, started: list) -> bool:
        """-> False when stopped after `stop_after` frames, True at the sequence's end (for a
        live camera also at Ctrl-C: the run is finished with the frames so far)."""
        done, config = self.done, self.system.config
        every = 0 if self.sequence.live else config.outputs.checkpoint_every
        if self.sequence.live and config.outputs.checkpoint_every:
            log.warning("a live run writes no checkpoints (it cannot be resumed)")
        start = time.perf_counter() - done.elapsed
        try:
            with closing(self._frames()) as frames:
                for position, (frame, error) in frames:
                    result = self.system.process(frame) if frame is not None else None
                    if not started:
                        started.append(True)
                        rf.drop_staged(self.out_dir)  # the run it replaces goes only now
                    self._record(position, frame, result, error)
                    done.next_position = position + 1
                    done.elapsed = time.perf_counter() - start
                    self._show(position)
                    if every and done.next_position % every == 0:
                        save_checkpoint(self.out_dir, self.system, done)
                        rf.write_manifest(self.out_dir)
                    if stop_after is not None and done.next_position >= stop_after:
                        return False
        finally:
            if self.bar is not None:
                self.bar.close()
        return True

    def _record(self, position: int, frame, result, error) -> None:
        done = self.done
        if result is None or result.skipped:
            reason = error if result is None else result.skipped
            log.warning("frame %d skipped: %s", position, reason)
            done.skipped.append({"frame": position, "reason": reason})
            return
        done.kept.append(position)
        done.rows.append(
            {
                "frame": position,
                "keyframe": int(result.is_keyframe),
                "submap": result.submap_id,
                **result.timings,
            }
        )
        if result.tracking:
            done.tracking.append({"frame": position, **result.tracking})
        if self.viewer is not None:
            self.viewer.log_frame(frame, result, self.system)

    def _show(self, position: int) -> None:
        if self.bar is None:
            return
        done, gt = self.done, self.gt
        n = len(done.kept)
        if gt is not None and n >= 3 and (n % 10 == 0 or position == len(self.sequence) - 1):
            # Only a progress display: a failure (degenerate motion, bad ground truth) is
            # reported once at the end, in metrics.json.
            running = running_ate(self.system.trajectory(), gt[done.kept], self.gt_valid[done.kept])
            if running is not None:
                self.bar.set_postfix_str(f"ATE {running * 100:.2f} cm", refresh=False)
        self.bar.update(1)


def _finish_and_write(
    config, sequence, out_dir: Path, system, done: Progress, viewer, gt, extra=None
) -> dict:
    """System.finish() -> the outputs (trajectory, timings, submaps, keyframes, point cloud:
    on disk before any metric is computed, so that no evaluation failure can lose them) ->
    the evaluation, plots and report; the checkpoint and spill folder go at the end.
    gt: the sequence's ground truth (N, 4, 4), read once by the frame loop, or None. extra:
    entries for metrics.json (a live camera's dropped frames)."""
    finish_start = time.perf_counter()
    output = system.finish()
    metrics = _run_metrics(config, sequence, system, done, output, finish_start)
    metrics.update(extra or {})
    gt_kept = gt[done.kept] if gt is not None else None
    _write_outputs(out_dir, output, done, gt_kept)
    guarded(metrics, "point_cloud", lambda: rf.export_point_cloud(out_dir))
    _write_metrics(out_dir, metrics)
    views = [
        rf.KeyframeView(
            kf.frame_index,
            output.keyframe_submap[kf.id],
            kf.world_from_cam,
            kf.rgb.cpu().numpy(),
            kf.depth.cpu().numpy(),
            kf.K,
        )
        for kf in output.keyframes
    ]
    gaussians = {s.id: s.render_args() for s in output.submaps}
    heldout = guarded(
        metrics,
        "heldout_views",
        lambda: _heldout_views(
            sequence,
            output.trajectory,
            output.keyframe_frames,
            done.kept,
            [int(row["submap"]) for row in done.rows],
            config.outputs.heldout_every,
        ),
    )
    _merge(
        metrics,
        _evaluate(out_dir, config, output.trajectory, gt_kept, views, gaussians, sequence, heldout),
    )
    _write_metrics(out_dir, metrics)
    guarded(
        metrics,
        "plots_and_report",
        lambda: _plots_and_report(
            out_dir, metrics, output.trajectory, gt_kept, output.keyframe_frames, done.rows
        ),
    )
    checkpoint = out_dir / rf.CHECKPOINT
    if checkpoint.is_file():
        checkpoint.unlink()  # the run is complete: its outputs supersede the checkpoint
    if (out_dir / SPILL_DIR).is_dir():
        shutil.rmtree(out_dir / SPILL_DIR)  # submaps/ holds the map now
    rf.write_manifest(out_dir)
    if viewer is not None:
        viewer.close()
    return metrics


def _run_metrics(config, sequence, system, done: Progress, output, finish_start) -> dict:
    """What the run measured of itself: frames, speed, map size, memory, skips, loops."""
    finish_s = time.perf_counter() - finish_start
    tracking = done.tracking
    metrics = {
        "sequence": str(sequence),
        "frames": len(done.kept),
        "wall_time_s": done.elapsed,
        "fps": len(done.kept) / max(done.elapsed, 1e-9),
        # finish(): the last loop search and mapping.final_iterations (refinement_s of it)
        "finish_s": finish_s,
        "refinement_s": output.refinement_s,
        "fps_with_refinement": len(done.kept) / max(done.elapsed + finish_s, 1e-9),
        "seconds_per_frame": _per_frame(done.rows),
        "keyframes": len(output.keyframe_frames),
        "submaps": len(output.submaps),
        "gaussians": int(sum(s.count for s in output.submaps)),
        "device": str(system.device),
        "peak_host_memory_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "skipped_frames": done.skipped,
        "tracking_method": config.tracking.method,
        "tracking_issues": tracking,
        "frames_lost": sum(1 for t in tracking if t["status"] == "lost"),
        "loops": [dataclasses.asdict(loop) for loop in output.loops],
    }
    if system.device.type == "cuda":
        metrics["peak_gpu_memory_mib"] = torch.cuda.max_memory_allocated() / 2**20
    return metrics


def _write_outputs(out_dir: Path, output, done: Progress, gt_kept) -> None:
    rf.write_trajectories(
        out_dir, output.timestamps, output.trajectory, gt_kept, output.keyframe_frames
    )
    rf.write_timings(out_dir, done.rows)
    keyframe_frame_of = {kf.id: kf.frame_index for kf in output.keyframes}
    rf.write_submaps(out_dir, output.submaps, keyframe_frame_of)
    rf.write_keyframes_meta(
        out_dir,
        [
            {
                "keyframe_id": kf.id,
                "frame": kf.frame_index,
                "dataset_index": done.kept[kf.frame_index],
                "submap": output.keyframe_submap[kf.id],
            }
            for kf in output.keyframes
        ],
    )


def _write_metrics(out_dir: Path, metrics: dict) -> None:
    (out_dir / rf.METRICS).write_text(json.dumps(jsonable(metrics), indent=2))


def _per_frame(rows: list[dict]) -> dict:
    stages = sorted({k for row in rows for k in row} - {"frame", "keyframe", "submap"})
    return {k: sum(row.get(k, 0.0) for row in rows) / len(rows) for k in stages}


def _ground_truth_mesh(config, sequence):
    """data.gt_mesh when set (a Replica or ScanNet mesh, whole or already culled), else the
    dataset's own (the synthetic scene), else None. With outputs.cull_gt_mesh the metrics
    then use only the faces the ground-truth poses see (_culled)."""
    if config.data.gt_mesh:
        from glc_slam.io.mesh import read_mesh_ply

        return read_mesh_ply(config.data.gt_mesh)
    return sequence.mesh() if hasattr(sequence, "mesh") else None


def _culled(gt_mesh, gt, view):
    """The ground-truth mesh's faces seen from the ground-truth poses, with the frames'
    camera (glc_slam.evaluation.mesh_depth.cull_to_views)."""
    from glc_slam.evaluation.mesh_depth import cull_to_views

    height, width = view.depth.shape
    faces = cull_to_views(*gt_mesh, gt, view.K, width, height)
    if len(faces) == 0:
        raise ValueError("the ground-truth poses see none of the ground-truth mesh")
    return faces


def _heldout_views(sequence, trajectory, keyframe_frames, positions, submap_ids, every):
    """The held-out frames (glc_slam.evaluation.heldout) as views: each trajectory row's input
    read again from the dataset (`positions`: the row's dataset position), at its estimated
    pose, with the submap that tracked it (`submap_ids`, one per row). A frame that cannot be
    read again is left out."""
    from glc_slam.evaluation import heldout_frames

    if len(positions) != len(trajectory) or len(submap_ids) != len(trajectory):
        raise ValueError(
            f"{len(positions)} timing rows for {len(trajectory)} trajectory frames "
            f"({rf.TIMINGS} and {rf.TRAJ_EST} disagree)"
        )
    views = []
    for row in heldout_frames(len(trajectory), keyframe_frames, every):
        frame, error = _load_frame(sequence, positions[row])
        if frame is None:
            log.warning("held-out frame %d left out: %s", positions[row], error)
            continue
        views.append(
            rf.KeyframeView(
                row,
                submap_ids[row],
                trajectory[row],
                np.asarray(frame.rgb, np.float32),
                np.asarray(frame.depth, np.float32),
                frame.intrinsics.K,
            )
        )
    return views


def _evaluate(out_dir, config, trajectory, gt, views, gaussians, sequence, heldout=None) -> dict:
    """Trajectory, rendering and mesh metrics, each guarded (glc_slam.evaluation.guarded).
    heldout: views of the held-out frames (_heldout_views), scored as the keyframes are."""
    metrics = trajectory_metrics(trajectory, gt)
    if heldout:
        metrics.update(
            guarded(metrics, "heldout_metrics", lambda: rf.heldout_outputs(gaussians, heldout))
            or {}
        )
    gt_mesh = None
    if config.outputs.mesh_voxel_size > 0:
        gt_mesh = guarded(
            metrics, "ground_truth_mesh", lambda: _ground_truth_mesh(config, sequence)
        )
    if gt_mesh is not None and config.outputs.cull_gt_mesh and gt is not None and views:
        culled = guarded(metrics, "gt_mesh_culling", lambda: _culled(gt_mesh, gt, views[0]))
        if culled is not None:
            metrics["gt_mesh_faces"], metrics["gt_mesh_faces_seen"] = len(gt_mesh[1]), len(culled)
            gt_mesh = (gt_mesh[0], culled)
    keyframe_metrics = guarded(
        metrics,
        "keyframe_metrics",
        lambda: rf.keyframe_outputs(
            out_dir,
            gaussians,
            views,
            config.outputs.renders,
            config.outputs.mesh_voxel_size,
            gt_mesh,
            config.outputs.mesh_depth_views,
        ),
    )
    _merge(metrics, keyframe_metrics or {})
    return metrics


def _merge(metrics: dict, new: dict) -> None:
    """metrics.update(new), the reasons under "unavailable" of both kept."""
    reasons = {**metrics.get("unavailable", {}), **new.get("unavailable", {})}
    metrics.update(new)
    if reasons:
        metrics["unavailable"] = reasons


def _plots_and_report(out_dir, metrics, trajectory, gt, keyframe_frames, rows) -> None:
    from glc_slam.app.report import plot_error, plot_timing, write_report
    from glc_slam.evaluation import ate_statistics, plot_trajectory

    plots = out_dir / rf.PLOTS
    plots.mkdir(exist_ok=True)
    if gt is not None and metrics.get("ate_rmse_m") is not None:
        accepted = [
            (lp["query_frame"], lp["match_frame"]) for lp in metrics["loops"] if lp["accepted"]
        ]
        valid = valid_ground_truth(gt)
        if not valid.all():  # frame numbers no longer match: no loop lines, no keyframe marks
            trajectory, gt, accepted, keyframe_frames = trajectory[valid], gt[valid], [], []
        plot_trajectory(
            plots / "trajectory.png", trajectory, gt, title=metrics["sequence"], loops=accepted
        )
        plot_error(plots / "error.png", ate_statistics(trajectory, gt)["errors"], keyframe_frames)
    if rows:
        plot_timing(plots / "timing.png", rows)
    write_report(out_dir, metrics)


# The metrics.json keys (and "unavailable" names) `glc-slam eval` recomputes, by prefix: always
# (the trajectory metrics, the plots and report), and with render from the map and the frames.
TRAJECTORY_METRICS = ("ate_", "plots_and_report")
RENDERED_METRICS = (
    "keyframes_rendered", "psnr_db", "ssim", "depth_", "heldout_", "mesh", "gt_mesh",
    "ground_truth_mesh", "keyframe_metrics",
)  # fmt: skip


def evaluate_run(run_dir, render: bool = True) -> dict:
    """`glc-slam eval`: recomputes the trajectory metrics from traj_est.txt / traj_gt.txt and,
    when the dataset named in config.yaml is readable, the keyframe rendering and mesh metrics
    from submaps/; rewrites metrics.json (timings and memory, which cannot be recomputed,
    are kept), the plots and the report."""
    run_dir = rf.require_run_folder(run_dir)
    config = SystemConfig.from_yaml(run_dir / rf.CONFIG)
    previous = rf.read_json(run_dir / rf.METRICS) if (run_dir / rf.METRICS).is_file() else {}
    # What eval recomputes is never carried over from the old metrics.json: a metric it cannot
    # compute now is null with its reason under "unavailable", not the old value.
    recomputed = TRAJECTORY_METRICS + (RENDERED_METRICS if render else ())
    metrics = {
        key: value
        for key, value in previous.items()
        if key != "unavailable" and not key.startswith(recomputed)
    }
    metrics["unavailable"] = {
        name: reason
        for name, reason in previous.get("unavailable", {}).items()
        if not name.startswith(recomputed)
    }
    _, trajectory, gt = rf.read_trajectories(run_dir)
    keyframes = rf.read_keyframes_meta(run_dir, len(trajectory))
    metrics["frames"] = len(trajectory)
    if render:
        sequence = _recorded_sequence(config)
        views = []
        for number, kf in enumerate(keyframes):
            if not 0 <= kf["dataset_index"] < len(sequence):
                raise ValueError(
                    f"{run_dir / rf.KEYFRAMES_META}: keyframe {number} is dataset frame "
                    f"{kf['dataset_index']}, but {sequence} has {len(sequence)} frames"
                )
            frame = sequence[kf["dataset_index"]]
            views.append(
                rf.KeyframeView(
                    kf["frame"],
                    kf["submap"],
                    trajectory[kf["frame"]],
                    frame.rgb,
                    frame.depth,
                    frame.intrinsics.K,
                )
            )
        gaussians = {info["id"]: g for g, info in rf.read_submaps(run_dir)}
        heldout = None
        if (run_dir / rf.TIMINGS).is_file():  # the rows' dataset positions and submaps
            rows = rf.read_timings(run_dir)
            heldout = guarded(
                metrics,
                "heldout_views",
                lambda: _heldout_views(
                    sequence,
                    trajectory,
                    [kf["frame"] for kf in keyframes],
                    [int(row["frame"]) for row in rows],
                    [int(row["submap"]) for row in rows],
                    config.outputs.heldout_every,
                ),
            )
        _merge(
            metrics, _evaluate(run_dir, config, trajectory, gt, views, gaussians, sequence, heldout)
        )
    else:
        _merge(metrics, trajectory_metrics(trajectory, gt))
    for key in previous:  # recomputed before, not now: null (its reason is under unavailable)
        if key.startswith(recomputed) and key not in metrics:
            metrics[key] = None
    if not metrics["unavailable"]:
        del metrics["unavailable"]
    metrics.setdefault("loops", [])
    metrics.setdefault("sequence", str(run_dir))
    _write_metrics(run_dir, metrics)
    rows = rf.read_timings(run_dir) if (run_dir / rf.TIMINGS).is_file() else []
    _plots_and_report(run_dir, metrics, trajectory, gt, [kf["frame"] for kf in keyframes], rows)
    if rf.is_run_folder(run_dir):  # what eval wrote (a render, a plot) is the run's too
        rf.write_manifest(run_dir)
    return metrics
