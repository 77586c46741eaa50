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


def mapping_pixel_terms_reference(out, rgb, depth, config):
    """The per-pixel terms the core fuses (glc_slam.ops.losses.mapping_color_depth_loss) as
    torch operations: lambda_color (1 - lambda) L1 + lambda_depth L_depth."""
    from glc_slam.ops.render import depth_uncertainty

    valid = depth > 0
    uncertainty = depth_uncertainty(out, depth).detach().clamp_min(config.uncertainty_floor)
    weight = torch.where(valid, 1.0 / uncertainty, torch.zeros_like(uncertainty))
    valid_count = valid.sum().clamp_min(1)
    weight = weight / (weight.sum() / valid_count).clamp_min(1e-12)  # mean 1 over valid pixels
    depth_loss = (weight * (out.depth - depth).abs()).sum() / valid_count
    l1 = (out.color - rgb).abs().mean()
    return config.color_weight * (1 - config.ssim_weight) * l1 + config.depth_weight * depth_loss


def mapping_loss_reference(out, rgb, depth, log_scales, config):
    """Eq. 13 as torch operations (the mapping loss before its per-pixel terms were fused):
    rgb (H, W, 3), depth (H, W), log_scales (N, 3); config a MappingConfig."""
    from glc_slam.ops.ssim import ssim

    structure = ssim(out.color, rgb)
    scales = log_scales.exp()
    reg = (scales - scales.mean(1, keepdim=True)).abs().mean() if len(scales) else 0.0
    return (
        mapping_pixel_terms_reference(out, rgb, depth, config)
        + config.color_weight * config.ssim_weight * (1 - structure)
        + config.reg_weight * reg
    )
