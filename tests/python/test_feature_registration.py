"""Feature registration of loop candidates (glc_slam.slam.feature_registration): ORB matches
lifted with depth, LO-RANSAC + refinement by pycolmap, on real 7-Scenes frames."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from conftest import SEVEN
from glc_slam import datasets
from glc_slam.ops.se3 import relative_motion
from glc_slam.slam.feature_registration import orb_correspondences, register_features


def _keyframe(frame):
    return SimpleNamespace(
        rgb=torch.from_numpy(frame.rgb), depth=torch.from_numpy(frame.depth), K=frame.intrinsics.K
    )


@pytest.fixture(scope="module")
def clip():
    if not SEVEN.exists():
        pytest.skip(f"{SEVEN} not present")
    return datasets.open(SEVEN)


@pytest.mark.parametrize(
    "query_index, match_index, max_cm, max_deg", [(45, 40, 1.5, 0.75), (30, 20, 3.0, 2.5)]
)
def test_two_real_frames_apart_are_registered_close_to_the_ground_truth(
    clip, query_index, match_index, max_cm, max_deg
):
    """Measured: 0.9 cm / 0.35 deg (5 frames apart, 3.6 deg of motion) and 1.4 cm / 1.7 deg
    (10 frames, 7 deg). OpenCV's solvePnPRansac on the same correspondences lands within
    0.1 deg of these (bench/registration_bench.py prints both): what remains is the data
    (7-Scenes' depth is not registered to its colour camera; the KinectFusion ground truth),
    not the estimator."""
    query, match = clip[query_index], clip[match_index]
    found = register_features(_keyframe(query), _keyframe(match), min_inliers=15, seed=0)
    assert found.query_from_match is not None, found
    assert found.inliers >= 100 and found.correspondences >= found.inliers
    true = np.linalg.inv(query.world_from_cam) @ match.world_from_cam
    moved_m, moved_deg = relative_motion(true, found.query_from_match)
    print(found.inliers, moved_m, moved_deg, relative_motion(np.eye(4), true))
    assert moved_m < max_cm / 100 and moved_deg < max_deg
    again = register_features(_keyframe(query), _keyframe(match), min_inliers=15, seed=0)
    np.testing.assert_array_equal(again.query_from_match, found.query_from_match)


def test_correspondences_are_lifted_with_the_match_depth(clip):
    query, match = _keyframe(clip[5]), _keyframe(clip[0])
    points, pixels = orb_correspondences(query, match)
    assert points.shape[1] == 3 and pixels.shape == (len(points), 2) and len(points) > 50
    assert (points[:, 2] > 0).all() and np.isfinite(points).all()
    no_depth = SimpleNamespace(rgb=match.rgb, depth=torch.zeros_like(match.depth), K=match.K)
    assert len(orb_correspondences(query, no_depth)[0]) == 0
    found = register_features(query, no_depth, min_inliers=15)
    assert found.query_from_match is None and found.inliers == 0


def test_a_textureless_pair_registers_nothing():
    flat = SimpleNamespace(
        rgb=torch.full((120, 160, 3), 0.5), depth=torch.ones(120, 160), K=np.eye(3)
    )
    found = register_features(flat, flat, min_inliers=15)
    assert found.query_from_match is None and found.correspondences == 0
