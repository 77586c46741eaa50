"""The pose step: the NumPy reference (ops/reference/pose_optim.py) against autograd through the
torch exponential map (ops/reference/se3.py) and torch.optim.Adam, and the core's step
(glc_slam.ops.pose_adam, CPU and CUDA) against that reference."""

import numpy as np
import pytest
import torch

from conftest import DEVICES
from glc_slam.ops import se3
from glc_slam.ops.pose_adam import PoseAdam
from glc_slam.ops.reference import pose_optim
from glc_slam.ops.reference.se3 import se3_exp as se3_exp_torch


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


LEARNING_RATES = [5e-3] * 3 + [2e-3] * 3


@pytest.mark.parametrize("device", DEVICES)
def test_core_step_follows_the_reference_step_for_step(device):
    """Random gradients, large and small, at poses far from and near the small-angle switch:
    the twists agree to float64 rounding, the poses written are exp(xi^) T0 in float32."""
    rng = np.random.default_rng(7)
    init = _random_pose(rng)
    iterations = 40
    core = PoseAdam(init, LEARNING_RATES, device, iterations)
    reference, xi = pose_optim.Adam(LEARNING_RATES), np.zeros(6)
    pose = core.first_pose()
    assert pose.device.type == device and pose.dtype == torch.float32
    np.testing.assert_array_equal(pose.cpu().numpy(), init.astype(np.float32))
    for step in range(iterations):
        grad = (rng.normal(size=(4, 4)) * rng.uniform(1e-3, 1e2)).astype(np.float32)
        grad[3] = 0.0  # the last row of a pose is constant: the rasterizer's gradient is 0 there
        rendered = se3.se3_exp(xi) @ init
        xi = reference.step(xi, pose_optim.twist_gradient(xi, rendered, grad.astype(np.float64)))
        pose = core.step(torch.from_numpy(grad).to(device), step)
        np.testing.assert_allclose(pose.cpu().numpy(), se3.se3_exp(xi) @ init, rtol=0, atol=2e-6)
    twists, stopped = core.finish()
    assert stopped is None and twists.shape == (iterations + 1, 6)
    np.testing.assert_array_equal(twists[0], np.zeros(6))
    np.testing.assert_allclose(twists[-1], xi, rtol=1e-10, atol=1e-13)
    assert np.abs(xi).max() > 0.05  # the run moved: the comparison compares something


@pytest.mark.parametrize("device", DEVICES)
def test_a_non_finite_gradient_stops_the_core_run(device):
    init = _random_pose(np.random.default_rng(3))
    core = PoseAdam(init, LEARNING_RATES, device, 5)
    good = torch.full((4, 4), 0.5, device=device)
    bad = good.clone()
    bad[1, 2] = float("nan")
    first = core.step(good, 0)
    stuck = [core.step(g, s) for s, g in ((1, bad), (2, good), (3, good), (4, bad))]
    twists, stopped = core.finish()
    assert stopped == 1
    for pose in stuck:
        assert torch.equal(pose, first)
    np.testing.assert_array_equal(twists[2:], np.repeat(twists[1:2], 4, axis=0))
    assert np.abs(twists[1]).max() > 0


def test_core_step_arguments_are_checked_by_name():
    init = np.eye(4)
    with pytest.raises(ValueError, match="init_cam_from_world"):
        PoseAdam(np.eye(3), LEARNING_RATES, "cpu", 3)
    with pytest.raises(ValueError, match="learning_rates"):
        PoseAdam(init, [1e-3] * 5, "cpu", 3)
    with pytest.raises(ValueError, match="learning rate 2"):
        PoseAdam(init, [1e-3, 1e-3, -1.0, 1e-3, 1e-3, 1e-3], "cpu", 3).step(torch.zeros(4, 4), 0)
    core = PoseAdam(init, LEARNING_RATES, "cpu", 3)
    with pytest.raises(ValueError, match="step must be in"):
        core.step(torch.zeros(4, 4), 3)
    with pytest.raises(ValueError, match="grad_pose must be float32"):
        core.step(torch.zeros(4, 4, dtype=torch.float64), 0)
    with pytest.raises(ValueError, match="grad_pose must have shape"):
        core.step(torch.zeros(3, 4), 0)
    with pytest.raises(ValueError, match="beta1"):
        PoseAdam(init, LEARNING_RATES, "cpu", 3, betas=(1.0, 0.999)).step(torch.zeros(4, 4), 0)
