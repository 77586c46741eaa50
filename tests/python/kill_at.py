"""Runs `glc-slam ARGS...` and SIGKILLs itself at one point of the run: a real kill (no
exception handler, no `finally`, no flush runs), placed deterministically.

    python kill_at.py POINT N -- run --out DIR ...

POINT (the N-th time it is reached in this process):
  spill_write       half-way through writing a frozen submap's spill file
  checkpoint_write  half-way through writing checkpoint.partial
  checkpoint_done   after checkpoint.pt was replaced, before its older spill files are released
  pose_graph        inside the loop closure's pose-graph solve
  after_loop        N frames after a loop's correction was applied
  evaluation        inside the evaluation, after the outputs are written
"""

from __future__ import annotations

import io
import os
import signal
import sys

import torch

from glc_slam.app import cli, run
from glc_slam.slam import system
from glc_slam.slam.loop import closer


def _die() -> None:
    sys.stdout.flush()
    os.kill(os.getpid(), signal.SIGKILL)


def _counted(n: int):
    calls = [0]

    def reached() -> bool:
        calls[0] += 1
        return calls[0] == n

    return reached


def _kill_inside_save(reached, name_matches) -> None:
    save = torch.save

    def save_then_die(obj, f, *args, **kwargs):
        if isinstance(f, (str, os.PathLike)) and name_matches(os.fspath(f)) and reached():
            buffer = io.BytesIO()
            save(obj, buffer, *args, **kwargs)
            data = buffer.getvalue()
            with open(f, "wb") as out:
                out.write(data[: len(data) // 2])
                out.flush()
                os.fsync(out.fileno())
            _die()
        return save(obj, f, *args, **kwargs)

    torch.save = save_then_die


def _kill_before(owner, name: str, reached) -> None:
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        if reached():
            _die()
        return original(*args, **kwargs)

    setattr(owner, name, wrapper)


def _kill_frames_after_loop(frames: int) -> None:
    apply_correction, process = system.System.apply_correction, system.System.process
    since = [None]  # frames processed since the first correction of this process

    def corrected(self, correction):
        out = apply_correction(self, correction)
        if since[0] is None:
            since[0] = 0
        return out

    def processed(self, frame):
        out = process(self, frame)
        if since[0] is not None:
            since[0] += 1
            if since[0] > frames:
                _die()
        return out

    system.System.apply_correction, system.System.process = corrected, processed


def main(argv: list[str]) -> int:
    point, n, separator, *args = argv
    assert separator == "--", "usage: kill_at.py POINT N -- glc-slam arguments"
    reached = _counted(int(n))
    if point == "spill_write":
        _kill_inside_save(reached, lambda p: os.path.basename(p).startswith("submap_"))
    elif point == "checkpoint_write":
        _kill_inside_save(reached, lambda p: os.path.basename(p) == "checkpoint.partial")
    elif point == "checkpoint_done":
        _kill_before(system.System, "checkpoint_written", reached)
    elif point == "pose_graph":
        _kill_before(closer.LoopCloser, "optimise_graph", reached)
    elif point == "after_loop":
        _kill_frames_after_loop(int(n))
    elif point == "evaluation":
        _kill_before(run, "_evaluate", reached)
    else:
        raise SystemExit(f"unknown kill point {point!r}")
    return cli.main(args)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
