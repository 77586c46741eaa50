"""Loop closure from run folders: per run the ATE and, for every accepted loop, its kind,
registration, correction and how far the loop's relative pose (match -> query keyframe) is
from the ground truth's, as a Markdown table. Not a test.

    glc-slam run configs/synthetic_hard_loop.yaml --device cpu --out runs/hard_on
    glc-slam run configs/synthetic_hard_loop.yaml --device cpu --out runs/hard_off \
        loop.enabled=false
    python bench/loop_bench.py runs/hard_off runs/hard_on
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from glc_slam.app import run_folder as rf
from glc_slam.ops.se3 import relative_motion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of glc-slam run")
    parser.add_argument(
        "--odometry",
        action="store_true",
        help="also each frame's motion from the previous frame against the ground truth's",
    )
    args = parser.parse_args()
    print(
        "| run | ATE cm | loop (query -> match frame) | kind | registration "
        "| correction cm / deg | relative pose vs ground truth cm / deg |"
    )
    print("|---|---|---|---|---|---|---|")
    for folder in args.runs:
        metrics = json.loads((rf.require_run_folder(folder) / rf.METRICS).read_text())
        _, est, gt = rf.read_trajectories(folder)
        ate = metrics.get("ate_rmse_m")
        ate_cm = f"{100 * ate:.2f}" if ate is not None else "-"
        accepted = [lp for lp in metrics.get("loops", []) if lp.get("accepted")]
        if not accepted:
            print(f"| {folder} | {ate_cm} | none | | | | |")
        for lp in accepted:
            q, m = lp["query_frame"], lp["match_frame"]
            error = "-"
            if gt is not None and np.isfinite(gt[[q, m]]).all():
                # (match_from_query estimated) against (match_from_query true)
                t, r = relative_motion(np.linalg.inv(gt[m]) @ gt[q], np.linalg.inv(est[m]) @ est[q])
                error = f"{100 * t:.2f} / {r:.2f}"
            correction = lp.get("correction_cm")
            moved = f"{correction:.1f} / {lp['correction_deg']:.2f}" if correction else "-"
            print(
                f"| {folder} | {ate_cm} | {q} -> {m} | {lp.get('kind', '')} "
                f"| {lp.get('registration') or 'pnp'} | {moved} | {error} |"
            )
    if args.odometry:
        for folder in args.runs:
            _, est, gt = rf.read_trajectories(folder)
            if gt is None:
                continue
            errors = [
                relative_motion(
                    np.linalg.inv(gt[i - 1]) @ gt[i], np.linalg.inv(est[i - 1]) @ est[i]
                )
                for i in range(1, len(gt))
            ]
            row = " ".join(f"{i}: {100 * t:.1f}/{r:.1f}" for i, (t, r) in enumerate(errors, 1))
            print(f"\n{folder}: per-frame motion error cm/deg (frame: error) {row}")


if __name__ == "__main__":
    main()
