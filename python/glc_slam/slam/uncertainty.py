"""Uncertainty-minimised keyframe selection (the paper's Eq. 4, 5 and 9).

- U (Eq. 4) is glc_slam.ops.render.depth_uncertainty of a render.
- nu_g (Eq. 5): over a window of keyframes, the weighted squared depth error on the pixels
  Gaussian g dominates, divided by their number: sum_k depth_error_sum_k / sum_k
  dominated_valid_k (from the statistics pass); 0 for a Gaussian that dominates no pixel.
- s_infor (Eq. 9) of a keyframe: (1/|G|) sum over the Gaussians it observes that are still
  labelled unobserved of nu_g, |G| being all the Gaussians it observes.
- Selection: k times, take the keyframe with the highest score, then label its Gaussians
  observed; when every Gaussian is labelled, reset the labels. The labels persist across
  mapping iterations, so successive iterations cover different parts of the submap.
"""

from __future__ import annotations

import torch

from glc_slam.ops.render import gaussian_stats


def window_statistics(submap, keyframes, observed_weight: float):
    """Returns nu (N,) and visibility (K, N) bool for the submap's Gaussians over keyframes."""
    n = submap.count
    device = submap.device
    error = torch.zeros(n, dtype=torch.float64, device=device)
    pixels = torch.zeros(n, dtype=torch.float64, device=device)
    visibility = torch.zeros(len(keyframes), n, dtype=torch.bool, device=device)
    args = submap.render_args()
    for row, kf in enumerate(keyframes):
        cam_from_world = torch.as_tensor(
            _inverse(kf.world_from_cam), dtype=torch.float32, device=device
        )
        stats = gaussian_stats(
            args["means"],
            args["quats_wxyz"],
            args["log_scales"],
            args["opacity_logits"],
            cam_from_world,
            kf.K,
            kf.depth.shape[1],
            kf.depth.shape[0],
            observed_depth=kf.depth,
        )
        error += stats.depth_error_sum.double()
        pixels += stats.dominated_valid.double()
        visibility[row] = stats.total_weight >= observed_weight
    nu = torch.where(pixels > 0, error / pixels.clamp_min(1), torch.zeros_like(error))
    return nu.float(), visibility


def informative_scores(nu: torch.Tensor, visibility: torch.Tensor, unobserved: torch.Tensor):
    """Eq. 9 with already-covered Gaussians contributing nothing. nu (N,), visibility (K, N),
    unobserved (N,) bool -> (K,) scores."""
    counts = visibility.sum(1).clamp_min(1).float()
    return (visibility & unobserved[None]).float() @ nu.float() / counts


class KeyframeSelector:
    """Greedy selection with the observed/unobserved labelling of the paper."""

    def __init__(self):
        self.unobserved: torch.Tensor | None = None

    def select(self, nu: torch.Tensor, visibility: torch.Tensor, k: int) -> list[int]:
        num_keyframes, n = visibility.shape
        if self.unobserved is None or self.unobserved.shape[0] != n:
            self.unobserved = torch.ones(n, dtype=torch.bool, device=nu.device)
        chosen: list[int] = []
        for _ in range(min(k, num_keyframes)):
            if not bool((self.unobserved & visibility.any(0)).any()):
                self.unobserved = torch.ones(n, dtype=torch.bool, device=nu.device)  # reset
            scores = informative_scores(nu, visibility, self.unobserved)
            if chosen:
                scores[chosen] = -1.0
            best = int(torch.argmax(scores))
            chosen.append(best)
            self.unobserved &= ~visibility[best]
        return chosen


def _inverse(world_from_cam):
    import numpy as np

    return np.linalg.inv(world_from_cam)
