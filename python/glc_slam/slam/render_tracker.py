"""The paper's render-loss tracker (section IV-A, Eq. 7; `tracking.method: render`, settings
`tracking.render`), also the Gauss-Newton tracker's refinement.

A twist xi applied on the left, cam_from_world = exp(xi) cam_from_world_init, is optimised with
Adam (separate steps for rotation and translation; the step runs in the core on the images'
device, glc_slam.ops.pose_adam, so that an iteration waits for the GPU only for the
rasterizer's tile count, and not at all with bounded_binning) on

    L = sum M_inlier M_alpha (lambda_c |C_hat - C|_1 + (1 - lambda_c) |D_hat - D|_1) / (H W)

against the active submap, where D_hat = depth / alpha, M_alpha = [alpha > alpha_threshold]
and M_inlier = [|D_hat - D| < inlier_factor x median]: glc_slam.ops.losses.tracking_loss, one
fused core call (csrc/loss/). The lowest-loss pose of the run is returned.

Failure fallback: when the loss at the initial pose exceeds failure_ratio x the running median
of past initial losses, tracking also starts from the previous pose (zero velocity), both runs
get failure_extra_iterations x the iterations, and the zero-velocity result replaces the other
only when its final loss is below 0.7 x the other's.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from glc_slam.config import RenderTrackingConfig
from glc_slam.ops.align import View
from glc_slam.ops.instance_bounds import InstanceBounds
from glc_slam.ops.losses import tracking_loss
from glc_slam.ops.pose_adam import PoseAdam
from glc_slam.ops.render import rasterize
from glc_slam.ops.se3 import orthonormalised, se3_exp
from glc_slam.slam.tracking import Motion, Tracker, TrackingResult

log = logging.getLogger("glc_slam")


class RenderTracker(Tracker):
    """Adam on the render loss (module docstring); keeps the running history of initial
    losses that its failure test compares against."""

    def __init__(self, config: RenderTrackingConfig):
        self.config = config
        self.history: list[float] = []

    def track(
        self, submap, live: View, K, motion: Motion, previous: View | None = None
    ) -> TrackingResult:
        """Tracker.track; `previous` is not used (the loss compares with the map alone).
        Without a velocity the run gets the fallback's iteration budget from the start."""
        cfg = self.config
        rgb, depth = live.rgb, live.depth
        init = np.asarray(motion.init_cam_from_world, dtype=np.float64)
        before = np.asarray(motion.previous_cam_from_world, dtype=np.float64)
        extra = int(cfg.iterations * cfg.failure_extra_iterations)
        iterations = cfg.iterations if motion.has_velocity else extra
        pose, initial, final = self.optimise(submap, rgb, depth, K, init, iterations)
        fallback = False
        median = float(np.median(self.history)) if len(self.history) >= 3 else None
        self.history = (self.history + [initial])[-50:]
        if median is not None and initial > cfg.failure_ratio * max(median, 1e-9):
            fallback = True
            iterations = extra
            pose, _, final = self.optimise(submap, rgb, depth, K, init, iterations)
            still_pose, _, still_final = self.optimise(submap, rgb, depth, K, before, iterations)
            if still_final < 0.7 * final:
                pose, final = still_pose, still_final
        status = "recovered" if fallback else "tracked"
        reason = "render loss far above its running median" if fallback else ""
        if fallback and final > cfg.failure_ratio * max(median, 1e-9):
            # The retries did not bring the loss back to what tracked frames reach: no pose
            # found here is trusted.
            status = "lost"
            reason = (
                f"render loss {final:.3g} after the retries, > {cfg.failure_ratio:g} x its "
                f"median {median:.3g}"
            )
        if final == 0.0:  # exactly 0: no pixel was compared, the map renders nothing here
            status, reason = "lost", "the map renders nothing at this pose (loss exactly 0)"
        return TrackingResult(
            orthonormalised(pose),
            initial,
            final,
            iterations,
            fallback,
            status=status,
            reason=reason,
            attempt="map",
        )

    def optimise(self, submap, rgb, depth, K, init: np.ndarray, iterations: int):
        """`iterations` Adam steps from init (4, 4) float64 cam_from_world, on rgb (H, W, 3),
        depth (H, W), K (3, 3) -> (best pose, initial loss, best loss). With bounded_binning
        on CUDA, the renders after the first bin with a bound learnt from it (the pose moves
        little), so that no iteration waits for the host (the pose step runs on the device
        too); a run whose bound overflowed is redone with exact counts."""
        bounds = None
        if self.config.bounded_binning and rgb.device.type == "cuda":
            bounds = InstanceBounds(rgb.device)
        result = self._adam(submap, rgb, depth, K, init, iterations, bounds)
        if bounds is not None and bounds.overflowed():
            log.info("tracking: a render exceeded its Gaussian-tile bound; redone counted")
            result = self._adam(submap, rgb, depth, K, init, iterations, None)
        return result

    def _adam(self, submap, rgb, depth, K, init, iterations, bounds):
        """Adam on the twist of cam_from_world = exp(xi^) init, stepped in the core where the
        images are (glc_slam.ops.pose_adam): the gradient the rasterizer writes is read there
        and the next pose written there, so the step adds no wait for the GPU. The losses and
        twists are read back once, after the loop."""
        cfg = self.config
        device = rgb.device
        view = bounds.view("frame") if bounds is not None else None
        optimiser = PoseAdam(
            init, [cfg.translation_lr] * 3 + [cfg.rotation_lr] * 3, device, iterations
        )
        gaussians = {k: v.detach() for k, v in submap.render_args().items()}
        height, width = depth.shape
        losses = torch.empty(iterations + 1, device=device)
        cam_from_world = optimiser.first_pose()
        for step in range(iterations + 1):
            cam_from_world.requires_grad_(step < iterations)
            out = rasterize(
                **gaussians,
                cam_from_world=cam_from_world,
                K=K,
                width=width,
                height=height,
                instance_bound=view,
            )
            loss, _ = tracking_loss(
                out,
                rgb,
                depth,
                color_weight=cfg.color_weight,
                alpha_threshold=cfg.alpha_threshold,
                inlier_factor=cfg.inlier_factor,
            )
            losses[step] = loss.detach()
            if step == iterations:
                break
            (grad_pose,) = torch.autograd.grad(loss, [cam_from_world])
            cam_from_world = optimiser.step(grad_pose, step)
        losses = losses.cpu().numpy().astype(np.float64)
        twists, stopped = optimiser.finish()
        if stopped is not None:  # a gradient was not finite: no later pose is trusted
            losses[stopped + 1 :] = np.inf
        best = int(np.argmin(np.nan_to_num(losses, nan=np.inf)))  # a NaN loss never wins
        return se3_exp(twists[best]) @ init, float(losses[0]), float(losses[best])
