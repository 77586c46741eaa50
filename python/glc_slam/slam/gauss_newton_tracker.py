"""The Gauss-Newton tracker (`tracking.method: gauss_newton`, the default; settings
`tracking.gauss_newton`).

The active submap is rendered once at the prediction (colour, depth, alpha) and the live frame
is aligned to that view coarse to fine (glc_slam.ops.align: point-to-plane ICP + photometric
term, Huber IRLS, pyramid). Pixels where the map has no data (rendered alpha below
map_min_alpha) are matched against the previous frame instead. With `rerender` the map is
rendered again at the result and the finer levels are aligned once more (the map seen from the
right place covers the view better); `refine_iterations` > 0 adds the paper's render-loss Adam
steps from there (glc_slam.slam.render_tracker, with tracking.render's steps and weights, on
every refine_scale-th pixel).

The frame is judged by the alignment's quality (alignment_failure): the share of live depth
pixels that matched the model within the robust threshold (min_inlier_ratio), the
conditioning of the 6x6 information (max_condition), whether the finest level could be solved
at all, how far the pose moved from its start (max_correction, max_correction_deg) and the
robust cost per residual against its running median (max_cost_ratio). A frame that fails is
tracked again (1) from the previous pose (zero velocity), (2) from the prediction with one
more, coarser pyramid level, (3) frame to frame against the previous frame alone, (4) from the
pose ORB features and PnP give against the previous frame (feature_recovery: motion beyond the
aligner's basin, whatever the velocity said); the best attempt that passes is kept, and the
outcome, with the reason, is in the result (status "tracked", "recovered" or "lost"). A lost
frame keeps the best pose found, and says so.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from glc_slam.config import GaussNewtonConfig, RenderTrackingConfig
from glc_slam.ops.align import Alignment, AlignSettings, View, align
from glc_slam.ops.se3 import orthonormalised, relative_motion
from glc_slam.slam.feature_registration import RgbdImage, register_features
from glc_slam.slam.render_tracker import RenderTracker
from glc_slam.slam.tracking import (
    Motion,
    Tracker,
    TrackingResult,
    as_numpy,
    downscaled,
    render_view,
)


def align_settings(
    cfg: GaussNewtonConfig, shape: tuple, levels: int | None = None, extra_levels: int = 0
) -> AlignSettings:
    """The aligner's plain settings for images of `shape` (H, W): cfg.levels (+ extra_levels:
    a coarser start), or fewer where the image is too small for them (the coarsest level
    keeps at least 8 pixels a side); `levels` runs only the finest levels (the others get no
    steps)."""
    n = cfg.levels + extra_levels
    while n > 1 and min(shape) >> (n - 1) < 8:
        n -= 1
    active = n if levels is None else min(levels, n)
    iterations = tuple(cfg.iterations if level < active else 0 for level in range(n))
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
    a: Alignment, cfg: GaussNewtonConfig, start: np.ndarray, cost_median: float | None = None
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


class GaussNewtonTracker(Tracker):
    """Alignment to the rendered map, judged and retried (module docstring). Keeps the running
    history of tracked frames' costs and the last live view (its pyramid: the next frame's
    second reference)."""

    def __init__(self, config: GaussNewtonConfig, refinement: RenderTrackingConfig):
        self.config = config
        self.refiner = RenderTracker(refinement)  # its optimise(), when refine_iterations > 0
        self.history: list[float] = []
        self._last_live: View | None = None

    def __getstate__(self) -> dict:
        # The pyramid cache is rebuilt from the next frame on; checkpoints do not carry it.
        return {**self.__dict__, "_last_live": None}

    def track(
        self, submap, live: View, K, motion: Motion, previous: View | None = None
    ) -> TrackingResult:
        """Tracker.track. Without a velocity the start is off by the whole inter-frame motion,
        not by its change: the first attempt then starts one pyramid level coarser (a wider
        basin)."""
        cfg = self.config
        init = np.asarray(motion.init_cam_from_world, dtype=np.float64)
        before = np.asarray(motion.previous_cam_from_world, dtype=np.float64)
        extra = 0 if motion.has_velocity else 1
        live = View(live.rgb, live.depth, reference_later=cfg.use_previous_frame)
        previous_view = self._previous_view(previous)
        self._last_live = live
        median = float(np.median(self.history)) if len(self.history) >= 5 else None

        def failure(start, a):
            return alignment_failure(a, cfg, start, median)

        first = self._gauss_newton(submap, live, K, init, previous_view, extra_levels=extra)
        attempts = [("map", init, first)]
        reason = failure(init, first)
        if reason:
            starts = (init, before)
            attempts += self._retries(submap, live, K, starts, previous, previous_view, extra)
        passing = [(n, a) for n, start, a in attempts if not failure(start, a)]
        pool = passing or [(n, a) for n, _, a in attempts]
        name, best = max(pool, key=lambda item: (item[1].inlier_ratio, -item[1].mean_cost))
        if passing:
            self.history = (self.history + [best.mean_cost])[-50:]
        status = "tracked" if not reason else ("recovered" if passing else "lost")
        pose = best.cam_from_world
        iterations = sum(a.iterations for _, _, a in attempts)
        if cfg.refine_iterations > 0 and status != "lost":
            small = downscaled(live.rgb, live.depth, K, cfg.refine_scale)
            pose, _, _ = self.refiner.optimise(submap, *small, pose, cfg.refine_iterations)
            iterations += cfg.refine_iterations
        return TrackingResult(
            orthonormalised(pose),
            first.mean_cost,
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

    def _previous_view(self, previous: View | None) -> View | None:
        """The previous frame as the second reference (None when not used); the last live
        view's pyramid is reused when it holds the same images."""
        if previous is None or not self.config.use_previous_frame:
            return None
        last = self._last_live
        if last is not None and last.rgb is previous.rgb and last.depth is previous.depth:
            return dataclasses.replace(last, cam_from_world=previous.cam_from_world)
        return View(previous.rgb, previous.depth, previous.cam_from_world)

    def _retries(self, submap, live, K, motion_starts, previous, previous_view, extra) -> list:
        """The attempts after a failed first one -> [(name, start, Alignment)]: from the
        previous pose, one level coarser, frame to frame, from ORB + PnP against `previous`
        (the previous frame, also when it is not the second reference previous_view).
        motion_starts: (the prediction, the previous pose), cam_from_world (4, 4)."""
        init, before = motion_starts

        def aligned(start, levels=extra):
            return self._gauss_newton(submap, live, K, start, previous_view, levels)

        attempts = [
            ("previous_pose", before, aligned(before)),
            ("coarser", init, aligned(init, extra + 1)),
        ]
        if previous_view is not None:
            settings = align_settings(self.config, tuple(live.depth.shape))
            f2f = align(live, [previous_view], as_numpy(K), init, settings)
            attempts.append(("frame_to_frame", init, f2f))
        start = self._feature_start(live, K, previous)
        if start is not None:
            attempts.append(("features", start, aligned(start, 0)))
        return attempts

    def _align_to_map(self, submap, live, K, start, previous_view, settings):
        refs = [render_view(submap, K, live.depth.shape, start)]
        if previous_view is not None:
            refs.append(previous_view)
        return align(live, refs, as_numpy(K), start, settings)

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

    def _feature_start(self, live: View, K, previous: View | None) -> np.ndarray | None:
        """cam_from_world of the live frame from ORB matches against the previous frame, lifted
        with its depth, and PnP LO-RANSAC (glc_slam.slam.feature_registration): a start that
        does not depend on the motion model, for motion too fast for the aligner's basin.
        None without a previous frame or with too few inliers."""
        cfg = self.config
        if previous is None or not cfg.feature_recovery:
            return None
        K = as_numpy(K)
        found = register_features(
            RgbdImage(live.rgb, live.depth, K),
            RgbdImage(previous.rgb, previous.depth, K),
            cfg.feature_min_inliers,
        )
        if found.query_from_match is None:
            return None
        return found.query_from_match @ np.asarray(previous.cam_from_world, dtype=np.float64)
