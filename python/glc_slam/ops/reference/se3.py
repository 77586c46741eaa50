"""The SE(3) exponential map in torch, differentiable everywhere: the autograd reference
that the closed-form twist gradient of pose_optim.py is tested against (tracking
used it until the pose step moved to NumPy, then into the core). xi = (rho, phi):
translation part first, metres; rotation part, radians.

    exp(xi) = [R  V rho; 0 1],  R = I + a [phi]x + b [phi]x^2,  V = I + b [phi]x + c [phi]x^2
    a = sin(t)/t, b = (1 - cos t)/t^2, c = (t - sin t)/t^3,  t = |phi|
with Taylor series below t = 1e-4 so that gradients stay finite at zero.
"""

from __future__ import annotations

import torch


def hat(phi: torch.Tensor) -> torch.Tensor:  # (3,) -> (3, 3)
    zero = torch.zeros((), dtype=phi.dtype, device=phi.device)
    x, y, z = phi.unbind()
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero]).reshape(3, 3)


def se3_exp(xi: torch.Tensor) -> torch.Tensor:  # (6,) -> (4, 4)
    rho, phi = xi[:3], xi[3:]
    theta_sq = (phi * phi).sum()
    small = theta_sq < 1e-8
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta_sq), theta_sq))
    a = torch.where(small, 1 - theta_sq / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta_sq / 24, (1 - torch.cos(theta)) / theta**2)
    c = torch.where(small, 1.0 / 6 - theta_sq / 120, (theta - torch.sin(theta)) / theta**3)
    K = hat(phi)
    K2 = K @ K
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device)
    R = eye + a * K + b * K2
    V = eye + b * K + c * K2
    top = torch.cat([R, (V @ rho)[:, None]], dim=1)
    bottom = torch.tensor([[0.0, 0.0, 0.0, 1.0]], dtype=xi.dtype, device=xi.device)
    return torch.cat([top, bottom], dim=0)
