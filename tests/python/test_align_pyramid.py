"""The aligner's image pyramid in the core (csrc/align/pyramid_impl.h) against the torch
reference (glc_slam.ops.reference.pyramid): a real 7-Scenes frame at an odd size, a render's
premultiplied output, the depth rule at discontinuities, gradients of a ramp, the view's
cache, bad input. CUDA against the CPU: test_align_cuda.py."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import SEVEN
from glc_slam import datasets
from glc_slam._ext import _core
from glc_slam.datasets.synthetic import Synthetic
from glc_slam.ops.align import View, pyramid
from glc_slam.ops.reference import pyramid as reference_pyramid

PLANES = ("intensity", "depth", "alpha", "grad_x", "grad_y")


def assert_same(core_levels, reference_levels):
    assert len(core_levels) == len(reference_levels)
    for level, (got, want) in enumerate(zip(core_levels, reference_levels, strict=True)):
        for name in PLANES:
            if want[name] is None:
                assert got[name] is None, (level, name)
                continue
            assert got[name].shape == want[name].shape, (level, name)
            torch.testing.assert_close(
                got[name], want[name], atol=2e-6, rtol=1e-6, msg=f"level {level} {name}"
            )


def frame_views():
    if SEVEN.is_dir():
        frame = datasets.open(SEVEN)[7]
        rgb, depth = torch.from_numpy(frame.rgb), torch.from_numpy(frame.depth)
    else:  # ../shared is beside the checkout only; the synthetic scene stands in
        seq = Synthetic(width=320, height=240, num_frames=10)
        rgb_np, depth_np = seq.render(seq.trajectory[3], np.random.default_rng(0))
        rgb, depth = torch.from_numpy(rgb_np), torch.from_numpy(depth_np)
    return rgb[:241, :319].contiguous(), depth[:241, :319].contiguous()  # odd sizes


def test_matches_the_torch_reference_on_a_real_frame_at_an_odd_size():
    rgb, depth = frame_views()
    view = View(rgb, depth)
    got = pyramid(view, 4, 0.1, reference=True)
    assert [tuple(p["depth"].shape) for p in got] == [(241, 319), (120, 159), (60, 79), (30, 39)]
    assert_same(got, reference_pyramid.pyramid(rgb, depth, None, 4, 0.1))
    assert (got[3]["depth"] > 0).float().mean() > 0.5  # real data, not an empty image


def test_matches_the_reference_on_a_premultiplied_render():
    rgb, depth = frame_views()
    generator = torch.Generator().manual_seed(0)
    alpha = torch.rand(depth.shape, generator=generator)
    alpha[:40] = 5e-4  # below the covered threshold: no data there
    alpha[40:60, :50] = 0.0
    view = View(rgb * alpha[..., None], depth * alpha, alpha=alpha, premultiplied=True)
    got = pyramid(view, 3, 0.1, reference=True)
    assert_same(got, reference_pyramid.pyramid(view.rgb, view.depth, alpha, 3, 0.1, True, True))
    assert (got[0]["depth"][:40] == 0).all() and (got[0]["intensity"][:40] == 0).all()
    assert got[0]["alpha"] is alpha  # level 0's alpha is the view's own


def test_depth_rule_keeps_the_nearer_surface_and_skips_missing_depth():
    depth = torch.tensor(
        [[1.0, 1.05, 0.0, 0.0, 2.0, 0.0], [3.0, 0.0, 0.0, 0.0, 0.0, 2.2]], dtype=torch.float32
    )
    rgb = torch.zeros(2, 6, 3)
    got = pyramid(View(rgb, depth), 2, 0.1, reference=False)[1]["depth"]
    # block 0: 1.0 and 1.05 are one surface, 3.0 is behind it; block 1: nothing; block 2:
    # 2.0 and 2.2 are 0.2 m apart, so only the nearer 2.0 counts.
    torch.testing.assert_close(got, torch.tensor([[1.025, 0.0, 2.0]]))


def test_gradients_of_a_ramp_are_its_slope():
    width, height = 16, 10
    ramp = 0.01 * torch.arange(width, dtype=torch.float32).expand(height, width)
    rgb = ramp[..., None].expand(height, width, 3).contiguous()  # luma of grey = grey
    level = pyramid(View(rgb, torch.ones(height, width)), 1, 0.1, reference=True)[0]
    torch.testing.assert_close(level["grad_x"][:, 1:-1], torch.full((height, width - 2), 0.01))
    torch.testing.assert_close(level["grad_x"][:, 0], torch.full((height,), 0.005))  # border
    torch.testing.assert_close(level["grad_y"], torch.zeros(height, width))


def test_a_pyramid_with_gradients_serves_a_use_without():
    rgb, depth = frame_views()
    view = View(rgb, depth)
    with_gradients = pyramid(view, 3, 0.1, reference=True)
    assert pyramid(view, 3, 0.1, reference=False) is with_gradients
    later = View(rgb, depth, reference_later=True)
    assert pyramid(later, 3, 0.1, reference=False)[0]["grad_x"] is not None


def test_bad_input_is_refused_with_a_sentence():
    from glc_slam.ops._tensor_arg import tensor_arg as arg

    rgb, depth = torch.zeros(8, 8, 3), torch.ones(8, 8)
    plane = lambda h, w: torch.zeros(h, w)  # noqa: E731
    keep = [plane(8, 8), plane(8, 8), plane(3, 3), plane(3, 3)]
    levels = [
        (8, 8, [arg(keep[0]), arg(keep[1]), None, None, None]),
        (3, 3, [arg(keep[2]), arg(keep[3]), None, None, None]),
    ]
    source = [arg(rgb), arg(depth), None]
    with pytest.raises(ValueError, match="level 1 must be half the size of level 0"):
        _core.align_pyramid_cpu(levels, source, False, 0.1, 1)
    with pytest.raises(ValueError, match="depth_jump"):
        _core.align_pyramid_cpu(levels[:1], source, False, 0.0, 1)
    with pytest.raises(ValueError, match="premultiplied"):
        _core.align_pyramid_cpu(levels[:1], source, True, 0.1, 1)
    # The binding's own checks (csrc/bindings/tensor_arg.h): shape, dtype, contiguity.
    wrong = [(8, 8, [arg(plane(8, 7)), arg(keep[1]), None, None, None])]
    with pytest.raises(ValueError, match=r"intensity must have shape \(8, 8\), got \(8, 7\)"):
        _core.align_pyramid_cpu(wrong, source, False, 0.1, 1)
    with pytest.raises(ValueError, match="source depth must be float32, got float64"):
        _core.align_pyramid_cpu(levels[:1], [arg(rgb), arg(depth.double()), None], False, 0.1, 1)
    with pytest.raises(ValueError, match="source color must be contiguous"):
        _core.align_pyramid_cpu(
            levels[:1], [arg(rgb.transpose(0, 1)), arg(depth), None], False, 0.1, 1
        )
