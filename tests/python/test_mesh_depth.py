"""The mesh depth L1 (glc_slam.evaluation.mesh_depth): the core's z-buffer (ops.mesh_depth)
against the synthetic scene's own depth, and the metric on identical, shifted and partial
meshes."""

import numpy as np
import pytest

from glc_slam import datasets
from glc_slam.evaluation import mesh_depth_l1
from glc_slam.evaluation.mesh_depth import cull_to_views
from glc_slam.ops.mesh_depth import render_mesh_depth


@pytest.fixture(scope="module")
def room():
    return datasets.Synthetic(seed=0, width=160, height=120, num_frames=40, noise=False)


def test_the_room_mesh_rendered_at_a_frame_gives_that_frames_depth(room):
    """An independent check of pose convention, intrinsics and perspective-correct depth: the
    scene's depth images come from its analytic shapes, the mesh is their tessellation."""
    vertices, faces = room.mesh()
    for index in (0, 17, 33):
        frame = room[index]
        depth = render_mesh_depth(
            vertices, faces, np.linalg.inv(frame.world_from_cam), frame.intrinsics.K, 160, 120
        )
        assert depth.shape == (120, 160) and depth.dtype == np.float32
        both = (depth > 0) & (frame.depth > 0)
        assert both.mean() > 0.9
        error = np.abs(depth[both] - frame.depth[both])
        assert np.median(error) < 0.001 and np.quantile(error, 0.9) < 0.01, index  # 0 and 3 mm


def test_the_metric_is_zero_for_the_ground_truth_and_grows_with_an_offset(room):
    vertices, faces = room.mesh()
    same = mesh_depth_l1(vertices, faces, vertices, faces, views=20)
    assert same["views"] == 20 and same["depth_l1"] == 0.0 and same["coverage"] == 1.0
    shifted = mesh_depth_l1(vertices + [0.02, 0.0, 0.0], faces, vertices, faces, views=20)
    # A 2 cm shift seen along random directions: |dz| is 2 cm times a cosine, plus the
    # edges where a shifted object uncovers what is behind it.
    assert 0.003 < shifted["depth_l1"] < 0.05, shifted


def test_a_partial_reconstruction_shows_in_coverage_not_in_the_error(room):
    vertices, faces = room.mesh()
    centroids = vertices[faces].mean(axis=1)
    half = faces[centroids[:, 0] < np.median(centroids[:, 0])]
    partial = mesh_depth_l1(vertices, half, vertices, faces, views=20)
    assert 0.1 < partial["coverage"] < 0.95
    # Where the half mesh has depth it is the ground truth's surface, or one behind a removed
    # face: the error stays a fraction of the room's size, not zero.
    assert partial["views"] == 20 and partial["depth_l1"] is not None


def test_culling_keeps_exactly_what_the_cameras_saw(room):
    """Every face some view shows is kept (so those views render the culled mesh exactly as
    the whole one), and a view elsewhere finds faces missing."""
    vertices, faces = room.mesh()
    poses = room.ground_truth()
    K = room[0].intrinsics.K
    seen = cull_to_views(vertices, faces, poses[:10], K, 160, 120)
    assert 0 < len(seen) < len(faces) and set(map(tuple, seen)) <= set(map(tuple, faces))
    for pose in poses[[0, 5, 9]]:
        cam_from_world = np.linalg.inv(pose)
        whole, ids = render_mesh_depth(vertices, faces, cam_from_world, K, 160, 120, face_ids=True)
        assert np.array_equal(whole > 0, ids >= 0) and ids.max() < len(faces)
        assert np.array_equal(render_mesh_depth(vertices, seen, cam_from_world, K, 160, 120), whole)
    away = np.linalg.inv(poses[30])
    assert (render_mesh_depth(vertices, seen, away, K, 160, 120) > 0).mean() < (
        render_mesh_depth(vertices, faces, away, K, 160, 120) > 0
    ).mean()
    nan_rows = np.concatenate([poses[:10], np.full((3, 4, 4), np.nan)])
    assert np.array_equal(cull_to_views(vertices, faces, nan_rows, K, 160, 120), seen)
    with pytest.raises(ValueError, match="no finite camera pose"):
        cull_to_views(vertices, faces, np.full((2, 4, 4), np.nan), K, 160, 120)


def test_bad_arguments_are_named():
    vertices = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    faces = np.array([[0, 1, 2]])
    K = np.array([[50, 0, 31.5], [0, 50, 23.5], [0, 0, 1]])
    pose = np.eye(4)
    assert render_mesh_depth(vertices, faces, pose, K, 64, 48).max() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="outside 0..2"):
        render_mesh_depth(vertices, faces + 1, pose, K, 64, 48)
    with pytest.raises(ValueError, match=r"faces must have shape \(N, 3\)"):
        render_mesh_depth(vertices, faces[:, :2], pose, K, 64, 48)
    with pytest.raises(TypeError, match="faces must hold integers"):
        render_mesh_depth(vertices, faces.astype(float), pose, K, 64, 48)
    with pytest.raises(ValueError, match="must be finite"):
        render_mesh_depth(vertices * np.nan, faces, pose, K, 64, 48)
    with pytest.raises(ValueError, match="width must be a positive int"):
        render_mesh_depth(vertices, faces, pose, K, 64.0, 48)
    with pytest.raises(ValueError, match="focal lengths must be finite and > 0"):
        render_mesh_depth(vertices, faces, pose, -K, 64, 48)
    with pytest.raises(ValueError, match="views must be a positive int"):
        mesh_depth_l1(vertices, faces, vertices, faces, views=0)
