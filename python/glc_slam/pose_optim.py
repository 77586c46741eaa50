"""Pose optimisation on six numbers without autograd: the exponential map, its left Jacobian,
the gradient of a loss w.r.t. the twist, and Adam, in float64 NumPy.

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

_SMALL_ANGLE = 1e-2


def hat(v: np.ndarray) -> np.ndarray:  # (3,) -> (3, 3)
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _coefficients(theta: float) -> tuple[float, float, float, float, float]:
    """a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3,
    d = (t^2 + 2 cos t - 2) / (2 t^4), e = (2 t - 3 sin t + t cos t) / (2 t^5)."""
    t2 = theta * theta
    if theta < _SMALL_ANGLE:
        return (
            1.0 - t2 / 6.0,
            0.5 - t2 / 24.0,
            1.0 / 6.0 - t2 / 120.0,
            1.0 / 24.0 - t2 / 720.0,
            1.0 / 120.0 - t2 / 2520.0,
        )
    s, c = np.sin(theta), np.cos(theta)
    return (
        s / theta,
        (1.0 - c) / t2,
        (theta - s) / (t2 * theta),
        (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2),
        (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t2 * t2 * theta),
    )


def se3_exp(xi: np.ndarray) -> np.ndarray:  # (6,) -> (4, 4)
    """exp(xi^) = [R V rho; 0 1], R = I + a K + b K^2, V = I + b K + c K^2, K = phi^."""
    rho, phi = np.asarray(xi[:3], dtype=np.float64), np.asarray(xi[3:], dtype=np.float64)
    a, b, c, _, _ = _coefficients(float(np.linalg.norm(phi)))
    K = hat(phi)
    K2 = K @ K
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + a * K + b * K2
    out[:3, 3] = (np.eye(3) + b * K + c * K2) @ rho
    return out


def se3_left_jacobian(xi: np.ndarray) -> np.ndarray:  # (6,) -> (6, 6)
    rho, phi = np.asarray(xi[:3], dtype=np.float64), np.asarray(xi[3:], dtype=np.float64)
    _, b, c, d, e = _coefficients(float(np.linalg.norm(phi)))
    P, R = hat(phi), hat(rho)
    PP = P @ P
    PR, RP = P @ R, R @ P
    PRP = PR @ P
    Q = 0.5 * R + c * (PR + RP + PRP) + d * (PP @ R + R @ PP - 3.0 * PRP) + e * (PRP @ P + P @ PRP)
    J = np.zeros((6, 6))
    J[:3, :3] = J[3:, 3:] = np.eye(3) + b * P + c * PP
    J[:3, 3:] = Q
    return J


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
