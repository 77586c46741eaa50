"""A run's checkpoint: its size on disk, and the time to write and to read it back. Not a test.

Runs the default config (the synthetic loop) for --frames frames, then writes checkpoint.pt
(glc_slam.app.checkpoint.save_checkpoint) and reads it (load_checkpoint, which rebuilds the System,
the place recognizer's backbone from the package included) --repeats times each into a
temporary run folder; prints the size and the fastest and slowest of each, and the time
that building the place recognizer (what a read spends most on) takes alone.

    python bench/checkpoint_bench.py [--frames 30] [--repeats 3] [--device cpu] [key=value ...]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from glc_slam.app.checkpoint import Progress, load_checkpoint, save_checkpoint
from glc_slam.app.run import default_config_path, open_sequence
from glc_slam.config import SystemConfig
from glc_slam.slam.loop.descriptors import PlaceRecognizer
from glc_slam.slam.system import System


def _timed(function, repeats: int) -> tuple[list[float], object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(1000 * (time.perf_counter() - start))
    return times, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"))
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    overrides = [*args.overrides, f"data.max_frames={args.frames}", f"device={args.device}"]
    config = SystemConfig.from_yaml(default_config_path(), overrides)
    sequence = open_sequence(config)
    system = System(config)
    done = Progress()
    for i in range(len(sequence)):
        result = system.process(sequence[i])
        done.next_position = i + 1
        if not result.skipped:
            done.kept.append(i)
            done.rows.append({"frame": i, **result.timings})
    with tempfile.TemporaryDirectory(prefix="glc_checkpoint_bench_") as folder:
        saves, path = _timed(lambda: save_checkpoint(Path(folder), system, done), args.repeats)
        loads, _ = _timed(lambda: load_checkpoint(Path(folder)), args.repeats)
        size = path.stat().st_size / 2**20
    keyframes, gaussians = len(system.map.keyframes), sum(s.count for s in system.submaps)
    print(
        f"{len(sequence)} frames, {keyframes} keyframes, {gaussians} Gaussians: checkpoint "
        f"{size:.2f} MiB, written in {min(saves):.0f}-{max(saves):.0f} ms, read in "
        f"{min(loads):.0f}-{max(loads):.0f} ms ({args.repeats} each)"
    )
    # What a read spends on rebuilding the place recognizer (its backbone from the package).
    recognizer = system.loop_closer.recognizer if system.loop_closer is not None else None
    if isinstance(recognizer, PlaceRecognizer):
        builds, _ = _timed(lambda: PlaceRecognizer(device=recognizer.device), args.repeats)
        print(f"of which PlaceRecognizer(): {min(builds):.0f}-{max(builds):.0f} ms")


if __name__ == "__main__":
    main()
