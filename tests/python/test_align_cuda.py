"""CUDA aligner against the CPU reference (marked cuda: skipped without a GPU): the sums
of one evaluation (pixel math in float on both, sums in double; only the order of the
additions differs), the whole coarse-to-fine solve, determinism, the second reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from glc_slam.datasets.synthetic import Synthetic
from glc_slam.ops.align import AlignSettings, View, align, evaluate
from test_align import offset, pose_error

pytestmark = pytest.mark.cuda


@pytest.fixture(scope="module")
def pair():
    seq = Synthetic(width=320, height=240, num_frames=60)
    rng = np.random.default_rng(3)
    world_from_ref = seq.trajectory[30]
    world_from_live = world_from_ref @ offset([0.03, 0.02, -0.03], 4.0)
    return (
        seq.intrinsics.K,
        world_from_ref,
        world_from_live,
        seq.render(world_from_ref, rng),
        seq.render(world_from_live, rng),
    )


def _views(pair, device, alpha=None):
    K, world_from_ref, _, (rgb_r, d_r), (rgb_l, d_l) = pair
    t = lambda a: torch.from_numpy(a).to(device)  # noqa: E731
    ref = View(
        t(rgb_r), t(d_r), np.linalg.inv(world_from_ref), None if alpha is None else alpha.to(device)
    )
    return ref, View(t(rgb_l), t(d_l))


@pytest.mark.parametrize("level", [0, 1, 2])
def test_cuda_sums_match_the_cpu(pair, level):
    K, world_from_ref, world_from_live, _, _ = pair
    x = np.linalg.inv(world_from_ref @ offset([0.01, 0.0, 0.01], 1.0))
    sums = {}
    for device in ("cpu", "cuda"):
        ref, live = _views(pair, device)
        sums[device] = evaluate(live, [ref], K, x, level=level)
    cpu, gpu = sums["cpu"], sums["cuda"]
    # Counts: a pixel whose projection sits on a rounding boundary may flip (float on both).
    assert np.all(np.abs(cpu[28:] - gpu[28:]) <= 1e-3 * cpu[30] + 1), (cpu[28:], gpu[28:])
    scale = np.abs(cpu[:27]).max()
    assert np.abs(cpu[:27] - gpu[:27]).max() <= 1e-4 * scale, (cpu, gpu)
    assert abs(cpu[27] - gpu[27]) <= 1e-3 * abs(cpu[27])


def test_cuda_alignment_matches_the_cpu_and_recovers_the_motion(pair):
    K, world_from_ref, world_from_live, _, _ = pair
    results = {}
    for device in ("cpu", "cuda"):
        ref, live = _views(pair, device)
        results[device] = align(live, [ref], K, np.linalg.inv(world_from_ref))
    cpu, gpu = results["cpu"], results["cuda"]
    assert np.abs(cpu.cam_from_world - gpu.cam_from_world).max() < 1e-5
    t_err, r_err = pose_error(gpu.cam_from_world, world_from_live)
    assert t_err < 0.003 and r_err < 0.1
    assert abs(cpu.geometric_residuals - gpu.geometric_residuals) <= 0.001 * cpu.live_pixels


def test_cuda_alignment_is_deterministic_and_uses_the_second_reference(pair):
    K, world_from_ref, world_from_live, _, _ = pair
    alpha = torch.ones(240, 320)
    alpha[:, 160:] = 0.0
    half, live = _views(pair, "cuda", alpha)
    full, _ = _views(pair, "cuda")
    runs = [align(live, [half, full], K, np.linalg.inv(world_from_ref)) for _ in range(2)]
    assert np.array_equal(runs[0].cam_from_world, runs[1].cam_from_world)
    assert np.array_equal(runs[0].information, runs[1].information)
    assert runs[0].secondary_pixels > 0.2 * runs[0].live_pixels
    t_err, r_err = pose_error(runs[0].cam_from_world, world_from_live)
    assert t_err < 0.003 and r_err < 0.1


def test_cuda_geometry_only(pair):
    K, world_from_ref, _, _, _ = pair
    out = {}
    for device in ("cpu", "cuda"):
        ref, live = _views(pair, device)
        out[device] = align(
            live, [ref], K, np.linalg.inv(world_from_ref), AlignSettings(photometric_weight=0.0)
        )
    # ICP alone does not converge in 24 steps here (the synthetic room is planar), so float
    # rounding differences grow over the steps: a looser bound than the converged case.
    assert np.abs(out["cpu"].cam_from_world - out["cuda"].cam_from_world).max() < 1e-4


@pytest.mark.parametrize("premultiplied", [False, True])
def test_pyramid_matches_the_cpu(pair, premultiplied):
    from glc_slam.ops.align import pyramid

    _, _, _, (rgb, depth), _ = pair
    rgb, depth = torch.from_numpy(rgb)[:239, :317], torch.from_numpy(depth)[:239, :317]
    alpha = None
    if premultiplied:
        alpha = torch.rand(depth.shape, generator=torch.Generator().manual_seed(2))
        alpha[:30] = 0.0
        rgb, depth = rgb * alpha[..., None], depth * alpha

    def build(device):
        view = View(
            rgb.contiguous().to(device),
            depth.contiguous().to(device),
            alpha=None if alpha is None else alpha.to(device),
            premultiplied=premultiplied,
        )
        return pyramid(view, 4, 0.1, reference=True)

    for level, (cpu, gpu) in enumerate(zip(build("cpu"), build("cuda"), strict=True)):
        for name, plane in cpu.items():
            if plane is None:
                assert gpu[name] is None
                continue
            torch.testing.assert_close(
                gpu[name].cpu(), plane, atol=1e-6, rtol=1e-6, msg=f"level {level} {name}"
            )
