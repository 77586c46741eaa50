"""SSIM (Wang et al. 2004) with an 11-tap Gaussian window (sigma 1.5), as separable
convolutions.

The definition is torchmetrics' `structural_similarity_index_measure` with its defaults
(reflect padding by 5 pixels, so the SSIM map has the image's size; C1 = (0.01 L)^2,
C2 = (0.03 L)^2 for data range L; variances clamped at 0; the mean over the map), which
tests/python/test_ssim.py checks value and gradient against. Two differences, both for speed
in the mapping loop: the 2-D window is applied as two 1-D passes (11 + 11 taps instead of 121),
and the window is built once per device instead of on every call.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

WINDOW_SIZE = 11
SIGMA = 1.5
_PAD = WINDOW_SIZE // 2
_windows: dict[tuple[torch.device, torch.dtype], torch.Tensor] = {}


def _window(device: torch.device, dtype: torch.dtype) -> torch.Tensor:  # (WINDOW_SIZE,)
    key = (device, dtype)
    if key not in _windows:
        offsets = torch.arange(WINDOW_SIZE, dtype=torch.float64) - _PAD
        taps = torch.exp(-0.5 * (offsets / SIGMA) ** 2)
        _windows[key] = (taps / taps.sum()).to(device=device, dtype=dtype)
    return _windows[key]


def ssim(
    x: torch.Tensor,  # (H, W, C) e.g. a rendered image
    y: torch.Tensor,  # (H, W, C) the reference
    data_range: float = 1.0,
) -> torch.Tensor:  # () mean SSIM over pixels and channels
    """Mean SSIM of two channels-last images; differentiable w.r.t. both."""
    if x.shape != y.shape or x.dim() != 3:
        raise ValueError(
            f"ssim: x and y must both be (H, W, C), got {tuple(x.shape)} and {tuple(y.shape)}"
        )
    height, width, channels = x.shape
    if height <= _PAD or width <= _PAD:
        raise ValueError(
            f"ssim: images must be larger than {_PAD} pixels a side, got {height}x{width}"
        )
    c1 = (0.01 * data_range) ** 2
    c2 = (0.03 * data_range) ** 2
    x = x.permute(2, 0, 1)[None]  # (1, C, H, W)
    y = y.permute(2, 0, 1)[None]
    x = F.pad(x, (_PAD, _PAD, _PAD, _PAD), mode="reflect")
    y = F.pad(y, (_PAD, _PAD, _PAD, _PAD), mode="reflect")
    stack = torch.cat([x, y, x * x, y * y, x * y], dim=1)  # (1, 5C, H + 10, W + 10)
    taps = _window(x.device, x.dtype)
    groups = stack.shape[1]
    stack = F.conv2d(stack, taps.view(1, 1, -1, 1).expand(groups, 1, -1, 1), groups=groups)
    stack = F.conv2d(stack, taps.view(1, 1, 1, -1).expand(groups, 1, 1, -1), groups=groups)
    mu_x, mu_y, xx, yy, xy = stack.split(channels, dim=1)  # each (1, C, H, W)
    mu_xx, mu_yy, mu_xy = mu_x * mu_x, mu_y * mu_y, mu_x * mu_y
    var_x = (xx - mu_xx).clamp_min(0.0)
    var_y = (yy - mu_yy).clamp_min(0.0)
    cov = xy - mu_xy
    numerator = (2 * mu_xy + c1) * (2 * cov + c2)
    denominator = (mu_xx + mu_yy + c1) * (var_x + var_y + c2)
    return (numerator / denominator).mean()
