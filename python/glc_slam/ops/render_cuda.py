"""The CUDA backend of glc_slam.ops.render (arguments already checked by render.py).

Buffers whose size the core only learns while it runs (tile lists, sort scratch) come from
torch's caching allocator through `_DeviceBuffers`, so torch.cuda.max_memory_allocated
accounts for them; kernels run on torch's current stream.
"""

from __future__ import annotations

import torch

from glc_slam._ext import _core
from glc_slam.ops._tensor_arg import current_stream, tensor_arg


class _DeviceBuffers:
    """Allocator handed to the core: each call returns the address of a new uint8 tensor that
    stays alive as long as this object does."""

    def __init__(self, device: torch.device):
        self.device = device
        self.tensors: list[torch.Tensor] = []

    def __call__(self, nbytes: int) -> int:
        buffer = torch.empty(max(int(nbytes), 1), dtype=torch.uint8, device=self.device)
        self.tensors.append(buffer)
        return buffer.data_ptr()


class RasterizeCuda(torch.autograd.Function):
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
        intrinsics,  # (fx, fy, cx, cy)
        width,
        height,
        instance_bound,  # ViewBound or None (glc_slam.ops.instance_bounds)
    ):
        device = means.device
        options = dict(dtype=torch.float32, device=device)
        color = torch.empty(height, width, 3, **options)
        depth = torch.empty(height, width, **options)
        depth_sq = torch.empty(height, width, **options)
        alpha = torch.empty(height, width, **options)
        buffers = _DeviceBuffers(device)
        gaussians = (means, quats_wxyz, log_scales, opacity_logits, colors)
        capacity, overflow = 0, None
        if instance_bound is not None:
            bounds = instance_bound.bounds
            capacity, overflow = bounds.capacity(instance_bound.key), bounds.overflow
        state = _core.raster_forward_cuda(
            [tensor_arg(t) for t in gaussians],
            tensor_arg(cam_from_world),
            intrinsics,
            width,
            height,
            tensor_arg(background),
            [tensor_arg(t) for t in (color, depth, depth_sq, alpha)],
            capacity,
            tensor_arg(overflow),
            buffers,
            current_stream(device),
        )
        if instance_bound is not None:
            if capacity == 0:
                bounds.counted += 1
                bounds.learn(instance_bound.key, state.instances)
            else:
                bounds.bounded += 1
        ctx.state, ctx.buffers, ctx.image_shape = state, buffers, (height, width)
        ctx.save_for_backward(*gaussians, cam_from_world, background)
        return color, depth, depth_sq, alpha

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, *grads_in):  # dL/d(color, depth, depth_sq, alpha), None = unused
        *gaussians, cam_from_world, background = ctx.saved_tensors
        device = gaussians[0].device
        # An image the loss did not use has no gradient: the core reads a null pointer as 0.
        upstream = [None if g is None else g.float().contiguous() for g in grads_in]
        wanted = ctx.needs_input_grad
        grads = [torch.empty_like(t) if wanted[k] else None for k, t in enumerate(gaussians)]
        grad_pose = torch.empty(4, 4, dtype=torch.float32, device=device) if wanted[5] else None
        grad_background = torch.empty(3, dtype=torch.float32, device=device) if wanted[6] else None
        _core.raster_backward_cuda(
            ctx.state,
            [tensor_arg(t) for t in gaussians],
            tensor_arg(background),
            [tensor_arg(g) for g in upstream],
            [tensor_arg(g) for g in (*grads, grad_pose, grad_background)],
            _DeviceBuffers(device),
            current_stream(device),
        )
        return (*grads, grad_pose, grad_background, None, None, None, None)


def gaussian_stats(gaussians, cam_from_world, intrinsics, width, height, observed_depth):
    """gaussians: means, quats_wxyz, log_scales, opacity_logits (contiguous, on one GPU)."""
    device = gaussians[0].device
    count = gaussians[0].shape[0]
    total_weight = torch.empty(count, dtype=torch.float32, device=device)
    depth_error_sum = torch.empty(count, dtype=torch.float32, device=device)
    dominated = torch.empty(count, dtype=torch.int32, device=device)
    dominated_valid = torch.empty(count, dtype=torch.int32, device=device)
    _core.raster_stats_cuda(
        [*(tensor_arg(t) for t in gaussians), None],
        tensor_arg(cam_from_world),
        intrinsics,
        width,
        height,
        tensor_arg(observed_depth),
        [tensor_arg(t) for t in (total_weight, dominated, depth_error_sum, dominated_valid)],
        _DeviceBuffers(device),
        current_stream(device),
    )
    return total_weight, dominated, depth_error_sum, dominated_valid
