"""The pose step in float64 NumPy: the closed-form gradient of a loss w.r.t. the twist and
Adam, the reference that glc_slam.ops.pose_adam (the core's step, csrc/pose/pose_adam_impl.h,
where the derivation is written) is tested against. Tracking ran this on the host until the
step moved into the core; it is itself checked against autograd through the
torch exponential map (se3.py) and torch.optim.Adam (test_pose_adam.py).

dL/dxi = J(xi)^T w with w_k = <G T^T, E_k> for G = dL/dT at the rendered pose T = exp(xi^) T0
and the generators E_k of se(3).
"""

from __future__ import annotations

import numpy as np

from glc_slam.ops.se3 import se3_left_jacobian


def twist_gradient(
    xi: np.ndarray,  # (6,) the twist at which the pose was rendered
    pose: np.ndarray,  # (4, 4) exp(xi^) T0, the pose that was rendered
    grad_pose: np.ndarray,  # (4, 4) dL/dpose from the rasterizer
) -> np.ndarray:  # (6,) dL/dxi
    A = grad_pose @ pose.T
    w = np.array(
        [
            A[0, 3],
            A[1, 3],
            A[2, 3],
            A[2, 1] - A[1, 2],
            A[0, 2] - A[2, 0],
            A[1, 0] - A[0, 1],
        ]
    )
    return se3_left_jacobian(xi).T @ w


class Adam:
    """torch.optim.Adam's update (no weight decay, no amsgrad) on a float64 vector with one
    learning rate per entry."""

    def __init__(self, learning_rates, betas=(0.9, 0.999), eps: float = 1e-8):
        self.lr = np.asarray(learning_rates, dtype=np.float64)
        self.beta1, self.beta2 = betas
        self.eps = eps
        self.m = np.zeros_like(self.lr)
        self.v = np.zeros_like(self.lr)
        self.steps = 0

    def step(self, params: np.ndarray, grad: np.ndarray) -> np.ndarray:
        self.steps += 1
        self.m = self.beta1 * self.m + (1.0 - self.beta1) * grad
        self.v = self.beta2 * self.v + (1.0 - self.beta2) * grad * grad
        bias1 = 1.0 - self.beta1**self.steps
        bias2_sqrt = np.sqrt(1.0 - self.beta2**self.steps)
        denominator = np.sqrt(self.v) / bias2_sqrt + self.eps
        return params - (self.lr / bias1) * self.m / denominator
