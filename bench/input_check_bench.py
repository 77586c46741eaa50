"""Host cost of the checks every frame passes before tracking, per frame: building the Frame
(shape, dtype and the colour range) and System's input check (glc_slam.slam.system.
_sanitised) on a clean frame, where four reductions decide, and on a frame with one negative
depth pixel, which takes the per-pixel masks; and the masks' test alone, which every frame
paid before the shortcut. Not a test.

    python bench/input_check_bench.py [--width 640 --height 480] [--repeats 200]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.frame import Frame
from glc_slam.slam.system import _sanitised


def _median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def _masks(rgb, depth) -> bool:
    bad_rgb = ~np.isfinite(rgb).all(-1)
    bad_depth = ~np.isfinite(depth) | (depth < 0)
    return bool(bad_rgb.any() or bad_depth.any())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    w, h = args.width, args.height
    generator = np.random.default_rng(0)
    rgb = generator.random((h, w, 3), dtype=np.float32)  # (H, W, 3)
    depth = (0.5 + 3 * generator.random((h, w), dtype=np.float32)).astype(np.float32)  # (H, W)
    intrinsics = Intrinsics(525.0, 525.0, (w - 1) / 2, (h - 1) / 2, w, h)
    clean = Frame(0, 0.0, rgb, depth, intrinsics)
    flawed_depth = depth.copy()
    flawed_depth[0, 0] = -1.0
    flawed = Frame(0, 0.0, rgb, flawed_depth, intrinsics)
    rows = [
        ("Frame(...) (shape, dtype, colour range)", lambda: Frame(0, 0.0, rgb, depth, intrinsics)),
        ("input check, clean frame (the shortcut)", lambda: _sanitised(clean)),
        ("input check, one negative depth pixel (the masks)", lambda: _sanitised(flawed)),
        ("the masks' test alone (every frame, before the shortcut)", lambda: _masks(rgb, depth)),
    ]
    print(f"{w}x{h}, {platform.processor() or platform.machine()}, median of {args.repeats}")
    print("| step | ms per frame |")
    print("|---|---|")
    for name, fn in rows:
        print(f"| {name} | {_median_ms(fn, args.repeats):.3f} |")


if __name__ == "__main__":
    import logging

    logging.getLogger("glc_slam").setLevel(logging.ERROR)  # the flawed frame's warning
    main()
