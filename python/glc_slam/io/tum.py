"""TUM trajectories exactly as evo reads them: "timestamp tx ty tz qx qy qz qw" per line,
world_from_cam, quaternion xyzw, 8 columns, no trailing space."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glc_slam.geometry import quat_xyzw_from_rotation, rigid_from_quat_xyzw


def write_tum(path, timestamps: np.ndarray, world_from_cam: np.ndarray) -> None:
    """timestamps (N,), world_from_cam (N, 4, 4)."""
    timestamps = np.asarray(timestamps, dtype=np.float64)
    world_from_cam = np.asarray(world_from_cam, dtype=np.float64)
    if world_from_cam.ndim != 3 or world_from_cam.shape[1:] != (4, 4):
        raise ValueError(f"world_from_cam must be (N, 4, 4), got {world_from_cam.shape}")
    if len(timestamps) != len(world_from_cam):
        raise ValueError(f"{len(timestamps)} timestamps for {len(world_from_cam)} poses")
    lines = []
    for stamp, T in zip(timestamps, world_from_cam, strict=True):
        q = quat_xyzw_from_rotation(T[:3, :3])
        values = [*T[:3, 3], *q]
        lines.append(f"{stamp:.6f} " + " ".join(f"{v:.9f}" for v in values))
    Path(path).write_text("\n".join(lines) + "\n")


def read_tum(path) -> tuple[np.ndarray, np.ndarray]:
    """Returns timestamps (N,) and world_from_cam (N, 4, 4)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != 8:
            raise ValueError(f"{path}:{number}: a TUM line has 8 numbers, got {len(fields)}")
        try:
            rows.append([float(v) for v in fields])
        except ValueError as error:
            raise ValueError(f"{path}:{number}: {error}") from error
    if not rows:
        raise ValueError(f"{path}: no poses")
    data = np.asarray(rows)
    poses = np.stack([rigid_from_quat_xyzw(r[4:8], r[1:4]) for r in data])
    return data[:, 0], poses
