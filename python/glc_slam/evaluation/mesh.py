"""Mesh reconstruction: TSDF fusion + marching cubes (Open3D, where installed), and the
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
    to_gt = cKDTree(gt_points).query(pred_points)[0]  # accuracy side
    to_pred = cKDTree(pred_points).query(gt_points)[0]  # completion side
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


def tsdf_mesh(frames, world_from_cams, voxel_size: float = 0.02, depth_max: float = 5.0):
    """Fuses RGB-D frames at the given poses into a TSDF and extracts a mesh. Returns
    (vertices (V, 3), faces (F, 3)). Needs Open3D (`pip install open3d`)."""
    try:
        import open3d as o3d
    except ImportError as error:
        raise RuntimeError(
            "TSDF meshing needs Open3D, which is not installed: pip install open3d"
        ) from error
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel_size,
        sdf_trunc=4 * voxel_size,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8,
    )
    for frame, world_from_cam in zip(frames, world_from_cams, strict=True):
        k = frame.intrinsics
        color = o3d.geometry.Image(np.ascontiguousarray((frame.rgb * 255).astype(np.uint8)))
        depth = o3d.geometry.Image(np.ascontiguousarray(frame.depth))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, depth, depth_scale=1.0, depth_trunc=depth_max, convert_rgb_to_intensity=False
        )
        intrinsic = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        volume.integrate(rgbd, intrinsic, np.linalg.inv(world_from_cam))
    mesh = volume.extract_triangle_mesh()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)
