"""Depth maps of a triangle mesh from the core's z-buffer (csrc/mesh/mesh_depth.h: OpenCV
camera, pixel centres at integers, perspective-correct depth, clipping at `near`), for the
mesh depth L1 (glc_slam.evaluation.mesh_depth). CPU only; the core releases the GIL."""

from __future__ import annotations

import numpy as np
import torch

from glc_slam._ext import _core
from glc_slam.ops._tensor_arg import tensor_arg

NEAR = 0.05  # metres


def render_mesh_depth(
    vertices, faces, cam_from_world, K, width: int, height: int, near=NEAR, face_ids=False
):
    """Depth (height, width) float32 of the mesh's nearest surface (camera z, metres; 0 where
    no triangle covers a pixel centre). vertices (V, 3), faces (F, 3) integer indices,
    cam_from_world (4, 4), K (3, 3) pinhole; numpy or torch. With face_ids, (depth, ids):
    ids (height, width) int32, the face each pixel shows, -1 where none."""
    vertices = _array("vertices", vertices, np.float64, (None, 3))
    faces = _array("faces", faces, np.int64, (None, 3))
    cam_from_world = _array("cam_from_world", cam_from_world, np.float64, (4, 4))
    K = _array("K", K, np.float64, (3, 3))
    if not (np.isfinite(vertices).all() and np.isfinite(cam_from_world).all()):
        raise ValueError("vertices and cam_from_world must be finite")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"faces: a triangle refers to a vertex outside 0..{len(vertices) - 1}")
    if len(vertices) >= 2**31:
        raise ValueError(f"vertices: {len(vertices)} are more than int32 face indices reach")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    depth = torch.empty((int(height), int(width)), dtype=torch.float32)
    ids = torch.empty((int(height), int(width)), dtype=torch.int32) if face_ids else None
    arrays = (  # no copies for a mesh passed as prepared_mesh gives it
        torch.from_numpy(np.ascontiguousarray(vertices)),
        torch.from_numpy(faces if _is_int32(faces) else np.ascontiguousarray(faces, np.int32)),
        torch.from_numpy(np.ascontiguousarray(cam_from_world)),
    )
    _core.render_mesh_depth_cpu(
        *(tensor_arg(a) for a in arrays),
        (K[0, 0], K[1, 1], K[0, 2], K[1, 2]),
        float(near),
        tensor_arg(depth),
        tensor_arg(ids),
    )
    return (depth.numpy(), ids.numpy()) if face_ids else depth.numpy()


def prepared_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """(vertices float64, faces int32), contiguous: what the core reads, so that rendering one
    mesh from many views converts it once."""
    return np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int32)


def _is_int32(faces: np.ndarray) -> bool:
    return faces.dtype == np.int32 and faces.flags.c_contiguous


def _array(name: str, value, dtype, shape: tuple) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    array = np.asarray(value)
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = ", ".join("N" if s is None else str(s) for s in shape)
        raise ValueError(f"{name} must have shape ({wanted}), got {array.shape}")
    wants_integers = np.issubdtype(dtype, np.integer)
    if wants_integers and array.size and not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"{name} must hold integers, got {array.dtype}")
    if wants_integers:  # any integer type is kept (the range is checked by the caller)
        return array
    return array.astype(dtype, copy=False)
