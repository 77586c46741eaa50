"""Pose optimisation on six numbers without autograd: the gradient of a loss w.r.t. the twist
and Adam, in float64 NumPy (the exponential map and its left Jacobian: glc_slam.ops.se3).

Tracking optimises a twist xi = (rho, phi) (translation first, metres; rotation, radians)
with cam_from_world(xi) = exp(xi^) T0. The rasterizer returns G = dL/dT for the 4x4 pose T.
The gradient w.r.t. xi follows from the left Jacobian J(xi) of SE(3),

    exp((xi + d)^) = exp((J(xi) d)^) exp(xi^) + O(|d|^2),

so that L(xi + d) = L(exp((J d)^) T) and, with the generators E_k of se(3) (d^ = sum d_k E_k),

    dL/dxi = J(xi)^T w,    w_k = <G, E_k T> = <G T^T, E_k>.

For E_k of the translation part <A, E_k> = A[k, 3]; for the rotation part it is the
component of the skew part of A[:3, :3]. J(xi) = [[J_so3, Q], [0, J_so3]] with J_so3 = V of
exp and Q as in Barfoot, "State Estimation for Robotics" (2017), eq. 7.86. Taylor series
replace the closed forms below |phi| = 1e-2, where their cancellations lose digits.

tests/python/test_pose_optim.py checks the gradient against autograd through the torch
exponential map (tests/python/reference_se3.py), and Adam against torch.optim.Adam step for
step.
This replaces autograd through the torch exponential map and torch.optim.Adam on two
3-vectors (Adam's step alone took 0.48 ms per tracking iteration in the H100 profile of
BENCHMARKS.md): 828 -> 73 us per iteration on the dev CPU (bench/pose_step_bench.py).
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
