"""The statistics pass against the dense reference's per-pixel weights."""

import pytest
import torch

from glc_slam.ops.reference.renderer import render_reference
from glc_slam.ops.reference.scenes import random_scene
from glc_slam.ops.render import gaussian_stats


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stats_match_reference_weights(seed):
    scene = random_scene(150, seed, 48, 36)
    ref = render_reference(
        **{k: (v.double() if torch.is_tensor(v) else v) for k, v in scene.items()}
    )
    order = ref["order"]
    weights = torch.zeros_like(ref["weights"])
    weights[order] = ref["weights"]  # back to Gaussian index order, (N, H, W)
    gen = torch.Generator().manual_seed(seed)
    observed = 0.5 + 3 * torch.rand(36, 48, generator=gen)
    observed[::5] = 0  # invalid rows
    stats = gaussian_stats(
        scene["means"],
        scene["quats_wxyz"],
        scene["log_scales"],
        scene["opacity_logits"],
        scene["cam_from_world"],
        scene["K"],
        48,
        36,
        observed_depth=observed,
    )

    assert torch.allclose(stats.total_weight.double(), weights.sum((1, 2)), atol=1e-5)
    covered = weights.sum(0) > 0
    best = weights.argmax(0)
    dominated = torch.bincount(best[covered], minlength=150)
    assert torch.equal(stats.dominated_pixels.long(), dominated)
    valid = covered & (observed > 0)
    dominated_valid = torch.bincount(best[valid], minlength=150)
    assert torch.equal(stats.dominated_valid.long(), dominated_valid)

    p_cam = scene["means"].double() @ scene["cam_from_world"][:3, :3].double().T
    depth = p_cam[:, 2] + scene["cam_from_world"][2, 3].double()
    w_best = weights.max(0).values
    err = w_best * (observed.double() - depth[best]) ** 2
    expected = torch.zeros(150, dtype=torch.float64).index_add_(0, best[valid], err[valid])
    assert torch.allclose(stats.depth_error_sum.double(), expected, rtol=1e-4, atol=1e-6)
    assert int(stats.dominated_pixels.sum()) == int(covered.sum())


def test_stats_without_observed_depth_leave_depth_terms_zero():
    scene = random_scene(40, 5, 32, 24)
    stats = gaussian_stats(
        scene["means"],
        scene["quats_wxyz"],
        scene["log_scales"],
        scene["opacity_logits"],
        scene["cam_from_world"],
        scene["K"],
        32,
        24,
    )
    assert stats.dominated_pixels.sum() > 0
    assert torch.count_nonzero(stats.depth_error_sum) == 0
    assert torch.count_nonzero(stats.dominated_valid) == 0
