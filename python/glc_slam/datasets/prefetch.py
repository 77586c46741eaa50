"""Frames read ahead of the SLAM loop, in order, by one background thread.

Reading and decoding a 640x480 colour + depth pair costs 6-12 ms of CPU time, which is a
sixth of a frame's budget at 15 fps; a live camera delivers frames while the previous one is
processed, and so does this. Image decoding (PIL, OpenCV) and numpy release the GIL, so the
thread overlaps with tracking and mapping. Loads are pure functions of the position: results
do not depend on whether frames were read ahead.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")


def read_ahead(
    load: Callable[[int], T], positions: Iterable[int], depth: int
) -> Iterator[tuple[int, T]]:
    """Yields (position, load(position)) for each position in order. depth: loads running
    ahead of the consumer (0: each load runs when its frame is asked for). An exception in a
    load is raised where its frame is yielded; closing the iterator early cancels the loads
    not yet started."""
    if depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    if depth == 0:
        for position in positions:
            yield position, load(position)
        return
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="glc_slam_frames")
    pending = deque()
    remaining = iter(positions)
    try:
        for position in remaining:
            pending.append((position, pool.submit(load, position)))
            if len(pending) >= depth:
                break
        while pending:
            position, future = pending.popleft()
            upcoming = next(remaining, None)
            if upcoming is not None:
                pending.append((upcoming, pool.submit(load, upcoming)))
            yield position, future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
