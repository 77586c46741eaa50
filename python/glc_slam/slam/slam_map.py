"""SlamMap: the one owner of the map — the submaps, their keyframes, and which submap each
keyframe belongs to.

Its mutators are the only ways the map's structure and poses change:
- add_submap: a new active submap (the previous one is frozen: it leaves the compute device);
- add_keyframe: a keyframe into the active submap;
- apply_correction: a loop closure's world_after_from_world_before per keyframe — each
  keyframe takes its corrected pose and every Gaussian follows the keyframe that created it
  (the paper's Eq. 15, glc_slam.slam.loop.adjustment); COLMAP's Reconstruction.Transform, per
  keyframe.
A submap's Gaussians are appended and pruned by Submap.append / Submap.keep (seeding and the
mapping's pruning) and their parameters optimised in place by the mapping (glc_slam.slam.mapping);
everything else (tracking, the loop closer, the outputs) reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glc_slam.ops.se3 import rigidity_problem
from glc_slam.slam.gaussians import Keyframe, Submap
from glc_slam.slam.loop.adjustment import adjust_submap


@dataclass
class Correction:
    """What a loop closure changes: keyframe id -> (4, 4) world_after_from_world_before
    (T' T^-1 of its world_from_cam), for every keyframe of the pose graph."""

    world_after_from_world_before: dict


class SlamMap:
    def __init__(self):
        self.submaps: list[Submap] = []  # by id; the last one is active
        self.keyframes: dict[int, Keyframe] = {}  # id -> Keyframe, every submap's
        self.keyframe_submap: dict[int, int] = {}  # keyframe id -> submap id

    @property
    def active_submap(self) -> Submap | None:
        return self.submaps[-1] if self.submaps else None

    def submap_of(self, keyframe_id: int) -> Submap:
        return self.submaps[self.keyframe_submap[keyframe_id]]

    def add_submap(self, device) -> Submap:
        """A new active submap whose global keyframe is the next keyframe added; the previous
        active submap is frozen and moves to the CPU."""
        if self.submaps:
            self.submaps[-1].to("cpu")
        submap = Submap(len(self.submaps), len(self.keyframes), device)
        self.submaps.append(submap)
        return submap

    def add_keyframe(
        self,
        frame_index: int,
        world_from_cam: np.ndarray,  # (4, 4)
        rgb,  # (H, W, 3) on the active submap's device
        depth,  # (H, W)
        K: np.ndarray,  # (3, 3)
        tracking_information: np.ndarray | None = None,  # (6, 6) or None
    ) -> Keyframe:
        """A keyframe of the active submap (add_submap first)."""
        if not self.submaps:
            raise RuntimeError("SlamMap.add_keyframe: no submap yet (add_submap first)")
        submap = self.active_submap
        keyframe = Keyframe(len(self.keyframes), frame_index, world_from_cam, rgb, depth, K)
        keyframe.tracking_information = tracking_information
        self.keyframes[keyframe.id] = keyframe
        self.keyframe_submap[keyframe.id] = submap.id
        submap.keyframes.append(keyframe)
        return keyframe

    def apply_correction(self, correction: Correction) -> int:
        """Moves every corrected keyframe and the Gaussians it created; -> Gaussians moved."""
        changes = correction.world_after_from_world_before
        unknown = set(changes) - set(self.keyframes)
        if unknown:
            raise KeyError(f"correction for keyframes not in the map: {sorted(unknown)[:5]}")
        # All checked before any is applied: a correction refused halfway would leave the map
        # half moved. The tolerance is rigidity_problem's for measured poses, since a change
        # T' T^-1 carries the (float32-tracked) keyframe pose's own drift off SO(3).
        for k, change in changes.items():
            problem = rigidity_problem(change)
            if problem:
                raise ValueError(
                    f"correction of keyframe {k} is not a rigid transform ({problem}); "
                    "nothing was moved"
                )
        for k, change in changes.items():
            keyframe = self.keyframes[k]
            keyframe.world_from_cam = change @ keyframe.world_from_cam
        return sum(adjust_submap(submap, changes) for submap in self.submaps)
