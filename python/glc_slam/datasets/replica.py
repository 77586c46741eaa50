"""Replica in the NICE-SLAM layout: results/frame%06d.jpg, results/depth%06d.png (uint16,
metres = value / 6553.5), traj.txt (one row-major 4x4 world_from_cam per line, OpenCV camera),
cam_params.json ({"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}) in the scene folder
or its parent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    intrinsics_entries,
    read_color,
    read_depth_png,
    warn_skip,
)
from glc_slam.frame import Frame


def looks_like(path: Path) -> bool:
    return (path / "results").is_dir() and any((path / "results").glob("depth*.png"))


class Replica(Sequence):
    def __init__(self, path, **options):
        super().__init__(path, **options)
        results = self.path / "results"
        colors = _numbered(results, "frame", (".jpg", ".png"))
        depths = _numbered(results, "depth", (".png",))
        if not depths:
            raise DatasetError(f"{results}: no depth*.png files")
        # Paired by frame number, never by sort position: one missing file must not shift
        # every later pair.
        unpaired = sorted(set(colors) ^ set(depths))
        if unpaired:
            warn_skip(
                f"{results}: {len(unpaired)} frame numbers have only a colour or only a depth "
                f"image (first {unpaired[0]}); those frames are skipped"
            )
        self.numbers = sorted(set(colors) & set(depths))
        if not self.numbers:
            raise DatasetError(f"{results}: no frame number has both frame*.jpg and depth*.png")
        self.colors = [colors[n] for n in self.numbers]
        self.depths = [depths[n] for n in self.numbers]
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
            entries = {
                key: (name, cam[name])
                for key, name in (("fx", "fx"), ("fy", "fy"), ("cx", "cx"), ("cy", "cy"))
                + (("width", "w"), ("height", "h"))
            }
        except (KeyError, TypeError, json.JSONDecodeError) as error:
            raise DatasetError(f"{params_path}: missing or bad entry {error}") from error
        entries["depth_scale"] = ("scale", cam.get("scale", 6553.5))
        self.intrinsics, self.depth_scale = intrinsics_entries(params_path, entries)
        traj = self.path / "traj.txt"
        self.poses = None
        if traj.exists():
            try:
                values = np.loadtxt(traj, dtype=np.float64, ndmin=2)
            except ValueError as error:
                raise DatasetError(f"{traj}: not rows of numbers ({error})") from None
            if values.shape[1] != 16:
                raise DatasetError(f"{traj}: expected 16 numbers per line, got {values.shape[1]}")
            if len(values) <= self.numbers[-1]:
                raise DatasetError(
                    f"{traj}: {len(values)} poses, but frame number {self.numbers[-1]} needs "
                    f"line {self.numbers[-1] + 1}"
                )
            self.poses = values.reshape(-1, 4, 4)[self.numbers]  # line k is frame k

    def _num_raw(self) -> int:
        return len(self.depths)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        return None if self.poses is None else self.poses[raw_index]

    def _load(self, raw_index: int) -> Frame:
        size = (self.intrinsics.width, self.intrinsics.height)  # cam_params.json's
        rgb = read_color(self.colors[raw_index], size)
        depth = read_depth_png(self.depths[raw_index], self.depth_scale, size=size)
        number = self.numbers[raw_index]
        return Frame(raw_index, float(number), rgb, depth, self.intrinsics, self._pose(raw_index))


def _numbered(folder: Path, prefix: str, suffixes: tuple) -> dict[int, Path]:
    """frame number -> file, for PREFIX<digits><suffix> in folder."""
    out = {}
    for path in folder.glob(f"{prefix}*"):
        digits = path.stem[len(prefix) :]
        if path.suffix.lower() in suffixes and digits.isdigit():
            out.setdefault(int(digits), path)
    return out
