"""mapping.concurrent: mapping iterations on a background thread (and CUDA stream) beside
tracking, with the rule of glc_slam.slam.mapping_worker; the sequential mode stays the
default."""

import io
import threading
import time

import numpy as np
import pytest
import torch

from conftest import DEVICES, FAST
from glc_slam import datasets
from glc_slam.app.run import default_config_path
from glc_slam.config import SystemConfig
from glc_slam.evaluation.trajectory import ate_rmse
from glc_slam.slam.system import System


def _system(device: str, concurrent: bool, extra=()) -> System:
    overrides = [o for o in FAST if not o.startswith("device=")]
    config = SystemConfig.from_yaml(
        default_config_path(),
        [*overrides, f"device={device}", f"mapping.concurrent={str(concurrent).lower()}", *extra],
    )
    return System(config)


def _run(system: System, frames: int):
    sequence = datasets.Synthetic(seed=0, width=96, height=72, num_frames=60, max_frames=frames)
    gt = []
    for frame in sequence:
        system.process(frame)
        gt.append(frame.world_from_cam)
    return system.finish(), np.stack(gt)


def _assert_same_trajectory_and_map(a, b) -> None:
    """Two SlamOutputs agree to the last bit: trajectory and every submap tensor."""
    assert np.array_equal(a.trajectory, b.trajectory)
    for x, y in zip(a.submaps, b.submaps, strict=True):
        assert x.count == y.count
        assert all(torch.equal(x.tensors[k], y.tensors[k]) for k in x.tensors)


@pytest.mark.parametrize("lag", [0, 2])
@pytest.mark.parametrize("device", DEVICES)
def test_concurrent_mapping_tracks_as_well_as_sequential_mapping(device, lag):
    """Same sequence, both modes: the concurrent run maps every keyframe (the same keyframes
    and submaps here), its trajectory stays within 3 cm RMSE of the sequential one's and its
    ATE within 1 cm of it (tracking sees each keyframe's map a frame or two later — with lag
    0 when depends on the machine's timing — so the runs are not identical; measured on the
    2-core CPU: lag 0 1.2 cm apart, ATE 2.51 cm sequential, 2.62 concurrent; lag 2 1.2 cm
    apart, ATE 2.45 concurrent)."""
    sequential, gt = _run(_system(device, False), 24)
    concurrent, _ = _run(_system(device, True, [f"mapping.concurrent_lag={lag}"]), 24)
    assert concurrent.keyframe_frames == sequential.keyframe_frames
    assert len(concurrent.submaps) == len(sequential.submaps)
    for a, b in zip(concurrent.submaps, sequential.submaps, strict=True):
        assert a.count > 0 and abs(a.count - b.count) <= 0.1 * b.count
    difference = np.linalg.norm(
        concurrent.trajectory[:, :3, 3] - sequential.trajectory[:, :3, 3], axis=1
    )
    assert np.sqrt((difference**2).mean()) < 0.03
    ate_sequential = ate_rmse(sequential.trajectory, gt)
    ate_concurrent = ate_rmse(concurrent.trajectory, gt)
    print(  # pytest -s shows the numbers the docstring quotes
        f"{device}: trajectories {100 * np.sqrt((difference**2).mean()):.2f} cm RMS apart, ATE "
        f"{100 * ate_sequential:.2f} cm sequential, {100 * ate_concurrent:.2f} concurrent"
    )
    assert ate_concurrent < ate_sequential + 0.01, (ate_concurrent, ate_sequential)


def test_the_mapping_runs_on_another_thread_and_is_applied_before_the_next_keyframe(
    monkeypatch,
):
    """Each keyframe's iterations run off the main thread, at most one keyframe's at a time,
    and every one is applied (the submap written on the main thread) before the next
    keyframe is seeded and before finish() returns."""
    from glc_slam.slam.mapping import SubmapOptimiser

    system = _system("cpu", True)
    main = threading.get_ident()
    events = []
    run, apply = SubmapOptimiser.run, SubmapOptimiser.apply

    def spy_run(self, submap, iterations, include_current=None):
        events.append(("run", threading.get_ident() != main))
        return run(self, submap, iterations, include_current)

    def spy_apply(self, submap, result, prune=True):
        events.append(("apply", threading.get_ident() == main))
        return apply(self, submap, result, prune)

    monkeypatch.setattr(SubmapOptimiser, "run", spy_run)
    monkeypatch.setattr(SubmapOptimiser, "apply", spy_apply)
    output, _ = _run(system, 12)
    kinds = [kind for kind, _ in events]
    assert kinds == ["run", "apply"] * len(output.keyframe_frames)
    assert all(ok for _, ok in events)  # run: a worker thread; apply: the main thread
    assert not system.mapping_worker.pending


def test_with_a_lag_the_concurrent_run_does_not_depend_on_the_workers_speed(monkeypatch):
    """mapping.concurrent_lag=2: each keyframe's mapping is applied two frames after the
    keyframe (or before the next keyframe, when that comes first), however long the worker
    takes, so a run whose worker is slowed by 0.3 s a keyframe gives the same trajectory and
    map to the last bit as one whose worker is not (on the CPU). (With lag 0 the mapping is
    applied at the first frame that finds the worker done: a frame that moves with the
    worker's speed and the machine's load.)"""
    from glc_slam.slam.mapping import SubmapOptimiser

    delay, applied = [0.0], []
    run, apply = SubmapOptimiser.run, SubmapOptimiser.apply

    def slow_run(self, submap, iterations, include_current=None):
        time.sleep(delay[0])
        return run(self, submap, iterations, include_current)

    def spy_apply(self, submap, result, prune=True):
        applied[-1].append(len(system.records))  # the frames System has taken in so far
        return apply(self, submap, result, prune)

    monkeypatch.setattr(SubmapOptimiser, "run", slow_run)
    monkeypatch.setattr(SubmapOptimiser, "apply", spy_apply)
    outputs = []
    for seconds in (0.0, 0.3):
        delay[0] = seconds
        applied.append([])
        # Slow motion and a low overlap threshold: keyframes 5 frames apart, so that the lag
        # (not the next keyframe) decides.
        system = _system(
            "cpu", True, ["mapping.concurrent_lag=2", "keyframes.overlap_threshold=0.4"]
        )
        for frame in datasets.Synthetic(seed=0, width=96, height=72, num_frames=200, max_frames=16):
            system.process(frame)
        outputs.append(system.finish())
    fast, slow = outputs
    assert applied[0] == applied[1]
    keyframes = fast.keyframe_frames
    assert slow.keyframe_frames == keyframes and len(keyframes) >= 3
    assert any(b - a > 2 for a, b in zip(keyframes, keyframes[1:], strict=False))
    for k, (keyframe, at) in enumerate(zip(keyframes, applied[0], strict=True)):
        following = keyframes[k + 1] if k + 1 < len(keyframes) else len(fast.trajectory)
        assert at == min(keyframe + 2, following), (keyframes, applied[0])
    _assert_same_trajectory_and_map(fast, slow)


def test_an_error_in_the_mapping_thread_reaches_the_caller(monkeypatch):
    from glc_slam.slam.mapping import SubmapOptimiser

    def broken(self, submap, iterations, include_current=None):
        raise RuntimeError("mapping broke")

    monkeypatch.setattr(SubmapOptimiser, "run", broken)
    with pytest.raises(RuntimeError, match="mapping broke"):
        _run(_system("cpu", True), 6)


def _checkpoint_round_trip(system: System) -> System:
    """The System through plain data and a file, as a checkpoint writes and resume reads it."""
    from glc_slam.app.checkpoint import checkpoint_classes
    from glc_slam.io.plain_state import PlainDecoder, PlainEncoder

    buffer = io.BytesIO()
    torch.save(PlainEncoder(checkpoint_classes()).encode(system), buffer)
    buffer.seek(0)
    return PlainDecoder(checkpoint_classes()).decode(torch.load(buffer, weights_only=True))


def test_a_run_resumed_from_a_checkpoint_taken_while_mapping_is_pending_repeats_the_run():
    """A checkpoint taken while a keyframe's mapping is in flight waits for it but keeps it
    pending: the resumed System applies it at the frame the uninterrupted run does
    (mapping.concurrent_lag=2), so trajectory and map agree to the last bit (CPU). Taking the
    checkpoint changes nothing for the run that goes on either. (Applying the mapping at the
    checkpoint instead, as before, moves it a frame early and the runs differ.)"""
    # Frozen submaps stay in memory: the two Systems that go on would share one spill folder.
    extra = ["mapping.concurrent_lag=2", "keyframes.overlap_threshold=0.4", "submaps.offload=false"]
    frames = list(datasets.Synthetic(seed=0, width=96, height=72, num_frames=200, max_frames=16))

    uninterrupted = _system("cpu", True, extra)
    for frame in frames:
        uninterrupted.process(frame)
    expected = uninterrupted.finish()

    system = _system("cpu", True, extra)
    cut = None
    for i, frame in enumerate(frames):
        result = system.process(frame)
        if result.is_keyframe and i > 0:
            cut = i + 1
            break
    assert cut is not None and cut < len(frames) - 2
    assert system.mapping_worker.pending
    restored = _checkpoint_round_trip(system)
    assert system.mapping_worker.pending  # the checkpoint did not apply it
    job = restored.mapping_worker.job
    assert job is not None and job.future.done() and job.submitted_at == cut - 1
    assert job.submap is restored.map.submaps[-1]  # the restored map's objects, not copies
    assert job.optimiser is restored.optimisers[job.submap.id]
    for frame in frames[cut:]:
        system.process(frame)
        restored.process(frame)
    for output in (system.finish(), restored.finish()):
        assert output.keyframe_frames == expected.keyframe_frames
        _assert_same_trajectory_and_map(output, expected)
