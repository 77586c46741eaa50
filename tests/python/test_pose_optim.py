"""The closed-form twist gradient and the NumPy Adam of glc_slam.ops.pose_optim against autograd
through the torch exponential map (reference_se3.py) and torch.optim.Adam."""

import numpy as np
import pytest
import torch

from glc_slam.ops import pose_optim, se3

from reference_se3 import se3_exp as se3_exp_torch


def _random_pose(rng):
    return se3.se3_exp(np.concatenate([rng.normal(size=3), rng.normal(size=3)]))


@pytest.mark.parametrize("angle", [0.0, 1e-6, 3e-3, 0.009, 0.011, 0.3, 2.0])
def test_exp_matches_torch(angle):
    rng = np.random.default_rng(1)
    phi = rng.normal(size=3)
    xi = np.concatenate([rng.normal(size=3) * 0.1, phi / np.linalg.norm(phi) * angle])
    want = se3_exp_torch(torch.tensor(xi, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(se3.se3_exp(xi), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-5, 2e-3, 0.0099, 0.0101, 0.2, 1.5])
@pytest.mark.parametrize("seed", range(3))
def test_twist_gradient_matches_autograd(angle, seed):
    """L = <W, exp(xi^) T0> for a random W: dL/dT = W, and dL/dxi by autograd."""
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=3)
    xi = np.concatenate([rng.normal(size=3) * 0.05, phi / np.linalg.norm(phi) * angle])
    T0, W = _random_pose(rng), rng.normal(size=(4, 4))
    xi_t = torch.tensor(xi, dtype=torch.float64, requires_grad=True)
    loss = (torch.tensor(W) * (se3_exp_torch(xi_t) @ torch.tensor(T0))).sum()
    (want,) = torch.autograd.grad(loss, [xi_t])
    pose = se3.se3_exp(xi) @ T0
    got = pose_optim.twist_gradient(xi, pose, W)
    np.testing.assert_allclose(got, want.numpy(), rtol=1e-9, atol=1e-9)


def test_adam_matches_torch_step_for_step():
    rng = np.random.default_rng(4)
    lrs = np.array([5e-3] * 3 + [2e-3] * 3)
    rho, phi = torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64)
    rho.requires_grad_(), phi.requires_grad_()
    reference = torch.optim.Adam([{"params": [rho], "lr": 5e-3}, {"params": [phi], "lr": 2e-3}])
    ours, params = pose_optim.Adam(lrs), np.zeros(6)
    for _ in range(50):
        grad = rng.normal(size=6) * rng.uniform(1e-4, 1e2)
        rho.grad, phi.grad = torch.tensor(grad[:3]), torch.tensor(grad[3:])
        reference.step()
        params = ours.step(params, grad)
        np.testing.assert_allclose(params, torch.cat([rho, phi]).detach().numpy(), atol=1e-14)
