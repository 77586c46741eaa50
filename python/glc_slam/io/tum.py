"""TUM trajectories exactly as evo reads them: "timestamp tx ty tz qx qy qz qw" per line,
world_from_cam, quaternion xyzw, 8 columns, no trailing space."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from glc_slam.ops.se3 import quat_xyzw_from_rotation, rigid_from_quat_xyzw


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


def read_tum(path, invalid: str = "raise") -> tuple[np.ndarray, np.ndarray]:
    """Returns timestamps (N,) and world_from_cam (N, 4, 4). A line whose pose is not finite or
    whose quaternion is (near) zero raises naming the file and line, or with invalid="nan"
    (ground truth: the frame is then left out of the evaluation) warns so and gives NaN."""
    if invalid not in ("raise", "nan"):
        raise ValueError(f"invalid must be 'raise' or 'nan', got {invalid!r}")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    rows, numbers = [], []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != 8:
            raise ValueError(f"{path}:{number}: a TUM line has 8 numbers, got {len(fields)}")
        try:
            rows.append([float(v) for v in fields])
            numbers.append(number)
        except ValueError as error:
            raise ValueError(f"{path}:{number}: {error}") from error
    if not rows:
        raise ValueError(f"{path}: no poses")
    data = np.asarray(rows)
    poses = np.full((len(data), 4, 4), np.nan)
    for i, (r, number) in enumerate(zip(data, numbers, strict=True)):
        norm = float(np.linalg.norm(r[4:8]))
        problem = ""
        if not np.isfinite(r).all():
            problem = "NaN or inf"
        elif norm < 1e-6:
            problem = "a zero quaternion"
        if not problem:
            poses[i] = rigid_from_quat_xyzw(r[4:8] / norm, r[1:4])
        elif invalid == "raise":
            raise ValueError(f"{path}:{number}: the pose has {problem}")
        else:
            warnings.warn(
                f"{path}:{number}: the pose has {problem}; left out of the evaluation",
                stacklevel=2,
            )
    return data[:, 0], poses
