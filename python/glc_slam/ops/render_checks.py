"""Argument checks for glc_slam.ops.render: every problem is reported with the argument's name
before any kernel runs."""

from __future__ import annotations

import numpy as np
import torch

GAUSSIAN_FIELDS = (
    ("means", 3),
    ("quats_wxyz", 4),
    ("log_scales", 3),
    ("opacity_logits", 1),
    ("colors", 3),
)


def check_float_tensor(name: str, value, shape: tuple, device: torch.device | None) -> None:
    """shape may hold None for "any size" in a dimension."""
    if not isinstance(value, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(value).__name__}")
    if value.dtype == torch.float64:
        raise TypeError(
            f"{name} is float64; the rasterizer computes in float32 — pass {name}.float()"
        )
    if value.dtype != torch.float32:
        raise TypeError(f"{name} must be float32, got {value.dtype}")
    if value.dim() != len(shape) or any(
        want is not None and got != want for got, want in zip(value.shape, shape, strict=True)
    ):
        wanted = ", ".join("N" if s is None else str(s) for s in shape)
        raise ValueError(f"{name} must have shape ({wanted}), got {tuple(value.shape)}")
    if device is not None and value.device != device:
        raise ValueError(f"{name} is on {value.device} but the Gaussians are on {device}")


def check_gaussians(tensors: dict) -> tuple[int, torch.device]:
    means = tensors["means"]
    check_float_tensor("means", means, (None, 3), None)
    count, device = means.shape[0], means.device
    for name, width in GAUSSIAN_FIELDS:
        check_float_tensor(name, tensors[name], (count, width), device)
    if device.type == "cpu":
        for name, _ in GAUSSIAN_FIELDS:
            if not bool(torch.isfinite(tensors[name]).all()):
                raise ValueError(f"{name} contains NaN or inf")
    return count, device


def check_camera(cam_from_world, K, width, height, device) -> tuple[float, float, float, float]:
    """Returns (fx, fy, cx, cy)."""
    check_float_tensor("cam_from_world", cam_from_world, (4, 4), device)
    if device.type == "cpu":
        if not bool(torch.isfinite(cam_from_world).all()):
            raise ValueError("cam_from_world contains NaN or inf")
        last_row = cam_from_world[3].detach()
        if not torch.allclose(last_row, torch.tensor([0.0, 0.0, 0.0, 1.0]), atol=1e-6):
            raise ValueError(f"cam_from_world's last row must be 0 0 0 1, got {last_row.tolist()}")
        check_rotation_block(cam_from_world[:3, :3].detach())
    if isinstance(K, torch.Tensor):
        K = K.detach().cpu().double().numpy()
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 pinhole matrix, got shape {K.shape}")
    if not np.isfinite(K).all():
        raise ValueError("K contains NaN or inf")
    fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    if fx <= 0 or fy <= 0:
        raise ValueError(f"K: focal lengths must be > 0, got fx={fx} fy={fy}")
    if K[0, 1] != 0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError(f"K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    return fx, fy, cx, cy


ROTATION_TOLERANCE = 1e-3  # |R R^T - I| entries; float32 poses composed over a run stay ~1e-5


def check_rotation_block(rotation) -> None:
    """rotation (3, 3): a rotation, not a scaled or reflected one. A similarity or a mirror
    renders without complaint but puts every Gaussian at the wrong depth or side, and the pose
    gradients assume SE(3)."""
    gram = rotation.double() @ rotation.double().T
    deviation = float((gram - torch.eye(3, dtype=torch.float64)).abs().max())
    if deviation > ROTATION_TOLERANCE:
        raise ValueError(
            "cam_from_world's upper-left 3x3 block must be a rotation (orthonormal); R R^T "
            f"differs from I by {deviation:.3g} (a scaled or sheared matrix?)"
        )
    if float(torch.linalg.det(rotation.double())) < 0:
        raise ValueError(
            "cam_from_world's upper-left 3x3 block is a reflection (determinant -1), not a "
            "rotation: is one axis flipped?"
        )


def check_background(background, device) -> torch.Tensor:
    if background is None:
        return torch.zeros(3, dtype=torch.float32, device=device)
    check_float_tensor("background", background, (3,), device)
    if device.type == "cpu" and not bool(torch.isfinite(background).all()):
        raise ValueError("background contains NaN or inf")
    return background


def check_observed_depth(observed_depth, width, height, device) -> torch.Tensor:
    check_float_tensor("observed_depth", observed_depth, (height, width), device)
    if device.type == "cpu" and not bool(torch.isfinite(observed_depth).all()):
        raise ValueError("observed_depth contains NaN or inf (use 0 for invalid depth)")
    return observed_depth.contiguous()
