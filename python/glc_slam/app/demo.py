"""The current main job: render a procedural Gaussian room to PNG on the CPU and time the
forward and backward passes."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from glc_slam import build_info
from glc_slam.ops.render import rasterize
from glc_slam.scenes import room_camera, room_scene


def _depth_to_rgb(depth: np.ndarray) -> np.ndarray:  # (H, W) -> (H, W, 3) uint8
    valid = depth > 0
    if not valid.any():
        return np.zeros((*depth.shape, 3), dtype=np.uint8)
    lo, hi = np.percentile(depth[valid], [1, 99])
    t = np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = np.stack([t, 1 - np.abs(2 * t - 1), 1 - t], -1)
    rgb[~valid] = 0
    return (255 * rgb).astype(np.uint8)


OUTPUTS = ("color.png", "depth.png", "timings.json")


def run_demo(
    out_dir: Path, width: int, height: int, num_gaussians: int, repeats: int, overwrite=False
) -> dict:
    """Writes OUTPUTS into out_dir; files of those names there already are refused unless
    overwrite (then replaced, a symbolic link itself rather than what it points to)."""
    out_dir = Path(out_dir)
    held = [n for n in OUTPUTS if (out_dir / n).exists() or (out_dir / n).is_symlink()]
    if held and not overwrite:
        raise FileExistsError(
            f"{out_dir} holds {', '.join(held)} already: --overwrite replaces them, or choose "
            "another --out"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    cam_from_world, K = room_camera(width, height)
    scene = room_scene(num_gaussians, seed=0, clear_of=cam_from_world)
    params = {k: v.requires_grad_(True) for k, v in scene.items()}
    cam_from_world.requires_grad_(True)

    forward_s, backward_s = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        out = rasterize(**params, cam_from_world=cam_from_world, K=K, width=width, height=height)
        forward_s.append(time.perf_counter() - start)
        loss = out.color.mean() + out.depth.mean()
        start = time.perf_counter()
        loss.backward()
        backward_s.append(time.perf_counter() - start)

    color = (out.color.detach().clamp(0, 1).numpy() * 255).astype(np.uint8)
    depth = (out.depth / out.alpha.clamp_min(1e-6)).detach().numpy() * (out.alpha > 0.5).numpy()
    _replace(out_dir / "color.png", lambda f: Image.fromarray(color).save(f, format="PNG"))
    _replace(out_dir / "depth.png", lambda f: Image.fromarray(_depth_to_rgb(depth)).save(f, "PNG"))
    report = {
        "width": width,
        "height": height,
        "gaussians": num_gaussians,
        "threads": torch.get_num_threads(),
        "forward_ms_median": 1e3 * float(np.median(forward_s)),
        "backward_ms_median": 1e3 * float(np.median(backward_s)),
        "mean_alpha": float(out.alpha.detach().mean()),
        "build": build_info(),
    }
    _replace(out_dir / "timings.json", lambda f: f.write(json.dumps(report, indent=2).encode()))
    return report


def _replace(path: Path, write) -> None:
    """write(file) into a temporary file beside `path`, then os.replace: never through a
    symbolic link at `path`, never a half-written file."""
    partial = path.with_name(path.name + ".partial")
    with open(partial, "wb") as f:
        write(f)
    os.replace(partial, path)
