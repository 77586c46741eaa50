"""Gaussian submaps: the parameters of one submap's Gaussians (model in raster_impl.h), the
keyframe that created each Gaussian, and the submap's keyframes."""

from __future__ import annotations

import os
from pathlib import Path

import torch

PARAMS = ("means", "quats_wxyz", "log_scales", "opacity_logits", "colors")
WIDTHS = {"means": 3, "quats_wxyz": 4, "log_scales": 3, "opacity_logits": 1, "colors": 3}


class Keyframe:
    """A keyframe's pose, input and intrinsics. rgb / depth live on the submap's device; while
    the submap is spilled to disk (Submap.spill) they are read back on first access."""

    def __init__(self, id, frame_index, world_from_cam, rgb, depth, K):
        self.id, self.frame_index = id, frame_index
        self.world_from_cam = world_from_cam  # (4, 4) estimated pose, updated by loop closure
        self._rgb, self._depth = rgb, depth  # (H, W, 3), (H, W)
        self.K = K  # (3, 3)
        self.owner: Submap | None = None  # the submap whose spill file holds its images
        # (6, 6) Gauss-Newton Hessian of the tracking that placed it ((v, w) order, the
        # aligner's), or None (first frame, the render tracker): its odometry edge's shape
        self.tracking_information = None

    @property
    def rgb(self) -> torch.Tensor:  # (H, W, 3)
        if self._rgb is None:
            self.owner.load()
        return self._rgb

    @rgb.setter
    def rgb(self, value: torch.Tensor) -> None:
        self._rgb = value

    @property
    def depth(self) -> torch.Tensor:  # (H, W)
        if self._depth is None:
            self.owner.load()
        return self._depth

    @depth.setter
    def depth(self, value: torch.Tensor) -> None:
        self._depth = value

    def release_images(self, owner: Submap) -> None:
        """Its images were written to its submap's spill file: freed, read back on access."""
        self.owner, self._rgb, self._depth = owner, None, None


class Submap:
    """A submap's Gaussians (name -> (N, width) float32), the keyframe that created each, and
    its keyframes. A frozen submap can be spilled to a file and is read back transparently on
    the first access to its tensors or its keyframes' images (then spill() again to free the
    memory): long runs keep host memory for the active submap only."""

    def __init__(self, id: int, global_keyframe_id: int, device):
        self.id, self.global_keyframe_id = id, global_keyframe_id
        self.device = torch.device(device)
        self._tensors = {k: torch.zeros(0, w, device=self.device) for k, w in WIDTHS.items()}
        self._keyframe_ids = torch.zeros(0, dtype=torch.int64, device=self.device)
        self.keyframes: list[Keyframe] = []  # in insertion order
        self.spill_path: Path | None = None
        self._spilled_count = 0

    # --- storage ---------------------------------------------------------------------------
    @property
    def loaded(self) -> bool:
        return self._tensors is not None

    @property
    def tensors(self) -> dict:
        if self._tensors is None:
            self.load()
        return self._tensors

    @tensors.setter
    def tensors(self, value: dict) -> None:
        self._tensors = value

    @property
    def keyframe_ids(self) -> torch.Tensor:  # (N,) int64: the keyframe that created each
        if self._tensors is None:
            self.load()
        return self._keyframe_ids

    @keyframe_ids.setter
    def keyframe_ids(self, value: torch.Tensor) -> None:
        self._keyframe_ids = value

    def spill(self, path) -> None:
        """Writes Gaussians and keyframe images to `path` (atomically) and frees them."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        images = {kf.id: (kf.rgb.cpu(), kf.depth.cpu()) for kf in self.keyframes}
        state = {
            "tensors": {k: v.detach().cpu() for k, v in self.tensors.items()},
            "keyframe_ids": self.keyframe_ids.cpu(),
            "images": images,
        }
        partial = path.with_suffix(".partial")
        torch.save(state, partial)
        os.replace(partial, path)
        self._spilled_count = self.count
        self.spill_path = path
        self._tensors = self._keyframe_ids = None
        for kf in self.keyframes:
            kf.release_images(self)

    def load(self) -> None:
        if self._tensors is not None:
            return
        if self.spill_path is None:
            raise RuntimeError(f"submap {self.id} has no tensors and was never spilled")
        state = torch.load(self.spill_path, weights_only=True)
        self._tensors = {k: v.to(self.device) for k, v in state["tensors"].items()}
        self._keyframe_ids = state["keyframe_ids"].to(self.device)
        for kf in self.keyframes:
            rgb, depth = state["images"][kf.id]
            kf.rgb, kf.depth = rgb.to(self.device), depth.to(self.device)

    # --- Gaussians -------------------------------------------------------------------------
    @property
    def count(self) -> int:
        if self._tensors is None:
            return self._spilled_count
        return int(self._tensors["means"].shape[0])

    def append(self, new: dict, keyframe_id: int) -> None:
        n = new["means"].shape[0]
        for k in PARAMS:
            value = new[k].to(device=self.device, dtype=torch.float32)
            if value.shape != (n, WIDTHS[k]):
                raise ValueError(f"{k} must be ({n}, {WIDTHS[k]}), got {tuple(value.shape)}")
            self.tensors[k] = torch.cat([self.tensors[k].detach(), value])
        ids = torch.full((n,), keyframe_id, dtype=torch.int64, device=self.device)
        self.keyframe_ids = torch.cat([self.keyframe_ids, ids])

    def set_parameters(self, params: dict) -> None:
        """Replaces some or all of the Gaussians' parameters (name -> (N, width), N unchanged):
        the mapping's optimised values, a loop correction's moved means and rotations."""
        n = self.count
        for k, value in params.items():
            if k not in WIDTHS:
                raise KeyError(f"set_parameters: unknown parameter {k!r} (one of {PARAMS})")
            if tuple(value.shape) != (n, WIDTHS[k]):
                raise ValueError(f"{k} must be ({n}, {WIDTHS[k]}), got {tuple(value.shape)}")
        for k, value in params.items():
            self.tensors[k] = value.detach().to(device=self.device, dtype=torch.float32)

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
