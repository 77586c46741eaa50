"""Gaussian submaps: the parameters of one submap's Gaussians (model in raster_impl.h), the
keyframe that created each Gaussian, and the submap's keyframes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

PARAMS = ("means", "quats_wxyz", "log_scales", "opacity_logits", "colors")
WIDTHS = {"means": 3, "quats_wxyz": 4, "log_scales": 3, "opacity_logits": 1, "colors": 3}


@dataclass
class Keyframe:
    id: int
    frame_index: int
    world_from_cam: np.ndarray  # (4, 4) estimated pose, updated by loop closure
    rgb: torch.Tensor  # (H, W, 3) on the submap's device
    depth: torch.Tensor  # (H, W)
    K: np.ndarray  # (3, 3)


@dataclass
class Submap:
    id: int
    global_keyframe_id: int
    device: torch.device
    tensors: dict = field(default_factory=dict)  # name -> (N, width) float32
    keyframe_ids: torch.Tensor | None = None  # (N,) int64: the keyframe that created each
    keyframes: list = field(default_factory=list)  # Keyframe, in insertion order

    def __post_init__(self):
        if not self.tensors:
            self.tensors = {k: torch.zeros(0, w, device=self.device) for k, w in WIDTHS.items()}
            self.keyframe_ids = torch.zeros(0, dtype=torch.int64, device=self.device)

    @property
    def count(self) -> int:
        return int(self.tensors["means"].shape[0])

    def append(self, new: dict, keyframe_id: int) -> None:
        n = new["means"].shape[0]
        for k in PARAMS:
            value = new[k].to(device=self.device, dtype=torch.float32)
            if value.shape != (n, WIDTHS[k]):
                raise ValueError(f"{k} must be ({n}, {WIDTHS[k]}), got {tuple(value.shape)}")
            self.tensors[k] = torch.cat([self.tensors[k].detach(), value])
        ids = torch.full((n,), keyframe_id, dtype=torch.int64, device=self.device)
        self.keyframe_ids = torch.cat([self.keyframe_ids, ids])

    def keep(self, mask: torch.Tensor) -> None:
        for k in PARAMS:
            self.tensors[k] = self.tensors[k].detach()[mask]
        self.keyframe_ids = self.keyframe_ids[mask]

    def to(self, device) -> Submap:
        self.device = torch.device(device)
        self.tensors = {k: v.detach().to(device) for k, v in self.tensors.items()}
        self.keyframe_ids = self.keyframe_ids.to(device)
        for kf in self.keyframes:
            kf.rgb, kf.depth = kf.rgb.to(device), kf.depth.to(device)
        return self

    def render_args(self) -> dict:
        return {k: self.tensors[k] for k in PARAMS}
