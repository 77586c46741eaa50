"""Loss benchmark, each side by side with what it replaced, in the same process on identical
inputs. Not a test.

- Tracking: the fused core loss (glc_slam.ops.losses.tracking_loss) against the same loss as
  plain torch operations (glc_slam/ops/reference/losses.py).
- Mapping's SSIM: glc_slam.ops.ssim against torchmetrics' structural_similarity_index_measure.
- Mapping: the mapping loss of glc_slam.slam.mapping (per-pixel terms fused in the core) against
  its plain-torch formulation (reference_losses.mapping_loss_reference), SSIM in both; and the
  fused per-pixel terms alone against theirs (mapping_pixel_terms_reference).
- What a tensor costs to cross into the core: building its TensorArg against data_ptr().

Each measurement is the wall time of --repeats back-to-back forward + backward calls with no
synchronisation between them (as in the tracking loop), divided by --repeats, after --warmup
calls; on a GPU the queue is drained before and after. This includes Python, autograd and
launch overhead, which is what the fused loss removes.

    python bench/loss_bench.py [--device cuda] [--repeats 200]
"""

from __future__ import annotations

import argparse
import time

import torch
from torchmetrics.functional.image import structural_similarity_index_measure

from glc_slam.config import MappingConfig, RenderTrackingConfig
from glc_slam.ops._tensor_arg import tensor_arg
from glc_slam.ops.losses import tracking_loss
from glc_slam.ops.reference.losses import (
    mapping_loss_reference,
    mapping_pixel_terms_reference,
    tracking_loss_reference,
)
from glc_slam.ops.reference.scenes import synthetic_render
from glc_slam.ops.render import RenderOutput
from glc_slam.ops.ssim import ssim
from glc_slam.slam.mapping import mapping_loss, mapping_pixel_terms

SHAPES = [(90, 120), (480, 640), (680, 1200)]


def _sync(device: str) -> None:
    if device == "cuda":
        torch.cuda.synchronize()


def _per_call_ms(step, device: str, repeats: int, warmup: int) -> float:
    """Wall time of `repeats` back-to-back calls of step() after `warmup` calls."""
    for _ in range(warmup):
        step()
    _sync(device)
    start = time.perf_counter()
    for _ in range(repeats):
        step()
    _sync(device)
    return (time.perf_counter() - start) / repeats * 1e3


def _backward_step(fn, *args):
    """step() = fn(*args) and backward of its (first) output."""

    def step():
        value = fn(*args)
        (value[0] if isinstance(value, tuple) else value).backward()

    return step


def _fused_tracking_loss(out, rgb, depth, config):
    return tracking_loss(
        out,
        rgb,
        depth,
        color_weight=config.color_weight,
        alpha_threshold=config.alpha_threshold,
        inlier_factor=config.inlier_factor,
    )


def _mapping_inputs(height, width, device):
    """A render with colour, depth and a second moment, the observation, and log-scales."""
    out, rgb, depth = synthetic_render(height, width, seed=0)
    out = RenderOutput(
        color=out.color.detach().to(device).requires_grad_(),
        depth=out.depth.detach().to(device).requires_grad_(),
        depth_sq=(out.depth.detach() ** 2 / out.alpha + 1e-3).to(device),
        alpha=out.alpha.to(device),
    )
    log_scales = torch.randn(20000, 3, device=device).requires_grad_()
    return out, rgb.to(device), depth.to(device), log_scales


def _ssim_torchmetrics(x, y):
    return structural_similarity_index_measure(
        x.permute(2, 0, 1)[None], y.permute(2, 0, 1)[None], data_range=1.0
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--warmup", type=int, default=20)
    args = parser.parse_args()
    name = torch.cuda.get_device_name() if args.device == "cuda" else "CPU"
    print(f"device {name}; torch {torch.__version__}; {args.repeats} calls each")
    print("| image | torch ms/call | fused ms/call | fused / torch |")
    print("|---|---|---|---|")
    config = RenderTrackingConfig()
    for height, width in SHAPES:
        out, rgb, depth = synthetic_render(height, width, seed=0)
        out.color = out.color.detach().to(args.device).requires_grad_()
        out.depth = out.depth.detach().to(args.device).requires_grad_()
        out.alpha = out.alpha.to(args.device)
        rgb, depth = rgb.to(args.device), depth.to(args.device)
        times = [
            _per_call_ms(
                _backward_step(fn, out, rgb, depth, config), args.device, args.repeats, args.warmup
            )
            for fn in (tracking_loss_reference, _fused_tracking_loss)
        ]
        print(
            f"| {width}x{height} | {times[0]:.3f} | {times[1]:.3f} | {times[1] / times[0]:.2f} |",
            flush=True,
        )
    print(
        "\n| image | torchmetrics SSIM ms/call | glc_slam.ops.ssim ms/call | ours / torchmetrics |"
    )
    print("|---|---|---|---|")
    for height, width in SHAPES:
        gen = torch.Generator().manual_seed(0)
        y = torch.rand(height, width, 3, generator=gen).to(args.device)
        x = (y + 0.1 * torch.rand(height, width, 3, generator=gen).to(args.device)).clamp(0, 1)
        x.requires_grad_()
        repeats = max(3, args.repeats // 10) if args.device == "cpu" else args.repeats
        times = [
            _per_call_ms(_backward_step(fn, x, y), args.device, repeats, min(args.warmup, 3))
            for fn in (_ssim_torchmetrics, ssim)
        ]
        print(
            f"| {width}x{height} | {times[0]:.3f} | {times[1]:.3f} | {times[1] / times[0]:.2f} |",
            flush=True,
        )

    config = MappingConfig()
    for title, torch_fn, fused_fn, with_scales in (
        ("mapping loss (SSIM in both)", mapping_loss_reference, mapping_loss, True),
        ("mapping per-pixel terms", mapping_pixel_terms_reference, mapping_pixel_terms, False),
    ):
        print(f"\n| image | torch {title} ms/call | fused ms/call | fused / torch |")
        print("|---|---|---|---|")
        for height, width in SHAPES:
            out, rgb, depth, log_scales = _mapping_inputs(height, width, args.device)
            inputs = (
                (out, rgb, depth, log_scales, config) if with_scales else (out, rgb, depth, config)
            )
            repeats = max(3, args.repeats // 10) if args.device == "cpu" else args.repeats
            times = [
                _per_call_ms(_backward_step(fn, *inputs), args.device, repeats, min(args.warmup, 3))
                for fn in (torch_fn, fused_fn)
            ]
            print(
                f"| {width}x{height} | {times[0]:.3f} | {times[1]:.3f} | "
                f"{times[1] / times[0]:.2f} |",
                flush=True,
            )

    tensor = torch.zeros(100, 3, device=args.device)
    calls = 20000
    costs = []
    for fn in (tensor.data_ptr, lambda: tensor_arg(tensor)):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        costs.append((time.perf_counter() - start) / calls * 1e6)
    print(f"\nper tensor: data_ptr() {costs[0]:.2f} us, tensor_arg() {costs[1]:.2f} us")


if __name__ == "__main__":
    main()
