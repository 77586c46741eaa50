"""Where a run's map falls short, per keyframe: coverage and what the uncovered pixels are,
the depth L1 by observed depth, and how much an exposure model could give. Not a test.

For a run folder (`glc-slam run ... --out RUN`), every keyframe is rendered from its submap
as the run's evaluation renders it (run_folder.render_view) and compared with its input:

- coverage (alpha >= 0.5) over all pixels, the share of pixels without depth, the median
  observed depth of the uncovered pixels that have one, PSNR over all / covered pixels;
- the depth L1 over covered pixels with depth in bands of observed depth;
- the "exposure oracle": a per-channel affine colour map (gain, bias) fitted by least squares
  to the render against the input — the most any per-keyframe exposure model can add.

    python bench/map_diagnostics.py RUN [--bands 0,2,4,6,20]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from glc_slam.app import run_folder as rf
from glc_slam.app.run import open_sequence
from glc_slam.config import SystemConfig
from glc_slam.evaluation import psnr


def affine_fit(color: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """color (H, W, 3) mapped per channel by the least-squares gain and bias onto reference."""
    x, y = color.reshape(-1, 3), reference.reshape(-1, 3)
    fitted = np.empty_like(x)
    for c in range(3):
        design = np.stack([x[:, c], np.ones(len(x))], 1)
        solution, *_ = np.linalg.lstsq(design, y[:, c], rcond=None)
        fitted[:, c] = design @ solution
    return np.clip(fitted.reshape(color.shape), 0, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--bands", default="0,2,4,6,20", help="observed depth bands, metres")
    args = parser.parse_args()
    edges = [float(b) for b in args.bands.split(",")]
    run_dir = rf.require_run_folder(args.run)
    sequence = open_sequence(SystemConfig.from_yaml(run_dir / rf.CONFIG))
    _, trajectory, _ = rf.read_trajectories(run_dir)
    gaussians = {info["id"]: g for g, info in rf.read_submaps(run_dir)}
    band_errors = {band: [] for band in zip(edges[:-1], edges[1:], strict=True)}
    print(
        "| keyframe | coverage | no depth | uncovered median depth m | PSNR all | PSNR covered "
        "| PSNR exposure oracle |\n|---|---|---|---|---|---|---|"
    )
    for kf in rf.read_keyframes_meta(run_dir, len(trajectory)):
        frame = sequence[kf["dataset_index"]]
        view = rf.KeyframeView(
            kf["frame"], kf["submap"], trajectory[kf["frame"]], frame.rgb, frame.depth,
            frame.intrinsics.K,
        )  # fmt: skip
        color, depth, alpha = rf.render_view(gaussians[kf["submap"]], view)
        covered, measured = alpha >= 0.5, frame.depth > 0
        uncovered = ~covered & measured
        far = f"{np.median(frame.depth[uncovered]):.2f}" if uncovered.any() else ""
        print(
            f"| {kf['frame']} | {covered.mean():.3f} | {(~measured).mean():.3f} | {far} "
            f"| {psnr(color, frame.rgb):.2f} | {psnr(color, frame.rgb, covered):.2f} "
            f"| {psnr(affine_fit(color, frame.rgb), frame.rgb):.2f} |"
        )
        both = measured & (depth > 0)
        for low, high in band_errors:
            band = both & (frame.depth >= low) & (frame.depth < high)
            if band.any():
                band_errors[(low, high)].append(np.abs(depth[band] - frame.depth[band]).mean())
    print("\n| observed depth m | depth L1 cm (covered, mean over keyframes) |\n|---|---|")
    for (low, high), errors in band_errors.items():
        if errors:
            print(f"| {low:g}-{high:g} | {100 * np.mean(errors):.1f} |")


if __name__ == "__main__":
    main()
