"""Microsoft 7-Scenes: frame-XXXXXX.color.{png,jpg}, frame-XXXXXX.depth.png (uint16 mm, 0 and
65535 = no measurement), frame-XXXXXX.pose.txt (4x4 world_from_cam), camera-intrinsics.txt
(3x3 K; the official release documents fx = fy = 585, cx = 320, cy = 240 when it is absent)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    intrinsics_from_K,
    read_color,
    read_depth_png,
    read_matrix,
)
from glc_slam.frame import Frame

_FRAME = re.compile(r"frame-(\d+)\.depth\.png$")


def looks_like(path: Path) -> bool:
    return any(path.glob("frame-*.depth.png")) or any(path.glob("seq-*/frame-*.depth.png"))


class SevenScenes(Sequence):
    depth_scale = 1000.0  # millimetres (65535: no measurement)

    def __init__(self, path, **options):
        super().__init__(path, **options)
        folder = self.path
        if not any(folder.glob("frame-*.depth.png")) and any(folder.glob("seq-*")):
            folder = sorted(folder.glob("seq-*"))[0]  # a scene folder: its first sequence
        self.folder = folder
        self.stems = sorted(
            (int(m.group(1)), p.name[: -len(".depth.png")])
            for p in folder.glob("frame-*.depth.png")
            if (m := _FRAME.search(p.name))
        )
        if not self.stems:
            raise DatasetError(f"{folder}: no frame-XXXXXX.depth.png files")
        K_path = next(
            (
                p
                for p in (folder / "camera-intrinsics.txt", folder.parent / "camera-intrinsics.txt")
                if p.exists()
            ),
            None,
        )
        K = (
            read_matrix(K_path, (3, 3))
            if K_path
            else np.array([[585, 0, 320], [0, 585, 240], [0, 0, 1]])
        )
        first_depth = read_depth_png(folder / f"{self.stems[0][1]}.depth.png", self.depth_scale)
        self.intrinsics = intrinsics_from_K(
            K_path or "the 7-Scenes default", K, first_depth.shape[1], first_depth.shape[0]
        )

    def _num_raw(self) -> int:
        return len(self.stems)

    def _color_path(self, stem: str) -> Path:
        for ext in ("png", "jpg"):
            path = self.folder / f"{stem}.color.{ext}"
            if path.exists():
                return path
        raise DatasetError(f"{self.folder / stem}.color.png (or .jpg): file not found")

    def _pose(self, raw_index: int) -> np.ndarray | None:
        path = self.folder / f"{self.stems[raw_index][1]}.pose.txt"
        return read_matrix(path, (4, 4)) if path.exists() else None

    def _load(self, raw_index: int) -> Frame:
        number, stem = self.stems[raw_index]
        color_path, depth_path = self._color_path(stem), self.folder / f"{stem}.depth.png"
        size = (self.intrinsics.width, self.intrinsics.height)  # the first frame's
        rgb = read_color(color_path, size)
        depth = read_depth_png(depth_path, self.depth_scale, invalid_values=(0, 65535), size=size)
        return Frame(raw_index, float(number), rgb, depth, self.intrinsics, self._pose(raw_index))
