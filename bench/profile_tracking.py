"""Where a SLAM frame's time goes: per-part milliseconds of Gauss-Newton tracking (map render,
pyramids, the core's alignment, the rest), counts of kernel launches and host syncs per
frame, and torch.profiler's top operators. Not a test.

Runs CONFIG for --warmup frames, then measures the next --frames frames twice: once with a
CUDA-synchronising timer around each part of tracking (the parts then add up; the syncs
shift time between parts but not the total much), once under torch.profiler (CUPTI sees
every kernel launch and copy, the core's too) for the counts and operator tables, and for
the share of each frame's wall time in which the GPU ran anything (keyframes, which carry
seeding and mapping, apart from the other frames): wall / busy bounds what removing host
syncs and launch gaps (CUDA graphs) could gain. Mapping runs sequentially here
(mapping.concurrent=false first, an override may set it again): the timers synchronise the
device, which a CUDA graph being captured on the worker's stream does not allow.

    python bench/profile_tracking.py configs/sevenscenes/redkitchen.yaml --device cuda \
        data.path=PATH data.width=640 data.height=480 loop.enabled=false
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections import defaultdict

import numpy as np
import torch
from torch.autograd import DeviceType
from torch.profiler import ProfilerActivity, profile, record_function

import glc_slam.ops.align as align_module
import glc_slam.slam.gauss_newton_tracker as tracker_module
from glc_slam.app.run import open_sequence
from glc_slam.config import SystemConfig
from glc_slam.slam.system import System

PARTS: dict = defaultdict(float)  # part -> seconds, this frame
COUNTS: dict = defaultdict(int)  # part -> calls, this frame


def _sync() -> None:
    if torch.cuda.is_available():
        torch.cuda.synchronize()


def timed(name: str, function):
    """function wrapped so that its (synchronised) wall time adds to PARTS[name]."""

    def wrapper(*args, **kwargs):
        _sync()
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            _sync()
            PARTS[name] += time.perf_counter() - start
            COUNTS[name] += 1

    return wrapper


@contextlib.contextmanager
def breakdown():
    """Timers around the parts of Gauss-Newton tracking, removed afterwards."""
    patches = [
        (tracker_module.GaussNewtonTracker, "track", "tracking (all)"),
        (tracker_module, "render_view", "map render + normalise"),
        (tracker_module, "align", "align (all)"),
        (align_module, "_build_pyramid", "pyramids"),
        (align_module, "_core", None),
    ]
    saved = [(owner, attr, getattr(owner, attr)) for owner, attr, _ in patches]
    try:
        for owner, attr, name in patches:
            if name is not None:
                setattr(owner, attr, timed(name, getattr(owner, attr)))
        core = align_module._core

        class CoreTimer:  # the core's align calls, timed; everything else passed through
            def __getattr__(self, attr):
                value = getattr(core, attr)
                return timed("core align", value) if attr.startswith("align_") else value

        align_module._core = CoreTimer()
        yield
    finally:
        for owner, attr, value in saved:
            setattr(owner, attr, value)


def device_intervals(events) -> list[tuple[float, float]]:
    """(start, end) microseconds of every kernel and copy, sorted. Not the device-side
    annotations: a record_function range (ours, the optimiser's step) also shows on the device
    as one interval spanning its kernels and the gaps between them."""
    return sorted(
        (e.time_range.start, e.time_range.end)
        for e in events
        if e.device_type == DeviceType.CUDA and not getattr(e, "is_user_annotation", False)
    )


def gpu_busy_seconds(intervals, window: tuple[float, float]) -> float:
    """Seconds of window = (start, end) in which at least one of the sorted intervals ran
    (their union, clipped to the window). busy / wall bounds what removing host-side waits
    (syncs, launch gaps) could gain: at most wall / busy."""
    low, high = window
    busy_us, current_start, current_end = 0.0, None, None
    for begin, end in intervals:
        begin, end = max(begin, low), min(end, high)
        if end <= begin:
            continue
        if current_end is None or begin > current_end:
            if current_end is not None:
                busy_us += current_end - current_start
            current_start, current_end = begin, end
        else:
            current_end = max(current_end, end)
    if current_end is not None:
        busy_us += current_end - current_start
    return busy_us / 1e6


def print_gpu_busy(events, keyframe_of: dict) -> None:
    """The GPU-busy share of each profiled frame's wall window (a record_function range per
    frame, closed by a synchronisation, so that a frame's kernels end inside its window),
    keyframes (tracking + seeding + mapping) and other frames (tracking) apart."""
    intervals = device_intervals(events)
    windows = {
        e.name: (e.time_range.start, e.time_range.end)
        for e in events
        if e.name in keyframe_of and e.device_type == DeviceType.CPU
    }
    for is_keyframe in (False, True):
        names = [name for name, kf in keyframe_of.items() if kf == is_keyframe and name in windows]
        if not names:
            continue
        wall = sum(windows[n][1] - windows[n][0] for n in names) / 1e6
        busy = sum(gpu_busy_seconds(intervals, windows[n]) for n in names)
        kind = "keyframes" if is_keyframe else "other frames"
        print(
            f"GPU busy, {kind} ({len(names)}): {1000 * busy / len(names):.2f} of "
            f"{1000 * wall / len(names):.2f} ms wall per frame ({100 * busy / wall:.0f}%; the "
            "wall time includes the profiler's overhead)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--warmup", type=int, default=12)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    # Sequential mapping: the timers synchronise the device, which is not allowed while the
    # mapping worker captures a CUDA graph on its own stream (mapping.concurrent).
    sequential = ["mapping.concurrent=false"]
    config = SystemConfig.from_yaml(
        args.config, [*sequential, *args.overrides, f"device={args.device}"]
    )
    sequence = open_sequence(config)
    system = System(config)
    if len(sequence) < args.warmup + 2 * args.frames:
        raise SystemExit(
            f"the sequence has {len(sequence)} frames; --warmup {args.warmup} + 2 x --frames "
            f"{args.frames} = {args.warmup + 2 * args.frames} are needed"
        )
    for i in range(args.warmup):
        system.process(sequence[i])
    card = torch.cuda.get_device_name() if system.device.type == "cuda" else "CPU"
    print(f"device: {card}; torch {torch.__version__}; {config.data.width}x{config.data.height}")

    rows = []
    with breakdown():
        for i in range(args.warmup, args.warmup + args.frames):
            PARTS.clear()
            COUNTS.clear()
            result = system.process(sequence[i])
            rows.append((dict(PARTS), dict(COUNTS), result.timings.get("tracking", 0.0)))
    names = sorted({n for parts, _, _ in rows for n in parts})
    print("| part | ms per frame (mean) | calls per frame |")
    print("|---|---|---|")
    for name in names:
        ms = np.mean([1000 * parts.get(name, 0.0) for parts, _, _ in rows])
        calls = np.mean([counts.get(name, 0) for _, counts, _ in rows])
        print(f"| {name} | {ms:.2f} | {calls:.1f} |")
    stage_ms = 1000 * np.mean([r[2] for r in rows])
    print(f"| System tracking stage (timed parts on) | {stage_ms:.2f} | |")

    activities = [ProfilerActivity.CPU]
    if system.device.type == "cuda":
        _sync()
        activities.append(ProfilerActivity.CUDA)
    tracking_ms = []
    start = args.warmup + args.frames
    keyframe_of = {}  # record_function label -> the frame was a keyframe
    with profile(activities=activities) as prof:
        for i in range(start, start + args.frames):
            label = f"glc_slam frame {i}"
            with record_function(label):
                result = system.process(sequence[i])
                _sync()
            keyframe_of[label] = result.is_keyframe
            tracking_ms.append(1000 * result.timings.get("tracking", 0.0))
            ms = {k: round(v * 1000, 1) for k, v in result.timings.items()}
            print(f"frame {i}: keyframe={result.is_keyframe} {ms}")
    print(f"tracking stage without timers: {np.mean(tracking_ms):.2f} ms per frame (mean)")
    table = prof.key_averages()
    runtime = {e.key: e.count for e in table if e.key.startswith("cuda")}
    for key in sorted(runtime):
        print(f"{key}: {runtime[key] / args.frames:.1f} per frame")
    print(table.table(sort_by="cpu_time_total", row_limit=25, max_name_column_width=50))
    if system.device.type == "cuda":
        print(table.table(sort_by="cuda_time_total", row_limit=20, max_name_column_width=50))
        print_gpu_busy(prof.events(), keyframe_of)


if __name__ == "__main__":
    main()
