"""A dense pure-torch renderer of the model in csrc/raster/raster_impl.h, without tiles or
sorting kernels: every Gaussian is evaluated on every pixel of the tiles its 3-sigma square
touches, and torch autograd provides the gradients the extension is checked against."""

from __future__ import annotations

import torch

TILE = 16
NEAR = 0.01
LOW_PASS = 0.3
ALPHA_MAX = 0.99
ALPHA_MIN = 1.0 / 255.0
T_MIN = 1e-4
FRUSTUM = 1.3


def quat_wxyz_to_rotation(q: torch.Tensor) -> torch.Tensor:  # (N, 4) unit -> (N, 3, 3)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        -1,
    ).reshape(-1, 3, 3)


def render_reference(
    means,  # (N, 3)
    quats_wxyz,  # (N, 4)
    log_scales,  # (N, 3)
    opacity_logits,  # (N, 1)
    colors,  # (N, 3)
    cam_from_world,  # (4, 4)
    K,  # (3, 3)
    width: int,
    height: int,
    background,  # (3,)
) -> dict:
    dtype = means.dtype
    Z, u, v, (a, b, c), mid, det, in_front = _projected(
        means, quats_wxyz, log_scales, cam_from_world, K, width, height
    )
    opacity = torch.sigmoid(opacity_logits[:, 0])

    with torch.no_grad():  # the tile rectangle: no gradient, as in the extension
        radius = 3.0 * (mid + (mid**2 - det).clamp_min(0).sqrt()).sqrt()
        tiles_x, tiles_y = (width + TILE - 1) // TILE, (height + TILE - 1) // TILE
        tx0 = torch.floor((u - radius) / TILE).clamp(0, tiles_x)
        tx1 = (torch.floor((u + radius) / TILE) + 1).clamp(0, tiles_x)
        ty0 = torch.floor((v - radius) / TILE).clamp(0, tiles_y)
        ty1 = (torch.floor((v + radius) / TILE) + 1).clamp(0, tiles_y)
        visible = in_front & (tx0 < tx1) & (ty0 < ty1)
        py, px = torch.meshgrid(
            torch.arange(height, dtype=dtype), torch.arange(width, dtype=dtype), indexing="ij"
        )
        tile_x, tile_y = torch.floor(px / TILE), torch.floor(py / TILE)
        covered = (
            (tile_x[None] >= tx0[:, None, None])
            & (tile_x[None] < tx1[:, None, None])
            & (tile_y[None] >= ty0[:, None, None])
            & (tile_y[None] < ty1[:, None, None])
            & visible[:, None, None]
        )  # (N, H, W)
        order = torch.sort(Z.detach(), stable=True).indices

    dx = u[:, None, None] - px[None]
    dy = v[:, None, None] - py[None]
    power = (
        -0.5 * (a[:, None, None] * dx**2 + c[:, None, None] * dy**2) - b[:, None, None] * dx * dy
    )
    alpha = (opacity[:, None, None] * power.clamp(max=0).exp()).clamp(max=ALPHA_MAX)
    used = covered & (power <= 0) & (alpha >= ALPHA_MIN)
    alpha = torch.where(used, alpha, torch.zeros_like(alpha))[order]  # depth order
    # Blending stops before the first Gaussian whose transmittance would fall below 1e-4;
    # T is non-increasing, so the blended set is exactly where the inclusive product >= 1e-4.
    with torch.no_grad():
        keep = torch.cumprod(1 - alpha, dim=0) >= T_MIN
    alpha = torch.where(keep, alpha, torch.zeros_like(alpha))
    one_minus = 1 - alpha
    T = torch.cat([torch.ones_like(alpha[:1]), torch.cumprod(one_minus, dim=0)[:-1]], 0)
    w = alpha * T  # (N, H, W) in depth order
    T_final = torch.prod(one_minus, dim=0)
    zs, cols = Z[order], colors[order]
    return dict(
        color=torch.einsum("nhw,nc->hwc", w, cols) + T_final[..., None] * background,
        depth=torch.einsum("nhw,n->hw", w, zs),
        depth_sq=torch.einsum("nhw,n->hw", w, zs**2),
        alpha=w.sum(0),
        weights=w,
        order=order,
    )


def _projected(means, quats_wxyz, log_scales, cam_from_world, K, width: int, height: int):
    """Each Gaussian in the image: camera depth Z (N,), centre u, v (N,), the inverse 2D
    covariance's entries (a, b, c) (N,) each, half its trace `mid` and its determinant `det`
    (N,), and the widened-frustum cull `in_front` (N,) bool."""
    dtype = means.dtype
    W, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    p = means @ W.T + t
    X, Y, Z = p.unbind(-1)
    half_w = max(float(K[0, 2]) + 0.5, width - 0.5 - float(K[0, 2]))
    half_h = max(float(K[1, 2]) + 0.5, height - 0.5 - float(K[1, 2]))
    in_front = Z >= NEAR
    with torch.no_grad():  # the widened-frustum cull of the means
        Zd = torch.where(in_front, Z, torch.ones_like(Z))
        in_front = (
            in_front
            & ((X / Zd * K[0, 0]).abs() <= FRUSTUM * half_w)
            & ((Y / Zd * K[1, 1]).abs() <= FRUSTUM * half_h)
        )
    # Culled Gaussians get harmless stand-in values so that no inf/NaN reaches autograd.
    Zs = torch.where(in_front, Z, torch.ones_like(Z))
    q = quats_wxyz / quats_wxyz.norm(dim=-1, keepdim=True)
    R = quat_wxyz_to_rotation(q)
    M = R * log_scales.exp()[:, None, :]
    sigma = M @ M.transpose(1, 2)
    sigma_cam = W @ sigma @ W.T
    zeros = torch.zeros_like(Z)
    J = torch.stack([fx / Zs, zeros, -fx * X / Zs**2, zeros, fy / Zs, -fy * Y / Zs**2], -1).reshape(
        -1, 2, 3
    )
    s2 = J @ sigma_cam @ J.transpose(1, 2) + LOW_PASS * torch.eye(2, dtype=dtype)
    det = s2[:, 0, 0] * s2[:, 1, 1] - s2[:, 0, 1] ** 2
    a, b, c = s2[:, 1, 1] / det, -s2[:, 0, 1] / det, s2[:, 0, 0] / det
    u, v = fx * X / Zs + cx, fy * Y / Zs + cy
    mid = 0.5 * (s2[:, 0, 0] + s2[:, 1, 1])
    return Z, u, v, (a, b, c), mid, det, in_front
