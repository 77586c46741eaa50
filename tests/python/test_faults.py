"""Fault injection: a `glc-slam run` with a loop closure, SIGKILLed at a spread of points
(kill_at.py: inside a spill write, at a checkpoint boundary, inside a checkpoint write,
inside the loop's pose-graph solve, frames after the loop's correction, inside the
evaluation), each time resumed with `glc-slam run --resume` until it completes, against the
same run left alone. The result must be the same run, and nothing outside the run folder may
change.

One chain of kills and resumes (each resume is killed at the next point) costs about one run
more than the uninterrupted one: each resume repeats at most checkpoint_every frames."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from glc_slam.io.ply import read_gaussians_ply
from glc_slam.io.tum import read_tum

# 60 frames of the synthetic loop at 96x72: a loop (frame 56 -> 1) is accepted during the
# run, after the checkpoint at 55 and before the one at 60; frozen submaps are spilled from
# frame 4 on.
OVERRIDES = [
    "data.width=96",
    "data.height=72",
    "data.synthetic_frames=60",
    "tracking.render.iterations=10",
    "mapping.iterations=3",
    "mapping.first_iterations=10",
    "outputs.checkpoint_every=5",
    "outputs.mesh_voxel_size=0",
    "device=cpu",
]

# Where each run of the chain is killed; the last resume runs to the end.
KILLS = [
    ("spill_write", 3),  # the 3rd spill file, half-written
    ("checkpoint_done", 2),  # the 2nd checkpoint replaced, its older spill files still there
    ("checkpoint_write", 3),  # the 3rd checkpoint half-written: the one before it is used
    ("pose_graph", 1),  # inside the first loop closure's solve
    ("after_loop", 2),  # 2 frames after the loop moved the frozen submaps
    ("evaluation", 1),  # the outputs written, the evaluation running
]

KILL_AT = Path(__file__).with_name("kill_at.py")


def _glc_slam(*args: str, kill_at: tuple[str, int] | None = None) -> int:
    """Runs the CLI in a process of its own, with one thread count for every run (CPU
    kernels are deterministic for a fixed one); -> its exit status (-9: killed)."""
    command = [sys.executable, "-m", "glc_slam.app.cli"]
    if kill_at is not None:
        command = [sys.executable, str(KILL_AT), kill_at[0], str(kill_at[1]), "--"]
    env = dict(os.environ, OMP_NUM_THREADS="2")
    done = subprocess.run([*command, *args], env=env, capture_output=True, timeout=900)
    if done.returncode not in (0, -9):
        print(done.stderr.decode(errors="replace")[-3000:])
    return done.returncode


def _snapshot(root: Path, skip: Path) -> dict:
    """path -> sha256 of every file under root outside `skip`."""
    out = {}
    for path in sorted(root.rglob("*")):
        if path.is_file() and skip not in path.parents:
            out[str(path.relative_to(root))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def _gaussian_means(run_dir: Path) -> dict:
    return {
        p.name: read_gaussians_ply(p)["means"]
        for p in sorted((run_dir / "submaps").glob("submap_*.ply"))
    }


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "run"
    assert _glc_slam("run", *OVERRIDES, "--out", str(out)) == 0
    return out


def test_a_run_killed_anywhere_resumes_to_the_uninterrupted_result(tmp_path, uninterrupted):
    user = tmp_path / "user_files"  # a user's files beside the run folder
    (user / "plots").mkdir(parents=True)
    (user / "report.md").write_text("my notes\n")
    (user / "plots" / "figure1.png").write_bytes(b"\x89PNG not really")
    out = tmp_path / "run"
    before = _snapshot(tmp_path, out)

    args = ["run", *OVERRIDES, "--out", str(out)]
    for point, n in KILLS:
        rc = _glc_slam(*args, kill_at=(point, n))
        assert rc == -9, f"the run was to be killed at {point} #{n}, it ended with rc {rc}"
        assert not (out / "traj_est.txt").exists() or point == "evaluation"
        args = ["run", "--resume", str(out)]
    assert _glc_slam("run", "--resume", str(out)) == 0

    metrics = json.loads((out / "metrics.json").read_text())
    whole = json.loads((uninterrupted / "metrics.json").read_text())
    accepted = [loop for loop in whole["loops"] if loop["accepted"] and loop["kind"] != "final"]
    assert accepted, "the uninterrupted run closed no loop during the run: the test is moot"
    assert [loop["query_frame"] for loop in metrics["loops"] if loop["accepted"]] == [
        loop["query_frame"] for loop in whole["loops"] if loop["accepted"]
    ]

    _, resumed = read_tum(out / "traj_est.txt")
    _, reference = read_tum(uninterrupted / "traj_est.txt")
    assert resumed.shape == reference.shape == (60, 4, 4)
    assert np.abs(resumed - reference).max() < 1e-6
    means, reference_means = _gaussian_means(out), _gaussian_means(uninterrupted)
    assert means.keys() == reference_means.keys()
    for name, value in means.items():
        assert value.shape == reference_means[name].shape, name
        assert np.abs(value - reference_means[name]).max() < 1e-6, name

    assert not (out / "checkpoint.pt").exists() and not (out / "frozen_submaps").exists()
    assert not list(out.rglob("*.partial"))
    assert _snapshot(tmp_path, out) == before  # nothing outside the run folder changed


def test_spill_versions_are_never_rewritten_and_the_checkpoints_are_kept(tmp_path):
    """The rule that makes a checkpoint a snapshot, on its own: a new spill of a submap is a
    new file; the version a checkpoint refers to survives later spills until the next
    checkpoint; adopt() (a resume) keeps only what the checkpoint refers to."""
    from glc_slam.slam.spill_files import SpillFiles

    files = SpillFiles(tmp_path)
    first = files.next_path(3)
    first.write_bytes(b"v1")
    files.pin([first])  # a checkpoint refers to v1
    second = files.next_path(3)
    assert second != first
    second.write_bytes(b"v2")
    files.superseded(first)
    assert first.read_bytes() == b"v1"  # pinned: the checkpoint still needs it
    third = files.next_path(3)
    third.write_bytes(b"v3")
    files.superseded(second)
    assert not second.exists()  # nobody refers to it
    (tmp_path / "submap_004_v000009.partial").write_bytes(b"half")  # a killed spill
    files.adopt(tmp_path, [first])  # resumed from that checkpoint
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.name]
    fourth = files.next_path(3)
    assert fourth.name not in (first.name, second.name, third.name)
    fourth.write_bytes(b"v4")
    files.pin([fourth])  # the next checkpoint: v1 is needed no more
    assert sorted(p.name for p in tmp_path.iterdir()) == [fourth.name]
