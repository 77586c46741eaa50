"""checkpoint.pt: a run's whole state (System and Progress) as plain data, and its checks.

Every `outputs.checkpoint_every` frames `glc-slam run` writes the System and the run's
Progress (glc_slam.io.plain_state: nothing in the file can run code), atomically (a kill
while writing leaves the previous checkpoint); `--resume` continues from it. The frozen
submaps it refers to stay on disk unchanged until the next checkpoint (slam/spill_files.py).

A file a user can be handed may hold anything plain data can: `load_checkpoint` checks
every field the run reads before resuming (its type, its range, and that the fields agree
with one another), and an error names the file and the field; it never surfaces later as an
IndexError inside the pipeline or as a run that silently skips frames.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from glc_slam.app.run_folder import CHECKPOINT
from glc_slam.io.plain_state import PlainDecoder, PlainEncoder

# Bumped whenever what a checkpoint holds changes shape; another format is refused on resume.
# 6: plain data (glc_slam.io.plain_state) instead of pickled glc_slam objects.
# 7: frozen submaps in versioned spill files (glc_slam.slam.spill_files), never rewritten.
# 8: the tracking config in sections (tracking.gauss_newton, tracking.render), two tracker classes.
CHECKPOINT_FORMAT = 8


@dataclass
class Progress:
    """What a run has done so far; saved with the System in checkpoint.pt."""

    next_position: int = 0  # the dataset position to read next
    kept: list = field(default_factory=list)  # dataset positions that became trajectory frames
    skipped: list = field(default_factory=list)  # {"frame": position, "reason": text}
    rows: list = field(default_factory=list)  # per-frame timing rows, one per kept frame
    # frames whose tracking needed a retry or failed: {"frame", "status", "reason", ...}
    tracking: list = field(default_factory=list)
    elapsed: float = 0.0  # seconds of processing so far


def save_checkpoint(out_dir: Path, system, progress: Progress) -> Path:
    from glc_slam import __version__

    path = Path(out_dir) / CHECKPOINT
    partial = path.with_suffix(".partial")
    encoder = PlainEncoder(checkpoint_classes())
    referenced = system.spilled_files()  # the frozen submaps' files this state reads
    state = {
        "format": CHECKPOINT_FORMAT,
        "glc_slam_version": __version__,
        "config": system.config.to_dict(),
        "system": encoder.encode(system, "system"),
        "progress": encoder.encode(progress, "progress"),
    }
    torch.save(state, partial)
    os.replace(partial, path)  # atomic: a kill mid-write keeps the previous checkpoint
    system.checkpoint_written(referenced)  # only now may the previous one's files go
    return path


def load_checkpoint(out_dir: Path, spill_dir: Path | None = None, frames: int | None = None):
    """-> (System, Progress) from out_dir/checkpoint.pt, every field checked; ValueError
    naming the file and the field otherwise. spill_dir: where the run's frozen submaps are
    now (the run folder may have been moved); frames: the sequence's length, which the
    progress must fit."""
    path = Path(out_dir) / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no checkpoint to resume from (run with --checkpoint-every)"
        )
    try:
        state = torch.load(path, weights_only=True)  # plain data: torch's allow-list only
    except (pickle.UnpicklingError, RuntimeError, EOFError) as error:
        reason = (str(error).splitlines() or [type(error).__name__])[0]  # EOFError: no text
        raise ValueError(
            f"{path}: not a glc_slam checkpoint, or a damaged one; it was not loaded "
            f"({reason[:300]})"
        ) from None
    if not isinstance(state, dict) or not {"system", "progress"} <= set(state):
        raise ValueError(f"{path}: not a glc_slam checkpoint (no system/progress)")
    if state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(
            f"{path}: checkpoint format {state.get('format', 1)} (glc_slam "
            f"{state.get('glc_slam_version', 'before 0.2')}), this glc_slam reads format "
            f"{CHECKPOINT_FORMAT}: start the run again"
        )
    from glc_slam.slam.system import System

    decoder = PlainDecoder(checkpoint_classes())
    try:
        system, progress = decoder.decode(state["system"]), decoder.decode(state["progress"])
    except ValueError as error:
        raise ValueError(f"{path}: a damaged glc_slam checkpoint ({error})") from None
    if not isinstance(progress, Progress) or not isinstance(system, System):
        raise ValueError(f"{path}: not a glc_slam checkpoint (no System and progress in it)")
    try:
        _check_progress(progress, frames)
        _check_system(system, progress)
    except _Invalid as error:
        raise ValueError(f"{path}: a damaged glc_slam checkpoint: {error}") from None
    if spill_dir is not None:
        system.resumed_in(spill_dir)
        missing = [p for p in system.spilled_files() if not Path(p).is_file()]
        if missing:
            raise ValueError(f"{path}: the frozen submap file {missing[0]} it refers to is missing")
    return system, progress


class _Invalid(ValueError):
    pass


def _expect(ok: bool, where: str, what: str, value) -> None:
    if not ok:
        text = repr(value)
        text = text if len(text) <= 80 else text[:75] + " ...)"
        raise _Invalid(f"{where} must be {what}, got {text}")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _int_list(value, where: str, low: int, high: int) -> None:
    _expect(isinstance(value, list), where, "a list", value)
    for i, item in enumerate(value):
        _expect(_is_int(item) and low <= item < high, f"{where}[{i}]", f"in [{low}, {high})", item)


def _check_progress(progress: Progress, frames: int | None) -> None:
    n = progress.next_position
    _expect(_is_int(n) and n >= 0, "progress.next_position", "an integer >= 0", n)
    if frames is not None and n > frames:
        raise _Invalid(
            f"progress.next_position is {n}, but the sequence has {frames} frames now: "
            f"frame {frames} on, which the run has read, is missing from the dataset"
        )
    _int_list(progress.kept, "progress.kept", 0, n)
    _expect(
        all(a < b for a, b in zip(progress.kept[:-1], progress.kept[1:], strict=True)),
        "progress.kept",
        "increasing",
        progress.kept,
    )
    for name in ("skipped", "rows", "tracking"):
        items = getattr(progress, name)
        _expect(isinstance(items, list), f"progress.{name}", "a list", items)
        for i, item in enumerate(items):
            _expect(
                isinstance(item, dict) and _is_int(item.get("frame")) and 0 <= item["frame"] < n,
                f"progress.{name}[{i}]",
                f"a dict whose 'frame' is in [0, {n})",
                item,
            )
    _expect(
        len(progress.rows) == len(progress.kept),
        "progress.rows",
        f"one per kept frame ({len(progress.kept)})",
        len(progress.rows),
    )
    _expect(
        isinstance(progress.elapsed, (int, float)) and np.isfinite(progress.elapsed),
        "progress.elapsed",
        "a finite number",
        progress.elapsed,
    )


def _check_system(system, progress: Progress) -> None:
    from glc_slam.config import SystemConfig
    from glc_slam.slam.loop.closer import LoopCloser
    from glc_slam.slam.mapping import SubmapOptimiser
    from glc_slam.slam.slam_map import SlamMap
    from glc_slam.slam.spill_files import SpillFiles
    from glc_slam.slam.system import _PoseRecord
    from glc_slam.slam.tracking import Tracker

    config = system.__dict__.get("config")
    _expect(isinstance(config, SystemConfig), "system.config", "a SystemConfig", config)
    kinds = {
        "tracker": Tracker,
        "map": SlamMap,
        "records": list,
        "timestamps": list,
        "optimisers": dict,
        "generator": torch.Generator,
        "frames_since_keyframe": int,
    }
    for name, kind in kinds.items():
        value = system.__dict__.get(name)
        _expect(isinstance(value, kind), f"system.{name}", f"a {kind.__name__}", value)
    since = system.frames_since_keyframe
    _expect(since >= 0, "system.frames_since_keyframe", ">= 0", since)
    records = system.records
    for i, record in enumerate(records):
        _expect(isinstance(record, _PoseRecord), f"system.records[{i}]", "a pose record", record)
    _expect(
        len(records) == len(progress.kept) == len(system.timestamps),
        "system.records",
        f"one per kept frame ({len(progress.kept)}), as many as timestamps "
        f"({len(system.timestamps)})",
        len(records),
    )
    closer = system.__dict__.get("loop_closer")
    if config.loop.enabled:
        _expect(isinstance(closer, LoopCloser), "system.loop_closer", "a LoopCloser", closer)
    else:
        _expect(closer is None, "system.loop_closer", "None (loop.enabled is false)", closer)
    spill = system.__dict__.get("spill_files")
    if config.submaps.offload:
        _expect(isinstance(spill, SpillFiles), "system.spill_files", "a SpillFiles", spill)
    _check_map(system.map, records)
    last = system.__dict__.get("last_keyframe")
    _expect(
        last is None or last in system.map.keyframes, "system.last_keyframe", "a keyframe id", last
    )
    for key, optimiser in system.optimisers.items():
        _expect(
            isinstance(optimiser, SubmapOptimiser) and key in range(len(system.map.submaps)),
            f"system.optimisers[{key!r}]",
            "a SubmapOptimiser of a submap",
            optimiser,
        )


def _check_map(the_map, records: list) -> None:
    """Submaps in id order, each loaded or spilled; keyframes of known submaps and frames;
    every pose record relative to a keyframe, finite."""
    from glc_slam.slam.gaussians import Keyframe, Submap

    _expect(isinstance(the_map.submaps, list), "system.map.submaps", "a list", the_map.submaps)
    for i, submap in enumerate(the_map.submaps):
        _expect(isinstance(submap, Submap), f"system.map.submaps[{i}]", "a Submap", submap)
        _expect(submap.id == i, f"system.map.submaps[{i}].id", f"{i}", submap.id)
        if not submap.loaded:
            _expect(
                submap.spill_path is not None,
                f"system.map.submaps[{i}]",
                "loaded or spilled to a file",
                None,
            )
    keyframes = the_map.keyframes
    _expect(isinstance(keyframes, dict), "system.map.keyframes", "a dict", keyframes)
    for key, keyframe in keyframes.items():
        _expect(isinstance(keyframe, Keyframe), f"system.map.keyframes[{key}]", "a Keyframe", key)
        _expect(
            the_map.keyframe_submap.get(key, -1) in range(len(the_map.submaps)),
            f"system.map.keyframe_submap[{key}]",
            f"a submap id in [0, {len(the_map.submaps)})",
            the_map.keyframe_submap.get(key),
        )
        _expect(
            _is_int(keyframe.frame_index) and 0 <= keyframe.frame_index < len(records),
            f"system.map.keyframes[{key}].frame_index",
            f"a trajectory frame in [0, {len(records)})",
            keyframe.frame_index,
        )
    for i, record in enumerate(records):
        _expect(
            record.reference_keyframe in keyframes,
            f"system.records[{i}].reference_keyframe",
            "a keyframe id",
            record.reference_keyframe,
        )
        pose = record.kf_from_cam
        _expect(
            isinstance(pose, np.ndarray) and pose.shape == (4, 4) and np.isfinite(pose).all(),
            f"system.records[{i}].kf_from_cam",
            "a finite 4x4 array",
            pose,
        )


def config_differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """'key: a -> b' for every leaf that differs between two config dicts."""
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out += config_differences(x, y, f"{prefix}{key}.")
        elif x != y:
            out.append(f"{prefix}{key}: {x!r} -> {y!r}")
    return out


def checkpoint_classes() -> list:
    """The classes a checkpoint may rebuild (glc_slam.io.plain_state): the System's own and
    its config's. Everything else in it is plain data; a class missing here makes saving fail
    with an error naming where it sits (tests/python/test_checkpoint.py), never silently."""
    import glc_slam.config as config_module
    from glc_slam.ops.posegraph import PoseGraph
    from glc_slam.slam import (
        gauss_newton_tracker,
        gaussians,
        mapping,
        render_tracker,
        slam_map,
        spill_files,
        system,
        uncertainty,
    )
    from glc_slam.slam.loop import closer, descriptors, netvlad_vgg16

    configs = [
        getattr(config_module, name)
        for name in dir(config_module)
        if name.endswith("Config") and dataclasses.is_dataclass(getattr(config_module, name))
    ]
    return [
        *configs,
        gaussians.Keyframe,
        gaussians.Submap,
        closer.LoopCloser,
        closer._Pending,
        closer.Loop,
        slam_map.SlamMap,
        descriptors.KeyframeDatabase,
        descriptors.PlaceRecognizer,
        netvlad_vgg16.OfficialRecognizer,
        mapping.SubmapOptimiser,
        PoseGraph,
        Progress,
        system.System,
        system._PoseRecord,
        spill_files.SpillFiles,
        gauss_newton_tracker.GaussNewtonTracker,
        render_tracker.RenderTracker,
        uncertainty.KeyframeSelector,
    ]
