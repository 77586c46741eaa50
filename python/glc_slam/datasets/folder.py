"""The generic folder format, for users' own data (and what `glc-slam synth` writes):

    DIR/intrinsics.json   {"fx", "fy", "cx", "cy", "width", "height", "depth_scale"}
    DIR/rgb/<name>.png|jpg  colour, 8-bit
    DIR/depth/<name>.png    uint16, metres = value / depth_scale, 0 = invalid
    DIR/poses.txt           optional, TUM format "timestamp tx ty tz qx qy qz qw", one line
                            per frame in name order (world_from_cam, quaternion xyzw)
    DIR/timestamps.txt      optional, one timestamp (seconds) per line in name order (what
                            a recording writes; poses.txt's timestamps come first)

Colour and depth files are paired by name (without extension), in sorted order."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import (
    DatasetError,
    Sequence,
    intrinsics_entries,
    read_color,
    read_depth_png,
)
from glc_slam.frame import Frame

INTRINSICS_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")


def looks_like(path: Path) -> bool:
    return (path / "intrinsics.json").is_file() and (path / "depth").is_dir()


def _read_timestamps(path: Path, count: int) -> np.ndarray:
    """timestamps.txt: one timestamp (seconds) per line, in name order, `count` of them."""
    lines = [line.strip() for line in path.read_text().splitlines() if line.strip()]
    if len(lines) != count:
        raise DatasetError(f"{path}: {len(lines)} timestamps for {count} frames")
    try:
        stamps = np.array([float(line) for line in lines])
    except ValueError as error:
        raise DatasetError(f"{path}: not a timestamp per line ({error})") from None
    if not np.isfinite(stamps).all():
        raise DatasetError(f"{path}: a timestamp is not finite")
    return stamps


class Folder(Sequence):
    def __init__(self, path, **options):
        super().__init__(path, **options)
        info_path = self.path / "intrinsics.json"
        if not info_path.is_file():
            raise DatasetError(f"{info_path}: file not found")
        try:
            info = json.loads(info_path.read_text())
        except json.JSONDecodeError as error:
            raise DatasetError(f"{info_path}: not valid JSON ({error})") from error
        missing = [k for k in INTRINSICS_KEYS if k not in info]
        if missing:
            raise DatasetError(
                f"{info_path}: missing entry {missing[0]!r} (needs {', '.join(INTRINSICS_KEYS)})"
            )
        self.intrinsics, self.depth_scale = intrinsics_entries(
            info_path, {k: (k, info[k]) for k in INTRINSICS_KEYS}
        )
        depths = {p.stem: p for p in (self.path / "depth").glob("*.png")}
        colors: dict[str, Path] = {}
        for ext in ("png", "jpg", "jpeg"):
            for p in sorted((self.path / "rgb").glob(f"*.{ext}")):
                other = colors.setdefault(p.stem, p)
                if other != p:  # which one the camera gave cannot be told
                    raise DatasetError(
                        f"{other} and {p}: two colour images for frame {p.stem}; keep one"
                    )
        if not depths:
            raise DatasetError(f"{self.path / 'depth'}: no .png depth images")
        missing_rgb = sorted(set(depths) - set(colors))
        if missing_rgb:
            raise DatasetError(f"{self.path / 'rgb'}: no colour image named {missing_rgb[0]}.*")
        missing_depth = sorted(set(colors) - set(depths))
        if missing_depth:
            raise DatasetError(
                f"{self.path / 'depth'}: no depth image {missing_depth[0]}.png for "
                f"{colors[missing_depth[0]]}"
            )
        self.names = sorted(depths)
        self.depths, self.colors = depths, colors
        self.stamps = np.arange(len(self.names), dtype=np.float64)
        stamps_path = self.path / "timestamps.txt"
        if stamps_path.is_file():
            self.stamps = _read_timestamps(stamps_path, len(self.names))
        self.poses = None
        poses_path = self.path / "poses.txt"
        if poses_path.exists():
            from glc_slam.io.tum import read_tum

            self.stamps, self.poses = read_tum(poses_path, invalid="nan")
            if len(self.poses) != len(self.names):
                raise DatasetError(
                    f"{poses_path}: {len(self.poses)} poses for {len(self.names)} frames"
                )

    def _num_raw(self) -> int:
        return len(self.names)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        return None if self.poses is None else self.poses[raw_index]

    def _load(self, raw_index: int) -> Frame:
        name = self.names[raw_index]
        size = (self.intrinsics.width, self.intrinsics.height)  # intrinsics.json's
        rgb = read_color(self.colors[name], size)
        depth = read_depth_png(self.depths[name], self.depth_scale, size=size)
        return Frame(
            raw_index,
            float(self.stamps[raw_index]),
            rgb,
            depth,
            self.intrinsics,
            self._pose(raw_index),
        )


DATASET_FILES = ("intrinsics.json", "poses.txt", "timestamps.txt", "rgb", "depth")


class FolderRecorder:
    """Writes frames into `out_dir` in this format as they come (a live camera's), from the
    values the sensor gave: 8-bit colour and depth in its units (metres = value /
    depth_scale), so that the folder reads back as the same Frames. intrinsics.json is
    written first and each frame's timestamp as it is added (timestamps.txt): a recording cut
    short is still a dataset of the frames it holds. The folder must not hold a dataset
    already (new frames mixed with old ones would be a dataset no camera saw), and none of
    its entries may be a symbolic link (a frame would land wherever it points)."""

    def __init__(self, out_dir, intrinsics: Intrinsics, depth_scale: float):
        out = Path(out_dir)
        links = [n for n in DATASET_FILES if (out / n).is_symlink()]
        if links:
            raise FileExistsError(f"{out / links[0]} is a symbolic link: write into a plain folder")
        held = [
            name
            for name in DATASET_FILES
            if (out / name).is_file() or ((out / name).is_dir() and any((out / name).iterdir()))
        ]
        if held:
            raise FileExistsError(
                f"{out} holds a dataset already ({', '.join(held)}): write into an empty folder"
            )
        (out / "rgb").mkdir(parents=True, exist_ok=True)
        (out / "depth").mkdir(parents=True, exist_ok=True)
        info = dict(
            fx=intrinsics.fx,
            fy=intrinsics.fy,
            cx=intrinsics.cx,
            cy=intrinsics.cy,
            width=intrinsics.width,
            height=intrinsics.height,
            depth_scale=depth_scale,
        )
        (out / "intrinsics.json").write_text(json.dumps(info, indent=2))
        self.out = out
        self.stamps = (out / "timestamps.txt").open("w")
        self.count = 0

    def add(self, index: int, stamp: float, rgb8: np.ndarray, depth_raw: np.ndarray) -> None:
        """rgb8 (H, W, 3) uint8, depth_raw (H, W) uint16, as frame `index` (its file name)."""
        from PIL import Image

        name = f"{index:06d}"
        Image.fromarray(np.ascontiguousarray(rgb8, dtype=np.uint8)).save(
            self.out / "rgb" / f"{name}.png"
        )
        Image.fromarray(np.ascontiguousarray(depth_raw, dtype=np.uint16)).save(
            self.out / "depth" / f"{name}.png"
        )
        self.stamps.write(f"{stamp!r}\n")
        self.stamps.flush()
        self.count += 1

    def close(self) -> None:
        self.stamps.close()


def write_folder(out_dir, frames, intrinsics: Intrinsics, depth_scale: float = 1000.0) -> Path:
    """Writes frames (an iterable of Frame) in this format (FolderRecorder), with their
    ground truth in poses.txt when every frame has one; returns the folder. Depth that is not
    finite is written as 0 (no measurement)."""
    from glc_slam.io.tum import write_tum

    recorder = FolderRecorder(out_dir, intrinsics, depth_scale)
    stamps, poses = [], []
    try:
        for frame in frames:
            rgb8 = (np.clip(frame.rgb, 0, 1) * 255 + 0.5).astype(np.uint8)
            depth = np.nan_to_num(frame.depth, nan=0.0, posinf=0.0, neginf=0.0)
            raw = np.clip(np.round(depth * depth_scale), 0, 65535).astype(np.uint16)
            recorder.add(frame.index, frame.timestamp, rgb8, raw)
            stamps.append(frame.timestamp)
            poses.append(frame.world_from_cam)
    finally:
        recorder.close()
    if poses and all(p is not None for p in poses):
        write_tum(recorder.out / "poses.txt", np.asarray(stamps), np.stack(poses))
    return recorder.out
