"""Frame-to-model tracking: dense Gauss-Newton RGB-D alignment against the rendered map
(the default, `tracking.method: gauss_newton`), or the paper's render-loss tracker
(section IV-A, Eq. 6 and 7; `tracking.method: render`).

Both start from the constant-velocity prediction, cam_from_world_i = (cam_from_world_{i-1}
world_from_cam_{i-2}) cam_from_world_{i-1} (Eq. 6 on SE(3)).

gauss_newton: the active submap is rendered once at the prediction (colour, depth, alpha) and
the live frame is aligned to that view coarse to fine (glc_slam.ops.align: point-to-plane ICP +
photometric term, Huber IRLS, pyramid). Pixels where the map has no data (rendered alpha
below map_min_alpha) are matched against the previous frame instead. With `rerender` the map
is rendered again at the result and the finer levels are aligned once more (the map seen from
the right place covers the view better); `refine_iterations` > 0 adds the paper's render-loss
Adam steps from there. The frame is judged by the alignment's quality: the share of live depth
pixels that matched the model within the robust threshold (min_inlier_ratio), the
conditioning of the 6x6 information (max_condition), whether the finest level could be solved
at all, how far the pose moved from its start (max_correction, max_correction_deg) and the
robust cost per residual against its running median (max_cost_ratio). A frame that fails is
tracked again (1) from the previous pose (zero velocity), (2) from the prediction with one
more, coarser pyramid level, (3) frame to frame against the previous frame alone, (4) from
the pose ORB features and PnP give against the previous frame (feature_recovery: motion
beyond the aligner's basin, whatever the velocity said); the best attempt that passes is
kept, and the outcome, with the reason, is in the result (status "tracked", "recovered" or
"lost"). A lost frame keeps the best pose found, and says so.

render: a twist xi applied on the left, cam_from_world = exp(xi) cam_from_world_init, is
optimised with Adam (separate steps for rotation and translation; the step runs in the core
on the images' device, glc_slam.ops.pose_adam, so that an iteration waits for the GPU only
for the rasterizer's tile count, and not at all with tracking.bounded_binning) on

    L = sum M_inlier M_alpha (lambda_c |C_hat - C|_1 + (1 - lambda_c) |D_hat - D|_1) / (H W)

against the active submap, where D_hat = depth / alpha, M_alpha = [alpha > alpha_threshold]
and M_inlier = [|D_hat - D| < inlier_factor x median]: glc_slam.ops.losses.tracking_loss, one
fused core call (csrc/loss/). The lowest-loss pose of the run is returned. Its failure
fallback: when the loss at the initial pose exceeds failure_ratio x the running median of
past initial losses, tracking also starts from the previous pose (zero velocity), both runs
get failure_extra_iterations x the iterations, and the zero-velocity result replaces the other
only when its final loss is below 0.7 x the other's.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np
import torch

from glc_slam.config import TrackingConfig
from glc_slam.ops.align import Alignment, AlignSettings, View, align
from glc_slam.ops.instance_bounds import InstanceBounds
from glc_slam.ops.losses import tracking_loss
from glc_slam.ops.pose_adam import PoseAdam
from glc_slam.ops.render import rasterize
from glc_slam.ops.se3 import orthonormalised, relative_motion, se3_exp
from glc_slam.slam.feature_registration import RgbdImage, register_features

log = logging.getLogger("glc_slam")


@dataclass
class TrackingResult:
    cam_from_world: np.ndarray  # (4, 4) float64
    initial_loss: float  # render: Eq. 7 at the start; gauss_newton: robust cost per residual
    final_loss: float
    iterations: int
    fallback: bool  # a retry was needed
    status: str = "tracked"  # "tracked", "recovered" (by a retry) or "lost"
    reason: str = ""  # why the first attempt failed ("" when it did not)
    # which attempt gave the pose: map, previous_pose, coarser, frame_to_frame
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


def align_settings(
    cfg: TrackingConfig, shape: tuple, levels: int | None = None, extra_levels: int = 0
) -> AlignSettings:
    """The aligner's plain settings from the tracking config for images of `shape` (H, W):
    align_levels (+ extra_levels: a coarser start), or fewer where the image is too small for
    them (the coarsest level keeps at least 8 pixels a side); `levels` runs only the finest
    levels (the others get no steps)."""
    n = cfg.align_levels + extra_levels
    while n > 1 and min(shape) >> (n - 1) < 8:
        n -= 1
    active = n if levels is None else min(levels, n)
    iterations = tuple(cfg.align_iterations if level < active else 0 for level in range(n))
    return AlignSettings(
        iterations=iterations,
        photometric_weight=cfg.photometric_weight,
        intensity_sigma=cfg.intensity_sigma,
        depth_sigma_base=cfg.depth_sigma_base,
        depth_sigma_quadratic=cfg.depth_sigma_quadratic,
        huber_geometric=cfg.robust_threshold,
        huber_photometric=cfg.robust_threshold,
        max_distance=cfg.max_distance,
        min_alpha=cfg.map_min_alpha,
        min_translation_step=cfg.converged_step,
        min_rotation_step=cfg.converged_step,
    )


def alignment_failure(
    a: Alignment, cfg: TrackingConfig, start: np.ndarray, cost_median: float | None = None
) -> str:
    """Why an alignment started at `start` (cam_from_world) does not count as tracked ("" when
    it does): the finest level could not be solved; fewer than min_inlier_ratio of the live
    depth pixels match within the robust threshold; the 6x6 information is ill-conditioned;
    the pose moved further from its start than a frame's motion can explain; or its robust
    cost per residual is far above the running median of tracked frames (cost_median)."""
    if a.failure:
        return a.failure
    if not np.isfinite(a.cam_from_world).all():
        return "non-finite pose"
    # the camera's motion from start to the result: world_from_start^-1 world_from_result
    moved, turned = relative_motion(np.linalg.inv(start), np.linalg.inv(a.cam_from_world))
    if moved > cfg.max_correction or turned > cfg.max_correction_deg:
        return f"moved {moved:.2f} m / {turned:.1f} deg from its start"
    if cost_median is not None and a.mean_cost > cfg.max_cost_ratio * cost_median:
        return f"cost {a.mean_cost:.3g} > {cfg.max_cost_ratio:g} x its median {cost_median:.3g}"
    if a.inlier_ratio < cfg.min_inlier_ratio:
        return f"inlier ratio {a.inlier_ratio:.2f} < {cfg.min_inlier_ratio:.2f}"
    if not a.condition <= cfg.max_condition:
        return f"ill-conditioned (condition {a.condition:.3g} > {cfg.max_condition:.3g})"
    return ""


@dataclass
class Motion:
    """What tracking knows of the camera's motion before a frame."""

    init_cam_from_world: np.ndarray  # (4, 4) the constant-velocity prediction (Eq. 6)
    previous_cam_from_world: np.ndarray  # (4, 4) the previous frame's pose
    has_velocity: bool = True  # False for the first tracked frame


class Tracker:
    """Estimates a frame's camera pose against the active submap: track() runs the configured
    method (Gauss-Newton alignment to the rendered map, or the paper's render-loss Adam),
    judges the result (inlier ratio, cost against its running median, conditioning, motion)
    and retries from other starts when it fails; the TrackingResult says which attempt gave
    the pose and why the first one failed. Keeps only its running cost history and the last
    live view's pyramid; the map is read, never written."""

    def __init__(self, config: TrackingConfig):
        self.config = config
        self.history: list[float] = []
        # The last live frame's View: the next frame's second reference, pyramid included.
        self._last_live: View | None = None

    def __getstate__(self) -> dict:
        # The pyramid cache is rebuilt from the next frame on; checkpoints do not carry it.
        return {**self.__dict__, "_last_live": None}

    # --- the paper's render-loss tracker --------------------------------------------------
    def _optimise(self, submap, rgb, depth, K, init: np.ndarray, iterations: int):
        """init (4, 4) float64 cam_from_world -> (best pose, initial loss, best loss). With
        bounded_binning on CUDA, the renders after the first bin with a bound learnt from it
        (the pose moves little), so that no iteration waits for the host (the pose step runs
        on the device too); a run whose bound overflowed is redone with exact counts."""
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

    def _track_render(self, submap, rgb, depth, K, init, previous, has_velocity):
        cfg = self.config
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
            pose, _, final = self._optimise(submap, rgb, depth, K, init, iterations)
            still_pose, _, still_final = self._optimise(submap, rgb, depth, K, previous, iterations)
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

    # --- Gauss-Newton alignment -----------------------------------------------------------
    def map_view(self, submap, K, shape, cam_from_world: np.ndarray) -> View:
        """The active submap rendered at cam_from_world, as the rasterizer gives it (colour and
        depth alpha-weighted; the aligner's pyramid divides by alpha where the map covers the
        pixel, csrc/align/pyramid_impl.h), alpha kept for the coverage test."""
        height, width = shape
        gaussians = {k: v.detach() for k, v in submap.render_args().items()}
        device = gaussians["means"].device
        pose = torch.tensor(cam_from_world, dtype=torch.float32, device=device)
        with torch.no_grad():
            out = rasterize(**gaussians, cam_from_world=pose, K=K, width=width, height=height)
        return View(out.color, out.depth, cam_from_world, out.alpha, premultiplied=True)

    def _align_to_map(self, submap, live, K, start, previous_view, settings):
        refs = [self.map_view(submap, K, live.depth.shape, start)]
        if previous_view is not None:
            refs.append(previous_view)
        return align(live, refs, _as_numpy(K), start, settings)

    def _gauss_newton(self, submap, live, K, start, previous_view, extra_levels=0) -> Alignment:
        cfg = self.config
        shape = tuple(live.depth.shape)
        settings = align_settings(cfg, shape, extra_levels=extra_levels)
        result = self._align_to_map(submap, live, K, start, previous_view, settings)
        if cfg.rerender and not result.failure:
            again = self._align_to_map(
                submap, live, K, result.cam_from_world, previous_view, align_settings(cfg, shape, 2)
            )
            if not again.failure:
                again.iterations += result.iterations
                result = again
        return result

    def _track_gauss_newton(
        self, submap, rgb, depth, K, init, previous, previous_frame, has_velocity=True
    ):
        cfg = self.config
        # Without a motion history the start is off by the whole inter-frame motion, not by
        # its change: the first attempt then starts one pyramid level coarser (a wider basin).
        extra = 0 if has_velocity else 1
        live = View(rgb, depth, reference_later=cfg.use_previous_frame)
        previous_view = None
        if previous_frame is not None and cfg.use_previous_frame:
            last = self._last_live
            rgb_before, depth_before, _ = previous_frame
            if last is not None and last.rgb is rgb_before and last.depth is depth_before:
                # Same images as last frame's live view: its pyramid is reused.
                previous_view = dataclasses.replace(last, cam_from_world=previous_frame[2])
            else:
                previous_view = View(*previous_frame)
        self._last_live = live
        median = float(np.median(self.history)) if len(self.history) >= 5 else None

        def failure(start, a):
            return alignment_failure(a, cfg, start, median)

        first = self._gauss_newton(submap, live, K, init, previous_view, extra_levels=extra)
        attempts = [("map", init, first)]
        reason = failure(init, attempts[0][2])
        if reason:
            retry = self._gauss_newton(submap, live, K, previous, previous_view, extra)
            attempts.append(("previous_pose", previous, retry))
            coarser = self._gauss_newton(submap, live, K, init, previous_view, extra + 1)
            attempts.append(("coarser", init, coarser))
            if previous_view is not None:
                settings = align_settings(cfg, tuple(depth.shape))
                f2f = align(live, [previous_view], _as_numpy(K), init, settings)
                attempts.append(("frame_to_frame", init, f2f))
            start = self._feature_start(rgb, depth, K, previous_frame)
            if start is not None:
                by_features = self._gauss_newton(submap, live, K, start, previous_view)
                attempts.append(("features", start, by_features))
        passing = [(n, a) for n, start, a in attempts if not failure(start, a)]
        pool = passing or [(n, a) for n, _, a in attempts]
        name, best = max(pool, key=lambda item: (item[1].inlier_ratio, -item[1].mean_cost))
        if passing:
            self.history = (self.history + [best.mean_cost])[-50:]
        status = "tracked" if not reason else ("recovered" if passing else "lost")
        pose = best.cam_from_world
        iterations = sum(a.iterations for _, _, a in attempts)
        if cfg.refine_iterations > 0 and status != "lost":
            small = downscaled(rgb, depth, K, cfg.refine_scale)
            pose, _, _ = self._optimise(submap, *small, pose, cfg.refine_iterations)
            iterations += cfg.refine_iterations
        return TrackingResult(
            orthonormalised(pose),
            attempts[0][2].mean_cost,
            best.mean_cost,
            iterations,
            bool(reason),
            status=status,
            reason=reason,
            attempt=name,
            inlier_ratio=best.inlier_ratio,
            condition=best.condition,
            information=best.information,
            details={n: failure(start, a) or "ok" for n, start, a in attempts},
        )

    def _feature_start(self, rgb, depth, K, previous_frame) -> np.ndarray | None:
        """cam_from_world of the live frame from ORB matches against the previous frame, lifted
        with its depth, and PnP LO-RANSAC (glc_slam.slam.feature_registration): a start that
        does not depend on the motion model, for motion too fast for the aligner's basin.
        None without a previous frame or with too few inliers."""
        cfg = self.config
        if previous_frame is None or not cfg.feature_recovery:
            return None
        rgb_before, depth_before, cam_from_world_before = previous_frame
        K = _as_numpy(K)
        found = register_features(
            RgbdImage(rgb, depth, K),
            RgbdImage(rgb_before, depth_before, K),
            cfg.feature_min_inliers,
        )
        if found.query_from_match is None:
            return None
        return found.query_from_match @ np.asarray(cam_from_world_before, dtype=np.float64)

    def track(
        self, submap, live: View, K, motion: Motion, previous: View | None = None
    ) -> TrackingResult:
        """The pose of `live` (its rgb (H, W, 3) and depth (H, W)) against the submap, from
        `motion`'s prediction; K (3, 3). previous: the last tracked frame with its
        cam_from_world, the Gauss-Newton tracker's second reference. Without a velocity
        (the first tracked frame: no motion history yet) the render tracker gets the
        fallback's iteration budget from the start and the Gauss-Newton tracker one more
        (coarser) pyramid level."""
        init = np.asarray(motion.init_cam_from_world, dtype=np.float64)
        before = np.asarray(motion.previous_cam_from_world, dtype=np.float64)
        rgb, depth, velocity = live.rgb, live.depth, motion.has_velocity
        if self.config.method == "render":
            return self._track_render(submap, rgb, depth, K, init, before, velocity)
        reference = (
            None if previous is None else (previous.rgb, previous.depth, previous.cam_from_world)
        )
        return self._track_gauss_newton(submap, rgb, depth, K, init, before, reference, velocity)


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
    small_K = _as_numpy(K).copy()
    small_K[:2, :2] /= factor
    small_K[:2, 2] = (small_K[:2, 2] - offset) / factor
    return small_rgb, small_depth, small_K


def _as_numpy(K) -> np.ndarray:
    if isinstance(K, torch.Tensor):
        return K.detach().cpu().numpy().astype(np.float64)
    return np.asarray(K, dtype=np.float64)
