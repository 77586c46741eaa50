"""Random Gaussian scenes seen by random cameras, and renders with invalid pixels, outliers
and low alpha: the inputs on which the tests and benches compare the core's backends and the
references."""

from __future__ import annotations

import math

import torch

from glc_slam.ops.render import RenderOutput


def random_rotation(gen: torch.Generator) -> torch.Tensor:  # (3, 3)
    q = torch.randn(4, generator=gen, dtype=torch.float64)
    w, x, y, z = q / q.norm()
    return torch.tensor(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ],
        dtype=torch.float64,
    )


def random_scene(count: int, seed: int, width: int, height: int, behind: float = 0.1) -> dict:
    """Gaussians mostly inside the view frustum of a random camera, a fraction `behind` of
    them behind it; sizes spread over two orders of magnitude. float32 tensors."""
    gen = torch.Generator().manual_seed(seed)
    R = random_rotation(gen)
    t = torch.randn(3, generator=gen, dtype=torch.float64)
    cam_from_world = torch.eye(4, dtype=torch.float64)
    cam_from_world[:3, :3], cam_from_world[:3, 3] = R, t
    f = 0.8 * max(width, height)
    K = torch.tensor([[f, 0, (width - 1) / 2], [0, f * 1.05, (height - 1) / 2], [0, 0, 1]])

    z = 0.5 + 3.5 * torch.rand(count, generator=gen, dtype=torch.float64)
    flip = torch.rand(count, generator=gen) < behind
    z[flip] = -z[flip]
    x = (torch.rand(count, generator=gen, dtype=torch.float64) * 2 - 1) * 0.75 * z.abs() * width / f
    y = (
        (torch.rand(count, generator=gen, dtype=torch.float64) * 2 - 1)
        * 0.75
        * z.abs()
        * height
        / f
    )
    p_cam = torch.stack([x, y, z], -1)
    means = (p_cam - t) @ R  # R^T (p - t), row-vector form
    log_scales = math.log(0.01) + math.log(20.0) * torch.rand(count, 3, generator=gen)
    return dict(
        means=means.float(),
        quats_wxyz=torch.randn(count, 4, generator=gen),
        log_scales=log_scales.float(),
        opacity_logits=torch.randn(count, 1, generator=gen) + 0.5,
        colors=torch.rand(count, 3, generator=gen),
        cam_from_world=cam_from_world.float(),
        K=K.float(),
        width=width,
        height=height,
        background=torch.rand(3, generator=gen),
    )


def synthetic_render(height, width, seed, invalid=0.1, outliers=0.02, low_alpha=0.2):
    """A render and an observation with every case of the masks: alpha below the threshold,
    invalid observed depth, gross depth outliers, and ties between depth errors."""
    gen = torch.Generator().manual_seed(seed)
    alpha = torch.rand(height, width, generator=gen) * 0.1 + 0.9
    alpha[torch.rand(height, width, generator=gen) < low_alpha] *= 0.5
    observed_depth = 1.0 + 3.0 * torch.rand(height, width, generator=gen)
    observed_depth[torch.rand(height, width, generator=gen) < invalid] = 0.0
    depth_hat = observed_depth + 0.02 * torch.randn(height, width, generator=gen)
    far = torch.rand(height, width, generator=gen) < outliers
    depth_hat[far] += 5.0
    depth_hat[:, : width // 8] = observed_depth[:, : width // 8] + 0.01  # ties
    color = torch.rand(height, width, 3, generator=gen)
    observed_color = (color + 0.1 * torch.randn(height, width, 3, generator=gen)).clamp(0, 1)
    out = RenderOutput(
        color=color.requires_grad_(),
        depth=(depth_hat * alpha).requires_grad_(),
        depth_sq=torch.zeros(height, width),
        alpha=alpha,
    )
    return out, observed_color, observed_depth
