"""Map adjustment after pose-graph optimisation (the paper's Eq. 15): every Gaussian moves
with the correction of the keyframe that created it,

    mu' = T' T^-1 mu,      q' = q(R' R^-1) (x) q

where T = world_from_kf before and T' after the optimisation (R, R' their rotations)."""

from __future__ import annotations

import numpy as np
import torch

from glc_slam.ops.se3 import quat_wxyz_from_rotations


def _quat_multiply_wxyz(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:  # (..., 4)
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def adjust_submap(submap, corrections: dict[int, np.ndarray]) -> int:
    """corrections: keyframe id -> (4, 4) world_after_from_world_before = T' T^-1. Moves the
    means and rotations of the Gaussians each keyframe created; returns how many moved."""
    moved = 0
    means, quats = (
        submap.tensors["means"].detach().clone(),
        submap.tensors["quats_wxyz"].detach().clone(),
    )
    for keyframe_id, correction in corrections.items():
        mask = submap.keyframe_ids == keyframe_id
        count = int(mask.sum())
        if count == 0:
            continue
        C = torch.as_tensor(correction, dtype=torch.float64, device=means.device)
        means[mask] = (means[mask].double() @ C[:3, :3].T + C[:3, 3]).float()
        q_correction = torch.as_tensor(
            quat_wxyz_from_rotations(np.asarray(correction)[None, :3, :3])[0],
            dtype=torch.float32,
            device=means.device,
        )
        quats[mask] = _quat_multiply_wxyz(q_correction.expand(count, 4), quats[mask])
        moved += count
    submap.set_parameters({"means": means, "quats_wxyz": quats})
    return moved
