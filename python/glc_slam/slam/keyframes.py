"""Keyframe insertion (the paper's Eq. 8): the overlap ratio of observed-Gaussian sets."""

from __future__ import annotations

import numpy as np
import torch

from glc_slam.ops.render import gaussian_stats


def observed_gaussians(submap, world_from_cam, K, shape, weight: float) -> torch.Tensor:
    """(N,) bool: the submap's Gaussians whose total blending weight in the view
    (world_from_cam (4, 4), K (3, 3), shape (H, W)) reaches `weight`."""
    args = submap.render_args()
    view = torch.as_tensor(np.linalg.inv(world_from_cam), dtype=torch.float32, device=submap.device)
    stats = gaussian_stats(
        args["means"],
        args["quats_wxyz"],
        args["log_scales"],
        args["opacity_logits"],
        view,
        K,
        shape[1],
        shape[0],
    )
    return stats.total_weight >= weight


def overlap_ratio(observed_a: torch.Tensor, observed_b: torch.Tensor) -> float:
    """r_o = |G_a n G_b| / |G_a u G_b| for boolean (N,) masks over the same Gaussians; 0 when
    neither observes anything."""
    if observed_a.shape != observed_b.shape:
        raise ValueError(
            f"masks differ in shape: {tuple(observed_a.shape)} vs {tuple(observed_b.shape)}"
        )
    union = int((observed_a | observed_b).sum())
    return 0.0 if union == 0 else int((observed_a & observed_b).sum()) / union
