"""Differentiable rendering of 3D Gaussians (the model is stated in csrc/raster/raster_impl.h).

`rasterize` renders colour, depth (sum w Z), its second moment (sum w Z^2) and alpha
(sum w), differentiable w.r.t. every tensor argument, pose included. When no Gaussian tensor
requires grad (tracking), the backward pass computes only the pose and background gradients.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from glc_slam._ext import _core
from glc_slam.ops._dispatch import DeviceBuffers, call
from glc_slam.ops._tensor_arg import tensor_arg
from glc_slam.ops.instance_bounds import ViewBound
from glc_slam.ops.render_checks import (
    check_background,
    check_camera,
    check_float_tensor,
    check_gaussians,
    check_observed_depth,
)

BACKENDS = ("auto", "cpu", "cuda")


def available_backends() -> list[str]:
    """Rasterizer backends compiled into this build."""
    backends = ["cpu"]
    if hasattr(_core, "raster_forward_cuda"):
        backends.append("cuda")
    return backends


def cuda_usable() -> bool:
    """True when the CUDA rasterizer is built and a CUDA device is visible."""
    return "cuda" in available_backends() and _core.cuda_device_count() > 0


@dataclass
class RenderOutput:
    color: torch.Tensor  # (H, W, 3) sum w c + T_final background
    depth: torch.Tensor  # (H, W) sum w Z, not divided by alpha
    depth_sq: torch.Tensor  # (H, W) sum w Z^2
    alpha: torch.Tensor  # (H, W) sum w


@dataclass
class GaussianStats:
    total_weight: torch.Tensor  # (N,) float32, sum over pixels of w_i
    dominated_pixels: torch.Tensor  # (N,) int32, pixels where w_i is the largest weight
    depth_error_sum: torch.Tensor  # (N,) float32, over dominated pixels with D > 0: w_i (D - Z_i)^2
    dominated_valid: torch.Tensor  # (N,) int32, dominated pixels with D > 0


def _resolve_backend(backend: str, device: torch.device) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        backend = "cuda" if device.type == "cuda" else "cpu"
    if backend == "cuda" and "cuda" not in available_backends():
        raise RuntimeError(
            "backend='cuda': this build of glc_slam has no CUDA rasterizer "
            f"(available: {available_backends()}); use backend='cpu' with CPU tensors"
        )
    if backend == "cpu" and device.type != "cpu":
        raise ValueError(f"backend='cpu' needs CPU tensors, the Gaussians are on {device}")
    if backend == "cuda" and device.type != "cuda":
        raise ValueError(f"backend='cuda' needs CUDA tensors, the Gaussians are on {device}")
    return backend


class _Rasterize(torch.autograd.Function):
    """The core's rasterizer (raster_forward / raster_backward) on the tensors' device."""

    @staticmethod
    def forward(
        ctx,
        means,  # (N, 3)
        quats_wxyz,  # (N, 4)
        log_scales,  # (N, 3)
        opacity_logits,  # (N, 1)
        colors,  # (N, 3)
        cam_from_world,  # (4, 4)
        background,  # (3,)
        intrinsics,  # (fx, fy, cx, cy) floats
        width,
        height,
        instance_bound,  # ViewBound or None (glc_slam.ops.instance_bounds; CUDA only)
    ):
        device = means.device
        options = dict(dtype=torch.float32, device=device)
        color = torch.empty(height, width, 3, **options)
        depth = torch.empty(height, width, **options)
        depth_sq = torch.empty(height, width, **options)
        alpha = torch.empty(height, width, **options)
        gaussians = (means, quats_wxyz, log_scales, opacity_logits, colors)
        on_cuda = device.type == "cuda"
        buffers = DeviceBuffers(device) if on_cuda else None
        bound = instance_bound if on_cuda else None
        capacity, overflow = 0, None
        if bound is not None:
            capacity, overflow = bound.bounds.capacity(bound.key), bound.bounds.overflow
        state = call(
            "raster_forward",
            device,
            [tensor_arg(t) for t in gaussians],
            tensor_arg(cam_from_world),
            intrinsics,
            width,
            height,
            tensor_arg(background),
            [tensor_arg(t) for t in (color, depth, depth_sq, alpha)],
            cuda=(capacity, tensor_arg(overflow), buffers),
        )
        if bound is not None:
            if capacity == 0:
                bound.bounds.counted += 1
                bound.bounds.learn(bound.key, state.instances)
            else:
                bound.bounds.bounded += 1
        ctx.state, ctx.buffers = state, buffers  # the buffers back the state's device memory
        # The CUDA state points at the pose's device memory and reads it again in the
        # backward pass: the tensor is kept alive with the others.
        ctx.save_for_backward(*gaussians, cam_from_world, background)
        return color, depth, depth_sq, alpha

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, *grads_in):  # dL/d(color, depth, depth_sq, alpha), None = unused
        *gaussians, _pose, background = ctx.saved_tensors
        device = background.device
        # An image the loss did not use has no gradient: the core reads a null pointer as 0.
        upstream = [None if g is None else g.float().contiguous() for g in grads_in]
        wanted = ctx.needs_input_grad
        # The CPU backend adds into its gradients, the CUDA one writes every element.
        new = torch.empty if device.type == "cuda" else torch.zeros
        options = dict(dtype=torch.float32, device=device)
        grads = [new(t.shape, **options) if wanted[k] else None for k, t in enumerate(gaussians)]
        grad_pose = new(4, 4, **options) if wanted[5] else None
        grad_background = new(3, **options) if wanted[6] else None
        call(
            "raster_backward",
            device,
            ctx.state,
            [tensor_arg(t) for t in gaussians],
            tensor_arg(background),
            [tensor_arg(g) for g in upstream],
            [tensor_arg(g) for g in (*grads, grad_pose, grad_background)],
            cuda=(DeviceBuffers(device),),
        )
        return (*grads, grad_pose, grad_background, None, None, None, None)


def rasterize(
    means: torch.Tensor,  # (N, 3) world frame, metres
    quats_wxyz: torch.Tensor,  # (N, 4) rotation, any non-zero norm
    log_scales: torch.Tensor,  # (N, 3)
    opacity_logits: torch.Tensor,  # (N, 1) opacity = sigmoid(logit)
    colors: torch.Tensor,  # (N, 3) RGB
    cam_from_world: torch.Tensor,  # (4, 4) view matrix
    K,  # (3, 3) pinhole intrinsics: tensor, array or nested list
    width: int,
    height: int,
    background: torch.Tensor | None = None,  # (3,) RGB, default black
    backend: str = "auto",
    instance_bound: ViewBound | None = None,
) -> RenderOutput:
    """Renders colour, depth, depth_sq and alpha of N Gaussians; see RenderOutput.

    Every tensor argument is differentiable (means, quats_wxyz, log_scales, opacity_logits,
    colors, cam_from_world, background). Inputs are float32; non-contiguous ones are copied.
    Raises ValueError/TypeError naming the argument for bad input, before any kernel runs.
    instance_bound (InstanceBounds.view(key)): on CUDA, bin without the host read-back once
    this view has been rendered counted (glc_slam.ops.instance_bounds); the CPU ignores it.
    """
    tensors = dict(
        means=means,
        quats_wxyz=quats_wxyz,
        log_scales=log_scales,
        opacity_logits=opacity_logits,
        colors=colors,
    )
    _, device = check_gaussians(tensors)
    intrinsics = check_camera(cam_from_world, K, width, height, device)
    background = check_background(background, device)
    _resolve_backend(backend, device)  # the device decides; a backend that disagrees fails
    args = [t.contiguous() for t in tensors.values()]
    args += [cam_from_world.contiguous(), background.contiguous()]
    if instance_bound is not None and not isinstance(instance_bound, ViewBound):
        raise TypeError(
            "instance_bound must be an InstanceBounds.view(key), got "
            f"{type(instance_bound).__name__}"
        )
    color, depth, depth_sq, alpha = _Rasterize.apply(
        *args, intrinsics, width, height, instance_bound
    )
    return RenderOutput(color=color, depth=depth, depth_sq=depth_sq, alpha=alpha)


@torch.no_grad()
def gaussian_stats(
    means: torch.Tensor,  # (N, 3)
    quats_wxyz: torch.Tensor,  # (N, 4)
    log_scales: torch.Tensor,  # (N, 3)
    opacity_logits: torch.Tensor,  # (N, 1)
    cam_from_world: torch.Tensor,  # (4, 4)
    K,  # (3, 3)
    width: int,
    height: int,
    observed_depth: torch.Tensor | None = None,  # (H, W) metres, 0 = invalid
    backend: str = "auto",
) -> GaussianStats:
    """Per-Gaussian statistics of one view (no gradients): total blending weight, the pixels
    each Gaussian dominates and, with an observed depth map, the numerator of Eq. 5."""
    tensors = dict(
        means=means,
        quats_wxyz=quats_wxyz,
        log_scales=log_scales,
        opacity_logits=opacity_logits,
        colors=torch.zeros_like(means),
    )
    count, device = check_gaussians(tensors)
    intrinsics = check_camera(cam_from_world, K, width, height, device)
    _resolve_backend(backend, device)  # the device decides; a backend that disagrees fails
    if observed_depth is not None:
        observed_depth = check_observed_depth(observed_depth, width, height, device)
    gaussians = [
        tensors[k].contiguous() for k in ("means", "quats_wxyz", "log_scales", "opacity_logits")
    ]
    cam_from_world = cam_from_world.contiguous()
    # Zeroed: the CPU backend adds into them (the CUDA one writes every element).
    total_weight = torch.zeros(count, dtype=torch.float32, device=device)
    depth_error_sum = torch.zeros(count, dtype=torch.float32, device=device)
    dominated = torch.zeros(count, dtype=torch.int32, device=device)
    dominated_valid = torch.zeros(count, dtype=torch.int32, device=device)
    # `gaussians` and `cam_from_world` stay referenced until the core returns: it reads their
    # memory.
    call(
        "raster_stats",
        device,
        [*(tensor_arg(t) for t in gaussians), None],
        tensor_arg(cam_from_world),
        intrinsics,
        width,
        height,
        tensor_arg(observed_depth),
        [tensor_arg(t) for t in (total_weight, dominated, depth_error_sum, dominated_valid)],
        cuda=(DeviceBuffers(device),),
    )
    return GaussianStats(total_weight, dominated, depth_error_sum, dominated_valid)


def depth_uncertainty(
    out: RenderOutput,
    observed_depth: torch.Tensor,  # (H, W) metres
) -> torch.Tensor:  # (H, W)
    """The paper's Eq. 4, U = sum w (Z - D)^2 = depth_sq - 2 D depth + D^2 alpha, exact and
    differentiable from the rendered channels (no second pass)."""
    check_float_tensor("observed_depth", observed_depth, tuple(out.depth.shape), out.depth.device)
    D = observed_depth
    return out.depth_sq - 2.0 * D * out.depth + D * D * out.alpha
