"""The extension's forward and gradients against autograd through the dense reference, on
every device (the CPU, and CUDA where present: `cuda`-marked parameters)."""

import pytest
import torch

from conftest import DEVICES, on_device
from glc_slam.ops.reference.renderer import render_reference
from glc_slam.ops.reference.scenes import random_scene
from glc_slam.ops.render import rasterize

TENSOR_ARGS = (
    "means",
    "quats_wxyz",
    "log_scales",
    "opacity_logits",
    "colors",
    "cam_from_world",
    "background",
)
CASES = [  # (seed, Gaussians, width, height)
    (0, 1, 37, 29),
    (1, 20, 64, 40),
    (2, 120, 50, 70),
    (3, 300, 48, 33),
    (4, 500, 80, 45),
    (5, 60, 17, 100),
]


def _loss_weights(shape_hw, seed):
    gen = torch.Generator().manual_seed(1000 + seed)
    h, w = shape_hw
    return dict(
        color=torch.randn(h, w, 3, generator=gen, dtype=torch.float64),
        depth=torch.randn(h, w, generator=gen, dtype=torch.float64),
        depth_sq=0.3 * torch.randn(h, w, generator=gen, dtype=torch.float64),
        alpha=torch.randn(h, w, generator=gen, dtype=torch.float64),
    )


def _loss(outputs, weights):
    return sum(
        (getattr(outputs, k, None) if not isinstance(outputs, dict) else outputs[k])
        .double()
        .mul(w)
        .sum()
        for k, w in weights.items()
    )


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("seed,count,width,height", CASES)
def test_forward_and_gradients_match_reference(seed, count, width, height, device):
    scene = random_scene(count, seed, width, height)
    placed = on_device(scene, device)
    ours = {
        k: (placed[k].clone().requires_grad_(True) if k in TENSOR_ARGS else placed[k])
        for k in placed
    }
    theirs = {
        k: (scene[k].double().requires_grad_(True) if k in TENSOR_ARGS else scene[k]) for k in scene
    }
    theirs["K"] = scene["K"].double()

    out = rasterize(**ours)
    out = type(out)(*(t.cpu() for t in (out.color, out.depth, out.depth_sq, out.alpha)))
    ref = render_reference(**theirs)
    assert ref["alpha"].max() > 0.05, "scene must cover part of the image"
    assert (out.color.double() - ref["color"]).abs().max() <= 1e-5
    assert (out.alpha.double() - ref["alpha"]).abs().max() <= 1e-5
    depth_scale = ref["depth"].abs().max().clamp_min(1.0)
    assert (out.depth.double() - ref["depth"]).abs().max() <= 1e-5 * depth_scale
    assert (out.depth_sq.double() - ref["depth_sq"]).abs().max() <= 1e-5 * depth_scale**2

    weights = _loss_weights((height, width), seed)
    _loss(out, weights).backward()
    _loss(ref, weights).backward()
    for name in TENSOR_ARGS:
        got, want = ours[name].grad.cpu().double(), theirs[name].grad
        error = (got - want).norm() / want.norm().clamp_min(1e-12)
        assert error <= 1e-4, f"{name}: relative gradient error {error:.2e}"


@pytest.mark.parametrize("device", DEVICES)
def test_pose_only_backward_matches_full_backward(device):
    """Tracking's pose-only mode computes no per-Gaussian gradient; the pose gradient must be
    the full pass's (bitwise on the CPU; on CUDA within the reordering of its float atomics:
    each entry sums thousands of terms of either sign, so the bound is relative to the
    gradient's largest entry, not to each one — seen on an H200: 1e-3 on entries of 35 against
    a largest of 2236, i.e. 4.5e-7 of it)."""
    scene = on_device(random_scene(200, 11, 64, 48), device)
    pose = scene["cam_from_world"].clone().requires_grad_(True)
    out = rasterize(**{**scene, "cam_from_world": pose})
    (out.color.sum() + out.depth.sum()).backward()
    pose_only = pose.grad.clone()

    pose.grad = None
    means = scene["means"].clone().requires_grad_(True)
    out = rasterize(**{**scene, "cam_from_world": pose, "means": means})
    (out.color.sum() + out.depth.sum()).backward()
    assert pose_only.abs().max() > 0
    if device == "cpu":
        assert torch.equal(pose.grad, pose_only)
    else:
        scale = float(pose_only.abs().max())
        assert float((pose.grad - pose_only).abs().max()) <= 1e-5 * scale
    assert means.grad is not None and means.grad.abs().sum() > 0


def test_empty_scene_renders_background():
    scene = random_scene(3, 0, 20, 10)
    empty = {k: (v[:0] if k in TENSOR_ARGS[:5] else v) for k, v in scene.items()}
    out = rasterize(**empty)
    assert torch.equal(out.color, scene["background"].expand(10, 20, 3))
    assert torch.count_nonzero(out.alpha) == 0 and torch.count_nonzero(out.depth) == 0


def test_noncontiguous_inputs_are_accepted():
    scene = random_scene(50, 3, 32, 24)
    expected = rasterize(**scene).color
    strided = dict(scene)
    strided["means"] = scene["means"].T.contiguous().T  # column-major copy
    strided["cam_from_world"] = scene["cam_from_world"].T.contiguous().T
    assert not strided["means"].is_contiguous()
    assert torch.equal(rasterize(**strided).color, expected)


@pytest.mark.parametrize("device", DEVICES)
def test_unused_images_get_no_gradient_buffer_and_the_same_gradients(device):
    """The backward pass reads an image without upstream gradient (None from autograd, a null
    pointer in the core) as zero; the result must equal passing explicit zeros."""
    from glc_slam.scenes import room_camera, room_scene

    cam_from_world, K = room_camera(64, 48, yaw_degrees=5.0)
    scene = room_scene(2000, seed=3, clear_of=cam_from_world)
    cam_from_world = cam_from_world.to(device)
    grads = []
    for explicit_zeros in (False, True):
        tensors = {k: v.to(device).clone().requires_grad_() for k, v in scene.items()}
        out = rasterize(**tensors, cam_from_world=cam_from_world, K=K, width=64, height=48)
        loss = (out.color * out.color).sum()
        if explicit_zeros:
            loss = loss + 0.0 * (out.depth.sum() + out.depth_sq.sum() + out.alpha.sum())
        grads.append(torch.autograd.grad(loss, list(tensors.values())))
    assert grads[0][0].abs().max() > 0
    for got, want in zip(grads[0], grads[1], strict=True):
        if device == "cpu":
            torch.testing.assert_close(got, want, rtol=0, atol=0)
        else:
            # Float atomics in the CUDA backward add in varying order (seen: 2 of 60 000
            # entries off by 3e-5 relative between two runs); a garbage gradient is O(1).
            assert (got - want).norm() <= 1e-5 * want.norm().clamp_min(1e-12)
