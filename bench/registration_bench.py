"""Loop-candidate registration on real 7-Scenes pairs: glc_slam's feature registration
(ORB matches lifted with depth, pycolmap LO-RANSAC + refinement) against OpenCV's
solvePnPRansac on the same correspondences, both against the KinectFusion ground truth. Not a
test.

    .venv/bin/python bench/registration_bench.py [--data ../shared/data/7scenes_redkitchen_150-199]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import torch

from glc_slam import datasets
from glc_slam.ops.se3 import relative_motion
from glc_slam.slam.feature_registration import orb_correspondences, register_features

PAIRS = ((45, 40), (30, 20), (10, 0), (25, 5))  # (query, match) frame positions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).parents[1] / ".." / "shared" / "data" / "7scenes_redkitchen_150-199"
    parser.add_argument("--data", default=str(default))
    clip = datasets.open(parser.parse_args().data)

    def keyframe(frame):
        return SimpleNamespace(
            rgb=torch.from_numpy(frame.rgb),
            depth=torch.from_numpy(frame.depth),
            K=frame.intrinsics.K,
        )

    print(
        "| pair | motion cm / deg | pycolmap inliers | pycolmap error cm / deg |"
        " OpenCV inliers | OpenCV error cm / deg |"
    )
    print("|---|---|---|---|---|---|")
    for q, m in PAIRS:
        query, match = clip[q], clip[m]
        true = np.linalg.inv(query.world_from_cam) @ match.world_from_cam
        ours = register_features(keyframe(query), keyframe(match), min_inliers=15, seed=0)
        points, pixels = orb_correspondences(keyframe(query), keyframe(match))
        _, rvec, tvec, inliers = cv2.solvePnPRansac(
            points, pixels, query.intrinsics.K, None, iterationsCount=200,
            reprojectionError=3.0, confidence=0.999,
        )  # fmt: skip
        opencv = np.eye(4)
        opencv[:3, :3], opencv[:3, 3] = cv2.Rodrigues(rvec)[0], tvec[:, 0]
        motion = relative_motion(np.eye(4), true)
        e_ours = relative_motion(true, ours.query_from_match)
        e_cv = relative_motion(true, opencv)
        print(
            f"| {q} -> {m} | {100 * motion[0]:.1f} / {motion[1]:.2f} | {ours.inliers} | "
            f"{100 * e_ours[0]:.2f} / {e_ours[1]:.2f} | {len(inliers)} | "
            f"{100 * e_cv[0]:.2f} / {e_cv[1]:.2f} |"
        )


if __name__ == "__main__":
    main()
