"""glc_slam.System: the per-frame SLAM loop (tracking, keyframes, submaps, seeding, mapping).

    system = glc_slam.System(config)          # SystemConfig, dict, YAML path or None
    for frame in sequence:
        result = system.process(frame)        # pose, keyframe?, submap id, timings
    output = system.finish()                  # trajectory and submaps

Poses: keyframes store world_from_cam; every other frame stores kf_from_cam relative to its
reference keyframe (the last keyframe when it was tracked), so that it follows its keyframe
when loop closure moves it. The first frame's pose is its ground truth when the frame has one
(so that results are expressed in the dataset's frame), the identity otherwise.
"""

from __future__ import annotations

import ctypes
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from glc_slam.config import SystemConfig, default_config_path
from glc_slam.frame import Frame
from glc_slam.ops.align import View
from glc_slam.ops.render import rasterize
from glc_slam.ops.se3 import orthonormalised, relative_motion
from glc_slam.slam.gaussians import Keyframe, Submap
from glc_slam.slam.keyframes import observed_gaussians, overlap_ratio
from glc_slam.slam.mapping import SubmapOptimiser, seed_gaussians
from glc_slam.slam.mapping_worker import MappingWorker
from glc_slam.slam.slam_map import Correction, SlamMap
from glc_slam.slam.spill_files import SpillFiles
from glc_slam.slam.tracking import Motion, make_tracker

log = logging.getLogger("glc_slam")


@dataclass
class FrameResult:
    index: int  # this frame's row in System.trajectory(); -1 for a refused (skipped) frame
    world_from_cam: np.ndarray  # (4, 4)
    is_keyframe: bool
    submap_id: int
    new_submap: bool
    timings: dict = field(default_factory=dict)  # seconds per stage
    tracking_loss: float = float("nan")
    tracking_fallback: bool = False
    gaussians: int = 0
    skipped: str = ""  # why the frame was refused (then it is not in the trajectory)
    depth_fraction: float = 1.0  # share of pixels with a usable depth measurement
    # tracking's quality when the frame was not simply tracked (TrackingResult.quality())
    tracking: dict = field(default_factory=dict)


@dataclass
class SlamOutput:
    trajectory: np.ndarray  # (N, 4, 4) world_from_cam
    timestamps: np.ndarray  # (N,)
    keyframe_frames: list  # frame index of every keyframe
    submaps: list  # Submap (on the CPU)
    loops: list = field(default_factory=list)  # loop candidates (glc_slam.slam.loop.closer.Loop)
    keyframes: list = field(default_factory=list)  # Keyframe (id, frame_index, pose, images)
    keyframe_submap: dict = field(default_factory=dict)  # keyframe id -> submap id
    refinement_s: float = 0.0  # finish()'s mapping.final_iterations, seconds


@dataclass
class _PoseRecord:
    reference_keyframe: int  # keyframe id; the frame itself when it is a keyframe
    kf_from_cam: np.ndarray  # identity for keyframes


# Below this share of pixels with depth a frame is not tracked or mapped (its pose is
# extrapolated); 1 % of 640x480 is ~3000 pixels, far fewer than tracking needs.
MIN_DEPTH_FRACTION = 0.01


# A source that marks missing depth with NaN (ROS float depth) has flawed pixels in every
# frame: the first frames with flaws are logged in full, the rest counted for finish().
FLAWED_FRAMES_LOGGED = 3


@dataclass(frozen=True)
class _Flaws:
    frame_index: int
    colour: int  # pixels with a non-finite colour channel
    depth: int  # pixels with non-finite or negative depth


@dataclass
class _Step:
    """One frame on its way through System._process."""

    frame: Frame
    index: int  # its row of the trajectory
    start: float  # System._clock() when it arrived
    rgb: np.ndarray | torch.Tensor  # (H, W, 3) sanitised; a tensor on the device once uploaded
    depth: np.ndarray | torch.Tensor  # (H, W)
    usable: float  # share of pixels with depth
    timings: dict = field(default_factory=dict)  # stage -> seconds
    world_from_cam: np.ndarray | None = None  # (4, 4) once tracked
    loss: float = float("nan")  # tracking's final loss
    fallback: bool = False
    quality: dict = field(default_factory=dict)  # TrackingResult.quality() when not "tracked"
    information: np.ndarray | None = None  # (6, 6) tracking's, for the pose graph

    @property
    def K(self) -> np.ndarray:  # (3, 3)
        return self.frame.intrinsics.K


def _first_pose(frame: Frame) -> np.ndarray:
    """The first frame's world_from_cam: its ground truth where it has one (orthonormalised:
    7-Scenes' KinectFusion poses are off by ~1e-4), else the identity."""
    gt = frame.world_from_cam
    if gt is not None and np.isfinite(gt).all():
        return orthonormalised(gt)
    if gt is not None:
        log.warning(
            "frame %d: its ground-truth pose is not finite; starts at identity", frame.index
        )
    return np.eye(4)


def _sanitised(frame: Frame) -> tuple[np.ndarray, np.ndarray, float, _Flaws | None]:
    """Non-finite colour or depth and negative depth become "no measurement" (depth 0,
    colour 0), so that nothing non-finite reaches an optimiser. -> rgb, depth, share of
    pixels with depth, what was masked (None for a clean frame)."""
    rgb = np.ascontiguousarray(frame.rgb, dtype=np.float32)
    depth = np.ascontiguousarray(frame.depth, dtype=np.float32)
    # The common case first: finite extremes (NaN propagates into min and max) and no
    # negative depth mean a clean frame, returned as it is. (A Frame's images are never
    # empty: Intrinsics refuses a 0 size.)
    depth_min = depth.min()
    if np.isfinite([rgb.min(), rgb.max(), depth_min, depth.max()]).all() and depth_min >= 0:
        return rgb, depth, float((depth > 0).mean()), None
    # A pixel's channel sum is non-finite exactly when one of its channels is: Frame bounds
    # finite colour to COLOUR_RANGE, so no finite sum overflows. np.isfinite(rgb).all(-1)
    # gives the same mask, slowly: it made most of the old check's time (the last row of
    # bench/input_check_bench.py).
    bad_rgb = ~np.isfinite(rgb[..., 0] + rgb[..., 1] + rgb[..., 2])
    bad_depth = ~np.isfinite(depth) | (depth < 0)
    flaws = _Flaws(frame.index, int(bad_rgb.sum()), int(bad_depth.sum()))
    rgb, depth = rgb.copy(), depth.copy()  # the caller's arrays stay as they were
    rgb[bad_rgb] = 0.0
    depth[bad_depth | bad_rgb] = 0.0
    return rgb, depth, float((depth > 0).mean()), flaws


def _return_freed_memory() -> None:
    """glibc keeps freed heap memory for reuse instead of returning it to the system; after a
    submap is spilled that memory is not reused soon, and a long run's RSS grew by ~35 MiB
    per 100 frames because of it (bench/memory_bench.py). malloc_trim gives it back."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc: nothing to do
        return
    libc.malloc_trim(0)


def _warn_if_depth_looks_misscaled(frame: Frame) -> None:
    """Indoor RGB-D depth has its median within 0.1-20 m; outside, the depth scale is almost
    always wrong (millimetres read as metres, or the reverse): say which factor fixes it."""
    depth = np.asarray(frame.depth)
    valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size == 0:
        return
    median = float(np.median(valid))
    if 0.1 <= median <= 20.0:
        return
    factor = 10.0 ** round(np.log10(1.5 / median))
    log.warning(
        "frame %d: the median depth is %.4g m, outside the 0.1-20 m of indoor RGB-D; the depth "
        "scale is likely off by %g (the median would be %.3g m)",
        frame.index,
        median,
        factor,
        median * factor,
    )


def _camera(K) -> str:
    K = np.asarray(K)
    return " ".join(f"{v:g}" for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))


def _resolve_device(name: str) -> torch.device:
    if name == "auto":
        from glc_slam.ops.render import cuda_usable

        name = "cuda" if cuda_usable() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device: cuda was asked for but torch sees no CUDA device")
    return torch.device(name)


def _claim_spill_dir(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"spill_dir {folder} is a file, not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    taken = sorted(folder.glob("submap_*.pt"))
    if taken:
        raise ValueError(
            f"spill_dir {folder} holds spilled submaps already ({taken[0].name}, ...: another "
            "System's, or a finished or killed run's): give each System its own empty folder"
        )


class System:
    """The SLAM pipeline, one frame at a time (module docstring). Owns the SlamMap (submaps,
    keyframes), the per-frame pose records, the tracker, one mapping optimiser per submap and
    the loop closer; process(frame) runs tracking -> keyframe check -> seeding + mapping ->
    loop search -> correction, finish() the final loop search and the outputs."""

    def __init__(self, config: SystemConfig | dict | str | Path | None = None, spill_dir=None):
        """spill_dir: where frozen submaps go when config.submaps.offload is on (default: a
        temporary folder, removed by finish()). A folder of the caller's is created if missing
        and must not hold spill files (submap_*.pt) already: they would be overwritten, or be
        another System's, read back as this one's. config None is the built-in default
        (configs/synthetic.yaml, what `glc-slam run` runs); a dict is applied on top of the
        SystemConfig defaults."""
        if config is None:
            config = SystemConfig.from_yaml(default_config_path())
        elif isinstance(config, dict):
            config = SystemConfig.from_dict(config)
        elif isinstance(config, (str, Path)):
            config = SystemConfig.from_yaml(config)
        elif isinstance(config, SystemConfig):
            config = config.checked_copy()  # the caller's object may change after this
        else:
            raise TypeError(
                "config must be a SystemConfig, a dict, a YAML path or None, "
                f"got {type(config).__name__}"
            )
        self.config = config
        self.device = _resolve_device(config.device)
        self.spill_files, self._owns_spill_dir = None, False
        if config.submaps.offload:
            import tempfile

            self._owns_spill_dir = spill_dir is None
            folder = Path(spill_dir or tempfile.mkdtemp(prefix="glc_slam_submaps_"))
            if not self._owns_spill_dir:
                _claim_spill_dir(folder)
            self.spill_files = SpillFiles(folder)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.tracker = make_tracker(config.tracking)
        self._previous_frame = None  # (rgb, depth, cam_from_world) of the last tracked frame
        self.map = SlamMap()  # submaps, keyframes, keyframe -> submap: its only owner
        self.records: list[_PoseRecord] = []
        self.timestamps: list[float] = []
        self.last_keyframe: int | None = None
        self.frames_since_keyframe = 0
        self.optimisers: dict[int, SubmapOptimiser] = {}
        self.mapping_worker = self._new_mapping_worker()
        self.loop_closer = None
        self._final_search_done = False  # finish() searches for loops once
        self.refinement_seconds: float | None = None  # finish()'s final refinement, once
        self._finished = False  # finish() was called: no more frames
        self._in_process = threading.Lock()  # held by the process() call running
        self._flawed_frames = 0  # frames with pixels _sanitised masked
        self.image_size: tuple[int, int] | None = None  # (width, height) of the first frame
        self.camera_K: np.ndarray | None = None  # (3, 3) the first frame's intrinsics
        if config.loop.enabled:
            from glc_slam.slam.loop.closer import LoopCloser

            self.loop_closer = LoopCloser(
                config.loop, config.tracking, config.keyframes.observed_weight, self.device
            )

    # --- public API -----------------------------------------------------------------------
    @property
    def active_submap(self) -> Submap | None:
        return self.map.active_submap

    @property
    def submaps(self) -> list[Submap]:  # read-only view of the map's (SlamMap owns them)
        return self.map.submaps

    @property
    def keyframes(self) -> dict[int, Keyframe]:  # id -> Keyframe, read-only view
        return self.map.keyframes

    @property
    def keyframe_submap(self) -> dict[int, int]:  # keyframe id -> submap id, read-only view
        return self.map.keyframe_submap

    def trajectory(self) -> np.ndarray:  # (N, 4, 4) world_from_cam of the processed frames
        if not self.records:
            return np.zeros((0, 4, 4))
        return np.stack([self._world_from_cam(r) for r in self.records])

    @property
    def spill_dir(self) -> Path | None:  # where frozen submaps are spilled (submaps.offload)
        return None if self.spill_files is None else self.spill_files.folder

    def spilled_files(self) -> list[Path]:
        """The files this state reads its spilled frozen submaps from: what a checkpoint of
        it refers to (glc_slam.slam.spill_files)."""
        return [s.spill_path for s in self.submaps if not s.loaded and s.spill_path is not None]

    def checkpoint_written(self, referenced) -> None:
        """A checkpoint referring to the spill files `referenced` (spilled_files() when it
        was encoded) is on disk: those are kept until the next one, older versions deleted."""
        if self.spill_files is not None:
            self.spill_files.pin(referenced)

    def resumed_in(self, folder) -> None:
        """This System was read from a checkpoint whose frozen submaps are in `folder` now (a
        resumed run folder, maybe moved or copied): they are read and written there, never
        in the old place, and spill files the checkpoint does not refer to (written after it
        by the run that was killed) are removed."""
        if self.spill_files is None:
            return
        for submap in self.submaps:
            if submap.spill_path is not None:
                submap.spill_path = Path(folder) / Path(submap.spill_path).name
        self.spill_files.adopt(folder, self.spilled_files())

    def process(self, frame: Frame) -> FrameResult:
        """One frame through the pipeline (-> its FrameResult; a refused frame has `skipped`
        set and is not in the trajectory). Not thread-safe: call it from one thread, one frame
        at a time; a call while another runs raises RuntimeError."""
        if self._finished:
            # finish() moved the map to the CPU and removed its spill folder: a frame now would
            # meet a map off the tracker's device, or a spilled submap with no file.
            raise RuntimeError(
                f"process(frame {frame.index if isinstance(frame, Frame) else '?'}) after "
                "finish(): a finished System takes no more frames; start a new System"
            )
        # Not thread-safe: a second call while one runs (another thread) would build its own
        # half of the map; it is refused instead of waited for (frames would interleave).
        if not self._in_process.acquire(blocking=False):
            raise RuntimeError(
                "System.process() called while another call is running (from another thread): "
                "a System takes one frame at a time; call it from one thread"
            )
        try:
            result = self._process(frame)
            self._spill_frozen()
        finally:
            self._in_process.release()
        return result

    def _spill_frozen(self) -> None:
        """Frozen submaps read back this frame (loop closure, registration) leave memory again."""
        if self.spill_files is None:
            return
        spilled = False
        for submap in self.submaps[:-1]:
            if submap.loaded:
                # A new version each time, never the file the last checkpoint refers to.
                previous = submap.spill_path
                submap.spill(self.spill_files.next_path(submap.id))
                self.spill_files.superseded(previous)
                spilled = True
        if spilled:
            _return_freed_memory()

    def _process(self, frame: Frame) -> FrameResult:
        """One frame through the pipeline: admit -> start (first frame) or predict (Eq. 6)
        and track -> keyframe decision -> seed, map and close loops (keyframes)."""
        step = self._admit(frame)
        if isinstance(step, str):
            return self._skipped(step)
        if self.mapping_worker is not None and self.mapping_worker.due(step.index):
            self._complete_mapping(step.timings)  # the last keyframe's mapping, done or due
        self._upload(step)
        if step.index == 0:
            step.world_from_cam = _first_pose(frame)
        else:
            t = self._clock()
            init = self._predict(frame)
            if step.usable < MIN_DEPTH_FRACTION:
                return self._extrapolated(step, init)
            self._track(step, init)
            step.timings["tracking"] = self._clock() - t
        # The last tracked frame with its own pose: a frame skipped for lack of depth must not
        # pair these images with its extrapolated pose.
        self._previous_frame = (step.rgb, step.depth, np.linalg.inv(step.world_from_cam))
        t = self._clock()
        is_keyframe = step.index == 0 or self._needs_keyframe(
            step.world_from_cam, step.K, step.depth
        )
        step.timings["keyframe_check"] = self._clock() - t
        if not is_keyframe:
            return self._record_non_keyframe(step)
        return self._record_keyframe(step)

    def _admit(self, frame) -> _Step | str:
        """The frame's checks (-> the reason it is refused) and its sanitised images; the
        first frame also fixes the sequence's image size and camera."""
        if not isinstance(frame, Frame):
            raise TypeError(f"process() takes a glc_slam.Frame, got {type(frame).__name__}")
        frame.check_layout()  # its arrays may have been replaced since it was built
        start = self._clock()
        refusal = self._refusal(frame)
        if refusal:
            return refusal
        rgb, depth, usable, flaws = _sanitised(frame)
        if flaws is not None:
            self._report(flaws)
        index = len(self.records)
        if index == 0:
            _warn_if_depth_looks_misscaled(frame)
            if usable < MIN_DEPTH_FRACTION:
                return f"frame {frame.index}: only {usable:.1%} of the first frame has depth"
            self.image_size = (frame.intrinsics.width, frame.intrinsics.height)
            self.camera_K = np.array(frame.intrinsics.K, dtype=np.float64)
        return _Step(frame, index, start, rgb, depth, usable)

    def _upload(self, step: _Step) -> None:
        # Copied (on the CPU, .to would alias them): keyframes and the previous-frame reference
        # keep these images, and a caller may refill the same arrays for its next frame.
        step.rgb = torch.from_numpy(step.rgb).to(self.device, copy=True)
        step.depth = torch.from_numpy(step.depth).to(self.device, copy=True)
        self.timestamps.append(step.frame.timestamp)

    def _predict(self, frame: Frame) -> np.ndarray:
        """Eq. 6: the constant-velocity prediction of this frame's cam_from_world (4, 4)."""
        previous = self._world_from_cam(self.records[-1])
        before = self._world_from_cam(self.records[-2]) if len(self.records) >= 2 else previous
        return np.linalg.inv(previous @ self._velocity_step(before, previous, frame))

    def _track(self, step: _Step, init: np.ndarray) -> None:
        before = np.linalg.inv(self._world_from_cam(self.records[-1]))
        previous = None if self._previous_frame is None else View(*self._previous_frame)
        result = self.tracker.track(
            self.active_submap,
            View(step.rgb, step.depth),
            step.K,
            Motion(init, before, has_velocity=step.index >= 2),
            previous,
        )
        step.world_from_cam = np.linalg.inv(result.cam_from_world)
        step.loss, step.fallback = result.final_loss, result.fallback
        step.information = result.information
        if result.status != "tracked":
            step.quality = result.quality()
            log.warning(
                "frame %d: tracking %s (%s); pose from the %s attempt, %d iterations",
                step.frame.index,
                result.status,
                result.reason,
                result.attempt,
                result.iterations,
            )

    def _extrapolated(self, step: _Step, init: np.ndarray) -> FrameResult:
        """Nothing to track against: the constant-velocity pose, nothing added to the map."""
        log.warning(
            "frame %d: only %.1f%% of the pixels have depth; pose extrapolated at constant "
            "velocity, frame not mapped",
            step.frame.index,
            100 * step.usable,
        )
        step.world_from_cam = np.linalg.inv(init)
        return self._record_non_keyframe(step)

    def _record_keyframe(self, step: _Step) -> FrameResult:
        new_submap = step.index == 0 or self._exceeds_submap_motion(step.world_from_cam)
        self._insert_keyframe(step, new_submap)
        self.records.append(_PoseRecord(self.last_keyframe, np.eye(4)))
        self.frames_since_keyframe = 0
        return self._result(step, is_keyframe=True, new_submap=new_submap)

    def finish(self) -> SlamOutput:
        """The result. With loop closure, a last loop search first (the sequence may end
        during a revisit, before any new submap would have triggered the global search).
        It ends the run: the map moves to the CPU, and the output holds the map's own
        submaps and keyframes (no copy of a large map); process() refuses later frames.
        A second call gives the same result again."""
        self.sync()
        if self._flawed_frames > FLAWED_FRAMES_LOGGED and not self._finished:
            log.warning(
                "%d of %d frames had non-finite colour or invalid depth pixels, treated as "
                "unmeasured (the first %d were logged)",
                self._flawed_frames,
                len(self.records),
                FLAWED_FRAMES_LOGGED,
            )
        if self.loop_closer is not None and not self._final_search_done:
            self._final_search_done = True
            search = self.loop_closer.final_search(self.map)
            if search.correction is not None:
                self.apply_correction(search.correction)
        if self.refinement_seconds is None:
            self.refinement_seconds = self._final_refinement()
        submaps = [s.to("cpu") for s in self.submaps]  # spilled ones are read back
        if self._owns_spill_dir:
            import shutil

            shutil.rmtree(self.spill_dir, ignore_errors=True)
        self._finished = True
        keyframe_frames = [kf.frame_index for kf in self.keyframes.values()]
        return SlamOutput(
            self.trajectory(),
            np.asarray(self.timestamps),
            keyframe_frames,
            submaps,
            self.loops,
            list(self.keyframes.values()),
            dict(self.keyframe_submap),
            self.refinement_seconds,
        )

    def _final_refinement(self) -> float:
        """mapping.final_iterations over each submap's keyframes, every submap in turn (a
        spilled one is read back onto the device for it). -> seconds taken."""
        iterations = self.config.mapping.final_iterations
        if iterations == 0:
            return 0.0
        start = self._clock()
        for submap in self.submaps:
            self._refine_whole(submap, iterations)
        return self._clock() - start

    def _refine_whole(
        self, submap: Submap, iterations: int, prune: bool = True, include_current=False
    ) -> None:
        """`iterations` mapping iterations on `submap` on the compute device (the submap goes
        back where it was), by default with every keyframe of it alike (the selection's
        coverage labels, not the newest keyframe, decide; None: mapping.include_current)."""
        if iterations == 0 or submap.count == 0:
            return
        home = submap.device
        submap.to(self.device)
        self.optimisers[submap.id].optimise(submap, iterations, prune, include_current)
        submap.to(home)

    # --- internals --------------------------------------------------------------------------
    def _report(self, flaws: _Flaws) -> None:
        self._flawed_frames += 1
        if self._flawed_frames > FLAWED_FRAMES_LOGGED:
            return
        log.warning(
            "frame %d: %d non-finite colour and %d invalid (non-finite or negative) depth "
            "pixels treated as unmeasured%s",
            flaws.frame_index,
            flaws.colour,
            flaws.depth,
            "; further frames with such pixels are counted, not logged (finish() gives the total)"
            if self._flawed_frames == FLAWED_FRAMES_LOGGED
            else "",
        )

    def _velocity_step(self, before, previous, frame) -> np.ndarray:
        """Eq. 6, constant velocity: the last motion (previous_from_next = before_from_previous)
        again, scaled by the ratio of the time steps when frames were dropped or the clock is
        uneven (rotation vector and translation scaled; exact for a constant twist of small
        rotation)."""
        from scipy.spatial.transform import Rotation

        step = np.linalg.inv(before) @ previous
        if len(self.timestamps) < 3:
            return step
        t_before, t_previous = self.timestamps[-3], self.timestamps[-2]
        ratio = (frame.timestamp - t_previous) / max(t_previous - t_before, 1e-9)
        if not np.isfinite(ratio) or abs(ratio - 1.0) < 1e-6:
            return step
        ratio = float(np.clip(ratio, 0.0, 5.0))
        scaled = np.eye(4)
        scaled[:3, :3] = Rotation.from_rotvec(
            Rotation.from_matrix(step[:3, :3]).as_rotvec() * ratio
        ).as_matrix()
        scaled[:3, 3] = step[:3, 3] * ratio
        return scaled

    def _refusal(self, frame: Frame) -> str:
        size = (frame.intrinsics.width, frame.intrinsics.height)
        first = self.image_size
        if self.records and first is not None and size != first:
            # The map, keyframes and tracker's caches are all at the first frame's size.
            return (
                f"frame {frame.index}: image {size[0]}x{size[1]}, the sequence's frames are "
                f"{first[0]}x{first[1]}"
            )
        K = self.camera_K
        if self.records and K is not None and not np.allclose(frame.intrinsics.K, K, rtol=1e-6):
            # Keyframes, the map and the tracker's pyramids are the first frame's camera: a
            # frame of another camera would be tracked as if it were this one.
            return (
                f"frame {frame.index}: intrinsics fx fy cx cy "
                f"{_camera(frame.intrinsics.K)}, the sequence's are {_camera(K)}"
            )
        if not np.isfinite(frame.timestamp):
            return f"frame {frame.index}: timestamp {frame.timestamp} is not finite"
        if self.timestamps and frame.timestamp <= self.timestamps[-1]:
            kind = "duplicates" if frame.timestamp == self.timestamps[-1] else "is before"
            return (
                f"frame {frame.index}: timestamp {frame.timestamp} {kind} the previous "
                f"frame's {self.timestamps[-1]}"
            )
        return ""

    def _skipped(self, reason: str) -> FrameResult:
        active = self.active_submap
        return FrameResult(
            index=-1,  # no row of the trajectory
            world_from_cam=self._world_from_cam(self.records[-1]) if self.records else np.eye(4),
            is_keyframe=False,
            submap_id=active.id if active else -1,
            new_submap=False,
            skipped=reason,
        )

    def _record_non_keyframe(self, step: _Step) -> FrameResult:
        world_from_kf = self.keyframes[self.last_keyframe].world_from_cam
        self.records.append(
            _PoseRecord(self.last_keyframe, np.linalg.inv(world_from_kf) @ step.world_from_cam)
        )
        self.frames_since_keyframe += 1
        self._background_mapping(step.index, step.timings)
        return self._result(step, is_keyframe=False, new_submap=False)

    def _result(self, step: _Step, is_keyframe: bool, new_submap: bool) -> FrameResult:
        step.timings["total"] = self._clock() - step.start
        active = self.active_submap
        return FrameResult(
            index=step.index,
            # A copy: a keyframe's pose is the map's own array, and a caller may change the
            # result in place (to its own frame, say) without moving the keyframe.
            world_from_cam=step.world_from_cam.copy(),
            is_keyframe=is_keyframe,
            submap_id=active.id,
            new_submap=new_submap,
            timings=step.timings,
            tracking_loss=step.loss,
            tracking_fallback=step.fallback,
            gaussians=active.count,
            depth_fraction=step.usable,
            tracking=step.quality,
        )

    def _clock(self) -> float:
        # CUDA work is asynchronous: a stage's time is only its own once the queue is drained.
        # One synchronisation per stage boundary (a handful per frame), never inside a loop.
        # Only this thread's stream: with mapping.concurrent the worker's stays busy meanwhile.
        if self.device.type == "cuda":
            torch.cuda.current_stream(self.device).synchronize()
        return time.perf_counter()

    def _world_from_cam(self, record: _PoseRecord) -> np.ndarray:
        return self.keyframes[record.reference_keyframe].world_from_cam @ record.kf_from_cam

    def _observed(self, world_from_cam, K, shape) -> torch.Tensor:
        weight = self.config.keyframes.observed_weight
        return observed_gaussians(self.active_submap, world_from_cam, K, shape, weight)

    def _needs_keyframe(self, world_from_cam, K, depth) -> bool:
        if self.frames_since_keyframe + 1 >= self.config.keyframes.max_interval:
            return True
        last = self.keyframes[self.last_keyframe]
        if self.active_submap.count == 0:
            return True
        current = self._observed(world_from_cam, K, depth.shape)
        previous = self._observed(last.world_from_cam, last.K, last.depth.shape)
        return overlap_ratio(current, previous) < self.config.keyframes.overlap_threshold

    def _exceeds_submap_motion(self, world_from_cam) -> bool:
        anchor = self.keyframes[self.active_submap.global_keyframe_id].world_from_cam
        translation, rotation = relative_motion(anchor, world_from_cam)
        cfg = self.config.submaps
        return translation > cfg.translation_threshold or rotation > cfg.rotation_threshold

    def _insert_keyframe(self, step: _Step, new_submap: bool) -> None:
        """The keyframe (a new submap first when due), its seeded Gaussians, its mapping
        (here, or submitted to the worker) and its loop search."""
        index, world_from_cam, timings = step.index, step.world_from_cam, step.timings
        rgb, depth, K = step.rgb, step.depth, step.K
        # One keyframe's mapping at a time: the previous one is applied (and its loop search
        # run) before this keyframe changes the map.
        self._complete_mapping(timings)
        if new_submap:
            if self.active_submap is not None and self.config.mapping.freeze_iterations:
                t = self._clock()
                self._refine_whole(self.active_submap, self.config.mapping.freeze_iterations)
                timings["freeze_refinement"] = self._clock() - t
            submap = self.map.add_submap(self.device)
            self.optimisers[submap.id] = SubmapOptimiser(
                self.config.mapping, self.config.keyframes.observed_weight, self.generator
            )
        submap = self.active_submap
        keyframe = self.map.add_keyframe(index, world_from_cam, rgb, depth, K, step.information)
        keyframe_id = keyframe.id
        self.last_keyframe = keyframe_id

        t = self._clock()
        out = None
        if submap.count:
            cam_from_world = torch.as_tensor(
                np.linalg.inv(world_from_cam), dtype=torch.float32, device=self.device
            )
            with torch.no_grad():
                out = rasterize(
                    **submap.render_args(),
                    cam_from_world=cam_from_world,
                    K=K,
                    width=depth.shape[1],
                    height=depth.shape[0],
                )
        first = len(submap.keyframes) == 1
        seeding = self.config.seeding
        budget = seeding.first_points if first else seeding.points_per_keyframe
        seed_gaussians(
            submap, rgb, depth, K, world_from_cam, out, seeding, budget, keyframe_id, self.generator
        )
        timings["seeding"] = self._clock() - t
        mapping = self.config.mapping
        iterations = mapping.first_iterations if first else mapping.iterations
        optimiser = self.optimisers[submap.id]
        if self.mapping_worker is not None:
            self.mapping_worker.submit(optimiser, submap, iterations, keyframe, new_submap, index)
            return
        t = self._clock()
        optimiser.optimise(submap, iterations)
        timings["mapping"] = self._clock() - t
        self._loop_search(keyframe, new_submap, timings)

    def _background_mapping(self, index: int, timings: dict) -> None:
        """mapping.background_iterations on the active submap at a frame that is not a
        keyframe: a job for the idle worker (mapping.concurrent), else run here."""
        iterations = self.config.mapping.background_iterations
        submap = self.active_submap
        if iterations == 0 or submap is None or submap.count == 0:
            return
        optimiser = self.optimisers[submap.id]
        worker = self.mapping_worker
        if worker is not None:
            if not worker.pending:
                worker.submit(optimiser, submap, iterations, None, False, index, False)
            return
        t = self._clock()
        optimiser.optimise(submap, iterations, include_current=False)
        timings["background_mapping"] = self._clock() - t

    def _loop_search(self, keyframe, new_submap: bool, timings: dict) -> None:
        if self.loop_closer is None:
            return
        t = self._clock()
        search = self.loop_closer.add_keyframe(self.map, keyframe, new_submap)
        if search.correction is not None:
            self.apply_correction(search.correction)
        timings["loop_closure"] = timings.get("loop_closure", 0.0) + self._clock() - t

    def _complete_mapping(self, timings: dict) -> None:
        """Concurrent mapping: waits for the keyframe's mapping in flight (if any), puts its
        result into the submap and runs the keyframe's loop search (mapping_worker's rule).
        The wait is this frame's `mapping` time."""
        worker = self.mapping_worker
        if worker is None or not worker.pending:
            return
        t = self._clock()
        job, result = worker.take()
        job.optimiser.apply(job.submap, result)
        timings["mapping"] = timings.get("mapping", 0.0) + self._clock() - t
        if job.keyframe is not None:  # a background job has no keyframe to search with
            self._loop_search(job.keyframe, job.new_submap, timings)

    def sync(self) -> None:
        """Finishes and applies the mapping running beside tracking (mapping.concurrent), so
        that the map is complete before it is read from outside. A no-op otherwise."""
        self._complete_mapping({})

    def __getstate__(self) -> dict:
        # A checkpoint holds the map, not the background thread. A pending mapping is waited
        # for but stays pending: its finished result goes into the checkpoint and is applied
        # at the frame where the uninterrupted run applies it (mapping_worker's rule), so a
        # resumed run repeats an uninterrupted one with mapping.concurrent_lag too.
        worker = self.mapping_worker
        state = dict(self.__dict__)
        state["mapping_worker"] = None
        state.pop("_in_process", None)  # a lock: this process's, not the run's
        state["_pending_mapping"] = worker.snapshot() if worker is not None else None
        return state

    def __setstate__(self, state: dict) -> None:
        pending = state.pop("_pending_mapping", None)
        self.__dict__.update(state)
        self._in_process = threading.Lock()
        self.mapping_worker = self._new_mapping_worker()
        if self.mapping_worker is not None:
            self.mapping_worker.restore(pending)

    def _new_mapping_worker(self) -> MappingWorker | None:
        mapping = self.config.mapping
        return MappingWorker(self.device, mapping.concurrent_lag) if mapping.concurrent else None

    def apply_correction(self, correction: Correction) -> list[int]:
        """A loop closure's correction: the map moves (keyframes, and the Gaussians with their
        keyframes, Eq. 15), then the active submap gets loop.refine_iterations mapping
        iterations and the frozen submaps the loop moved a few of their own
        (_refine_frozen). -> the frozen submaps refined."""
        self.map.apply_correction(correction)
        if self._previous_frame is not None and self.last_keyframe is not None:
            # The last tracked frame (the next frame's second reference) moves with the
            # newest keyframe, as the pose records do: its pose must not stay where the loop
            # moved the map away from.
            rgb, depth, cam_from_world = self._previous_frame
            moved = correction.world_after_from_world_before.get(self.last_keyframe)
            if moved is not None:
                self._previous_frame = (rgb, depth, cam_from_world @ np.linalg.inv(moved))
        active = self.active_submap
        self.optimisers[active.id].optimise(active, self.config.loop.refine_iterations, prune=False)
        return self._refine_frozen(correction.world_after_from_world_before)

    def _refine_frozen(self, corrections: dict) -> list[int]:
        """A few mapping iterations on the frozen submaps whose keyframes the loop moved
        (by > 5 mm or 0.25 deg), most-moved first, at most loop.frozen_refine_submaps of them
        and, with loop.frozen_refine_seconds > 0, within that time (then the run is no longer
        reproducible across machines; the default bound is the count). -> refined ids."""
        cfg = self.config.loop
        if cfg.frozen_refine_iterations == 0 or cfg.frozen_refine_submaps == 0:
            return []
        moved = []
        for submap in self.submaps[:-1]:
            shifts = [  # each keyframe's camera: before the loop -> now
                relative_motion(
                    np.linalg.inv(corrections[kf.id]) @ kf.world_from_cam, kf.world_from_cam
                )
                for kf in submap.keyframes
                if kf.id in corrections
            ]
            largest = max(shifts, default=(0.0, 0.0))
            if largest[0] > 0.005 or largest[1] > 0.25:
                moved.append((largest[0] + 0.01 * largest[1], submap))
        moved.sort(key=lambda item: -item[0])
        start, refined = time.perf_counter(), []
        for _, submap in moved[: cfg.frozen_refine_submaps]:
            if (
                cfg.frozen_refine_seconds
                and time.perf_counter() - start > cfg.frozen_refine_seconds
            ):
                log.info("loop: frozen submap refinement stopped at its time budget")
                break
            self._refine_whole(
                submap, cfg.frozen_refine_iterations, prune=False, include_current=None
            )
            refined.append(submap.id)
        return refined

    @property
    def loops(self) -> list:
        return [] if self.loop_closer is None else list(self.loop_closer.loops)
