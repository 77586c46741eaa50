"""Typed configuration: YAML files with inheritance, dotted overrides, validated ranges.

A YAML file may name a parent with `inherit_from: relative/or/absolute.yaml`; its keys
override the parent's, recursively. Overrides from the command line are `section.key=value`
strings parsed as YAML scalars. Every value is checked against its declared type and range,
and errors name the key. Thresholds are physical units (metres, degrees, pixels).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

import yaml

CONFIG_DIR = Path(__file__).parent / "configs"  # installed inside the package


def default_config_path() -> Path:
    """The built-in default config (the synthetic loop): what `glc-slam run` and `System()`
    with no config use."""
    for candidate in (
        CONFIG_DIR / "synthetic.yaml",
        Path(__file__).parents[2] / "configs" / "synthetic.yaml",  # a source checkout
    ):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError("the built-in configs/synthetic.yaml was not installed with glc_slam")


def _range(low=None, high=None, choices=None):
    return {"low": low, "high": high, "choices": choices}


def _f(default, low=None, high=None, choices=None, doc=""):
    return field(default=default, metadata={**_range(low, high, choices), "doc": doc})


@dataclass
class DataConfig:
    kind: str = _f(
        "synthetic",
        choices=(
            "synthetic",
            "replica",
            "tum",
            "scannet",
            "7scenes",
            "folder",
            "rosbag",
            "realsense",
            "auto",
        ),  # fmt: skip
    )
    path: str = _f("", doc="dataset folder, or a ROS 1 .bag file (unused for synthetic)")
    gt_mesh: str = _f(
        "",
        doc="ground-truth mesh (PLY, ASCII or binary) for the mesh metrics; empty: the "
        "dataset's own (only the synthetic scene has one)",
    )
    stride: int = _f(1, low=1)
    max_frames: int = _f(0, low=0, doc="0 = all")
    width: int = _f(0, low=0, high=16384, doc="resize to this width (0 = native)")
    height: int = _f(0, low=0, high=16384)
    crop_edge: int = _f(0, low=0, doc="TUM: border cropped after undistortion, pixels")
    color_topic: str = _f("", doc="rosbag: the colour image topic ('' = the bag's only one)")
    depth_topic: str = _f("", doc="rosbag: the depth image topic ('' = the bag's only one)")
    camera_info_topic: str = _f("", doc="rosbag: the CameraInfo topic ('' = found)")
    pose_topic: str = _f("", doc="rosbag: ground-truth poses (PoseStamped, Odometry, /tf)")
    pose_frames: str = _f("", doc="rosbag, pose_topic /tf: 'WORLD CAMERA', the two frames")
    camera_serial: str = _f("", doc="realsense: the device's serial ('' = the first one)")
    camera_width: int = _f(640, low=1, high=16384, doc="realsense: stream size, pixels")
    camera_height: int = _f(480, low=1, high=16384)
    camera_fps: int = _f(30, low=1, high=1000, doc="realsense: frames per second")
    playback: str = _f("", doc="realsense: a recording (.bag / .db3) played instead of a camera")
    record: str = _f(
        "", doc="realsense: folder the camera's frames are written to (a folder dataset)"
    )
    synthetic_frames: int = _f(100, low=2)
    synthetic_seed: int = _f(0)
    synthetic_revisit_yaw_deg: float = _f(
        0.0, low=-90.0, high=90.0, doc="the revisit's camera turned by this (hard loop case)"
    )
    synthetic_revisit_height: float = _f(0.0, low=-0.5, high=0.5, doc="and raised, metres")
    prefetch: int = _f(
        2, low=0, high=16, doc="frames read ahead by a background thread (0 = in the loop)"
    )


@dataclass
class GaussNewtonConfig:
    """tracking.gauss_newton: dense RGB-D alignment to the rendered map (glc_slam.ops.align),
    its quality checks and retries, and the render-loss refinement after it."""

    levels: int = _f(3, low=1, high=6, doc="pyramid levels")
    iterations: int = _f(10, low=1, high=200, doc="Gauss-Newton steps per level, at most")
    # 0.3 measured best of 0.1 / 0.3 / 1 / 3 on the 7-Scenes clip and the synthetic loop.
    photometric_weight: float = _f(0.3, low=0.0, doc="weight of the intensity term")
    intensity_sigma: float = _f(0.02, low=1e-6, high=1.0, doc="intensity noise, [0, 1] units")
    depth_sigma_base: float = _f(0.0012, low=1e-6, doc="depth noise at 0.4 m, metres")
    depth_sigma_quadratic: float = _f(0.0019, low=0.0, doc="depth noise growth, m per m^2")
    robust_threshold: float = _f(3.0, low=0.1, doc="Huber threshold in noise sigmas")
    max_distance: float = _f(0.1, low=1e-3, doc="metres; further from the map: outlier")
    map_min_alpha: float = _f(
        0.9, low=0.0, high=1.0, doc="rendered alpha below: the map has no data there"
    )
    use_previous_frame: bool = _f(
        True, doc="pixels the map does not cover are matched against the previous frame"
    )
    converged_step: float = _f(
        1e-5, low=0.0, doc="a Gauss-Newton step below this (metres and radians): converged"
    )
    rerender: bool = _f(True, doc="render again at the result and align once more")
    feature_recovery: bool = _f(
        True,
        doc="a frame that fails is also aligned from the pose ORB features + PnP (pycolmap) "
        "give against the previous frame",
    )
    feature_min_inliers: int = _f(
        8, low=6, doc="PnP RANSAC inliers for that start (the alignment from it is judged too)"
    )
    refine_iterations: int = _f(
        0,
        low=0,
        high=10000,
        doc="render-loss (Eq. 7) Adam iterations after Gauss-Newton, with tracking.render's "
        "steps and loss weights",
    )
    refine_scale: int = _f(
        1, low=1, high=8, doc="the refinement renders every this-th pixel (2: a quarter of them)"
    )
    min_inlier_ratio: float = _f(
        0.2, low=0.0, high=1.0, doc="share of live depth pixels that must match the model"
    )
    max_condition: float = _f(
        1e6, low=1.0, doc="largest / smallest eigenvalue of the 6x6 information, at most"
    )
    max_correction: float = _f(
        0.3, low=0.0, doc="metres the aligner may move the pose from its start, at most"
    )
    max_correction_deg: float = _f(30.0, low=0.0, high=180.0, doc="degrees, likewise")
    max_cost_ratio: float = _f(
        2.5, low=1.0, doc="robust cost per residual above this x its running median: failed"
    )


@dataclass
class RenderTrackingConfig:
    """tracking.render: the paper's Adam on the render loss of Eq. 7 (the tracker with
    tracking.method: render, and the Gauss-Newton tracker's refinement). Gaussian-SLAM's
    values (60 iterations, steps 2e-3 / 1e-2)."""

    iterations: int = _f(60, low=1, high=10000)
    rotation_lr: float = _f(2e-3, low=0.0, high=1.0, doc="Adam step on the twist's rotation")
    translation_lr: float = _f(1e-2, low=0.0, high=1.0, doc="Adam step, metres")
    color_weight: float = _f(0.6, low=0.0, high=1.0, doc="lambda_c of Eq. 7")
    alpha_threshold: float = _f(0.95, low=0.0, high=1.0, doc="M_alpha: rendered alpha above")
    inlier_factor: float = _f(20.0, low=1.0, doc="M_inlier: |depth error| < factor x median")
    failure_ratio: float = _f(5.0, low=1.0, doc="initial loss > ratio x running median = failure")
    failure_extra_iterations: float = _f(2.0, low=1.0, doc="iterations multiplier on failure")
    bounded_binning: bool = _f(
        False,
        doc="on CUDA, a render-loss run's renders after its first bin with a bound learnt "
        "from it instead of reading the tile count back (one host wait per iteration fewer; "
        "an overflowing run is redone counted, glc_slam.ops.instance_bounds)",
    )


@dataclass
class TrackingConfig:
    method: str = _f(
        "gauss_newton",
        choices=("gauss_newton", "render"),
        doc="gauss_newton: dense RGB-D alignment to the rendered map (glc_slam.ops.align); "
        "render: the paper's Adam on the render loss of Eq. 7",
    )
    gauss_newton: GaussNewtonConfig = field(default_factory=GaussNewtonConfig)
    render: RenderTrackingConfig = field(default_factory=RenderTrackingConfig)


@dataclass
class KeyframeConfig:
    overlap_threshold: float = _f(0.8, low=0.0, high=1.0, doc="new keyframe when r_o below")
    max_interval: int = _f(10, low=1, doc="a keyframe at least every this many frames")
    observed_weight: float = _f(1.0, low=0.0, doc="a Gaussian is observed when sum w >= this")


@dataclass
class SubmapConfig:
    translation_threshold: float = _f(0.5, low=0.0, doc="metres from the global keyframe")
    rotation_threshold: float = _f(50.0, low=0.0, high=180.0, doc="degrees")
    offload: bool = _f(True, doc="frozen submaps and their keyframe images go to disk")


@dataclass
class MappingConfig:
    iterations: int = _f(30, low=0, high=100000, doc="per keyframe")
    first_iterations: int = _f(100, low=0, doc="for the first keyframe of a submap")
    keyframes_per_iteration: int = _f(5, low=1, doc="k of the selection")
    selection: str = _f("uncertainty", choices=("uncertainty", "random"))
    include_current: bool = _f(True, doc="the newest keyframe is always among the k")
    color_weight: float = _f(1.0, low=0.0, doc="lambda_color of Eq. 13")
    depth_weight: float = _f(1.0, low=0.0, doc="lambda_depth")
    depth_l1_weight: float = _f(
        0.0,
        low=0.0,
        doc="weight of a depth L1 with every pixel alike, beside Eq. 10's 1/U-weighted one "
        "(which hardly pulls back a depth that is far off; glc_slam.slam.mapping.plain_depth_l1)",
    )
    reg_weight: float = _f(10.0, low=0.0, doc="lambda_reg")
    ssim_weight: float = _f(0.2, low=0.0, high=1.0, doc="lambda of Eq. 11")
    uncertainty_floor: float = _f(1e-4, low=1e-12, doc="U floor of Eq. 10, m^2")
    pruning_opacity: float = _f(0.1, low=0.0, high=1.0)
    freeze_iterations: int = _f(
        0,
        low=0,
        high=100000,
        doc="when a submap is frozen (a new one starts), this many iterations over all its "
        "keyframes first (the newest not preferred); on-line time, at submap changes only",
    )
    background_iterations: int = _f(
        0,
        low=0,
        high=100000,
        doc="between keyframes, mapping jobs of this many iterations over all the active "
        "submap's keyframes: with mapping.concurrent one whenever the worker is idle (applied "
        "concurrent_lag frames after it started, as a keyframe's), in sequence one at every "
        "frame that is not a keyframe; 0 = mapping only at keyframes",
    )
    final_iterations: int = _f(
        0,
        low=0,
        high=100000,
        doc="System.finish(): this many iterations per submap over all its keyframes, after "
        "the last loop search; timed apart from the on-line frames (metrics.json "
        "refinement_s, fps_with_refinement)",
    )
    concurrent: bool = _f(
        False,
        doc="mapping iterations beside tracking on a background thread (and CUDA stream); "
        "false: in sequence, reproducible (glc_slam.slam.mapping_worker)",
    )
    concurrent_lag: int = _f(
        2,
        low=0,
        high=1000,
        doc="with concurrent: a keyframe's mapping is applied this many frames after the "
        "keyframe (the main thread waits for it there), so that the run does not depend on "
        "timing; 0: at the first frame that finds it done (runs differ, and tracking sees "
        "unoptimised Gaussians longer: less accurate in every run measured, BENCHMARKS.md). "
        "Either way at the latest before the next keyframe",
    )
    bounded_binning: bool = _f(
        False,
        doc="on CUDA, renders of a keyframe after its first in a mapping run bin with a bound "
        "learnt from that first one instead of reading the tile count back (no host sync per "
        "render; an overflowing run is redone counted, glc_slam.ops.instance_bounds)",
    )
    cuda_graph: bool = _f(
        True,
        doc="on CUDA, a mapping run's iterations from the third on replay one captured CUDA "
        "graph (implies bounded_binning; glc_slam.slam.mapping_graph). On by default: "
        "mapping 2.2x (7-Scenes 640x480) / 2.5x (Replica 1200x680) faster at "
        "equal ATE on an H100 (BENCHMARKS.md); false gives the eager iterations",
    )
    # Adam steps; the upper bounds are ~100x the defaults (beyond, the map runs away within a
    # few iterations: Gaussians leave the view and the map empties).
    lr_means: float = _f(1e-4, low=0.0, high=0.01, doc="Adam step, metres")
    lr_colors: float = _f(2.5e-3, low=0.0, high=0.25)
    lr_opacity: float = _f(0.05, low=0.0, high=1.0)
    lr_scales: float = _f(5e-3, low=0.0, high=0.5)
    lr_quats: float = _f(1e-3, low=0.0, high=0.1)


@dataclass
class SeedingConfig:
    alpha_threshold: float = _f(0.6, low=0.0, high=1.0, doc="alpha_thre")
    depth_error_factor: float = _f(20.0, low=1.0, doc="large error: > factor x median")
    points_per_keyframe: int = _f(20000, low=1)
    first_points: int = _f(40000, low=1, doc="for the first keyframe of a submap")
    radius: float = _f(0.01, low=0.0, doc="metres; no new Gaussian within this of an old one")
    neighbours: int = _f(8, low=3, doc="k of the nearest-neighbour scale estimate")
    initial_opacity: float = _f(0.5, low=1e-4, high=0.9999)
    # Depth cameras see the far background too (TUM teddy: 6-9 m behind the bear); left
    # unseeded it renders black (keyframe PSNR 16 dB with a 6 m cut-off, 25 dB seeded;
    # BENCHMARKS.md, map quality). 15 m: beyond what indoor sensors measure.
    max_depth: float = _f(15.0, low=0.0, doc="metres; farther points are not seeded")


@dataclass
class LoopConfig:
    enabled: bool = _f(True, doc="loop closure on/off (the ablation switch)")
    s_local: float = _f(0.8, low=-1.0, high=1.0, doc="local loop similarity threshold")
    exclude_recent_submaps: int = _f(1, low=0, doc="global search skips this many recent submaps")
    temporal_gap: int = _f(5, low=0, doc="loop searches skip keyframes this close in id")
    min_overlap: float = _f(0.2, low=0.0, high=1.0, doc="geometry check: r_o after registration")
    min_keyframe_inlier_ratio: float = _f(
        0.5,
        low=0.0,
        high=1.0,
        doc="a loop edge is measured against the match keyframe's own RGB-D where that "
        "explains this share of the query's depth pixels, else against its submap",
    )
    min_inliers: int = _f(15, low=6, doc="PnP RANSAC inliers for a registration")
    pnp_max_error_px: float = _f(
        3.0, low=0.1, high=100.0, doc="LO-RANSAC reprojection threshold, query pixels"
    )
    fit_keyframes: int = _f(5, low=1, doc="keyframes whose features initialise NetVLAD's centres")
    clusters: int = _f(16, low=2)
    netvlad_checkpoint: str = _f(
        "",
        doc="official NetVLAD (VGG16) checkpoint; empty = "
        "EfficientNet-Lite0 + NetVLAD fitted on the sequence",
    )
    seed: int = _f(0)
    odometry_sigma_m: float = _f(0.02, low=1e-6, doc="sequential edge: translation sigma")
    odometry_sigma_deg: float = _f(1.0, low=1e-6)
    edge_information: str = _f(
        "isotropic",
        choices=("isotropic", "hessian"),
        doc="pose-graph edge weights: the sigmas in every direction, or shaped by the dense "
        "alignment's Gauss-Newton Hessian (glc_slam.slam.loop.edge_information; BENCHMARKS.md)",
    )
    loop_sigma_m: float = _f(0.02, low=1e-6, doc="loop edge sigma at 100 PnP inliers")
    loop_sigma_deg: float = _f(1.0, low=1e-6)
    robust_scale: float = _f(1.0, low=1e-6, doc="Cauchy scale on loop edges, in sigmas")
    refine_iterations: int = _f(10, low=0, doc="mapping iterations after map adjustment")
    # A loop edge whose chi-square (e^T information e) stays above this after optimisation
    # does not agree with the rest of the graph: it is switched off and the graph re-solved.
    # 22.5 = the 99.9 % quantile of chi-square with 6 degrees of freedom.
    # After a loop, frozen submaps whose keyframes moved get a few mapping iterations too
    # (most-moved first), not only the rigid per-keyframe correction (Eq. 15).
    frozen_refine_iterations: int = _f(5, low=0, doc="mapping iterations per corrected submap")
    frozen_refine_submaps: int = _f(4, low=0, doc="at most this many frozen submaps per loop")
    frozen_refine_seconds: float = _f(0.0, low=0.0, doc="time budget for them, 0 = none")
    min_photometric_ncc: float = _f(
        0.6, low=-1.0, high=1.0, doc="appearance check: intensity NCC at the registered pose"
    )
    final_search_keyframes: int = _f(
        5, low=0, doc="when the sequence ends, the newest keyframes searched for loops, 0 = none"
    )
    final_max_loops: int = _f(3, low=1, doc="loops the search at the end may accept")
    candidates_registered: int = _f(
        2, low=1, doc="place-recognition candidates registered, best first, until one is accepted"
    )
    candidates_recorded: int = _f(3, low=1, doc="place-recognition candidates kept on record")
    max_loop_chi2: float = _f(22.5, low=0.0, doc="loop edge consistency test after optimising")
    # A loop whose correction of the query keyframe exceeds what odometry can have drifted
    # since the match (a floor plus a share of the path travelled in between) is refused.
    plausible_drift_m: float = _f(0.15, low=0.0, doc="correction always plausible, metres")
    plausible_drift_ratio: float = _f(0.1, low=0.0, doc="plus this share of the path, m/m")
    plausible_drift_deg: float = _f(10.0, low=0.0, doc="rotation always plausible, degrees")
    plausible_drift_deg_per_m: float = _f(3.0, low=0.0, doc="plus degrees per metre of path")


@dataclass
class OutputConfig:
    renders: int = _f(8, low=0, doc="keyframes written side by side to renders/")
    mesh_voxel_size: float = _f(0.03, low=0.0, doc="metres; TSDF mesh of the map, 0 = no mesh")
    mesh_depth_views: int = _f(
        1000, low=0, doc="random views of the mesh depth L1 (the paper's metric), 0 = none"
    )
    cull_gt_mesh: bool = _f(
        True,
        doc="score the mesh against the ground-truth faces the frames saw (Co-SLAM-style)",
    )
    checkpoint_every: int = _f(0, low=0, doc="frames between checkpoints, 0 = none")
    heldout_every: int = _f(
        5,
        low=0,
        doc="every this many-th non-keyframe is a held-out view: rendered from its estimated "
        "pose, scored as the keyframes are (frames mapping never saw), 0 = none",
    )


@dataclass
class SystemConfig:
    device: str = _f("auto", choices=("auto", "cpu", "cuda"))
    seed: int = _f(0)
    output: str = _f("out", doc="folder for results of `glc-slam run`")
    data: DataConfig = field(default_factory=DataConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    submaps: SubmapConfig = field(default_factory=SubmapConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    seeding: SeedingConfig = field(default_factory=SeedingConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    outputs: OutputConfig = field(default_factory=OutputConfig)

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_dict(cls, values: dict) -> SystemConfig:
        config = cls()
        _update(config, values, "")
        _check_combinations(config)
        return config

    @classmethod
    def from_yaml(cls, path, overrides: list[str] | None = None) -> SystemConfig:
        values = load_yaml_with_inheritance(Path(path))
        for item in overrides or []:
            _apply_override(values, item)
        try:
            return cls.from_dict(values)
        except ValueError as error:  # which file the key came from (or its overrides)
            source = f"{path} with the overrides" if overrides else str(path)
            raise ValueError(f"{source}: {error}") from error

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def write(self, path) -> Path:
        path = Path(path)
        path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        return path

    def checked_copy(self) -> SystemConfig:
        """An independent copy with every value checked as from_dict checks it: a config
        built or changed in Python (`config.tracking.render.iterations = -1`) gets the errors a
        YAML file would, and a System's config stays as it was when the caller changes theirs.
        An attribute no section declares (a typo: `config.traking`) is refused too, rather
        than dropped without a word."""
        _refuse_stray_attributes(self, "")
        return SystemConfig.from_dict(self.to_dict())

    def with_overrides(self, overrides: list[str]) -> SystemConfig:
        values = self.to_dict()
        for item in overrides:
            _apply_override(values, item)
        return SystemConfig.from_dict(values)


def _check_combinations(config: SystemConfig) -> None:
    """Values each valid alone that contradict each other."""
    if config.data.kind == "synthetic" and config.data.path:
        # `glc-slam run --data DIR` with the default config would otherwise run the built-in
        # scene and never read DIR.
        raise ValueError(
            f"data.path is {config.data.path!r} but data.kind is 'synthetic' (the built-in "
            "scene reads no files): pass a config for the dataset (configs/) or add "
            "data.kind=auto"
        )


def load_yaml_with_inheritance(path: Path, seen: tuple = ()) -> dict:
    path = path.resolve()
    if path in seen:
        raise ValueError(f"{path}: inheritance cycle")
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    try:
        values = yaml.load(path.read_text(), Loader=_SafeLoader) or {}
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ValueError(f"{where}: not valid YAML ({problem})") from None
    if not isinstance(values, dict):
        raise ValueError(f"{path}: a config file must hold a mapping")
    parent = values.pop("inherit_from", None)
    if parent is None:
        return values
    base = load_yaml_with_inheritance((path.parent / parent), (*seen, path))
    return _merge(base, values)


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for key, value in top.items():
        out[key] = (
            _merge(out[key], value)
            if isinstance(value, dict) and isinstance(out.get(key), dict)
            else value
        )
    return out


def _apply_override(values: dict, item: str) -> None:
    if "=" not in item:
        raise ValueError(f"override {item!r} must look like section.key=value")
    key, raw = item.split("=", 1)
    parts = key.strip().split(".")
    node = values
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"override {item!r}: {part} is not a section")
    node[parts[-1]] = _scalar(raw)


def _scalar(raw: str):
    """A YAML scalar, except that numbers YAML 1.1 reads as strings ("1e-4", "5E3": no dot)
    are numbers, as a user means them."""
    if not raw.strip():
        return ""
    return yaml.load(raw, Loader=_SafeLoader)


_EXPONENT_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+")


# Nodes a config may hold once its aliases are expanded: real configs hold a few hundred; a
# "billion laughs" file (nested anchors, each alias repeating the one before) holds 10^9 in a
# few hundred bytes, and validating or copying it would take minutes and gigabytes.
MAX_EXPANDED_NODES = 100_000


# Sections and lists nested deeper than this are refused: a config nests three levels; PyYAML
# composes nodes recursively, and 20 000 levels ended in a RecursionError naming no file.
MAX_DEPTH = 64


class _SafeLoader(yaml.SafeLoader):
    """yaml.safe_load's loader (plain data only, nothing constructed from tags), with numbers
    in exponent notation without a dot ("1e-4", "5E3": strings to YAML 1.1) read as floats,
    and refused: documents whose aliases expand past MAX_EXPANDED_NODES, nesting deeper than
    MAX_DEPTH, a key given twice in one mapping (YAML keeps the last silently: a second
    `data:` block would drop the first's keys)."""

    _depth = 0

    def compose_node(self, parent, index):
        if self._depth >= MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark
            )
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        first: dict = {}  # (tag, key text) -> the key's node where it first appears
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.value == "<<":
                continue
            seen = first.setdefault((key_node.tag, key_node.value), key_node)
            if seen is not key_node:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"key {_quoted(key_node.value)} given twice (lines "
                    f"{seen.start_mark.line + 1} and {key_node.start_mark.line + 1}): "
                    "merge the two into one",
                    key_node.start_mark,
                )
        return super().construct_mapping(node, deep)

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            size = _expanded_size(node, {})
            if size > MAX_EXPANDED_NODES:
                raise yaml.YAMLError(
                    f"its aliases expand to more than {MAX_EXPANDED_NODES} values (a config "
                    "holds a few hundred): refused"
                )
        return node


def _expanded_size(node, sizes: dict) -> int:
    """Nodes of `node` with every alias expanded, counted in linear time (an aliased node is
    one object, counted once and reused by its id)."""
    key = id(node)
    if key in sizes:
        return sizes[key]
    sizes[key] = 1  # a node met again while being counted (a recursive alias) counts once
    total = 1
    if isinstance(node, yaml.SequenceNode):
        total += sum(_expanded_size(child, sizes) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        total += sum(_expanded_size(k, sizes) + _expanded_size(v, sizes) for k, v in node.value)
    sizes[key] = min(total, MAX_EXPANDED_NODES + 1)  # no need to count further
    return sizes[key]


_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(_EXPONENT_NUMBER.pattern + "$"), list("-+0123456789.")
)


def _update(obj, values: dict, prefix: str) -> None:
    if not isinstance(values, dict):
        raise ValueError(f"{prefix.rstrip('.') or 'config'} must be a mapping")
    hints = get_type_hints(type(obj))
    fields = {f.name: f for f in dataclasses.fields(obj)}
    for key, value in values.items():
        name = prefix + key
        if key not in fields:
            raise _unknown_key(name, fields)
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            _update(current, value, name + ".")
            continue
        setattr(obj, key, _check(name, value, hints[key], fields[key].metadata))


def _unknown_key(name: str, fields) -> ValueError:
    return ValueError(f"unknown config key {name!r} (known: {', '.join(sorted(fields))})")


def _refuse_stray_attributes(obj, prefix: str) -> None:
    fields = {f.name for f in dataclasses.fields(obj)}
    for key, value in vars(obj).items():
        if key not in fields:
            raise _unknown_key(prefix + key, fields)
        if dataclasses.is_dataclass(value):
            _refuse_stray_attributes(value, prefix + key + ".")


def _quoted(value, limit: int = 100) -> str:
    """repr(value), cut to `limit` characters: a message never quotes a whole large value (an
    alias-expanded list printed as megabytes)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...)"


def _check(name: str, value: Any, kind, meta: dict) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {_quoted(value)}")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {_quoted(value)}")
        if not -(2**63) <= value < 2**63:  # beyond that torch and NumPy fail naming no key
            raise ValueError(f"{name} must fit in 64 bits, got {_quoted(value)}")
    elif kind is float:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise ValueError(f"{name} must be a finite number, got {_quoted(value)}")
        value = float(value)
    elif kind is str and not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {_quoted(value)}")
    low, high, choices = meta.get("low"), meta.get("high"), meta.get("choices")
    if choices is not None and value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {_quoted(value)}")
    if low is not None and value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value}")
    return value
