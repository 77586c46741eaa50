"""The TSDF fusion of glc_slam.evaluation.tsdf_volume written the plain way: every voxel centre
of the grid stored and projected into every frame. The library visits only the sub-grid a
frame can update and transforms the centres axis by axis; the tests compare the two."""

from __future__ import annotations

import numpy as np

from glc_slam.evaluation.mesh import _facing_depth


def reference_tsdf(frames, world_from_cams, voxel_size, lo, shape, depth_max=5.0, trunc=None):
    """-> (tsdf, weight), both (X, Y, Z) float32, over the grid with first centre lo."""
    trunc = trunc or 4.0 * voxel_size
    axes = [(lo[a] + voxel_size * np.arange(shape[a])).astype(np.float32) for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    tsdf = np.ones(len(centres), np.float32)
    weight = np.zeros(len(centres), np.float32)
    for frame, world_from_cam in zip(frames, world_from_cams, strict=True):
        k = frame.intrinsics
        reliable = _facing_depth(frame, min_cos=0.3)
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
    return tsdf.reshape(shape), weight.reshape(shape)
