"""The mapping loss with its per-pixel terms fused in the core (glc_slam.ops.losses.
mapping_color_depth_loss, csrc/loss/mapping_loss_impl.h) against the torch formulation it
replaced (glc_slam.ops.reference.losses.mapping_loss_reference): value and gradients, on every
device."""

import pytest
import torch

from conftest import DEVICES, on_device
from glc_slam.config import MappingConfig
from glc_slam.ops.losses import mapping_color_depth_loss
from glc_slam.ops.reference.losses import mapping_loss_reference
from glc_slam.ops.reference.scenes import synthetic_render
from glc_slam.ops.render import RenderOutput, rasterize
from glc_slam.scenes import room_camera, room_scene
from glc_slam.slam.mapping import mapping_loss


def _render_with_uncertainty(height, width, seed, device):
    """synthetic_render's images with a second moment: U = depth_sq - 2 D depth + D^2 alpha
    spread over four orders of magnitude, some of it below the floor (and negative)."""
    out, rgb, depth = synthetic_render(height, width, seed)
    gen = torch.Generator().manual_seed(100 + seed)
    spread = 10.0 ** (-6 + 4 * torch.rand(height, width, generator=gen))
    depth_hat = out.depth.detach() / out.alpha
    depth_sq = out.alpha * depth_hat**2 + spread
    depth_sq[torch.rand(height, width, generator=gen) < 0.05] -= 1.0  # U < 0: the floor
    out = RenderOutput(
        color=out.color.detach().to(device).requires_grad_(),
        depth=out.depth.detach().to(device).requires_grad_(),
        depth_sq=depth_sq.to(device),
        alpha=out.alpha.to(device),
    )
    return out, rgb.to(device), depth.to(device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("shape", [(47, 61), (480, 640)])
def test_fused_mapping_loss_matches_the_torch_formulation(device, seed, shape):
    out, rgb, depth = _render_with_uncertainty(*shape, seed, device)
    log_scales = torch.randn(50, 3, generator=torch.Generator().manual_seed(seed)).to(device)
    log_scales.requires_grad_()
    config = MappingConfig()
    fused = mapping_loss(out, rgb, depth, log_scales, config)
    grads = torch.autograd.grad(fused, [out.color, out.depth, log_scales])
    reference = mapping_loss_reference(out, rgb, depth, log_scales, config)
    reference_grads = torch.autograd.grad(reference, [out.color, out.depth, log_scales])
    assert fused.item() > 0
    torch.testing.assert_close(fused, reference, rtol=1e-5, atol=1e-8)
    for got, want in zip(grads, reference_grads, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-9)


@pytest.mark.parametrize("device", DEVICES)
def test_no_valid_depth_leaves_only_the_colour_term(device):
    out, rgb, depth = _render_with_uncertainty(20, 30, 4, device)
    kwargs = dict(color_l1_weight=0.8, depth_weight=1.0, uncertainty_floor=1e-4)
    loss = mapping_color_depth_loss(out, rgb, torch.zeros_like(depth), **kwargs)
    grad_color, grad_depth = torch.autograd.grad(loss, [out.color, out.depth])
    torch.testing.assert_close(loss, 0.8 * (out.color - rgb).abs().mean(), rtol=1e-6, atol=0)
    assert grad_depth.abs().max() == 0 and grad_color.abs().max() > 0


@pytest.mark.parametrize("device", DEVICES)
def test_mapping_gradients_on_a_render_match_the_torch_formulation(device):
    """Through the rasterizer: the Gaussians' gradients from the fused loss are the
    reference's."""
    cam_from_world, K = room_camera(64, 48, yaw_degrees=10.0)
    scene = on_device(room_scene(2000, seed=2, clear_of=cam_from_world), device)
    pose = cam_from_world.to(device)
    observed = rasterize(**scene, cam_from_world=pose, K=K, width=64, height=48)
    rgb = observed.color.detach()
    depth = (observed.depth / observed.alpha.clamp_min(1e-6)).detach()
    shifted = {k: (v + 0.01 if k == "means" else v) for k, v in scene.items()}
    gradients = []
    for loss_fn in (mapping_loss, mapping_loss_reference):
        params = {k: v.clone().requires_grad_() for k, v in shifted.items()}
        out = rasterize(**params, cam_from_world=pose, K=K, width=64, height=48)
        loss = loss_fn(out, rgb, depth, params["log_scales"], MappingConfig())
        gradients.append(torch.autograd.grad(loss, [params["means"], params["colors"]]))
    for got, want in zip(*gradients, strict=True):
        assert got.abs().max() > 0
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-8)


def test_bad_arguments_name_themselves():
    out, rgb, depth = _render_with_uncertainty(10, 12, 0, "cpu")
    kwargs = dict(color_l1_weight=0.8, depth_weight=1.0, uncertainty_floor=1e-4)
    with pytest.raises(ValueError, match=r"mapping_color_depth_loss: depth must have shape"):
        mapping_color_depth_loss(out, rgb, depth[:, :-1], **kwargs)
    with pytest.raises(ValueError, match="uncertainty_floor must be finite and > 0"):
        mapping_color_depth_loss(out, rgb, depth, **{**kwargs, "uncertainty_floor": 0.0})
    with pytest.raises(ValueError, match="depth_weight must be finite and >= 0"):
        mapping_color_depth_loss(out, rgb, depth, **{**kwargs, "depth_weight": float("nan")})
