"""Mesh reconstruction: TSDF fusion + marching cubes (scikit-image), and the
metrics of the peers: accuracy, completion (metres, mean nearest-neighbour distances),
precision, recall and F1 at a threshold (1 cm by default), on points sampled uniformly from
both meshes' surfaces."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from glc_slam.io.mesh import sample_surface

# The largest block of voxels fused at once (its temporaries take ~40 bytes a voxel).
_SLAB_VOXELS = 4_000_000


def mesh_metrics(
    pred_vertices,
    pred_faces,
    gt_vertices,
    gt_faces,
    threshold: float = 0.01,
    samples: int = 200_000,
    seed: int = 0,
) -> dict:
    surfaces = []
    for name, vertices, faces, mesh_seed in (
        ("reconstructed", pred_vertices, pred_faces, seed),
        ("ground-truth", gt_vertices, gt_faces, seed + 1),
    ):
        try:
            surfaces.append(sample_surface(vertices, faces, samples, mesh_seed))
        except ValueError as error:
            raise ValueError(f"{name} mesh: {error}") from error
    return point_metrics(*surfaces, threshold)


def point_metrics(pred_points: np.ndarray, gt_points: np.ndarray, threshold: float = 0.01) -> dict:
    # Sliding-midpoint trees (balanced_tree=False): with the default median split, querying
    # points far from a compact set (a partial reconstruction against a whole room) took
    # 45 s for 200k points instead of 0.5 s; the distances are exact either way.
    def tree(points):
        return cKDTree(points, balanced_tree=False, compact_nodes=False)

    for name, points in (("pred_points", pred_points), ("gt_points", gt_points)):
        if np.ndim(points) != 2 or np.shape(points)[1] != 3 or len(points) == 0:
            raise ValueError(f"{name} must be (N >= 1, 3) points, got shape {np.shape(points)}")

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


def tsdf_volume(
    frames,
    world_from_cams,
    voxel_size: float = 0.02,
    depth_max: float = 5.0,
    truncation: float | None = None,
    bounds=None,
):
    """Fuses depth frames at the given poses into a truncated signed distance field: per voxel
    the weighted running average of the projective SDF / truncation, clipped to 1 in front of
    the surface, as in KinectFusion (one unit of weight per frame that updates the voxel).

    frames: Frames (depth in metres, 0 = invalid); world_from_cams: (N, 4, 4). The grid
    covers `bounds` ((3,) min, (3,) max in metres) or the back-projected points' bounding
    box. Returns (tsdf (X, Y, Z) float32, 1 where never updated; weight (X, Y, Z) float32;
    the first voxel's centre (3,) in the world frame)."""
    frames, poses = list(frames), np.asarray(world_from_cams, dtype=np.float64)
    if len(frames) == 0 or len(frames) != len(poses):
        raise ValueError(f"need one pose per frame, got {len(frames)} frames, {len(poses)} poses")
    if poses.shape[1:] != (4, 4) or not np.isfinite(poses).all():
        raise ValueError("world_from_cams must be (N, 4, 4) and finite")
    for name, value in (("voxel_size", voxel_size), ("depth_max", depth_max)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of metres, got {value}")
    if truncation is not None and not (np.isfinite(truncation) and truncation > 0):
        raise ValueError(f"truncation must be a positive number of metres, got {truncation}")
    trunc = truncation or 4.0 * voxel_size
    if bounds is None:
        points = np.concatenate(
            [
                f.points_cam()[::50] @ T[:3, :3].T + T[:3, 3]
                for f, T in zip(frames, poses, strict=True)
            ]
        )
        if len(points) == 0:
            raise ValueError("no frame has valid depth: there is nothing to fuse")
        lo, hi = points.min(0) - 2 * trunc, points.max(0) + 2 * trunc
    else:
        lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    shape = np.ceil((hi - lo) / voxel_size).astype(int) + 1
    if np.prod(shape) > 200_000_000:
        raise ValueError(f"TSDF grid of {shape.tolist()} voxels is too large; raise voxel_size")
    axes = [(lo[a] + voxel_size * np.arange(shape[a])).astype(np.float32) for a in range(3)]
    tsdf = np.ones(tuple(shape), np.float32)
    weight = np.zeros(tuple(shape), np.float32)
    for frame, world_from_cam in zip(frames, poses, strict=True):
        _integrate(tsdf, weight, axes, voxel_size, frame, world_from_cam, trunc, depth_max)
    return tsdf, weight, lo


def tsdf_mesh(
    frames,
    world_from_cams,
    voxel_size: float = 0.02,
    depth_max: float = 5.0,
    truncation: float | None = None,
    bounds=None,
):
    """The mesh of tsdf_volume(...) (same arguments): surface_of_volume. Returns vertices
    (V, 3) and faces (F, 3) in the world frame.

    Open3D's ScalableTSDFVolume was the first choice, but its 0.20 wheel returns empty
    meshes on Debian 12 even for a single fronto-parallel plane (so does the tensor
    VoxelBlockGrid), so the fusion is written here."""
    tsdf, weight, lo = tsdf_volume(
        frames, world_from_cams, voxel_size, depth_max, truncation, bounds
    )
    return surface_of_volume(tsdf, weight, voxel_size, lo)


def surface_of_volume(tsdf, weight, voxel_size: float, lo):
    """The zero level set of a tsdf_volume by marching cubes (scikit-image), without the faces
    that touch never-observed voxels. -> vertices (V, 3) in the world frame, faces (F, 3)."""
    from skimage.measure import marching_cubes

    shape = np.array(tsdf.shape)
    volume = np.where(weight > 0, tsdf, 1.0)
    if volume.min() >= 0 or volume.max() <= 0:
        raise ValueError("the fused volume has no surface (no zero crossing)")
    vertices, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(voxel_size,) * 3)
    # Keep only faces whose vertices lie on edges between two observed voxels: unobserved
    # voxels hold the default +1, which would close every surface with a spurious one
    # behind it (at the truncation distance).
    observed = weight > 0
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


def _integrate(
    tsdf, weight, axes, voxel_size: float, frame, world_from_cam, trunc: float, depth_max: float
) -> None:
    """Fuses one frame into the (X, Y, Z) grids tsdf and weight (in place; voxel centres at
    axes[0][i], axes[1][j], axes[2][k]). A voxel is updated only if it projects to a pixel with
    depth d in (0, depth_max] and lies in front of d + trunc, i.e. inside the cone of that
    pixel between the camera and d + trunc; so only the sub-grid in the bounding box of the
    camera centre and the pixels back-projected to d + trunc (widened by half a pixel's cone
    and a voxel) is visited, and its centres are transformed axis by axis instead of being
    stored: a frame that sees a third of the room costs about a third of the grid."""
    k = frame.intrinsics
    reliable = _facing_depth(frame, min_cos=0.3)  # grazing views give wrong SDF signs
    usable = (reliable > 0) & (reliable <= depth_max)
    if not usable.any():
        return
    v, u = np.nonzero(usable)
    far = reliable[v, u].astype(np.float64) + trunc
    rays = np.stack([(u - k.cx) / k.fx * far, (v - k.cy) / k.fy * far, far], -1)
    world_from_cam = np.asarray(world_from_cam, np.float64)
    ends = rays @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]
    ends = np.vstack([ends, world_from_cam[:3, 3]])
    margin = 0.71 * float(far.max()) / min(k.fx, k.fy) + voxel_size
    box_lo, box_hi = ends.min(0) - margin, ends.max(0) + margin
    ranges = []
    for a in range(3):
        first = int(np.searchsorted(axes[a], box_lo[a], side="left"))
        last = int(np.searchsorted(axes[a], box_hi[a], side="right"))
        if first >= last:
            return
        ranges.append(slice(first, last))
    cam_from_world = np.linalg.inv(world_from_cam).astype(np.float32)
    y, z = axes[1][ranges[1]], axes[2][ranges[2]]
    # Slabs along x of at most _SLAB_VOXELS voxels bound the temporaries when a frame sees the
    # whole grid.
    step = max(1, _SLAB_VOXELS // (len(y) * len(z)))
    for first in range(ranges[0].start, ranges[0].stop, step):
        slab = (slice(first, min(first + step, ranges[0].stop)), ranges[1], ranges[2])
        _integrate_block(
            tsdf[slab],
            weight[slab],
            (axes[0][slab[0]], y, z),
            reliable,
            k,
            cam_from_world,
            trunc,
            depth_max,
        )


def _integrate_block(tsdf, weight, axes, reliable, k, cam_from_world, trunc, depth_max) -> None:
    """_integrate on one block of the grid: tsdf and weight are views of it (written in place),
    axes its voxel centres' coordinates along x, y and z."""
    x, y, z = axes
    rotation, translation = cam_from_world[:3, :3], cam_from_world[:3, 3]
    p = [
        rotation[r, 0] * x[:, None, None]
        + rotation[r, 1] * y[None, :, None]
        + rotation[r, 2] * z[None, None, :]
        + translation[r]
        for r in range(3)
    ]
    depth_z = p[2]
    in_front = depth_z > 1e-3
    safe_z = np.where(in_front, depth_z, 1)
    u = np.round(k.fx * p[0] / safe_z + k.cx).astype(np.int64)
    v = np.round(k.fy * p[1] / safe_z + k.cy).astype(np.int64)
    inside = in_front & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
    depth = np.zeros_like(depth_z)
    depth[inside] = reliable[v[inside], u[inside]]
    sdf = depth - depth_z
    update = inside & (depth > 0) & (depth <= depth_max) & (sdf > -trunc)
    value = np.minimum(sdf[update] / trunc, 1.0)
    w = weight[update]
    tsdf[update] = (tsdf[update] * w + value) / (w + 1)
    weight[update] = w + 1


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
