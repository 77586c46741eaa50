"""Replica in the NICE-SLAM layout: results/frame%06d.jpg, results/depth%06d.png (uint16,
metres = value / 6553.5), traj.txt (one row-major 4x4 world_from_cam per line, OpenCV camera),
cam_params.json ({"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}) in the scene folder
or its parent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    check_same_size,
    read_color,
    read_depth_png,
)
from glc_slam.frame import Frame


def looks_like(path: Path) -> bool:
    return (path / "results").is_dir() and any((path / "results").glob("depth*.png"))


class Replica(Sequence):
    def __init__(self, path, **options):
        super().__init__(path, **options)
        results = self.path / "results"
        self.colors = sorted(results.glob("frame*.jpg")) or sorted(results.glob("frame*.png"))
        self.depths = sorted(results.glob("depth*.png"))
        if not self.depths:
            raise DatasetError(f"{results}: no depth*.png files")
        if len(self.colors) != len(self.depths):
            raise DatasetError(
                f"{results}: {len(self.colors)} colour images but {len(self.depths)} depth images"
            )
        params_path = next(
            (
                p
                for p in (self.path / "cam_params.json", self.path.parent / "cam_params.json")
                if p.exists()
            ),
            None,
        )
        if params_path is None:
            raise DatasetError(f"{self.path}: cam_params.json not found (here or in the parent)")
        try:
            cam = json.loads(params_path.read_text())["camera"]
            self.depth_scale = float(cam.get("scale", 6553.5))
            self.intrinsics = Intrinsics(
                float(cam["fx"]),
                float(cam["fy"]),
                float(cam["cx"]),
                float(cam["cy"]),
                int(cam["w"]),
                int(cam["h"]),
            )
        except (KeyError, TypeError, json.JSONDecodeError) as error:
            raise DatasetError(f"{params_path}: missing or bad entry {error}") from error
        traj = self.path / "traj.txt"
        self.poses = None
        if traj.exists():
            values = np.loadtxt(traj, dtype=np.float64, ndmin=2)
            if values.shape[1] != 16:
                raise DatasetError(f"{traj}: expected 16 numbers per line, got {values.shape[1]}")
            if len(values) < len(self.depths):
                raise DatasetError(f"{traj}: {len(values)} poses for {len(self.depths)} frames")
            self.poses = values.reshape(-1, 4, 4)

    def _num_raw(self) -> int:
        return len(self.depths)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        return None if self.poses is None else self.poses[raw_index]

    def _load(self, raw_index: int) -> Frame:
        rgb = read_color(self.colors[raw_index])
        depth = read_depth_png(self.depths[raw_index], self.depth_scale)
        check_same_size(rgb, depth, self.colors[raw_index], self.depths[raw_index])
        if rgb.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            raise DatasetError(
                f"{self.colors[raw_index]}: image is {rgb.shape[1]}x{rgb.shape[0]}, "
                f"cam_params.json says {self.intrinsics.width}x{self.intrinsics.height}"
            )
        return Frame(
            raw_index, float(raw_index), rgb, depth, self.intrinsics, self._pose(raw_index)
        )
