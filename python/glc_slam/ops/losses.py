"""Fused losses from the core (csrc/loss/): one call instead of dozens of torch operations.

`tracking_loss` is the paper's Eq. 7 with the inlier mask of the median depth error; the
formula and its gradient are stated in csrc/loss/tracking_loss_impl.h, and
tests/python/reference_losses.py holds the same loss in plain torch, which the tests compare
against. On a GPU the whole loss (median included) runs as 8 kernels with no host read-back,
where the torch formulation is ~25 operations (nanmedian's sort among them) plus their
backward: 0.56 against 1.45 ms per forward + backward on an H100 (bench/loss_bench.py).
"""

from __future__ import annotations

import torch

from glc_slam._ext import _core
from glc_slam.ops._tensor_arg import current_stream, tensor_arg


class _TrackingLoss(torch.autograd.Function):
    @staticmethod
    def forward(
        ctx,
        rendered_color,  # (H, W, 3)
        rendered_depth,  # (H, W) sum w Z
        rendered_alpha,  # (H, W)
        observed_color,  # (H, W, 3)
        observed_depth,  # (H, W)
        params,  # (color_weight, alpha_threshold, inlier_factor)
    ):
        inputs = (rendered_color, rendered_depth, rendered_alpha, observed_color, observed_depth)
        pixels = rendered_depth.numel()
        device = rendered_depth.device
        args = [tensor_arg(t) for t in inputs]
        loss = torch.empty((), dtype=torch.float32, device=device)
        median = torch.empty((), dtype=torch.float32, device=device)
        if device.type == "cuda":
            workspace = torch.empty(
                _core.tracking_loss_workspace_bytes(pixels), dtype=torch.uint8, device=device
            )
            _core.tracking_loss_cuda(
                args,
                params,
                tensor_arg(loss),
                tensor_arg(median),
                tensor_arg(workspace),
                current_stream(device),
            )
        else:
            _core.tracking_loss_cpu(
                args, params, tensor_arg(loss), tensor_arg(median), torch.get_num_threads()
            )
        ctx.params = params
        ctx.save_for_backward(*inputs, median)
        ctx.mark_non_differentiable(median)
        return loss, median

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_loss, _grad_median):
        *inputs, median = ctx.saved_tensors
        rendered_color, rendered_depth = inputs[0], inputs[1]
        grad_color = torch.empty_like(rendered_color)
        grad_depth = torch.empty_like(rendered_depth)
        grads = [tensor_arg(grad_color), tensor_arg(grad_depth)]
        grad_loss = grad_loss.float().contiguous()
        args = [tensor_arg(t) for t in inputs]
        if rendered_depth.device.type == "cuda":
            _core.tracking_loss_backward_cuda(
                args,
                ctx.params,
                tensor_arg(median),
                tensor_arg(grad_loss),
                grads,
                current_stream(rendered_depth.device),
            )
        else:
            _core.tracking_loss_backward_cpu(
                args,
                ctx.params,
                tensor_arg(median),
                tensor_arg(grad_loss),
                grads,
                torch.get_num_threads(),
            )
        return grad_color, grad_depth, None, None, None, None


def _checked_image(name: str, tensor: torch.Tensor, shape: tuple, device: torch.device):
    if not isinstance(tensor, torch.Tensor):
        raise TypeError(f"tracking_loss: {name} must be a torch.Tensor, got {type(tensor)}")
    if tuple(tensor.shape) != shape:
        raise ValueError(
            f"tracking_loss: {name} must have shape {shape}, got {tuple(tensor.shape)}"
        )
    if tensor.device != device:
        raise ValueError(f"tracking_loss: {name} is on {tensor.device}, the render on {device}")
    return tensor.float().contiguous()


def tracking_loss(
    out,  # RenderOutput of the frame's render
    rgb: torch.Tensor,  # (H, W, 3) observed colour in [0, 1]
    depth: torch.Tensor,  # (H, W) observed depth, metres, 0 = invalid
    *,
    color_weight: float = 0.6,  # lambda_c of Eq. 7
    alpha_threshold: float = 0.95,  # M_alpha: rendered alpha above this
    inlier_factor: float = 20.0,  # M_inlier: |depth error| < factor x median
) -> tuple[torch.Tensor, torch.Tensor]:
    """Returns (loss, median): the masked L1 colour + depth loss of Eq. 7 (differentiable
    w.r.t. the rendered colour and depth; alpha enters only through the masks) and the median
    depth error over the alpha/valid-depth mask that set its inlier bound (0-d tensors on
    the render's device)."""
    height, width = out.alpha.shape
    device = out.alpha.device
    plane, colour = (height, width), (height, width, 3)
    tensors = [
        _checked_image("rendered color", out.color, colour, device),
        _checked_image("rendered depth", out.depth, plane, device),
        _checked_image("rendered alpha", out.alpha.detach(), plane, device),
        _checked_image("rgb", rgb, colour, device).detach(),
        _checked_image("depth", depth, plane, device).detach(),
    ]
    params = (float(color_weight), float(alpha_threshold), float(inlier_factor))
    return _TrackingLoss.apply(*tensors, params)
