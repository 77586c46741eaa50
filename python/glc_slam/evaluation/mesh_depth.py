"""Mesh depth L1, the paper's (and NICE-SLAM's, Gaussian-SLAM's) second reconstruction metric:
the reconstructed and the ground-truth mesh rendered as depth maps from the same random
virtual views, and their mean absolute difference.

The views (our choice, stated because the peers' scripts differ in detail): 500 x 500 pixels,
f = 300 px (the peers' setting), the camera at a uniform point of the ground-truth mesh's
bounding box shrunk by 10 % a side, looking in a uniform direction with a uniform roll. A
view is kept when at least half of its pixels see the ground truth (not out of an open side
or into a wall at arm's length: the near plane is 5 cm), up to `attempts_per_view` draws a
view. Per view the error is the mean |reconstructed - ground truth| over the pixels where both
meshes have depth; the metric is the mean over the kept views. Pixels where only the ground
truth has depth are the reconstruction's holes: `coverage` (their complement's share) says how
much of the seen ground truth the metric rests on. Where a reconstruction lacks a surface that
the ground truth has, its pixels show what lies behind it and count as error: against a whole
ground-truth mesh a run that saw part of the scene scores worse than one that saw all of it.
The peers evaluate against ground-truth meshes culled to what the cameras saw (Co-SLAM's culled
Replica meshes); cull_to_views does that from the ground-truth poses (a run's
`outputs.cull_gt_mesh`). The depth maps come from the core's z-buffer (glc_slam.ops.mesh_depth)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from glc_slam.ops.mesh_depth import prepared_mesh, render_mesh_depth

VIEW_SIZE = 500
VIEW_FOCAL = 300.0
MIN_GT_SHARE = 0.5


def mesh_depth_l1(
    pred_vertices,
    pred_faces,
    gt_vertices,
    gt_faces,
    views: int = 1000,
    seed: int = 0,
    attempts_per_view: int = 20,
) -> dict:
    """-> {"depth_l1": metres or None, "views": kept views, "coverage": share of the kept
    views' ground-truth pixels that the reconstruction also covers}. See the module's text."""
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views <= 0:
        raise ValueError(f"views must be a positive int, got {views!r}")
    gt_vertices = np.asarray(gt_vertices, dtype=np.float64)
    if gt_vertices.ndim != 2 or gt_vertices.shape[1] != 3:
        raise ValueError(f"gt_vertices must have shape (N, 3), got {gt_vertices.shape}")
    if len(gt_vertices) == 0 or len(np.asarray(gt_faces)) == 0:
        raise ValueError("the ground-truth mesh is empty")
    pred_vertices, pred_faces = prepared_mesh(pred_vertices, pred_faces)
    gt_vertices, gt_faces = prepared_mesh(gt_vertices, gt_faces)
    K = np.array(
        [[VIEW_FOCAL, 0, (VIEW_SIZE - 1) / 2], [0, VIEW_FOCAL, (VIEW_SIZE - 1) / 2], [0, 0, 1]]
    )
    lo, hi = gt_vertices.min(axis=0), gt_vertices.max(axis=0)
    lo, hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    rng = np.random.default_rng(seed)

    def score(cam_from_world):  # -> (GT pixels, both, mean error or None), or None: skipped
        gt = render_mesh_depth(gt_vertices, gt_faces, cam_from_world, K, VIEW_SIZE, VIEW_SIZE)
        gt_valid = gt > 0
        if gt_valid.mean() < MIN_GT_SHARE:
            return None
        pred = render_mesh_depth(pred_vertices, pred_faces, cam_from_world, K, VIEW_SIZE, VIEW_SIZE)
        both = gt_valid & (pred > 0)
        error = float(np.abs(pred[both] - gt[both]).mean()) if both.any() else None
        return int(gt_valid.sum()), int(both.sum()), error

    # Candidates are drawn in one fixed sequence and taken in order, so the result does not
    # depend on the number of threads (the core releases the GIL while it renders).
    workers = max(1, min(8, os.cpu_count() or 1))
    errors, seen, covered, drawn = [], 0, 0, 0
    with ThreadPoolExecutor(workers) as pool:
        while len(errors) < views and drawn < views * attempts_per_view:
            batch = [_random_view(rng, lo, hi) for _ in range(2 * workers)]
            drawn += len(batch)
            for result in pool.map(score, batch):
                if result is None or len(errors) == views:
                    continue
                seen, covered = seen + result[0], covered + result[1]
                if result[2] is not None:
                    errors.append(result[2])
    return {
        "depth_l1": float(np.mean(errors)) if errors else None,
        "views": len(errors),
        "coverage": covered / seen if seen else 0.0,
    }


def cull_to_views(vertices, faces, world_from_cams, K, width: int, height: int, max_views=300):
    """The faces of a ground-truth mesh that the cameras saw: each view (world_from_cams
    (N, 4, 4); rows that are not finite are skipped; at most `max_views`, evenly spread)
    renders the mesh at K and width x height, and a face is kept when it is the nearest
    surface at one pixel centre of one view or more — Co-SLAM-style culling (frustum and
    occlusion), per face rather than per vertex, so that large faces (Replica's walls) seen
    only in their middle stay. -> (F', 3) faces."""
    faces = np.asarray(faces)
    poses = np.asarray(world_from_cams, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"world_from_cams must be (N, 4, 4), got {poses.shape}")
    poses = poses[np.isfinite(poses).all(axis=(1, 2))]
    if len(poses) == 0:
        raise ValueError("no finite camera pose to cull the mesh with")
    poses = poses[
        np.unique(np.linspace(0, len(poses) - 1, min(max_views, len(poses))).round().astype(int))
    ]

    mesh = prepared_mesh(vertices, faces)

    def seen(world_from_cam):
        _, ids = render_mesh_depth(
            *mesh, np.linalg.inv(world_from_cam), K, width, height, face_ids=True
        )
        return np.unique(ids[ids >= 0])

    workers = max(1, min(8, os.cpu_count() or 1))
    with ThreadPoolExecutor(workers) as pool:
        visible = np.unique(np.concatenate([*pool.map(seen, poses), np.zeros(0, np.int32)]))
    return faces[visible]


def _random_view(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """cam_from_world (4, 4): the camera at a uniform point of [lo, hi], its z axis a uniform
    direction, its roll uniform."""
    centre = lo + rng.random(3) * (hi - lo)
    forward = rng.normal(size=3)
    forward /= np.linalg.norm(forward)
    helper = np.eye(3)[np.argmin(np.abs(forward))]  # the axis least parallel to forward
    right = np.cross(helper, forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    roll = rng.uniform(0, 2 * np.pi)
    right, down = (
        np.cos(roll) * right + np.sin(roll) * down,
        -np.sin(roll) * right + np.cos(roll) * down,
    )
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = np.stack([right, down, forward], axis=1)
    world_from_cam[:3, 3] = centre
    return np.linalg.inv(world_from_cam)
