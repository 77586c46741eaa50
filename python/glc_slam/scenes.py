"""Procedural Gaussian scenes for the demo and the benchmarks: a room seen from inside.

Frames follow OpenCV: x right, y down, z forward. The room is the box [-3, 3] x [-1.5, 1.5] x
[-3, 3] metres; 70 % of the Gaussians lie flat on its six inner faces, 30 % form clutter
(blobs of small round Gaussians) inside it. Colours carry multi-scale stripes and checks so
that renders have texture at several frequencies.
"""

from __future__ import annotations

import math

import torch

ROOM_HALF_EXTENT = (3.0, 1.5, 3.0)
CAMERA_POSITION = (0.2, -0.1, -0.5)  # where room_camera stands; clutter keeps away from it
CLUTTER_CLEARANCE = 0.8  # metres


def _pattern(points: torch.Tensor) -> torch.Tensor:  # (M, 3) -> (M, 3) in [0, 1]
    x, y, z = points.unbind(-1)
    checks = ((torch.floor(x * 2) + torch.floor(y * 2) + torch.floor(z * 2)) % 2) * 0.25
    stripes = 0.15 * torch.sin(9.0 * x + 4.0 * z) + 0.1 * torch.sin(23.0 * y - 17.0 * x)
    base = torch.stack([0.45 + 0.1 * torch.sin(z), 0.4 + 0.1 * torch.cos(x), 0.35 + 0.05 * y], -1)
    return (base + (checks + stripes)[:, None] * torch.tensor([1.0, 0.8, 0.6])).clamp(0, 1)


def _quat_wxyz_from_normal(normal: torch.Tensor) -> torch.Tensor:  # (M, 3) -> (M, 4)
    """Rotation that maps +z onto each unit normal (so scale_z is the thin axis)."""
    z = torch.tensor([0.0, 0.0, 1.0]).expand_as(normal)
    axis = torch.cross(z, normal, dim=-1)
    w = 1.0 + (normal * z).sum(-1, keepdim=True)
    q = torch.cat([w, axis], -1)
    flipped = w.squeeze(-1) < 1e-6  # normal = -z: rotate by pi about x
    q[flipped] = torch.tensor([0.0, 1.0, 0.0, 0.0])
    return q / q.norm(dim=-1, keepdim=True)


def room_scene(
    num_gaussians: int,
    seed: int = 0,
    device: str | torch.device = "cpu",
    clear_of: torch.Tensor | None = None,  # (4, 4) cam_from_world
) -> dict:
    """Returns means, quats_wxyz, log_scales, opacity_logits, colors (float32 on `device`).

    With `clear_of`, no Gaussian lies in that camera's slab 0 <= Z < 0.3 m: splats that close
    to the camera plane but far off-axis project (with the exact pinhole Jacobian of our
    model) to huge ellipses that veil the whole view."""
    if num_gaussians <= 0:
        raise ValueError(f"num_gaussians must be > 0, got {num_gaussians}")
    candidates = _room_candidates(2 * num_gaussians + 64, seed)
    keep = torch.arange(candidates["means"].shape[0])
    if clear_of is not None:
        view = clear_of.detach().cpu().float()
        depth = candidates["means"] @ view[2, :3] + view[2, 3]
        keep = torch.nonzero((depth < 0) | (depth >= 0.3)).squeeze(-1)
    scene = {k: v[keep[:num_gaussians]] for k, v in candidates.items()}
    return {k: v.to(device=device, dtype=torch.float32).contiguous() for k, v in scene.items()}


def _room_candidates(num_gaussians: int, seed: int) -> dict:
    gen = torch.Generator().manual_seed(seed)
    hx, hy, hz = ROOM_HALF_EXTENT
    n_wall = int(round(0.7 * num_gaussians))
    n_clutter = num_gaussians - n_wall

    # Walls: pick a face with probability proportional to its area, then a point on it.
    areas = torch.tensor([hy * hz, hy * hz, hx * hz, hx * hz, hx * hy, hx * hy])
    face = torch.multinomial(areas, n_wall, replacement=True, generator=gen)
    uv = torch.rand(n_wall, 2, generator=gen) * 2 - 1
    axis = face // 2
    sign = 1.0 - 2.0 * (face % 2).float()
    half = torch.tensor(ROOM_HALF_EXTENT)
    points = torch.empty(n_wall, 3)
    normals = torch.zeros(n_wall, 3)
    for a in range(3):
        on_axis = axis == a
        others = [b for b in range(3) if b != a]
        points[on_axis, a] = sign[on_axis] * half[a]
        points[on_axis, others[0]] = uv[on_axis, 0] * half[others[0]]
        points[on_axis, others[1]] = uv[on_axis, 1] * half[others[1]]
        normals[on_axis, a] = -sign[on_axis]  # pointing into the room
    total_area = 8.0 * float(areas.sum())
    spacing = math.sqrt(total_area / max(n_wall, 1))
    wall_scales = torch.stack(
        [
            torch.full((n_wall,), 0.7 * spacing),
            torch.full((n_wall,), 0.7 * spacing),
            torch.full((n_wall,), 0.05 * spacing),
        ],
        -1,
    ) * torch.exp(0.3 * torch.randn(n_wall, 3, generator=gen))

    # Clutter: blobs around a few random centres on the lower half of the room.
    n_blobs = 12
    centres = (torch.rand(n_blobs, 3, generator=gen) * 2 - 1) * half * torch.tensor([0.8, 0.5, 0.8])
    centres[:, 1] = centres[:, 1].abs()  # y down: the lower half
    member = torch.randint(0, n_blobs, (n_clutter,), generator=gen)
    clutter = centres[member] + 0.3 * torch.randn(n_clutter, 3, generator=gen)
    clutter = torch.maximum(torch.minimum(clutter, half * 0.95), -half * 0.95)
    # Push clutter out of a ball around the camera, so that no splat fills the whole view.
    offset = clutter - torch.tensor(CAMERA_POSITION)
    distance = offset.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    too_close = distance < CLUTTER_CLEARANCE
    clutter = torch.where(
        too_close, torch.tensor(CAMERA_POSITION) + offset / distance * CLUTTER_CLEARANCE, clutter
    )
    clutter_scales = 0.02 * torch.exp(0.5 * torch.randn(n_clutter, 3, generator=gen))
    clutter_quats = torch.randn(n_clutter, 4, generator=gen)

    means = torch.cat([points, clutter])
    quats = torch.cat([_quat_wxyz_from_normal(normals), clutter_quats])
    scales = torch.cat([wall_scales, clutter_scales])
    colors = _pattern(means)
    logits = torch.cat([torch.full((n_wall, 1), 2.0), torch.full((n_clutter, 1), 1.0)])
    logits = logits + 0.5 * torch.randn(num_gaussians, 1, generator=gen)
    order = torch.randperm(num_gaussians, generator=gen)  # walls and clutter interleaved
    scene = dict(
        means=means,
        quats_wxyz=quats,
        log_scales=scales.log(),
        opacity_logits=logits,
        colors=colors,
    )
    return {k: v[order] for k, v in scene.items()}


def room_camera(
    width: int, height: int, yaw_degrees: float = 20.0, device: str | torch.device = "cpu"
) -> tuple[torch.Tensor, torch.Tensor]:
    """A camera near the room's centre looking along +z, turned by `yaw_degrees` about the
    vertical axis, with a horizontal field of view of about 90 degrees.

    Returns cam_from_world (4, 4) and K (3, 3), float32."""
    yaw = math.radians(yaw_degrees)
    world_from_cam = torch.eye(4)
    world_from_cam[:3, :3] = torch.tensor(
        [[math.cos(yaw), 0.0, math.sin(yaw)], [0.0, 1.0, 0.0], [-math.sin(yaw), 0.0, math.cos(yaw)]]
    )
    world_from_cam[:3, 3] = torch.tensor(CAMERA_POSITION)
    cam_from_world = torch.linalg.inv(world_from_cam)
    f = 0.5 * width
    K = torch.tensor([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return cam_from_world.to(device), K
