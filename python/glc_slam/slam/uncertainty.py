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

import numpy as np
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
    """Eq. 9 with already-covered Gaussians contributing nothing, one label per Gaussian.
    nu (N,), visibility (K, N), unobserved (N,) bool -> (K,) scores. KeyframeSelector computes
    the same on groups of Gaussians; this form is the definition its test checks against."""
    counts = visibility.sum(1).clamp_min(1).float()
    return (visibility & unobserved[None]).float() @ nu.float() / counts


class KeyframeSelector:
    """Greedy selection with the observed/unobserved labelling of the paper.

    A Gaussian's label changes only through the rows of `visibility` (cleared by the chosen
    keyframe's row, reset all together), so Gaussians with the same visibility column and the
    same label keep equal labels for as long as nu and visibility stay: the selection runs on
    those groups (at most 2^K of them, typically hundreds) in NumPy, with nu summed per group.
    A mapping run thus synchronises with the GPU twice when it groups (torch.unique's size, one
    copy of the group table) instead of twice per choice (k choices per iteration)."""

    def __init__(self):
        self._inputs = None  # the (nu, visibility) the groups were made from
        self._inverse: torch.Tensor | None = None  # (N,) group of each Gaussian
        self._labels: np.ndarray | None = None  # (U,) bool: the group is still unobserved
        self._seen = self._weight = self._counts = None  # (K, U) bool, (U,) sum of nu, (K,) |G|

    @property
    def unobserved(self) -> torch.Tensor | None:
        """(N,) bool: the Gaussians still labelled unobserved (None before the first call)."""
        if self._labels is None:
            return None
        labels = torch.from_numpy(self._labels).to(self._inverse.device)
        return labels[self._inverse]

    def select(self, nu: torch.Tensor, visibility: torch.Tensor, k: int) -> list[int]:
        """nu (N,), visibility (K, N) bool -> the indices of min(k, K) keyframes."""
        if self._inputs is None or self._inputs[0] is not nu or self._inputs[1] is not visibility:
            self._group(nu, visibility)
        seen, weight, counts = self._seen, self._weight, self._counts
        labels = self._labels
        chosen: list[int] = []
        for _ in range(min(k, seen.shape[0])):
            if not (labels & seen.any(0)).any():
                labels[:] = True  # everything observed: start afresh
            scores = (seen & labels) @ weight / counts  # Eq. 9, (K,)
            scores[chosen] = -1.0
            best = int(np.argmax(scores))
            chosen.append(best)
            labels &= ~seen[best]
        return chosen

    def _group(self, nu: torch.Tensor, visibility: torch.Tensor) -> None:
        """Groups the Gaussians by (visibility column, current label)."""
        n = visibility.shape[1]
        previous = self.unobserved
        if previous is None or previous.shape[0] != n:
            previous = torch.ones(n, dtype=torch.bool, device=visibility.device)
        columns = torch.cat([visibility, previous[None]])  # (K + 1, N)
        if columns.shape[0] <= 62:  # a column as the bits of one integer
            bits = 1 << torch.arange(columns.shape[0], dtype=torch.int64, device=columns.device)
            keys = (columns.long() * bits[:, None]).sum(0)
            groups, inverse = torch.unique(keys, return_inverse=True)
        else:
            groups, inverse = torch.unique(columns, dim=1, return_inverse=True)
        count = groups.shape[-1]
        first = torch.full((count,), n, dtype=torch.int64, device=inverse.device)
        first.scatter_reduce_(0, inverse, torch.arange(n, device=inverse.device), "amin")
        weight = torch.zeros(count, dtype=torch.float64, device=nu.device)
        weight.index_add_(0, inverse, nu.double())
        sizes = torch.bincount(inverse, minlength=count).double()
        # One copy: the groups' columns (K + 1 rows), their nu sums and their sizes.
        table = torch.cat([columns[:, first].double(), weight[None], sizes[None]]).cpu().numpy()
        self._seen, self._labels = table[:-3] > 0.5, table[-3] > 0.5
        self._weight = table[-2]
        self._counts = np.maximum(self._seen.astype(np.float64) @ table[-1], 1.0)  # |G|, Eq. 9
        self._inverse, self._inputs = inverse, (nu, visibility)


def _inverse(world_from_cam):
    return np.linalg.inv(world_from_cam)
