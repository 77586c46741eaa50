"""Mesh reconstruction: TSDF fusion + marching cubes (scikit-image), and the
metrics of the peers: accuracy, completion (metres, mean nearest-neighbour distances),
precision, recall and F1 at a threshold (1 cm by default), on points sampled uniformly from
both meshes' surfaces."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from glc_slam.io.mesh import sample_surface


def mesh_metrics(
    pred_vertices,
    pred_faces,
    gt_vertices,
    gt_faces,
    threshold: float = 0.01,
    samples: int = 200_000,
    seed: int = 0,
) -> dict:
    pred = sample_surface(np.asarray(pred_vertices), np.asarray(pred_faces), samples, seed)
    gt = sample_surface(np.asarray(gt_vertices), np.asarray(gt_faces), samples, seed + 1)
    return point_metrics(pred, gt, threshold)


def point_metrics(pred_points: np.ndarray, gt_points: np.ndarray, threshold: float = 0.01) -> dict:
    # Sliding-midpoint trees (balanced_tree=False): with the default median split, querying
    # points far from a compact set (a partial reconstruction against a whole room) took
    # 45 s for 200k points instead of 0.5 s; the distances are exact either way.
    def tree(points):
        return cKDTree(points, balanced_tree=False, compact_nodes=False)

    to_gt = tree(gt_points).query(pred_points)[0]  # accuracy side
    to_pred = tree(pred_points).query(gt_points)[0]  # completion side
    precision = float((to_gt < threshold).mean())
    recall = float((to_pred < threshold).mean())
    f1 = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return dict(
        accuracy=float(to_gt.mean()),
        completion=float(to_pred.mean()),
        precision=precision,
        recall=recall,
        f1=f1,
        threshold=threshold,
    )


def tsdf_mesh(
    frames,
    world_from_cams,
    voxel_size: float = 0.02,
    depth_max: float = 5.0,
    truncation: float | None = None,
    bounds=None,
):
    """Fuses depth frames at the given poses into a truncated signed distance field and
    extracts its zero level set with marching cubes (scikit-image).

    frames: Frames (depth in metres, 0 = invalid); world_from_cams: (N, 4, 4). The grid
    covers `bounds` ((3,) min, (3,) max in metres) or the back-projected points' bounding
    box. Returns vertices (V, 3) and faces (F, 3) in the world frame.

    Open3D's ScalableTSDFVolume was the first choice, but its 0.20 wheel returned empty
    meshes on Debian 12 even for a single fronto-parallel plane, so the fusion is written
    here (a weighted running average of the projective SDF, as in KinectFusion)."""
    from skimage.measure import marching_cubes

    frames, poses = list(frames), np.asarray(world_from_cams, dtype=np.float64)
    if len(frames) == 0 or len(frames) != len(poses):
        raise ValueError(f"need one pose per frame, got {len(frames)} frames, {len(poses)} poses")
    trunc = truncation or 4.0 * voxel_size
    if bounds is None:
        points = np.concatenate(
            [
                f.points_cam()[::50] @ T[:3, :3].T + T[:3, 3]
                for f, T in zip(frames, poses, strict=True)
            ]
        )
        lo, hi = points.min(0) - 2 * trunc, points.max(0) + 2 * trunc
    else:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    shape = np.ceil((hi - lo) / voxel_size).astype(int) + 1
    if np.prod(shape) > 200_000_000:
        raise ValueError(f"TSDF grid of {shape.tolist()} voxels is too large; raise voxel_size")
    axes = [lo[a] + voxel_size * np.arange(shape[a]) for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3).astype(np.float32)
    tsdf = np.ones(len(centres), np.float32)
    weight = np.zeros(len(centres), np.float32)
    for frame, world_from_cam in zip(frames, poses, strict=True):
        k = frame.intrinsics
        reliable = _facing_depth(frame, min_cos=0.3)  # grazing views give wrong SDF signs
        cam_from_world = np.linalg.inv(world_from_cam).astype(np.float32)
        p = centres @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        z = p[:, 2]
        in_front = z > 1e-3
        u = np.round(k.fx * p[:, 0] / np.where(in_front, z, 1) + k.cx).astype(np.int64)
        v = np.round(k.fy * p[:, 1] / np.where(in_front, z, 1) + k.cy).astype(np.int64)
        inside = in_front & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        depth = np.zeros_like(z)
        depth[inside] = reliable[v[inside], u[inside]]
        sdf = depth - z
        update = inside & (depth > 0) & (depth <= depth_max) & (sdf > -trunc)
        value = np.minimum(sdf[update] / trunc, 1.0)
        w = weight[update]
        tsdf[update] = (tsdf[update] * w + value) / (w + 1)
        weight[update] = w + 1
    volume = np.where(weight > 0, tsdf, 1.0).reshape(*shape)
    if volume.min() >= 0 or volume.max() <= 0:
        raise ValueError("the fused volume has no surface (no zero crossing)")
    vertices, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(voxel_size,) * 3)
    # Keep only faces whose vertices lie on edges between two observed voxels: unobserved
    # voxels hold the default +1, which would close every surface with a spurious one
    # behind it (at the truncation distance).
    observed = (weight > 0).reshape(*shape)
    grid = vertices / voxel_size
    below = np.clip(np.floor(grid + 1e-6).astype(np.int64), 0, shape - 1)
    above = np.clip(np.ceil(grid - 1e-6).astype(np.int64), 0, shape - 1)
    vertex_ok = observed[tuple(below.T)] & observed[tuple(above.T)]
    faces = faces[vertex_ok[faces].all(axis=1)]
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    vertices, faces = vertices[used], remap[faces]
    return vertices + lo, faces


def _facing_depth(frame, min_cos: float) -> np.ndarray:
    """The frame's depth with pixels seen at a grazing angle (|cos(ray, normal)| < min_cos,
    normals from neighbouring back-projected points) set to 0."""
    k, depth = frame.intrinsics, frame.depth
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(depth)], -1)
    points = rays * depth[..., None]
    du = np.zeros_like(points)
    dv = np.zeros_like(points)
    du[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dv[1:-1] = points[2:] - points[:-2]
    normal = np.cross(du, dv)
    norm = np.linalg.norm(normal, axis=-1) * np.linalg.norm(rays, axis=-1)
    cos = np.abs((normal * rays).sum(-1)) / np.maximum(norm, 1e-12)
    valid = np.zeros_like(depth, dtype=bool)
    valid[1:-1, 1:-1] = (
        (depth[1:-1, 1:-1] > 0)
        & (depth[1:-1, 2:] > 0)
        & (depth[1:-1, :-2] > 0)
        & (depth[2:, 1:-1] > 0)
        & (depth[:-2, 1:-1] > 0)
    )
    return np.where(valid & (cos >= min_cos), depth, 0.0).astype(np.float32)
