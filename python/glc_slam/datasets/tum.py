"""TUM RGB-D: rgb.txt / depth.txt / groundtruth.txt ("timestamp path" and "timestamp tx ty tz
qx qy qz qw" lines, '#' comments), depth = value / 5000. Colour and depth are associated by
nearest timestamp within max_dt, and each pair with the nearest ground-truth pose within
max_dt. Intrinsics and distortion by camera (freiburg1/2/3 in the folder name, or `camera`);
fr1 and fr2 images are undistorted (colour bilinear, depth nearest). `crop_edge` removes a
border after undistortion."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    Undistorter,
    read_color,
    read_depth_png,
)
from glc_slam.frame import Frame
from glc_slam.io.tum import read_tum
from glc_slam.ops.arguments import checked_int

# fx, fy, cx, cy and OpenCV distortion (k1, k2, p1, p2, k3) of the three TUM cameras.
CAMERAS = {
    "fr1": ((517.3, 516.5, 318.6, 255.3), (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "fr2": ((520.9, 521.0, 325.1, 249.7), (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "fr3": ((535.4, 539.2, 320.1, 247.6), (0.0, 0.0, 0.0, 0.0, 0.0)),
}


def looks_like(path: Path) -> bool:
    return (path / "rgb.txt").is_file() and (path / "depth.txt").is_file()


def read_list(path: Path, columns: int) -> tuple[np.ndarray, list[list[str]]]:
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    stamps, rows = [], []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        if len(fields) < columns:
            raise DatasetError(f"{path}:{number}: expected {columns} columns, got {len(fields)}")
        try:
            stamps.append(float(fields[0]))
        except ValueError as error:
            raise DatasetError(f"{path}:{number}: bad timestamp {fields[0]!r}") from error
        rows.append(fields[1:])
    return np.asarray(stamps), rows


def associate(reference: np.ndarray, other: np.ndarray, max_dt: float) -> np.ndarray:
    """For each reference stamp the index of the nearest `other` stamp, or -1 beyond max_dt."""
    if len(other) == 0:
        return np.full(len(reference), -1)
    order = np.argsort(other)
    sorted_other = other[order]
    pos = (
        np.clip(np.searchsorted(sorted_other, reference), 1, len(other) - 1)
        if len(other) > 1
        else np.zeros(len(reference), int)
    )
    left, right = sorted_other[np.maximum(pos - 1, 0)], sorted_other[pos]
    pick = np.where(
        np.abs(reference - left) <= np.abs(reference - right), np.maximum(pos - 1, 0), pos
    )
    matched = order[pick]
    return np.where(np.abs(other[matched] - reference) <= max_dt, matched, -1)


class TumRgbd(Sequence):
    def __init__(
        self, path, camera: str | None = None, max_dt: float = 0.02, crop_edge: int = 0, **options
    ):
        super().__init__(path, **options)
        if camera is None:
            match = re.search(r"freiburg([123])|fr([123])", self.path.name)
            camera = f"fr{(match.group(1) or match.group(2))}" if match else "fr1"
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {sorted(CAMERAS)}, got {camera!r}")
        (fx, fy, cx, cy), self.distortion = CAMERAS[camera]
        self.camera, self.crop_edge = camera, checked_int("crop_edge", crop_edge, 0)
        if not max_dt >= 0:
            raise ValueError(f"max_dt must be >= 0 seconds, got {max_dt}")
        rgb_stamps, rgb_rows = read_list(self.path / "rgb.txt", 2)
        depth_stamps, depth_rows = read_list(self.path / "depth.txt", 2)
        pair = associate(rgb_stamps, depth_stamps, max_dt)
        self.entries = [
            (rgb_stamps[i], rgb_rows[i][0], depth_rows[j][0]) for i, j in enumerate(pair) if j >= 0
        ]
        if not self.entries:
            raise DatasetError(f"{self.path}: no colour/depth pair within {max_dt} s")
        self.gt = None
        gt_path = self.path / "groundtruth.txt"
        if gt_path.exists():
            try:  # a NaN or zero-quaternion pose: NaN, out of the ATE, with a warning
                gt_stamps, gt_poses = read_tum(gt_path, invalid="nan")
            except ValueError as error:  # its message names the file and line
                raise DatasetError(str(error)) from None
            match = associate(np.array([e[0] for e in self.entries]), gt_stamps, max_dt)
            self.gt = [None if j < 0 else gt_poses[j] for j in match]
            if all(pose is None for pose in self.gt):  # else: "no usable frames", no reason
                frames = (self.entries[0][0], self.entries[-1][0])
                span = (
                    f"{gt_stamps.min():.3f}-{gt_stamps.max():.3f} s" if len(gt_stamps) else "none"
                )
                raise DatasetError(
                    f"{gt_path}: no pose within {max_dt} s of any frame (its timestamps "
                    f"{span}, the frames' {frames[0]:.3f}-{frames[1]:.3f} s): shifted "
                    "timestamps? frames without ground truth are skipped, so none is left"
                )
        self.native = Intrinsics(fx, fy, cx, cy, 640, 480)
        self.depth_scale = 5000.0
        self.intrinsics = self.native.cropped(self.crop_edge) if self.crop_edge else self.native
        self._undistort = Undistorter(self.native, self.distortion)

    def _num_raw(self) -> int:
        return len(self.entries)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        return None if self.gt is None else self.gt[raw_index]

    def _valid(self, raw_index: int) -> bool:
        # With ground truth present, frames outside its time range have no pose: skip them.
        return self.gt is None or self.gt[raw_index] is not None

    def _load(self, raw_index: int) -> Frame:
        stamp, rgb_name, depth_name = self.entries[raw_index]
        rgb_path, depth_path = self.path / rgb_name, self.path / depth_name
        size = (self.native.width, self.native.height)  # TUM's 640x480
        rgb, depth = read_color(rgb_path, size), read_depth_png(depth_path, 5000.0, size=size)
        rgb, depth = self._undistort(rgb, False), self._undistort(depth, True)
        if self.crop_edge:
            e = self.crop_edge
            rgb, depth = rgb[e:-e, e:-e], depth[e:-e, e:-e]
        return Frame(
            raw_index,
            float(stamp),
            np.ascontiguousarray(rgb),
            np.ascontiguousarray(depth),
            self.intrinsics,
            self._pose(raw_index),
        )
