"""Dense RGB-D alignment by Gauss-Newton in the core (csrc/align/): the live frame against one
or two reference views, coarse to fine over an image pyramid.

The cost, its Jacobians and the normal equations are stated in csrc/align/align_impl.h:
projective point-to-plane ICP on depth (divided by the Kinect depth noise sigma(z)) plus a
photometric term on intensity with image gradients, Huber IRLS weights on both. The pose
update is a twist (translation, rotation) on the left of cam_from_world, so the returned
information matrix (the Gauss-Newton Hessian at the result) is in the coordinates of
the tracker's pose step (glc_slam.ops.pose_adam) and of the pose graph.

A reference's pixels with alpha below `min_alpha` count as "not covered" (the map has nothing
there yet); a live pixel that lands there is matched against the next reference instead (the
previous frame, in tracking), so that surfaces entering at the border still hold the pose.

The pyramid is built in the core too (csrc/align/pyramid_impl.h: luma, 2x2 block averages,
depth averaged only over the measurements within `depth_jump` of the block's nearest one, so
that foreground and background are never mixed; Sobel gradients), from a render's output as
it is (premultiplied by alpha) or from a camera frame. Each Gauss-Newton step is one core
evaluation: on the GPU two kernels and one small read-back, the 6x6 solve on the host.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from glc_slam._ext import _core
from glc_slam.ops._dispatch import call, workspace
from glc_slam.ops._tensor_arg import tensor_arg


@dataclass
class View:
    """One RGB-D image to align against (a reference) or to align (the live frame)."""

    rgb: torch.Tensor  # (H, W, 3) in [0, 1]
    depth: torch.Tensor  # (H, W) metres, 0 = no measurement
    cam_from_world: np.ndarray | None = None  # (4, 4); references only
    alpha: torch.Tensor | None = None  # (H, W) rendered alpha; None = fully covered
    # rgb and depth are a render's alpha-weighted sums (the rasterizer's output as it is):
    # divided by alpha where it exceeds 1e-3, no data elsewhere (csrc/align/pyramid_impl.h).
    premultiplied: bool = False
    # A live frame that will be the next frame's reference: its pyramid gets the gradients
    # at once, so that it is built once for both uses.
    reference_later: bool = False
    # Pyramids built from this view, by (levels, depth_jump, reference): a view aligned twice
    # (tracking's re-render pass, its retries) is downsampled once.
    cache: dict = field(default_factory=dict, repr=False, compare=False)


@dataclass
class AlignSettings:
    """Plain settings (glc_slam.slam.gauss_newton_tracker fills them from tracking.gauss_newton)."""

    iterations: tuple = (6, 8, 10)  # Gauss-Newton steps per level, finest first
    photometric_weight: float = 0.3
    intensity_sigma: float = 0.02
    depth_sigma_base: float = 0.0012  # metres (Kinect axial noise at 0.4 m)
    depth_sigma_quadratic: float = 0.0019  # metres per m^2
    huber_geometric: float = 3.0  # in units of sigma(z)
    huber_photometric: float = 3.0  # in units of intensity_sigma
    max_distance: float = 0.1  # metres: further apart is not the same surface
    min_alpha: float = 0.9
    max_depth: float = 10.0
    depth_jump: float = 0.1  # metres
    damping: float = 1e-4
    min_translation_step: float = 1e-5  # metres: a smaller step (and rotation) = converged
    min_rotation_step: float = 1e-5  # radians
    max_translation_step: float = 0.2  # metres per step
    max_rotation_step: float = 0.2  # radians per step
    min_residuals: int = 60


@dataclass
class Alignment:
    cam_from_world: np.ndarray  # (4, 4) float64
    information: np.ndarray  # (6, 6) Gauss-Newton Hessian at the result, (v, w) order
    cost: float  # robust cost at the result
    geometric_residuals: int
    photometric_residuals: int
    live_pixels: int  # live pixels with depth on the finest level
    secondary_pixels: int  # matched against the second reference
    geometric_inliers: int  # ICP residuals within the Huber threshold
    condition: float  # largest / smallest eigenvalue of the information (inf: singular)
    min_eigenvalue: float
    iterations: int
    converged: bool
    failure: str = ""  # why the finest level could not be solved ("" when it could)
    extra: dict = field(default_factory=dict)

    @property
    def inlier_ratio(self) -> float:
        """Share of the live pixels with depth whose ICP residual is within the robust
        threshold (robust_threshold x the depth noise at that depth)."""
        return self.geometric_inliers / max(self.live_pixels, 1)

    @property
    def mean_cost(self) -> float:
        return self.cost / max(self.geometric_residuals + self.photometric_residuals, 1)


def _level_cameras(K: np.ndarray, width: int, height: int, levels: int) -> list:
    """(width, height, fx, fy, cx, cy) per level, finest first; pixel centres at integers,
    so a 2x2 block's centre maps to (c + 0.5) / 2 - 0.5."""
    fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    out = []
    for _ in range(levels):
        out.append((float(width), float(height), fx, fy, cx, cy))
        width, height = width // 2, height // 2
        fx, fy = fx / 2, fy / 2
        cx, cy = (cx + 0.5) / 2 - 0.5, (cy + 0.5) / 2 - 0.5
    return out


def pyramid(view: View, levels: int, depth_jump: float, reference: bool) -> list[dict]:
    """Planes per level, finest first: intensity, depth, alpha, grad_x, grad_y (None where
    not needed). All float32 contiguous on the view's device; cached on the view (a pyramid
    with gradients serves a use without them)."""
    with_gradients = (levels, float(depth_jump), True)
    if with_gradients in view.cache:
        return view.cache[with_gradients]
    key = (levels, float(depth_jump), reference or view.reference_later)
    if key not in view.cache:
        view.cache[key] = _build_pyramid(view, levels, depth_jump, key[2])
    return view.cache[key]


_PLANES = ("intensity", "depth", "alpha", "grad_x", "grad_y")


def _build_pyramid(view: View, levels: int, depth_jump: float, gradients: bool) -> list[dict]:
    """One core call (pyramid_impl.h: luma, alpha division of a render, 2x2 block averages
    with the depth rule, Sobel / 8); on the GPU 2 launches per level and no read-back."""
    color = view.rgb.float().contiguous()
    depth = view.depth.float().contiguous()
    alpha = None if view.alpha is None else view.alpha.float().contiguous()
    height, width = depth.shape
    out, specs = [], []
    for level in range(levels):
        shape = (height, width)

        def plane(shape=shape):
            return torch.empty(shape, dtype=torch.float32, device=depth.device)

        planes = {
            "intensity": plane(),
            "depth": plane(),
            "alpha": alpha if level == 0 or alpha is None else plane(),
            "grad_x": plane() if gradients else None,
            "grad_y": plane() if gradients else None,
        }
        out.append(planes)
        specs.append((width, height, [tensor_arg(planes[name]) for name in _PLANES]))
        width, height = width // 2, height // 2
    source = [tensor_arg(color), tensor_arg(depth), tensor_arg(alpha)]
    call("align_pyramid", depth.device, specs, source, view.premultiplied, depth_jump)
    return out


def _check_view(name: str, view: View, shape: tuple, device: torch.device, reference: bool):
    if not isinstance(view.rgb, torch.Tensor) or not isinstance(view.depth, torch.Tensor):
        raise TypeError(f"align: {name} rgb and depth must be torch tensors")
    if tuple(view.rgb.shape) != shape + (3,):
        raise ValueError(
            f"align: {name} rgb must have shape {shape + (3,)}, got {tuple(view.rgb.shape)}"
        )
    if tuple(view.depth.shape) != shape:
        raise ValueError(
            f"align: {name} depth must have shape {shape}, got {tuple(view.depth.shape)}"
        )
    if view.alpha is not None and tuple(view.alpha.shape) != shape:
        raise ValueError(
            f"align: {name} alpha must have shape {shape}, got {tuple(view.alpha.shape)}"
        )
    for tensor in (view.rgb, view.depth, view.alpha):
        if tensor is not None and tensor.device != device:
            raise ValueError(f"align: {name} is on {tensor.device}, the live frame on {device}")
    if reference:
        pose = (
            np.asarray(view.cam_from_world, dtype=np.float64)
            if view.cam_from_world is not None
            else None
        )
        if pose is None or pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise ValueError(f"align: {name} needs a finite (4, 4) cam_from_world")


def _pose_list(pose) -> list:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise ValueError(f"align: a pose must be a finite (4, 4) matrix, got shape {pose.shape}")
    return pose.reshape(-1).tolist()


def _core_params(s: AlignSettings):
    params = _core.AlignParams()
    for name in (
        "photometric_weight",
        "intensity_sigma",
        "depth_sigma_base",
        "depth_sigma_quadratic",
        "huber_geometric",
        "huber_photometric",
        "max_distance",
        "min_alpha",
        "max_depth",
        "depth_jump",
    ):
        setattr(params, name, float(getattr(s, name)))
    solver = _core.AlignSolverSettings()
    solver.damping = float(s.damping)
    solver.min_translation_step = float(s.min_translation_step)
    solver.min_rotation_step = float(s.min_rotation_step)
    solver.max_translation_step = float(s.max_translation_step)
    solver.max_rotation_step = float(s.max_rotation_step)
    solver.min_residuals = int(s.min_residuals)
    return params, solver


def prepare(live: View, references: list[View], K: np.ndarray, settings: AlignSettings):
    """Checks the inputs and builds the pyramids. -> (level specs for the core, the planes
    that must stay alive during the call, the reference poses)."""
    if not 1 <= len(references) <= 2:
        raise ValueError(f"align: 1 or 2 references, got {len(references)}")
    shape = tuple(live.depth.shape)
    device = live.depth.device
    _check_view("live", live, shape, device, reference=False)
    for r, ref in enumerate(references):
        _check_view(f"reference {r}", ref, shape, device, reference=True)
    levels = len(settings.iterations)
    if levels < 1 or any(int(i) < 0 for i in settings.iterations):
        raise ValueError(f"align: iterations must be >= 0 per level, got {settings.iterations}")
    height, width = shape
    if min(height, width) >> (levels - 1) < 8:
        raise ValueError(f"align: {width}x{height} is too small for {levels} pyramid levels")
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise ValueError("align: K must be a finite (3, 3) matrix")
    live_levels = pyramid(live, levels, settings.depth_jump, reference=False)
    ref_levels = [pyramid(r, levels, settings.depth_jump, reference=True) for r in references]
    cameras = _level_cameras(K, width, height, levels)
    specs, keep = [], []
    for level in range(levels):
        planes = [live_levels[level]] + [r[level] for r in ref_levels]
        planes += [dict.fromkeys(_PLANES)] * (3 - len(planes))
        pointers = [tensor_arg(p[name]) for p in planes for name in _PLANES]
        keep.append(planes)
        specs.append((cameras[level], int(settings.iterations[level]), pointers))
    poses = [_pose_list(r.cam_from_world) for r in references]
    return specs, keep, poses


def align(
    live: View,
    references: list[View],
    K: np.ndarray,  # (3, 3) intrinsics of the finest level
    init_cam_from_world: np.ndarray,  # (4, 4)
    settings: AlignSettings | None = None,
) -> Alignment:
    """Aligns the live frame to the references from init_cam_from_world; returns its
    cam_from_world and the quality of the fit (see Alignment)."""
    settings = settings or AlignSettings()
    specs, _keep, poses = prepare(live, references, K, settings)
    params, solver = _core_params(settings)
    init = _pose_list(init_cam_from_world)
    device = live.depth.device
    scratch = _workspace(device)
    raw = call("align", device, specs, poses, init, params, solver, cuda=(tensor_arg(scratch),))
    return Alignment(
        cam_from_world=np.asarray(raw.cam_from_world).reshape(4, 4),
        information=np.asarray(raw.hessian).reshape(6, 6),
        cost=raw.cost,
        geometric_residuals=raw.geometric_residuals,
        photometric_residuals=raw.photometric_residuals,
        live_pixels=raw.live_pixels,
        secondary_pixels=raw.secondary_pixels,
        geometric_inliers=raw.geometric_inliers,
        condition=raw.condition,
        min_eigenvalue=raw.min_eigenvalue,
        iterations=raw.iterations,
        converged=raw.converged,
        failure=raw.failure,
    )


def evaluate(
    live: View,
    references: list[View],
    K: np.ndarray,
    cam_from_world: np.ndarray,
    level: int = 0,
    settings: AlignSettings | None = None,
) -> np.ndarray:
    """The sums of align_impl.h (H's upper triangle, g, cost, counts) at one pose on one
    level: for tests and diagnostics."""
    settings = settings or AlignSettings()
    specs, _keep, poses = prepare(live, references, K, settings)
    params, _ = _core_params(settings)
    x = _pose_list(cam_from_world)
    device = live.depth.device
    scratch = _workspace(device)
    sums = call(
        "align_evaluate", device, specs, poses, x, params, level, cuda=(tensor_arg(scratch),)
    )
    return np.asarray(sums)


def _workspace(device: torch.device) -> torch.Tensor | None:
    """The CUDA aligner's scratch (None on the CPU)."""
    return workspace(device, _core.align_workspace_bytes()) if device.type == "cuda" else None
