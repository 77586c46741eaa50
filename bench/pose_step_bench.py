"""Host cost of one tracking pose step, side by side in the same process: the first torch
formulation (twist tensors, autograd through the torch exponential map of
glc_slam/ops/reference/se3.py, torch.optim.Adam), the NumPy closed forms tracking used next
(glc_slam/ops/reference/pose_optim.py) and the core's step that tracking uses now
(glc_slam.ops.pose_adam, here on CPU tensors; with --device cuda the time to queue it on the
GPU, synchronised once at the end). The rasterizer is left out: dL/dpose is a fixed random
4x4, as it would come back from the render. Not a test.

    python bench/pose_step_bench.py [--repeats 2000] [--device cuda]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from glc_slam.ops import se3
from glc_slam.ops.pose_adam import PoseAdam
from glc_slam.ops.reference import pose_optim
from glc_slam.ops.reference.se3 import se3_exp


def torch_steps(init, grad_pose, repeats: int) -> float:
    rho = torch.zeros(3, requires_grad=True)
    phi = torch.zeros(3, requires_grad=True)
    adam = torch.optim.Adam([{"params": [rho], "lr": 5e-3}, {"params": [phi], "lr": 2e-3}])
    init, grad_pose = torch.tensor(init, dtype=torch.float32), torch.tensor(grad_pose)
    start = time.perf_counter()
    for _ in range(repeats):
        pose = se3_exp(torch.cat([rho, phi])) @ init
        adam.zero_grad(set_to_none=True)
        pose.backward(grad_pose.float())
        adam.step()
    return (time.perf_counter() - start) / repeats * 1e6


def numpy_steps(init, grad_pose, repeats: int) -> float:
    adam = pose_optim.Adam([5e-3] * 3 + [2e-3] * 3)
    xi = np.zeros(6)
    start = time.perf_counter()
    for _ in range(repeats):
        pose = se3.se3_exp(xi) @ init
        xi = adam.step(xi, pose_optim.twist_gradient(xi, pose, grad_pose))
    return (time.perf_counter() - start) / repeats * 1e6


def core_steps(init, grad_pose, repeats: int, device: str) -> float:
    adam = PoseAdam(init, [5e-3] * 3 + [2e-3] * 3, device, repeats)
    grad = torch.tensor(grad_pose, dtype=torch.float32, device=device)
    start = time.perf_counter()
    for step in range(repeats):
        adam.step(grad, step)
    if device == "cuda":
        torch.cuda.synchronize()
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--device", default="cpu", help="the core step's device: cpu or cuda")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    init = se3.se3_exp(rng.normal(size=6))
    grad_pose = rng.normal(size=(4, 4)) * 1e-3
    torch.set_num_threads(1)
    core_steps(init, grad_pose, 10, args.device)  # warm (CUDA context, kernel load)
    old, new = (
        torch_steps(init, grad_pose, args.repeats),
        numpy_steps(init, grad_pose, args.repeats),
    )
    core = core_steps(init, grad_pose, args.repeats, args.device)
    print(f"torch {torch.__version__}, numpy {np.__version__}; {args.repeats} steps each")
    print("| pose step | µs per iteration |")
    print("|---|---|")
    print(f"| torch autograd + torch.optim.Adam | {old:.1f} |")
    print(f"| closed forms in NumPy (reference_pose_optim) | {new:.1f} |")
    print(f"| the core's step, glc_slam.ops.pose_adam ({args.device}) | {core:.1f} |")


if __name__ == "__main__":
    main()
