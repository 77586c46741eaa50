"""The SLAM pipeline on the CUDA backend: same sequences and bounds as the CPU end-to-end
tests (test_slam_e2e.py), so a CUDA-only bug in tracking, mapping, seeding or loop closure
shows as a failed bound. Runs on a GPU machine (`pytest -m cuda`); skipped elsewhere."""

from pathlib import Path

import pytest
import torch

from conftest import SEVEN
from glc_slam import datasets
from glc_slam.app.run import default_config_path
from glc_slam.config import SystemConfig
from glc_slam.evaluation import ate_rmse
from glc_slam.slam.system import System

pytestmark = pytest.mark.cuda


def _run(config, sequence):
    system = System(config)
    for frame in sequence:
        system.process(frame)
    return system


def test_synthetic_sequence_on_cuda():
    config = SystemConfig.from_yaml(
        default_config_path(), ["data.max_frames=30", "loop.enabled=false", "device=cuda"]
    )
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=30)
    system = _run(config, sequence)
    ate = ate_rmse(system.trajectory(), sequence.ground_truth())
    print(f"synthetic on CUDA: ATE {ate * 100:.2f} cm")
    assert ate < 0.04  # the CPU test's bound
    assert len(system.submaps) >= 2
    assert system.active_submap.tensors["means"].device.type == "cuda"
    assert all(s.tensors["means"].device.type == "cpu" for s in system.submaps[:-1])
    assert torch.cuda.max_memory_allocated() > 0


def test_seven_scenes_clip_on_cuda_with_loop_closure():
    if not SEVEN.exists():
        pytest.skip(f"{SEVEN} not present (set GLC_SLAM_TEST_DATA)")
    config = SystemConfig.from_yaml(
        default_config_path().parent / "sevenscenes" / "redkitchen.yaml", ["device=cuda"]
    )
    sequence = datasets.open(SEVEN, resize=(160, 120))
    system = _run(config, sequence)
    ate = ate_rmse(system.trajectory(), sequence.ground_truth())
    print(f"7-Scenes on CUDA: ATE {ate * 100:.2f} cm")
    assert ate < 0.025  # the CPU test's bound
    output = system.finish()
    assert all(s.tensors["means"].device.type == "cpu" for s in output.submaps)


def test_mapping_iterations_do_not_synchronise_from_python():
    # torch's sync debug mode reports every synchronising torch call (a read-back, a blocking
    # copy). The set-up of a mapping run (window statistics, the poses' upload, the selection's
    # grouping) synchronises, the iterations must not: a run of 8 iterations may report no
    # more than two syncs beyond one of 2 (a sync every iteration, or every other one, would
    # add at least 6 or 3). Not "exactly as many": on an H200 the set-up's count varied by one
    # between runs (10 with 2 iterations, 9 with 5). (The rasterizer's own read-back of its
    # tile count is the core's, not torch's.)
    import warnings

    # The eager iterations (the graphed ones replay without Python: test_instance_bounds).
    config = SystemConfig.from_yaml(
        default_config_path(), ["loop.enabled=false", "device=cuda", "mapping.cuda_graph=false"]
    )
    system = System(config)
    for frame in datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=40):
        system.process(frame)
        if len(system.active_submap.keyframes) >= 2:
            break
    submap = system.active_submap
    optimiser = system.optimisers[submap.id]
    assert len(submap.keyframes) >= 2 and config.mapping.selection == "uncertainty"

    def syncs(iterations: int) -> list[str]:
        optimiser.run(submap, iterations)  # warm: caches, allocator
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            torch.cuda.set_sync_debug_mode("warn")
            try:
                optimiser.run(submap, iterations)
            finally:
                torch.cuda.set_sync_debug_mode("default")
        return sorted(
            f"{Path(w.filename).name}:{w.lineno}" for w in caught if "synchroniz" in str(w.message)
        )

    few, many = syncs(2), syncs(8)
    print(f"torch syncs in a mapping run: {len(few)} with 2 iterations, {len(many)} with 8")
    assert len(many) - len(few) < 3, (
        f"syncs with 2 iterations: {few}; with 8: {many} (a call site that repeats in the "
        "second list is inside the iteration loop)"
    )
