"""RGB-D datasets as sequences of glc_slam.Frame; `open(path)` detects the format."""

from __future__ import annotations

from pathlib import Path

from glc_slam.datasets import folder, replica, rosbag, scannet, sevenscenes, tum
from glc_slam.datasets.base import DatasetError, Sequence
from glc_slam.datasets.folder import Folder, write_folder
from glc_slam.datasets.replica import Replica
from glc_slam.datasets.rosbag import RosBag
from glc_slam.datasets.scannet import ScanNet
from glc_slam.datasets.sevenscenes import SevenScenes
from glc_slam.datasets.synthetic import Synthetic
from glc_slam.datasets.tum import TumRgbd

KINDS = {
    "replica": (Replica, replica.looks_like),
    "tum": (TumRgbd, tum.looks_like),
    "scannet": (ScanNet, scannet.looks_like),
    "7scenes": (SevenScenes, sevenscenes.looks_like),
    "folder": (Folder, folder.looks_like),
    "rosbag": (RosBag, rosbag.looks_like),
}


def detect(path) -> str:
    """The kind of dataset in `path`, from the files it holds (or the file: a ROS 1 bag)."""
    path = Path(path)
    if path.is_file() and rosbag.looks_like(path):
        return "rosbag"
    if not path.is_dir():
        raise DatasetError(f"{path}: not a folder (nor a ROS .bag file)")
    for kind, (_, looks_like) in KINDS.items():
        if looks_like(path):
            return kind
    raise DatasetError(
        f"{path}: not a known RGB-D layout (Replica results/, TUM rgb.txt+depth.txt, ScanNet "
        "color/depth/pose/intrinsic, 7-Scenes frame-*.depth.png, or the generic folder with "
        "intrinsics.json, a ROS 2 bag folder; see the README)"
    )


def open(path, kind: str | None = None, **options) -> Sequence:  # noqa: A001 (the entry point's name)
    """Opens a dataset folder as a sequence of Frames. `kind` is one of KINDS (detected when
    omitted); options: stride, max_frames, resize=(width, height), and per-kind ones
    (TUM: camera, max_dt, crop_edge; rosbag: color_topic, depth_topic, camera_info_topic,
    pose_topic, max_dt)."""
    kind = kind or detect(path)
    if kind == "synthetic":
        return Synthetic(**options)
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {sorted(KINDS) + ['synthetic']}, got {kind!r}")
    return KINDS[kind][0](path, **options)


__all__ = [
    "DatasetError",
    "Folder",
    "Replica",
    "RosBag",
    "ScanNet",
    "Sequence",
    "SevenScenes",
    "Synthetic",
    "TumRgbd",
    "detect",
    "open",
    "write_folder",
]
