"""Held-out frames: the views a map is scored on that it was never fitted to.

Keyframe PSNR flatters a map (mapping optimises exactly those views). A held-out frame is a
non-keyframe — tracked, never used by mapping — rendered from its estimated pose with the
submap that tracked it. Every `every`-th non-keyframe is taken, counted from the first, so the
choice depends only on which frames became keyframes.
"""

from __future__ import annotations


def heldout_frames(frame_count: int, keyframe_frames, every: int) -> list[int]:
    """Trajectory rows (0 .. frame_count - 1) of every `every`-th non-keyframe; [] for
    every = 0. keyframe_frames: the rows of the keyframes."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise ValueError(f"every must be an integer >= 0, got {every!r}")
    if every == 0:
        return []
    keyframes = set(int(f) for f in keyframe_frames)
    others = [row for row in range(frame_count) if row not in keyframes]
    return others[::every]
