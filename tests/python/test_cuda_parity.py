"""CUDA backend vs the CPU reference: forward, every gradient, and the statistics pass.
Runs on a GPU machine (`pytest -m cuda`); skipped elsewhere."""

import pytest
import torch

from glc_slam.ops.reference.scenes import random_scene, synthetic_render
from glc_slam.ops.render import RenderOutput, gaussian_stats, rasterize
from glc_slam.scenes import room_camera, room_scene

pytestmark = pytest.mark.cuda

GAUSSIAN_ARGS = ("means", "quats_wxyz", "log_scales", "opacity_logits", "colors")
TENSOR_ARGS = (*GAUSSIAN_ARGS, "cam_from_world", "background")


def _room(count, width, height, yaw):
    cam_from_world, K = room_camera(width, height, yaw_degrees=yaw)
    scene = room_scene(count, seed=count % 7, clear_of=cam_from_world)
    return dict(
        scene,
        cam_from_world=cam_from_world,
        K=K,
        width=width,
        height=height,
        background=torch.tensor([0.2, 0.1, 0.3]),
    )


def _extreme_sizes(seed):
    scene = random_scene(3000, seed, 200, 120, behind=0.2)
    gen = torch.Generator().manual_seed(seed)
    pick = torch.rand(3000, generator=gen)
    scene["log_scales"][pick < 0.05] += 4.0  # a few metres wide: cover every tile
    scene["log_scales"][pick > 0.9] -= 5.0  # sub-pixel: one or two tiles
    return scene


CASES = {
    "random-500-37x29": lambda: random_scene(500, 0, 37, 29),
    "random-5k-160x90": lambda: random_scene(5000, 1, 160, 90),
    "random-20k-97x203": lambda: random_scene(20000, 2, 97, 203),
    "extreme-sizes-a": lambda: _extreme_sizes(3),
    "extreme-sizes-b": lambda: _extreme_sizes(4),
    "room-30k-640x480": lambda: _room(30000, 640, 480, 20.0),
    "room-100k-320x240": lambda: _room(100000, 320, 240, -60.0),
}


def _to(scene, device, grad):
    out = {}
    for k, v in scene.items():
        if torch.is_tensor(v) and k != "K":
            v = v.to(device).clone()
            if grad and k in TENSOR_ARGS:
                v.requires_grad_(True)
        out[k] = v
    return out


def _loss(out, weights):
    return sum((getattr(out, k).double() * w).sum() for k, w in weights.items())


# Host expf and CUDA expf may differ in the last bit, so a Gaussian whose alpha sits exactly at
# the 1/255 cut (or a pixel whose transmittance sits at the 1e-4 stop) can be blended by one
# backend and skipped by the other. Such a flip moves that pixel by at most about 1/255; it may
# happen on at most 1 pixel in 10 000 (seen: 1 of 76 800 in the 100k-Gaussian room). Every
# other pixel must agree to 1e-5, and the gradients are compared with flipped pixels excluded
# from the loss (their gradients differ by design, not by error).
FLIP_FRACTION = 1e-4
FLIP_BOUND = 2.0 / 255.0


def _flipped_pixels(out_gpu, out_cpu) -> torch.Tensor:  # (H, W) bool
    error = (out_gpu.color.detach().cpu() - out_cpu.color.detach()).abs().amax(-1)
    error = torch.maximum(error, (out_gpu.alpha.detach().cpu() - out_cpu.alpha.detach()).abs())
    assert error.max() <= FLIP_BOUND, f"max abs difference {error.max():.2e}"
    flipped = error > 1e-5
    allowed = max(1, int(FLIP_FRACTION * error.numel()))
    assert int(flipped.sum()) <= allowed, f"{int(flipped.sum())} pixels differ by > 1e-5"
    return flipped


@pytest.mark.parametrize("case", sorted(CASES))
def test_cuda_matches_cpu(case):
    scene = CASES[case]()
    cpu, gpu = _to(scene, "cpu", True), _to(scene, "cuda", True)
    out_cpu = rasterize(**cpu, backend="cpu")
    out_gpu = rasterize(**gpu, backend="cuda")
    assert out_cpu.alpha.max() > 0.1
    flipped = _flipped_pixels(out_gpu, out_cpu)
    kept = ~flipped
    for name in ("depth", "depth_sq"):
        ref = getattr(out_cpu, name).detach()[kept]
        got = getattr(out_gpu, name).detach().cpu()[kept]
        error = (got - ref).abs().max() / ref.abs().max().clamp_min(1)
        assert error <= 1e-5, f"{name}: max relative difference {error:.2e}"

    h, w = scene["height"], scene["width"]
    gen = torch.Generator().manual_seed(7)
    keep = kept.double()
    weights = dict(
        color=torch.randn(h, w, 3, generator=gen, dtype=torch.float64) * keep[..., None],
        depth=torch.randn(h, w, generator=gen, dtype=torch.float64) * keep,
        depth_sq=0.3 * torch.randn(h, w, generator=gen, dtype=torch.float64) * keep,
        alpha=torch.randn(h, w, generator=gen, dtype=torch.float64) * keep,
    )
    _loss(out_cpu, weights).backward()
    _loss(out_gpu, {k: v.cuda() for k, v in weights.items()}).backward()
    for name in TENSOR_ARGS:
        want, got = cpu[name].grad.double(), gpu[name].grad.cpu().double()
        error = (got - want).norm() / want.norm().clamp_min(1e-12)
        print(f"{case} {name}: relative gradient error {error:.2e}")  # `pytest -s` shows it
        assert error <= 1e-4, f"{name}: relative gradient error {error:.2e}"


@pytest.mark.parametrize("case", ["random-5k-160x90", "room-30k-640x480"])
def test_cuda_stats_match_cpu(case):
    scene = CASES[case]()
    h, w = scene["height"], scene["width"]
    observed = 0.5 + 3 * torch.rand(h, w, generator=torch.Generator().manual_seed(1))
    observed[::7] = 0
    results = []
    for device in ("cpu", "cuda"):
        s = _to(scene, device, False)
        gaussians = [s[k] for k in ("means", "quats_wxyz", "log_scales", "opacity_logits")]
        results.append(
            gaussian_stats(
                *gaussians,
                s["cam_from_world"],
                s["K"],
                w,
                h,
                observed_depth=observed.to(device),
                backend=device,
            )
        )
    cpu, gpu = results
    assert torch.equal(gpu.dominated_pixels.cpu(), cpu.dominated_pixels)
    assert torch.equal(gpu.dominated_valid.cpu(), cpu.dominated_valid)
    for name in ("total_weight", "depth_error_sum"):
        want, got = getattr(cpu, name), getattr(gpu, name).cpu()
        error = (got - want).abs().max() / want.abs().max().clamp_min(1)
        assert error <= 1e-5, f"{name}: max relative difference {error:.2e}"


def test_memory_goes_through_torch_allocator():
    scene = _to(_room(200000, 640, 480, 0.0), "cuda", True)
    torch.cuda.synchronize()
    torch.cuda.reset_peak_memory_stats()
    before = torch.cuda.memory_allocated()
    out = rasterize(**scene)
    peak = torch.cuda.max_memory_allocated() - before
    # Outputs (6 floats per pixel) + per-pixel state (2) + projected (44 B per Gaussian) +
    # sort buffers: the tile lists alone are several MB, so torch must have seen them.
    assert peak > 640 * 480 * 8 * 4 + 200000 * 44
    out.color.sum().backward()


def _loss_on(device, out, rgb, depth, config):
    from glc_slam.ops.losses import tracking_loss

    moved = RenderOutput(
        color=out.color.detach().to(device).requires_grad_(),
        depth=out.depth.detach().to(device).requires_grad_(),
        depth_sq=out.depth_sq.to(device),
        alpha=out.alpha.to(device),
    )
    settings = {
        "color_weight": config.color_weight,
        "alpha_threshold": config.alpha_threshold,
        "inlier_factor": config.inlier_factor,
    }
    loss, median = tracking_loss(moved, rgb.to(device), depth.to(device), **settings)
    grads = torch.autograd.grad(loss, [moved.color, moved.depth])
    return loss.cpu(), median.cpu(), [g.cpu() for g in grads]


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("shape", [(47, 61), (480, 640), (1200, 1600)])
def test_fused_tracking_loss_cuda_matches_cpu(seed, shape):
    from glc_slam.config import RenderTrackingConfig

    out, rgb, depth = synthetic_render(*shape, seed)
    config = RenderTrackingConfig(inlier_factor=3.0 + seed)
    cpu = _loss_on("cpu", out, rgb, depth, config)
    gpu = _loss_on("cuda", out, rgb, depth, config)
    again = _loss_on("cuda", out, rgb, depth, config)
    assert gpu[1].item() == cpu[1].item()  # the radix select finds the same order statistic
    torch.testing.assert_close(gpu[0], cpu[0], rtol=1e-6, atol=0)
    assert gpu[0].item() == again[0].item()  # block sums added in a fixed order
    for got, want in zip(gpu[2], cpu[2], strict=True):
        torch.testing.assert_close(got, want, rtol=1e-6, atol=1e-12)


def test_fused_tracking_loss_cuda_empty_mask():
    from glc_slam.config import RenderTrackingConfig

    out, rgb, depth = synthetic_render(30, 40, seed=1)
    loss, median, grads = _loss_on(
        "cuda", out, rgb, torch.zeros_like(depth), RenderTrackingConfig()
    )
    assert loss.item() == 0.0 and median.item() == 0.0
    assert all((g == 0).all() for g in grads)
