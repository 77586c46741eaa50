"""The aligner's image pyramid in plain torch (as glc_slam built it before it moved into the
core): the reference csrc/align/pyramid_impl.h is tested against."""

from __future__ import annotations

import torch
import torch.nn.functional as F

LUMA = (0.299, 0.587, 0.114)
COVERED_ALPHA = 1e-3


def intensity(rgb: torch.Tensor) -> torch.Tensor:  # (H, W, 3) -> (H, W)
    r, g, b = rgb.unbind(-1)
    return LUMA[0] * r + LUMA[1] * g + LUMA[2] * b


def blocks(plane: torch.Tensor) -> torch.Tensor:  # (H, W) -> (H/2, W/2, 4)
    h, w = plane.shape[0] // 2, plane.shape[1] // 2
    return plane[: 2 * h, : 2 * w].reshape(h, 2, w, 2).permute(0, 2, 1, 3).reshape(h, w, 4)


def half_depth(depth: torch.Tensor, depth_jump: float) -> torch.Tensor:  # (H, W) -> (H/2, W/2)
    b = blocks(depth)
    valid = b > 0
    nearest = torch.where(valid, b, torch.full_like(b, float("inf"))).amin(-1)
    use = valid & (b - nearest[..., None] < depth_jump)
    count = use.sum(-1)
    total = torch.where(use, b, torch.zeros_like(b)).sum(-1)
    return torch.where(count > 0, total / count.clamp(min=1), torch.zeros_like(total))


def gradients(plane: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Sobel / 8: dI/dx and dI/dy per pixel, replicated borders."""
    kernel_x = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]]) / 8.0
    kernels = torch.stack([kernel_x, kernel_x.T])[:, None].to(plane)  # (2, 1, 3, 3)
    padded = F.pad(plane[None, None], (1, 1, 1, 1), mode="replicate")
    grads = F.conv2d(padded, kernels)[0]
    return grads[0], grads[1]


def pyramid(rgb, depth, alpha, levels, depth_jump, with_gradients=True, premultiplied=False):
    """rgb (H, W, 3), depth (H, W), alpha (H, W) or None -> planes per level, finest first."""
    rgb, depth = rgb.float(), depth.float()
    if premultiplied:
        covered = alpha > COVERED_ALPHA
        safe = alpha.clamp(min=1e-6)
        rgb = torch.where(covered[..., None], (rgb / safe[..., None]).clamp(0, 1), 0.0)
        depth = torch.where(covered, depth / safe, 0.0)
    gray = intensity(rgb)
    out = []
    for level in range(levels):
        if level > 0:
            gray = blocks(gray).mean(-1)
            depth = half_depth(depth, depth_jump)
            alpha = None if alpha is None else blocks(alpha).mean(-1)
        grad_x, grad_y = gradients(gray) if with_gradients else (None, None)
        out.append(
            {"intensity": gray, "depth": depth, "alpha": alpha, "grad_x": grad_x, "grad_y": grad_y}
        )
    return out
