"""GPU rasterizer benchmark: glc_slam's CUDA backend side by side with gsplat on identical
inputs, in the same process. Not a test.

Scenes: the procedural room seen from inside (glc_slam.scenes). Outputs of both: colour,
depth (sum w Z) and depth^2 (sum w Z^2) and alpha; for gsplat, Z and Z^2 are two extra
feature channels computed in torch from the view matrix (as SLAM systems built on it do).
Loss = weighted sum of all outputs. Times are CUDA-event medians of --repeats runs after
--warmup runs, Python and autograd overhead included. Peak memory = max_memory_allocated
during one fwd+bwd minus what was allocated before.

    python bench/raster_bench.py [--repeats 50] [--no-gsplat]
"""

from __future__ import annotations

import argparse
import statistics

import torch

from glc_slam.ops.render import rasterize
from glc_slam.scenes import room_camera, room_scene

SIZES = [(640, 480), (1200, 680)]
COUNTS = [50_000, 200_000, 500_000]


def _time_ms(fn, repeats: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        fn()
        end.record()
        end.synchronize()
        times.append(start.elapsed_time(end))
    return statistics.median(times)


def _peak_mib(fn) -> float:
    torch.cuda.synchronize()
    torch.cuda.reset_peak_memory_stats()
    before = torch.cuda.memory_allocated()
    fn()
    torch.cuda.synchronize()
    return (torch.cuda.max_memory_allocated() - before) / 2**20


def _weights(height, width):
    gen = torch.Generator(device="cuda").manual_seed(0)
    shapes = ((height, width, 3), (height, width), (height, width), (height, width))
    return [torch.rand(*shape, device="cuda", generator=gen) for shape in shapes]


class Ours:
    name = "glc_slam"

    def __init__(self, scene, cam_from_world, K, width, height):
        self.scene, self.pose, self.K, self.size = scene, cam_from_world, K, (width, height)
        self.params = {k: v.clone().requires_grad_(True) for k, v in scene.items()}
        self.pose_param = cam_from_world.clone().requires_grad_(True)
        self.w = _weights(height, width)

    def _render(self, gaussians, pose):
        out = rasterize(
            **gaussians, cam_from_world=pose, K=self.K, width=self.size[0], height=self.size[1]
        )
        return out.color, out.depth, out.depth_sq, out.alpha

    def _loss(self, outputs):
        return sum((o * w).sum() for o, w in zip(outputs, self.w, strict=True))

    def forward(self):
        with torch.no_grad():
            self._render(self.scene, self.pose)

    def forward_backward(self):
        self._loss(self._render(self.params, self.pose_param)).backward()

    def pose_only(self):
        self._loss(self._render(self.scene, self.pose_param)).backward()


class Gsplat(Ours):
    name = "gsplat"

    def __init__(self, *args):
        super().__init__(*args)
        import gsplat

        self.gsplat = gsplat

    def _render(self, gaussians, pose):
        z = gaussians["means"] @ pose[2, :3] + pose[2, 3]
        features = torch.cat([gaussians["colors"], z[:, None], (z * z)[:, None]], -1)
        colors, alphas, _ = self.gsplat.rasterization(
            gaussians["means"],
            gaussians["quats_wxyz"],
            gaussians["log_scales"].exp(),
            torch.sigmoid(gaussians["opacity_logits"][:, 0]),
            features,
            pose[None],
            self.K[None],
            self.size[0],
            self.size[1],
            near_plane=0.01,
            eps2d=0.3,
            packed=False,
            tile_size=16,
        )
        return colors[0, ..., :3], colors[0, ..., 3], colors[0, ..., 4], alphas[0, ..., 0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--no-gsplat", action="store_true")
    args = parser.parse_args()
    systems = [Ours] if args.no_gsplat else [Ours, Gsplat]
    print(
        f"GPU: {torch.cuda.get_device_name()}, torch {torch.__version__}, "
        f"median of {args.repeats} after {args.warmup} warm-up runs"
    )
    print("| image | N | system | fwd ms | bwd ms | fwd+bwd ms | pose-only fwd+bwd ms | peak MiB |")
    print("|---|---|---|---|---|---|---|---|")
    ratios = []
    for width, height in SIZES:
        cam_from_world, K = room_camera(width, height, device="cuda")
        K = K.cuda()
        for count in COUNTS:
            scene = room_scene(count, seed=0, device="cuda", clear_of=cam_from_world)
            rows = {}
            for system in systems:
                s = system(scene, cam_from_world, K, width, height)
                fwd = _time_ms(s.forward, args.repeats, args.warmup)
                full = _time_ms(s.forward_backward, args.repeats, args.warmup)
                pose = _time_ms(s.pose_only, args.repeats, args.warmup)
                peak = _peak_mib(s.forward_backward)
                rows[s.name] = (fwd, full, pose)
                print(
                    f"| {width}x{height} | {count} | {s.name} | {fwd:.2f} | {full - fwd:.2f} | "
                    f"{full:.2f} | {pose:.2f} | {peak:.0f} |"
                )
            if "gsplat" in rows:
                ours, theirs = rows["glc_slam"], rows["gsplat"]
                ratios.append(
                    (
                        width,
                        height,
                        count,
                        ours[0] / theirs[0],
                        ours[1] / theirs[1],
                        (ours[2] - ours[0]) / (theirs[1] - theirs[0]),
                    )
                )
    if ratios:
        print(
            "\n| image | N | fwd ours/gsplat | fwd+bwd ours/gsplat |"
            " pose-only bwd ours / gsplat full bwd |"
        )
        print("|---|---|---|---|---|")
        for w, h, n, f, fb, p in ratios:
            print(f"| {w}x{h} | {n} | {f:.2f} | {fb:.2f} | {p:.2f} |")


if __name__ == "__main__":
    main()
