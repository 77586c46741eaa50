"""Upper bounds on the Gaussian-tile pairs of repeated renders of the same views, so that the
CUDA rasterizer bins them without its one host read-back (the core's InstanceBound,
csrc/raster/cuda/raster_cuda.h).

A mapping run renders each of its keyframes' views again and again while the Gaussians move
a little: the first render of a view counts its pairs exactly (and synchronises once), every
later one gets `margin` x that count (+ `slack`) slots and runs without a synchronisation.
All the views share one device-side overflow flag; a render whose pairs exceeded its bound is
incomplete, so whoever used the bounds reads `overflowed()` (one synchronisation) before
trusting the result, and redoes the work counted when it is True. The CPU rasterizer never
synchronises and ignores the bounds.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

import torch


class InstanceBounds:
    """The bounds of one run of renders (e.g. one mapping run), one per view key."""

    def __init__(self, device: torch.device, margin: float = 1.25, slack: int = 4096):
        if margin < 1.0:
            raise ValueError(f"margin must be >= 1, got {margin}")
        self.margin, self.slack = float(margin), int(slack)
        self.overflow = torch.zeros(1, dtype=torch.int32, device=device)  # (1,) set by the core
        self._capacity: dict[Hashable, int] = {}
        self.counted = 0  # renders that counted their pairs (one synchronisation each)
        self.bounded = 0  # renders that used a bound

    def view(self, key: Hashable) -> ViewBound:
        """The bound of the view `key` (say, a keyframe's index), for rasterize(instance_bound=)."""
        return ViewBound(self, key)

    def capacity(self, key: Hashable) -> int:
        """Slots for the next render of `key`: 0 (count exactly) until one render counted."""
        return self._capacity.get(key, 0)

    def learn(self, key: Hashable, instances: int) -> None:
        """Records a counted render's pair count as the view's bound."""
        self._capacity[key] = min(int(instances * self.margin) + self.slack, 2**31 - 1)

    def share(self, key: Hashable, from_keys) -> None:
        """Gives `key` the largest bound of `from_keys` (views rendered counted before), for
        renders that may show any of those views (a CUDA graph replayed for each of them)."""
        self._capacity[key] = max(self._capacity[k] for k in from_keys)

    def overflowed(self) -> bool:
        """True when a bounded render dropped pairs (reads the flag: a synchronisation)."""
        return self.bounded > 0 and bool(self.overflow.item())


@dataclass(frozen=True)
class ViewBound:
    bounds: InstanceBounds
    key: Hashable
