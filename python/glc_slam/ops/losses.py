"""Fused losses from the core (csrc/loss/): one call instead of dozens of torch operations.

`tracking_loss` is the paper's Eq. 7 with the inlier mask of the median depth error; the
formula and its gradient are stated in csrc/loss/tracking_loss_impl.h, and
glc_slam/ops/reference/losses.py holds the same loss in plain torch, which the tests compare
against. On a GPU the whole loss (median included) runs as 8 kernels with no host read-back,
where the torch formulation is ~25 operations (nanmedian's sort among them) plus their
backward: 0.56 against 1.45 ms per forward + backward on an H100 (bench/loss_bench.py).
"""

from __future__ import annotations

import torch

from glc_slam._ext import _core
from glc_slam.ops._dispatch import call, workspace
from glc_slam.ops._tensor_arg import tensor_arg


def _fused_forward(name: str, inputs: tuple, params: tuple):
    """A fused loss's forward pass in the core (`<name>_cpu` / `<name>_cuda`,
    csrc/bindings/bind_loss*.cc); inputs[1] is the rendered depth (H, W). -> (loss, the value
    its backward needs: the tracking loss's median, the mapping loss's depth scale), 0-d
    tensors on the inputs' device."""
    device = inputs[1].device
    loss = torch.empty((), dtype=torch.float32, device=device)
    saved = torch.empty((), dtype=torch.float32, device=device)
    scratch = None
    if device.type == "cuda":
        scratch = workspace(device, getattr(_core, f"{name}_workspace_bytes")(inputs[1].numel()))
    call(
        name,
        device,
        [tensor_arg(t) for t in inputs],
        params,
        tensor_arg(loss),
        tensor_arg(saved),
        cuda=(tensor_arg(scratch),),
    )
    return loss, saved


def _fused_backward(name: str, inputs: tuple, params: tuple, saved, grad_loss):
    """-> dL/d(rendered colour (H, W, 3), rendered depth (H, W)) from `<name>_backward_*`."""
    grad_color = torch.empty_like(inputs[0])
    grad_depth = torch.empty_like(inputs[1])
    call(
        f"{name}_backward",
        inputs[1].device,
        [tensor_arg(t) for t in inputs],
        params,
        tensor_arg(saved),
        tensor_arg(grad_loss.float().contiguous()),
        [tensor_arg(grad_color), tensor_arg(grad_depth)],
    )
    return grad_color, grad_depth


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
        loss, median = _fused_forward("tracking_loss", inputs, params)
        ctx.params = params
        ctx.save_for_backward(*inputs, median)
        ctx.mark_non_differentiable(median)
        return loss, median

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_loss, _grad_median):
        *inputs, median = ctx.saved_tensors
        grad_color, grad_depth = _fused_backward(
            "tracking_loss", inputs, ctx.params, median, grad_loss
        )
        return grad_color, grad_depth, None, None, None, None


def _checked_image(
    name: str, tensor: torch.Tensor, shape: tuple, device: torch.device, loss="tracking_loss"
):
    if not isinstance(tensor, torch.Tensor):
        raise TypeError(f"{loss}: {name} must be a torch.Tensor, got {type(tensor)}")
    if tuple(tensor.shape) != shape:
        raise ValueError(f"{loss}: {name} must have shape {shape}, got {tuple(tensor.shape)}")
    if tensor.device != device:
        raise ValueError(f"{loss}: {name} is on {tensor.device}, the render on {device}")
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


class _MappingLoss(torch.autograd.Function):
    @staticmethod
    def forward(
        ctx,
        rendered_color,  # (H, W, 3)
        rendered_depth,  # (H, W) sum w Z
        rendered_depth_sq,  # (H, W) sum w Z^2 (U only: no gradient)
        rendered_alpha,  # (H, W) (U only: no gradient)
        observed_color,  # (H, W, 3)
        observed_depth,  # (H, W)
        params,  # (color_l1_weight, depth_weight, uncertainty_floor)
    ):
        inputs = (
            rendered_color,
            rendered_depth,
            rendered_depth_sq,
            rendered_alpha,
            observed_color,
            observed_depth,
        )
        loss, depth_scale = _fused_forward("mapping_loss", inputs, params)
        ctx.params = params
        ctx.save_for_backward(*inputs, depth_scale)
        return loss

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_loss):
        *inputs, depth_scale = ctx.saved_tensors
        grad_color, grad_depth = _fused_backward(
            "mapping_loss", inputs, ctx.params, depth_scale, grad_loss
        )
        return grad_color, grad_depth, None, None, None, None, None


def mapping_color_depth_loss(
    out,  # RenderOutput of a keyframe's render
    rgb: torch.Tensor,  # (H, W, 3) observed colour
    depth: torch.Tensor,  # (H, W) observed depth, metres, 0 = invalid
    *,
    color_l1_weight: float,  # lambda_color (1 - lambda_ssim)
    depth_weight: float,  # lambda_depth
    uncertainty_floor: float,  # U floor of Eq. 10, m^2
) -> torch.Tensor:  # 0-d
    """The mapping loss's per-pixel terms (Eq. 10-13 without SSIM and the regulariser) in one
    core call: color_l1_weight x mean |C_hat - C| + depth_weight x the depth L1 weighted by
    1 / U (Eq. 4, detached) with the weights of mean 1 over the valid pixels; the formula and
    its gradient in csrc/loss/mapping_loss_impl.h. Differentiable w.r.t. the rendered colour
    and depth."""
    height, width = out.alpha.shape
    device = out.alpha.device
    plane, colour = (height, width), (height, width, 3)
    name = "mapping_color_depth_loss"
    tensors = [
        _checked_image("rendered color", out.color, colour, device, name),
        _checked_image("rendered depth", out.depth, plane, device, name),
        _checked_image("rendered depth_sq", out.depth_sq.detach(), plane, device, name),
        _checked_image("rendered alpha", out.alpha.detach(), plane, device, name),
        _checked_image("rgb", rgb, colour, device, name).detach(),
        _checked_image("depth", depth, plane, device, name).detach(),
    ]
    params = (float(color_l1_weight), float(depth_weight), float(uncertainty_floor))
    return _MappingLoss.apply(*tensors, params)
