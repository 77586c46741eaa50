"""The fused tracking loss (glc_slam.ops.losses, csrc/loss/) against its plain-torch
formulation (glc_slam.ops.reference.losses): value, median and gradients, on the CPU backend;
the CUDA backend is compared with the CPU one in test_cuda_parity.py."""

import pytest
import torch

from glc_slam.config import RenderTrackingConfig
from glc_slam.ops.losses import tracking_loss
from glc_slam.ops.reference.losses import tracking_loss_reference
from glc_slam.ops.reference.scenes import synthetic_render
from glc_slam.ops.render import rasterize
from glc_slam.scenes import room_camera, room_scene


def _loss_settings(config):  # the tracking loss's keyword arguments from tracking.render
    return {
        "color_weight": config.color_weight,
        "alpha_threshold": config.alpha_threshold,
        "inlier_factor": config.inlier_factor,
    }


def _compare(out, rgb, depth, config):
    fused, median = tracking_loss(out, rgb, depth, **_loss_settings(config))
    grads = torch.autograd.grad(fused, [out.color, out.depth])
    reference, reference_median = tracking_loss_reference(out, rgb, depth, config)
    reference_grads = torch.autograd.grad(reference, [out.color, out.depth])
    assert median.item() == reference_median.item()  # exact: same floats, same order statistic
    torch.testing.assert_close(fused, reference, rtol=1e-6, atol=1e-9)
    for got, want in zip(grads, reference_grads, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-10)
    return fused, median


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("shape", [(48, 64), (47, 61), (480, 640)])
def test_fused_tracking_loss_matches_torch(seed, shape):
    out, rgb, depth = synthetic_render(*shape, seed)
    config = RenderTrackingConfig(inlier_factor=3.0 + seed)  # small factors: the bound bites
    loss, median = _compare(out, rgb, depth, config)
    assert loss.item() > 0 and median.item() > 0


def test_fused_tracking_loss_on_a_render_gives_the_reference_pose_gradient():
    cam_from_world, K = room_camera(96, 72, yaw_degrees=10.0)
    scene = room_scene(3000, seed=1, clear_of=cam_from_world)
    observed = rasterize(**scene, cam_from_world=cam_from_world, K=K, width=96, height=72)
    rgb, depth = observed.color.detach(), (observed.depth / observed.alpha.clamp_min(1e-6)).detach()
    moved = cam_from_world.clone()
    moved[:3, 3] += torch.tensor([0.02, -0.01, 0.015])
    gradients = []

    def fused(out, rgb, depth, config):
        return tracking_loss(out, rgb, depth, **_loss_settings(config))

    for loss_fn in (fused, tracking_loss_reference):
        pose = moved.clone().requires_grad_()
        out = rasterize(**scene, cam_from_world=pose, K=K, width=96, height=72)
        loss, _ = loss_fn(out, rgb, depth, RenderTrackingConfig())
        (grad,) = torch.autograd.grad(loss, [pose])
        gradients.append(grad)
    assert gradients[0].abs().max() > 0
    torch.testing.assert_close(gradients[0], gradients[1], rtol=1e-5, atol=1e-8)


def test_empty_mask_gives_zero_loss_and_zero_gradient():
    out, rgb, depth = synthetic_render(20, 30, seed=5)
    out.alpha = torch.full_like(out.alpha, 0.5)  # below every threshold
    loss, median = _compare(out, rgb, depth, RenderTrackingConfig())
    assert loss.item() == 0.0 and median.item() == 0.0
    out, rgb, depth = synthetic_render(20, 30, seed=5)
    loss, median = _compare(out, rgb, torch.zeros_like(depth), RenderTrackingConfig())  # no depth
    assert loss.item() == 0.0 and median.item() == 0.0


def test_one_and_two_masked_pixels_take_the_lower_median():
    out, rgb, depth = synthetic_render(8, 8, seed=6)
    out.alpha = torch.zeros(8, 8)
    out.alpha[0, 0] = 1.0
    _, median = _compare(out, rgb, depth, RenderTrackingConfig())
    assert median.item() > 0
    out.alpha[3, 5] = 1.0
    _compare(out, rgb, depth, RenderTrackingConfig())


def test_nan_outside_the_mask_stays_out_of_loss_and_gradient():
    out, rgb, depth = synthetic_render(32, 32, seed=7)
    out.alpha = out.alpha.clone()
    out.alpha[:4] = 0.1  # outside M_alpha ...
    with torch.no_grad():
        out.depth[:4] = float("nan")  # ... where the render is NaN
        out.color[:4] = float("nan")
    loss, _ = tracking_loss(out, rgb, depth, **_loss_settings(RenderTrackingConfig()))
    grads = torch.autograd.grad(loss, [out.color, out.depth])
    assert torch.isfinite(loss)
    assert all(torch.isfinite(g).all() for g in grads)


def test_bad_arguments_name_themselves():
    out, rgb, depth = synthetic_render(16, 16, seed=8)
    with pytest.raises(ValueError, match="depth must have shape"):
        tracking_loss(out, rgb, depth[:8], **_loss_settings(RenderTrackingConfig()))
    with pytest.raises(ValueError, match="inlier_factor"):
        tracking_loss(
            out, rgb, depth, **_loss_settings(RenderTrackingConfig(inlier_factor=float("nan")))
        )
    with pytest.raises(TypeError, match="rgb must be a torch.Tensor"):
        tracking_loss(out, rgb.numpy(), depth, **_loss_settings(RenderTrackingConfig()))
