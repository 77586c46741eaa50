"""Frame-to-model tracking (the paper's section IV-A, Eq. 6 and 7).

The pose is initialised by constant velocity, cam_from_world_i = (cam_from_world_{i-1}
world_from_cam_{i-2}) cam_from_world_{i-1} (Eq. 6 on SE(3)), then refined by optimising a
twist xi applied on the left, cam_from_world = exp(xi) cam_from_world_init, with Adam (separate
steps for rotation and translation) on

    L = sum M_inlier M_alpha (lambda_c |C_hat - C|_1 + (1 - lambda_c) |D_hat - D|_1) / (H W)

against the active submap, where D_hat = depth / alpha, M_alpha = [alpha > alpha_threshold]
and M_inlier = [|D_hat - D| < inlier_factor x median]: glc_slam.losses.tracking_loss, one
fused core call (csrc/loss/). The lowest-loss pose of the run is returned. Losses stay on the
device during the loop; the best is picked after it.

Failure fallback: when the loss at the initial pose exceeds failure_ratio x the running
median of past initial losses, the constant-velocity guess is deemed wrong; tracking then
also starts from the previous pose (zero velocity), both runs get failure_extra_iterations x
the iterations, and the zero-velocity result replaces the other only when its final loss is
below 0.7 x the other's (the loss is a masked sum, so a pose that sees less of the map can
score a little lower without being better). This is reported in the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from glc_slam.config import TrackingConfig
from glc_slam.losses import tracking_loss
from glc_slam.pose_optim import Adam, se3_exp, twist_gradient
from glc_slam.render import rasterize


@dataclass
class TrackingResult:
    cam_from_world: np.ndarray  # (4, 4) float64
    initial_loss: float
    final_loss: float
    iterations: int
    fallback: bool


class Tracker:
    def __init__(self, config: TrackingConfig):
        self.config = config
        self.history: list[float] = []

    def _optimise(self, submap, rgb, depth, K, init: np.ndarray, iterations: int):
        """init (4, 4) float64 cam_from_world. The twist, its exponential map, the gradient
        w.r.t. the twist and Adam are float64 NumPy on the host (glc_slam.pose_optim, closed
        forms checked against autograd): on a GPU they were ~50 small torch operations per
        iteration, more host time than the rasterizer's GPU time (BENCHMARKS.md). Only the
        4x4 pose crosses to the device and its 4x4 gradient back."""
        cfg = self.config
        device = rgb.device
        adam = Adam([cfg.translation_lr] * 3 + [cfg.rotation_lr] * 3)
        gaussians = {k: v.detach() for k, v in submap.render_args().items()}
        height, width = depth.shape
        losses = torch.empty(iterations + 1, device=device)
        twists = np.zeros((iterations + 1, 6))
        xi = np.zeros(6)
        for step in range(iterations + 1):
            twists[step] = xi
            pose = se3_exp(xi) @ init
            cam_from_world = torch.tensor(pose, dtype=torch.float32).to(device)
            cam_from_world.requires_grad_(step < iterations)
            out = rasterize(
                **gaussians, cam_from_world=cam_from_world, K=K, width=width, height=height
            )
            loss, _ = tracking_loss(out, rgb, depth, cfg)
            losses[step] = loss.detach()
            if step == iterations:
                break
            (grad_pose,) = torch.autograd.grad(loss, [cam_from_world])
            grad = twist_gradient(xi, pose, grad_pose.cpu().numpy().astype(np.float64))
            if not np.isfinite(grad).all():
                losses[step + 1 :] = float("inf")  # stop here; a later pose never wins
                break
            xi = adam.step(xi, grad)
        # One read-back of the losses, after the loop; a non-finite loss never wins.
        best = int(torch.argmin(torch.nan_to_num(losses, nan=float("inf"))))
        return se3_exp(twists[best]) @ init, float(losses[0]), float(losses[best])

    def track(
        self,
        submap,
        rgb,
        depth,
        K,
        init_cam_from_world,
        previous_cam_from_world,
        has_velocity: bool = True,
    ) -> TrackingResult:
        """has_velocity=False (the first tracked frame: no motion history yet) gives the run
        the fallback's iteration budget from the start."""
        cfg = self.config
        init = np.asarray(init_cam_from_world, dtype=np.float64)
        iterations = (
            cfg.iterations if has_velocity else int(cfg.iterations * cfg.failure_extra_iterations)
        )
        pose, initial, final = self._optimise(submap, rgb, depth, K, init, iterations)
        fallback = False
        median = float(np.median(self.history)) if len(self.history) >= 3 else None
        self.history = (self.history + [initial])[-50:]
        if median is not None and initial > cfg.failure_ratio * max(median, 1e-9):
            fallback = True
            iterations = int(cfg.iterations * cfg.failure_extra_iterations)
            previous = np.asarray(previous_cam_from_world, dtype=np.float64)
            pose, _, final = self._optimise(submap, rgb, depth, K, init, iterations)
            still_pose, _, still_final = self._optimise(submap, rgb, depth, K, previous, iterations)
            if still_final < 0.7 * final:
                pose, final = still_pose, still_final
        return TrackingResult(orthonormalised(pose), initial, final, iterations, fallback)


def orthonormalised(T: np.ndarray) -> np.ndarray:
    """The nearest rigid transform: float32 products drift off SO(3) by ~1e-6 per frame."""
    u, _, vt = np.linalg.svd(T[:3, :3])
    out = T.copy()
    out[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out
