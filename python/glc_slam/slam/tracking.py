"""Frame-to-model tracking: what every tracker takes and gives, and the tracker a config asks
for.

Two trackers estimate a frame's cam_from_world against the active submap, both from the
constant-velocity prediction cam_from_world_i = (cam_from_world_{i-1} world_from_cam_{i-2})
cam_from_world_{i-1} (Eq. 6 on SE(3)):

- GaussNewtonTracker (`tracking.method: gauss_newton`, the default; settings
  `tracking.gauss_newton`): dense RGB-D alignment to the map rendered at the prediction,
  judged by the alignment's quality and retried from other starts when it fails
  (glc_slam.slam.gauss_newton_tracker);
- RenderTracker (`tracking.method: render`; settings `tracking.render`): the paper's Adam on
  the render loss of Eq. 7 (section IV-A; glc_slam.slam.render_tracker). The Gauss-Newton
  tracker runs it after the alignment when `tracking.gauss_newton.refine_iterations` > 0.

Both implement Tracker.track(submap, live, K, motion, previous) -> TrackingResult and keep only
a running history of their costs; the map is read, never written.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import torch

from glc_slam.config import TrackingConfig
from glc_slam.ops.align import View
from glc_slam.ops.render import rasterize


@dataclass
class TrackingResult:
    cam_from_world: np.ndarray  # (4, 4) float64
    initial_loss: float  # render: Eq. 7 at the start; gauss_newton: robust cost per residual
    final_loss: float
    iterations: int
    fallback: bool  # a retry was needed
    status: str = "tracked"  # "tracked", "recovered" (by a retry) or "lost"
    reason: str = ""  # why the first attempt failed ("" when it did not)
    # which attempt gave the pose: map, previous_pose, coarser, frame_to_frame, features
    attempt: str = "map"
    inlier_ratio: float = float("nan")
    condition: float = float("nan")
    information: np.ndarray | None = None  # (6, 6) Gauss-Newton Hessian, (v, w) order
    details: dict = field(default_factory=dict)

    def quality(self) -> dict:
        """What run.py writes into metrics.json for frames that were not simply tracked."""
        return {
            "status": self.status,
            "reason": self.reason,
            "attempt": self.attempt,
            "inlier_ratio": round(float(self.inlier_ratio), 4),
            "condition": float(self.condition),
            "attempts": dict(self.details),  # attempt -> "ok" or why it failed
        }


@dataclass
class Motion:
    """What tracking knows of the camera's motion before a frame."""

    init_cam_from_world: np.ndarray  # (4, 4) the constant-velocity prediction (Eq. 6)
    previous_cam_from_world: np.ndarray  # (4, 4) the previous frame's pose
    has_velocity: bool = True  # False for the first tracked frame


class Tracker(ABC):
    """The interface of the two trackers (module docstring)."""

    @abstractmethod
    def track(
        self, submap, live: View, K, motion: Motion, previous: View | None = None
    ) -> TrackingResult:
        """The pose of `live` (its rgb (H, W, 3) and depth (H, W)) against the submap, from
        `motion`'s prediction; K (3, 3). previous: the last tracked frame with its
        cam_from_world (the Gauss-Newton tracker's second reference). Without a velocity (the
        first tracked frame: no motion history yet) each tracker widens its search."""


def make_tracker(config: TrackingConfig) -> Tracker:
    """The tracker `config.method` names, with its settings section."""
    # Imported here: both modules import this one (its types).
    from glc_slam.slam.gauss_newton_tracker import GaussNewtonTracker
    from glc_slam.slam.render_tracker import RenderTracker

    if config.method == "render":
        return RenderTracker(config.render)
    return GaussNewtonTracker(config.gauss_newton, config.render)


def render_view(submap, K, shape, cam_from_world: np.ndarray) -> View:
    """The submap rendered at cam_from_world (4, 4) for images of `shape` (H, W), as the
    rasterizer gives it (colour and depth alpha-weighted; the aligner's pyramid divides by
    alpha where the map covers the pixel, csrc/align/pyramid_impl.h), alpha kept for the
    coverage test."""
    height, width = shape
    gaussians = {k: v.detach() for k, v in submap.render_args().items()}
    device = gaussians["means"].device
    pose = torch.tensor(cam_from_world, dtype=torch.float32, device=device)
    with torch.no_grad():
        out = rasterize(**gaussians, cam_from_world=pose, K=K, width=width, height=height)
    return View(out.color, out.depth, cam_from_world, out.alpha, premultiplied=True)


def downscaled(rgb, depth, K, factor: int):
    """(rgb (H, W, 3), depth (H, W), K (3, 3)) at 1/factor of the resolution: every factor-th
    pixel of both (point samples, as the rasterizer samples the map at pixel centres: no
    colour or depth is averaged across an edge), K for those pixels (pixel f*i + o becomes
    pixel i: c' = (c - o) / f, focal lengths / f). factor 1: the inputs themselves."""
    if factor == 1:
        return rgb, depth, K
    offset = factor // 2
    small_rgb = rgb[offset::factor, offset::factor].contiguous()
    small_depth = depth[offset::factor, offset::factor].contiguous()
    small_K = as_numpy(K).copy()
    small_K[:2, :2] /= factor
    small_K[:2, 2] = (small_K[:2, 2] - offset) / factor
    return small_rgb, small_depth, small_K


def as_numpy(K) -> np.ndarray:
    """K (3, 3), a tensor or an array, as float64 NumPy."""
    if isinstance(K, torch.Tensor):
        return K.detach().cpu().numpy().astype(np.float64)
    return np.asarray(K, dtype=np.float64)
