"""Checkpoint and resume: a `glc-slam run` process killed (SIGKILL) after a checkpoint, then
`glc-slam run --resume`, against the same run left alone."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from glc_slam.app import cli
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from glc_slam.io.tum import read_tum
from pickle_scan import pickled_globals

OVERRIDES = [
    "data.max_frames=12",
    "data.width=64",
    "data.height=48",
    "tracking.render.iterations=10",
    "mapping.iterations=3",
    "mapping.first_iterations=10",
    "outputs.checkpoint_every=3",
    "outputs.mesh_voxel_size=0",
    "device=cpu",
]


def _kill_after_first_checkpoint(out_dir) -> int:
    """Starts the CLI run, SIGKILLs it once a checkpoint exists; -> frames checkpointed."""
    checkpoint = out_dir / "checkpoint.pt"
    env = dict(os.environ, OMP_NUM_THREADS=str(torch.get_num_threads()))
    process = subprocess.Popen(
        [sys.executable, "-m", "glc_slam.app.cli", "run", *OVERRIDES, "--out", str(out_dir)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 600
    try:
        while not checkpoint.exists():
            if process.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the run ended (rc {process.returncode}) before any checkpoint")
            time.sleep(0.05)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    from glc_slam.app.checkpoint import load_checkpoint

    return load_checkpoint(out_dir)[1].next_position


def test_a_killed_run_resumes_to_the_result_of_an_uninterrupted_one(tmp_path):
    """Tolerance: 1e-6 m and 1e-6 rad per pose, i.e. the same result. The checkpoint holds the
    whole System (map, keyframes, optimiser labels, the tracker's loss history, the random
    generator, the loop closer's database and pose graph), and on the CPU every kernel is
    deterministic for a fixed thread count, so nothing but float printing may differ; any
    state the checkpoint missed would show as millimetres or more."""
    done = _kill_after_first_checkpoint(tmp_path / "killed")
    assert 3 <= done < 12
    assert not (tmp_path / "killed" / "metrics.json").exists()  # it really died mid-run
    assert cli.main(["run", "--resume", str(tmp_path / "killed")]) == 0

    config = SystemConfig.from_yaml(default_config_path(), OVERRIDES)
    reference = run(config, tmp_path / "whole", progress=None)

    _, resumed = read_tum(tmp_path / "killed" / "traj_est.txt")
    _, whole = read_tum(tmp_path / "whole" / "traj_est.txt")
    assert resumed.shape == whole.shape == (12, 4, 4)
    translation = np.abs(resumed[:, :3, 3] - whole[:, :3, 3]).max()
    rotation = np.abs(resumed[:, :3, :3] - whole[:, :3, :3]).max()
    print(f"resumed after {done} frames: max difference {translation:.2e} m, {rotation:.2e}")
    assert translation < 1e-6 and rotation < 1e-6
    metrics = json.loads((tmp_path / "killed" / "metrics.json").read_text())
    assert metrics["frames"] == 12 and metrics["gaussians"] == reference["gaussians"]
    assert not (tmp_path / "killed" / "checkpoint.pt").exists()


def test_resume_without_a_checkpoint_names_the_file(tmp_path):
    config = SystemConfig.from_yaml(default_config_path(), OVERRIDES)
    config.write(tmp_path / "config.yaml")
    with pytest.raises(FileNotFoundError, match="checkpoint.pt: no checkpoint"):
        run(config, tmp_path, progress=None, resume=True)


class _Payload:
    """Unpickling this runs code (writes a marker file): what a crafted checkpoint does."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


def test_a_crafted_or_damaged_checkpoint_is_refused_without_running_code(tmp_path):
    from glc_slam.app.checkpoint import load_checkpoint

    marker = tmp_path / "ran.txt"
    (tmp_path / "evil").mkdir()
    torch.save({"system": _Payload(marker), "progress": None}, tmp_path / "evil" / "checkpoint.pt")
    with pytest.raises(ValueError, match="checkpoint.pt: not a glc_slam checkpoint"):
        load_checkpoint(tmp_path / "evil")
    assert not marker.exists()
    (tmp_path / "cut").mkdir()
    data = (tmp_path / "evil" / "checkpoint.pt").read_bytes()
    (tmp_path / "cut" / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a glc_slam checkpoint"):
        load_checkpoint(tmp_path / "cut")


def test_a_checkpoint_holds_plain_data_only(tmp_path):
    """No glc_slam object is pickled into it (glc_slam.io.plain_state): its pickle names only
    torch's and collections' globals, which torch.load(weights_only=True) admits with nothing
    added; the place recognizer's backbone, the package's own weights, is not repeated in it."""
    from glc_slam.app.checkpoint import load_checkpoint

    folder = _checkpointed(tmp_path)
    path = folder / "checkpoint.pt"
    names = pickled_globals(path.read_bytes())
    assert names and all(n.startswith(("torch.", "collections.")) for n in names), names
    assert path.stat().st_size < 4e6, path.stat().st_size  # 20 MB with the backbone in it
    system, progress = load_checkpoint(folder)
    assert progress.next_position == 6 and system.loop_closer.recognizer.vlad.initialised


def _checkpointed(tmp_path, name="first", *extra):
    """A run stopped after its checkpoint at frame 6 (what a kill leaves)."""
    config = SystemConfig.from_yaml(default_config_path(), [*OVERRIDES, *extra])
    run(config, tmp_path / name, progress=None, stop_after=6)
    assert (tmp_path / name / "checkpoint.pt").is_file()
    return tmp_path / name


def test_a_copied_run_folder_resumes_into_itself_and_leaves_the_original_alone(tmp_path):
    import shutil

    original = _checkpointed(
        tmp_path, "first", "submaps.offload=true", "submaps.translation_threshold=0.05"
    )
    before = {p: p.stat().st_mtime_ns for p in original.rglob("*")}
    copy = tmp_path / "moved" / "copy"
    shutil.copytree(original, copy)
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    cwd = os.getcwd()
    try:
        os.chdir(elsewhere)  # resume from another working directory
        assert cli.main(["run", "--resume", str(copy)]) == 0
    finally:
        os.chdir(cwd)
    assert json.loads((copy / "metrics.json").read_text())["frames"] == 12
    assert {p: p.stat().st_mtime_ns for p in original.rglob("*")} == before  # untouched


@pytest.mark.cuda
def test_a_cuda_runs_checkpoint_is_plain_data_and_resumes_on_the_gpu(tmp_path):
    """The same plain data with the tensors on the GPU: read back there, and the run resumes."""
    from glc_slam.app.checkpoint import load_checkpoint

    folder = _checkpointed(tmp_path, "gpu", "device=cuda")
    names = pickled_globals((folder / "checkpoint.pt").read_bytes())
    assert all(n.startswith(("torch.", "collections.")) for n in names), names
    system, progress = load_checkpoint(folder)
    assert system.device.type == "cuda" and progress.next_position == 6
    assert all(t.is_cuda for t in system.active_submap.render_args().values())
    assert system.loop_closer.recognizer.vlad.centres.is_cuda
    assert cli.main(["run", "--resume", str(folder)]) == 0
    assert json.loads((folder / "metrics.json").read_text())["frames"] == 12


def test_resume_refuses_an_edited_config_naming_the_key(tmp_path):
    folder = _checkpointed(tmp_path)
    path = folder / "config.yaml"
    path.write_text(path.read_text().replace("iterations: 3", "iterations: 4", 1))
    assert cli.main(["run", "--resume", str(folder)]) == 1
    config = SystemConfig.from_yaml(path)
    with pytest.raises(ValueError, match=r"differs .*mapping.iterations: 3 -> 4"):
        run(config, folder, progress=None, resume=True)


def test_a_checkpoint_of_another_format_is_refused(tmp_path):
    from glc_slam.app.checkpoint import load_checkpoint

    folder = _checkpointed(tmp_path)
    state = torch.load(folder / "checkpoint.pt", weights_only=True)
    state["format"] = 1
    torch.save(state, folder / "checkpoint.pt")
    with pytest.raises(ValueError, match="checkpoint format 1 .* start the run again"):
        load_checkpoint(folder)


@pytest.fixture(scope="module")
def checkpointed_once(tmp_path_factory):
    return _checkpointed(
        tmp_path_factory.mktemp("base"),
        "first",
        "submaps.offload=true",
        "submaps.translation_threshold=0.05",  # a few submaps: frozen ones are spilled
    )


def _records_int(system, progress):
    system.records = 5


def _tracker_string(system, progress):
    system.tracker = "x"


def _negative_position(system, progress):
    progress.next_position = -3


def _kept_out_of_range(system, progress):
    progress.kept[0] = 999


def _unknown_last_keyframe(system, progress):
    system.last_keyframe = 77


def _rows_short(system, progress):
    progress.rows.pop()


def _position_past_the_sequence(system, progress):
    progress.next_position = 40


@pytest.mark.parametrize(
    "damage,match",
    [
        (_records_int, r"system.records must be a list, got 5"),
        (_tracker_string, r"system.tracker must be a Tracker, got 'x'"),
        (_negative_position, r"progress.next_position must be an integer >= 0, got -3"),
        (_kept_out_of_range, r"progress.kept\[0\] must be in \[0, 6\), got 999"),
        (_unknown_last_keyframe, r"system.last_keyframe must be a keyframe id, got 77"),
        (_rows_short, r"progress.rows must be one per kept frame \(6\), got 5"),
        (
            _position_past_the_sequence,
            r"progress.next_position is 40, but the sequence has 12 frames now",
        ),
    ],
    ids=lambda v: getattr(v, "__name__", "")[1:],
)
def test_every_checkpoint_field_is_checked_on_resume_naming_the_field(
    tmp_path, checkpointed_once, damage, match
):
    """A checkpoint of plain data whose fields are of the wrong type, out of range or at odds
    with one another (hand-edited, or written by other code) is refused on resume naming the
    file and the field; these were a TypeError, an AttributeError or an IndexError deep in
    the pipeline, or (a negative position) a run that silently repeated frames."""
    import shutil

    from glc_slam.app.checkpoint import load_checkpoint, save_checkpoint

    folder = tmp_path / "damaged"
    shutil.copytree(checkpointed_once, folder)
    system, progress = load_checkpoint(folder)
    damage(system, progress)
    save_checkpoint(folder, system, progress)
    config = SystemConfig.from_yaml(folder / "config.yaml")
    with pytest.raises(ValueError, match=rf"checkpoint.pt: a damaged glc_slam checkpoint: {match}"):
        run(config, folder, progress=None, resume=True)


def test_a_frozen_submap_file_gone_is_named_on_resume(tmp_path, checkpointed_once):
    import shutil

    folder = tmp_path / "lost"
    shutil.copytree(checkpointed_once, folder)
    spilled = sorted((folder / "frozen_submaps").glob("submap_*.pt"))
    assert spilled, "the base run spilled no submap: the test is moot"
    spilled[0].unlink()
    config = SystemConfig.from_yaml(folder / "config.yaml")
    with pytest.raises(ValueError, match=rf"the frozen submap file .*{spilled[0].name} it refers"):
        run(config, folder, progress=None, resume=True)
