"""Keyframe insertion (the paper's Eq. 8): the overlap ratio of observed-Gaussian sets."""

from __future__ import annotations

import torch


def overlap_ratio(observed_a: torch.Tensor, observed_b: torch.Tensor) -> float:
    """r_o = |G_a n G_b| / |G_a u G_b| for boolean (N,) masks over the same Gaussians; 0 when
    neither observes anything."""
    if observed_a.shape != observed_b.shape:
        raise ValueError(
            f"masks differ in shape: {tuple(observed_a.shape)} vs {tuple(observed_b.shape)}"
        )
    union = int((observed_a | observed_b).sum())
    return 0.0 if union == 0 else int((observed_a & observed_b).sum()) / union
