"""Feature registration of two RGB-D images: where the query image's camera is in the match
image's camera frame, from image features alone. Loop closure registers a candidate keyframe
pair with it (glc_slam.slam.loop.closer); tracking finds a start for a frame that failed from
the constant-velocity prediction (glc_slam.slam.tracking). Both images are anything with
`rgb` (H, W, 3), `depth` (H, W) and `K` (3, 3): a Keyframe or an RgbdImage.

ORB keypoints (OpenCV) of both keyframes are matched by Hamming distance with the cross check;
the match keyframe's depth lifts its keypoints to 3D (match camera frame,
X = z K^-1 [u, v, 1]); the query camera's pose with respect to those points comes from COLMAP's
absolute-pose estimator through pycolmap: LO-RANSAC over P3P minimal samples (each better
model locally optimised on its inliers), then a non-linear refinement of the reprojection
error on the inliers (`estimate_and_refine_absolute_pose`). The result is
query_cam_from_match_cam; the dense RGB-D aligner refines it after.
RANSAC's random seed is fixed, so a run is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class RgbdImage:
    rgb: torch.Tensor  # (H, W, 3) in [0, 1]
    depth: torch.Tensor  # (H, W) metres, 0 = no measurement
    K: np.ndarray  # (3, 3)


@dataclass
class FeatureRegistration:
    query_from_match: np.ndarray | None  # (4, 4) query_cam_from_match_cam; None: not found
    inliers: int  # LO-RANSAC inliers (0 when it did not run)
    correspondences: int  # matched keypoints with depth in the match keyframe


def _gray(keyframe) -> np.ndarray:  # (H, W) uint8
    rgb = keyframe.rgb.detach().cpu().numpy()
    return (rgb.mean(-1) * 255).clip(0, 255).astype(np.uint8)


def orb_correspondences(query, match) -> tuple[np.ndarray, np.ndarray]:
    """ORB matches between the keyframes, lifted with the match's depth: points (M, 3) in the
    match camera frame and their query keypoints (M, 2), pixels (centre of the first pixel
    at 0, OpenCV's convention)."""
    import cv2

    orb = cv2.ORB_create(nfeatures=1500, scaleFactor=1.2, nlevels=4, edgeThreshold=8, patchSize=15)
    keys_query, desc_query = orb.detectAndCompute(_gray(query), None)
    keys_match, desc_match = orb.detectAndCompute(_gray(match), None)
    if desc_query is None or desc_match is None:
        return np.zeros((0, 3)), np.zeros((0, 2))
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(desc_match, desc_query)
    if not pairs:
        return np.zeros((0, 3)), np.zeros((0, 2))
    uv_match = np.array([keys_match[p.queryIdx].pt for p in pairs], np.float64)
    uv_query = np.array([keys_query[p.trainIdx].pt for p in pairs], np.float64)
    depth = match.depth.detach().cpu().numpy()
    col, row = np.rint(uv_match).astype(np.int64).T
    inside = (row >= 0) & (row < depth.shape[0]) & (col >= 0) & (col < depth.shape[1])
    z = np.zeros(len(pairs))
    z[inside] = depth[row[inside], col[inside]]
    keep = np.isfinite(z) & (z > 0)
    K = np.asarray(match.K, np.float64)
    x = (uv_match[keep, 0] - K[0, 2]) / K[0, 0] * z[keep]
    y = (uv_match[keep, 1] - K[1, 2]) / K[1, 1] * z[keep]
    return np.stack([x, y, z[keep]], axis=1), uv_query[keep]


def register_features(
    query, match, min_inliers: int, max_error_px: float = 3.0, seed: int = 0
) -> FeatureRegistration:
    """query_cam_from_match_cam by LO-RANSAC + refinement (pycolmap), or None with fewer than
    min_inliers inliers. max_error_px: RANSAC's reprojection threshold in query pixels."""
    import pycolmap

    points, pixels = orb_correspondences(query, match)
    found = FeatureRegistration(None, 0, len(points))
    if len(points) < max(min_inliers, 4):
        return found
    height, width = query.depth.shape
    K = np.asarray(query.K, np.float64)
    camera = pycolmap.Camera(
        model="PINHOLE",
        width=int(width),
        height=int(height),
        params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
    )
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.max_error = float(max_error_px)
    options.ransac.random_seed = int(seed)
    # COLMAP puts the first pixel's centre at 0.5, we and OpenCV at 0: keypoints and
    # principal point are both in our convention, which leaves the projection unchanged.
    estimate = pycolmap.estimate_and_refine_absolute_pose(pixels, points, camera, options)
    if estimate is None:
        return found
    found.inliers = int(estimate["num_inliers"])
    if found.inliers >= min_inliers:
        found.query_from_match = np.vstack([estimate["cam_from_world"].matrix(), [0, 0, 0, 1]])
    return found
