"""ScanNet (SensReader export): color/<i>.jpg, depth/<i>.png (uint16 mm), pose/<i>.txt (4x4
world_from_cam; some are inf/nan — those frames are skipped with a warning),
intrinsic/intrinsic_depth.txt (4x4). Colour is resized to the depth resolution."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    intrinsics_from_K,
    read_color,
    read_depth_png,
    read_matrix,
    warn_skip,
)
from glc_slam.frame import Frame


def looks_like(path: Path) -> bool:
    return all((path / sub).is_dir() for sub in ("color", "depth", "pose", "intrinsic"))


def _numbered(folder: Path, pattern: str) -> dict[int, Path]:
    files = {}
    for p in folder.glob(pattern):
        if p.stem.isdigit():
            files[int(p.stem)] = p
    return files


class ScanNet(Sequence):
    depth_scale = 1000.0  # millimetres

    def __init__(self, path, **options):
        super().__init__(path, **options)
        depths = _numbered(self.path / "depth", "*.png")
        colors = _numbered(self.path / "color", "*.jpg") or _numbered(self.path / "color", "*.png")
        if not depths:
            raise DatasetError(f"{self.path / 'depth'}: no numbered .png files")
        missing = sorted(set(depths) - set(colors))
        if missing:
            raise DatasetError(f"{self.path / 'color'}: no colour image for frame {missing[0]}")
        self.numbers = sorted(depths)
        self.depths, self.colors = depths, colors
        K_path = self.path / "intrinsic" / "intrinsic_depth.txt"
        K = read_matrix(K_path, (4, 4))
        first = read_depth_png(depths[self.numbers[0]], self.depth_scale)
        self.intrinsics = intrinsics_from_K(K_path, K, first.shape[1], first.shape[0])
        self._poses: dict[int, np.ndarray | None] = {}

    def _num_raw(self) -> int:
        return len(self.numbers)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        number = self.numbers[raw_index]
        if number not in self._poses:
            pose = read_matrix(self.path / "pose" / f"{number}.txt", (4, 4))
            self._poses[number] = pose if np.isfinite(pose).all() else None
        return self._poses[number]

    def _valid(self, raw_index: int) -> bool:
        if self._pose(raw_index) is None:
            warn_skip(
                f"{self.path / 'pose'}/{self.numbers[raw_index]}.txt: pose has inf/nan, "
                "frame skipped"
            )
            return False
        return True

    def _load(self, raw_index: int) -> Frame:
        import cv2

        number = self.numbers[raw_index]
        depth = read_depth_png(self.depths[number], self.depth_scale)
        if depth.shape != (self.intrinsics.height, self.intrinsics.width):
            raise DatasetError(f"{self.depths[number]}: depth size differs from the first frame's")
        rgb = read_color(self.colors[number])
        if rgb.shape[:2] != depth.shape:
            rgb = cv2.resize(rgb, (depth.shape[1], depth.shape[0]), interpolation=cv2.INTER_AREA)
        return Frame(raw_index, float(number), rgb, depth, self.intrinsics, self._pose(raw_index))
