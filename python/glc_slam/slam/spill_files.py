"""Where frozen submaps are spilled to disk, so that a checkpoint is a consistent snapshot.

A frozen submap is written to a file and freed (Submap.spill); a loop closure or a
registration reads it back, changes it, and it is spilled again. A checkpoint stores only the
file's path. If the second spill rewrote the first file in place, a run killed after it and
resumed from the checkpoint would read the changed Gaussians under the old state, and apply
the loop's correction to them a second time (frozen means off by up to 23 cm on the
synthetic loop).

So every spill writes a new version, `submap_{id:03d}_v{version:06d}.pt`, the version one
counter over the whole System; a file is never written twice. A version is deleted when it is
superseded, unless the last checkpoint refers to it (it is *pinned*); `pin()` after each
checkpoint moves the pins to the files that checkpoint refers to and deletes the versions no
longer needed. On resume, `adopt()` deletes what the checkpoint does not refer to: versions
written after it, a half-written `.partial` of a kill. Disk holds at most two versions of a
submap: the checkpoint's and the current one.
"""

from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger(__name__)

PATTERNS = ("submap_*.pt", "submap_*.partial")


class SpillFiles:
    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.version = 0  # the last version written
        self.pinned: set[str] = set()  # file names the last checkpoint refers to

    def next_path(self, submap_id: int) -> Path:
        self.version += 1
        return self.folder / f"submap_{submap_id:03d}_v{self.version:06d}.pt"

    def superseded(self, old: Path | None) -> None:
        """`old` was a submap's file before its newer version was written: deleted unless the
        last checkpoint refers to it."""
        if old is not None and old.name not in self.pinned:
            old.unlink(missing_ok=True)

    def pin(self, referenced) -> None:
        """A checkpoint referring to the files `referenced` is complete (on disk, replaced
        atomically): they are kept from now on, the ones only the previous checkpoint needed
        are deleted."""
        self.pinned = {Path(p).name for p in referenced}
        self._delete_all_but(self.pinned)

    def adopt(self, folder: Path, referenced) -> None:
        """A resumed run: its frozen submaps are in `folder` (a moved or copied run folder),
        and only `referenced` (what its checkpoint refers to) is its state; any other spill
        file there was written after that checkpoint by the run that was killed."""
        self.folder = Path(folder)
        self.pin(referenced)

    def _delete_all_but(self, keep: set[str]) -> None:
        if not self.folder.is_dir():
            return
        for pattern in PATTERNS:
            for path in self.folder.glob(pattern):
                if path.name not in keep and not path.is_symlink() and path.is_file():
                    path.unlink()
                    log.debug("spill file %s removed: no checkpoint refers to it", path)
