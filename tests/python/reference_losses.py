"""Plain-torch formulations of the fused losses in glc_slam.ops.losses, for the tests."""

import torch


def tracking_loss_reference(out, rgb, depth, config):
    """Eq. 7 as torch operations: returns (loss, median). rgb (H, W, 3), depth (H, W)."""
    alpha = out.alpha.detach()
    depth_hat = out.depth / alpha.clamp_min(1e-6)
    valid = depth > 0
    mask = (alpha > config.alpha_threshold) & valid
    depth_error = (depth_hat - depth).abs()
    masked = torch.where(mask, depth_error.detach(), torch.full_like(depth_error, float("nan")))
    median = torch.nan_to_num(torch.nanmedian(masked), nan=0.0)
    inlier = depth_error.detach() < config.inlier_factor * median
    weight = (mask & inlier).float()
    color_error = (out.color - rgb).abs().mean(-1)
    per_pixel = config.color_weight * color_error + (1 - config.color_weight) * depth_error
    per_pixel = torch.where(weight > 0, per_pixel, torch.zeros_like(per_pixel))
    return (weight * per_pixel).sum() / depth.numel(), median
