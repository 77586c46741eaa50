"""Binning with an instance bound (glc_slam.ops.instance_bounds): on CUDA a bounded render is
the counted render's image exactly, an overflowing bound sets the flag without writing out of
bounds, and a mapping run with bounds neither synchronises per render nor differs from a
counted run (also when it must be redone). The CPU ignores the bounds."""

import copy
import dataclasses
import logging

import numpy as np
import pytest
import torch

from conftest import DEVICES, FAST, on_device
from glc_slam import datasets
from glc_slam.app.run import default_config_path
from glc_slam.config import SystemConfig
from glc_slam.ops.instance_bounds import InstanceBounds
from glc_slam.ops.reference.scenes import random_scene
from glc_slam.ops.render import rasterize
from glc_slam.slam import mapping
from glc_slam.slam.system import System

IMAGES = ("color", "depth", "depth_sq", "alpha")


def _render(scene, bound=None):
    return rasterize(**scene, instance_bound=bound)


def test_bounds_learn_from_a_count_and_check_their_margin():
    bounds = InstanceBounds(torch.device("cpu"), margin=1.5, slack=10)
    assert bounds.capacity("a") == 0  # unknown: count exactly
    bounds.learn("a", 100)
    assert bounds.capacity("a") == 160 and bounds.capacity("b") == 0
    bounds.learn("b", 2**40)
    assert bounds.capacity("b") == 2**31 - 1  # the core's limit
    assert not bounds.overflowed()  # no bounded render yet: the flag is not even read
    with pytest.raises(ValueError, match="margin"):
        InstanceBounds(torch.device("cpu"), margin=0.5)


def test_instance_bound_must_be_a_view_bound():
    scene = random_scene(50, 0, 32, 24)
    with pytest.raises(TypeError, match="instance_bound"):
        _render(scene, bound=1000)


def test_cpu_ignores_the_bound():
    scene = random_scene(2000, 1, 64, 48)
    bounds = InstanceBounds(torch.device("cpu"))
    bounds.learn("view", 1)  # far too small: would overflow on CUDA
    bounded, counted = _render(scene, bounds.view("view")), _render(scene)
    for name in IMAGES:
        assert torch.equal(getattr(bounded, name), getattr(counted, name)), name
    assert bounds.counted == bounds.bounded == 0 and not bounds.overflowed()


@pytest.mark.cuda
@pytest.mark.parametrize("seed,count,width,height", [(2, 5000, 160, 90), (3, 20000, 97, 203)])
def test_bounded_render_is_the_counted_render(seed, count, width, height):
    scene = on_device(random_scene(count, seed, width, height), "cuda")
    bounds = InstanceBounds(torch.device("cuda"))
    first = _render(scene, bounds.view(0))  # counts, learns the bound
    assert bounds.counted == 1 and bounds.capacity(0) > 0
    for name in IMAGES:  # counted with or without a bounds object: the same render
        assert torch.equal(getattr(first, name), getattr(_render(scene), name)), name
    second = _render(scene, bounds.view(0))
    assert bounds.bounded == 1 and not bounds.overflowed()
    for name in IMAGES:  # the real keys sort the same with the padding after them
        assert torch.equal(getattr(second, name), getattr(first, name)), name


@pytest.mark.cuda
def test_bounded_render_gradients_match_the_counted_ones():
    scene = on_device(random_scene(5000, 4, 160, 90), "cuda")
    names = ("means", "quats_wxyz", "log_scales", "opacity_logits", "colors", "cam_from_world")
    bounds = InstanceBounds(torch.device("cuda"))
    _render(scene, bounds.view("v"))
    grads = []
    for bound in (None, bounds.view("v")):
        leaves = {
            k: (v.clone().requires_grad_(True) if k in names else v) for k, v in scene.items()
        }
        out = _render(leaves, bound)
        (out.color.sum() + out.depth.sum() + out.alpha.sum()).backward()
        grads.append({k: leaves[k].grad for k in names})
    assert bounds.bounded == 1 and not bounds.overflowed()
    for k in names:  # float atomics in another order: equal up to rounding
        scale = grads[0][k].abs().max().clamp_min(1e-12)
        assert ((grads[1][k] - grads[0][k]).abs().max() / scale) < 1e-4, k


@pytest.mark.cuda
def test_overflowing_bound_sets_the_flag_and_stays_in_bounds():
    scene = on_device(random_scene(20000, 5, 160, 120), "cuda")
    counted = _render(scene)
    bounds = InstanceBounds(torch.device("cuda"), margin=1.0, slack=0)
    bounds.learn("v", 1000)  # far fewer than the scene's pairs
    dropped = _render(scene, bounds.view("v"))
    torch.cuda.synchronize()  # an out-of-bounds write would raise here
    assert bounds.overflowed()
    assert all(torch.isfinite(getattr(dropped, k)).all() for k in IMAGES)
    assert (dropped.alpha <= counted.alpha + 1e-5).all()  # Gaussians dropped, none added
    assert (dropped.alpha < counted.alpha - 1e-3).any()


@pytest.mark.cuda
def test_core_rejects_a_capacity_out_of_range():
    scene = on_device(random_scene(100, 6, 32, 24), "cuda")
    bounds = InstanceBounds(torch.device("cuda"))
    bounds._capacity["v"] = -1
    with pytest.raises(ValueError, match="instance capacity"):
        _render(scene, bounds.view("v"))


def _mapping_system(device: str) -> System:
    overrides = [o for o in FAST if not o.startswith("device=")] + [f"device={device}"]
    # Eager iterations unless a test asks for the graph: a graphed run is bounded, and these
    # tests compare counted with bounded binning.
    overrides.append("mapping.cuda_graph=false")
    system = System(SystemConfig.from_yaml(default_config_path(), overrides))
    for frame in datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=40):
        system.process(frame)
        if len(system.active_submap.keyframes) >= 3:
            return system
    raise AssertionError("no submap with 3 keyframes")


def _run(system, bounded: bool, iterations: int = 6) -> dict:
    submap = system.active_submap
    optimiser = system.optimisers[submap.id]
    optimiser.config.bounded_binning = bounded
    state, selector = optimiser.generator.get_state(), copy.deepcopy(optimiser.selector)
    try:
        return optimiser.run(submap, iterations)["params"]
    finally:  # the next run selects the same keyframes
        optimiser.generator.set_state(state)
        optimiser.selector = selector


def _assert_runs_agree(system, a: dict, b: dict, exact: bool) -> None:
    """Two mapping runs from the same submap agree: bit for bit (the CPU), or (CUDA) up to
    the order of the backward pass's float atomics. Adam turns a gradient that rounding
    flips in sign into a full step the other way, so entries may differ by a few learning
    rates; but only the few whose gradient is at the rounding level: on average the runs
    must differ by under 5 % of what they changed (a wrong render, e.g. dropped Gaussians,
    changes most gradients and fails this)."""
    initial = system.active_submap.render_args()
    for k in a:
        if exact:
            assert torch.equal(a[k], b[k]), k
            continue
        difference = (a[k] - b[k]).abs().mean()
        update = (a[k] - initial[k]).abs().mean()
        assert update > 0, k
        assert difference <= 0.05 * update, (k, float(difference), float(update))


@pytest.mark.parametrize("device", DEVICES)
def test_bounded_mapping_run_matches_a_counted_one(device):
    system = _mapping_system(device)
    system.config.mapping.selection = "random"
    counted, bounded = _run(system, False), _run(system, True)
    # CPU: the bounds are ignored, the run is the same run. CUDA: the same renders; Adam's
    # inputs differ only by the order of the backward's float atomics.
    _assert_runs_agree(system, counted, bounded, exact=device == "cpu")


class _TightBounds(InstanceBounds):
    """Bounds learnt at a tenth of the count: every bounded render overflows."""

    def learn(self, key, instances):
        super().learn(key, instances // 10)

    def __init__(self, device):
        super().__init__(device, margin=1.0, slack=0)


@pytest.mark.cuda
def test_overflowing_mapping_run_is_redone_counted(monkeypatch, caplog):
    system = _mapping_system("cuda")
    system.config.mapping.selection = "random"
    counted = _run(system, False)
    monkeypatch.setattr(mapping, "InstanceBounds", _TightBounds)
    with caplog.at_level(logging.INFO, logger="glc_slam"):
        redone = _run(system, True)
    assert "redone with exact counts" in caplog.text
    _assert_runs_agree(system, counted, redone, exact=False)
    # Not redone, the run with dropped Gaussians is told apart by the same comparison.
    monkeypatch.setattr(_TightBounds, "overflowed", lambda self: False)
    with pytest.raises(AssertionError):
        _assert_runs_agree(system, counted, _run(system, True), exact=False)


@pytest.mark.cuda
def test_bounded_mapping_iterations_do_not_synchronise_in_the_core():
    # The core's read-back (cudaStreamSynchronize) is invisible to torch's sync debug mode;
    # CUPTI sees it. A counted run synchronises once per render (k per iteration); a bounded
    # one only on each keyframe's first render, so 8 iterations add no more than 2 syncs to
    # the count of 2 iterations (counted: at least 6 x k).
    from torch.profiler import ProfilerActivity, profile

    system = _mapping_system("cuda")
    submap = system.active_submap
    optimiser = system.optimisers[submap.id]

    def stream_syncs(bounded: bool, iterations: int) -> int:
        optimiser.config.bounded_binning = bounded
        optimiser.run(submap, iterations)  # warm
        with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
            optimiser.run(submap, iterations)
        return sum(e.count for e in prof.key_averages() if e.key == "cudaStreamSynchronize")

    counted = stream_syncs(False, 8) - stream_syncs(False, 2)
    bounded = stream_syncs(True, 8) - stream_syncs(True, 2)
    print(f"core syncs added by 6 iterations: counted {counted}, bounded {bounded}")
    assert counted >= 6  # the measurement sees the read-back at all
    assert bounded <= 2


def test_graph_ready_needs_one_camera_and_a_fixed_k():
    from types import SimpleNamespace

    from glc_slam.slam.mapping_graph import graph_ready

    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    frames = [SimpleNamespace(depth=torch.zeros(48, 64), K=K.copy()) for _ in range(3)]
    assert graph_ready(frames, [[0, 1]] * 5)
    assert not graph_ready(frames, [[0, 1]] * 2)  # nothing left after the eager warm-up
    assert not graph_ready(frames, [[0, 1], [2], [0, 2], [1, 2]])  # k varies
    frames[2].K = K * 1.01
    assert not graph_ready(frames, [[0, 1]] * 5)
    frames[2] = SimpleNamespace(depth=torch.zeros(48, 65), K=K)
    assert not graph_ready(frames, [[0, 1]] * 5)


def test_cpu_mapping_ignores_cuda_graph():
    system = _mapping_system("cpu")
    system.config.mapping.selection = "random"
    eager = _run(system, False)
    system.config.mapping.cuda_graph = True
    same = _run(system, False)
    _assert_runs_agree(system, eager, same, exact=True)


@pytest.mark.cuda
@pytest.mark.parametrize("selection", ["random", "uncertainty"])
def test_graphed_mapping_run_matches_an_eager_one(selection):
    from torch.profiler import ProfilerActivity, profile

    system = _mapping_system("cuda")
    system.config.mapping.selection = selection
    eager = _run(system, False, iterations=8)
    system.config.mapping.cuda_graph = True
    with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
        graphed = _run(system, False, iterations=8)
    launches = sum(e.count for e in prof.key_averages() if e.key.startswith("cudaGraphLaunch"))
    assert launches == 6  # iterations 3-8 replayed, the first two eager
    _assert_runs_agree(system, eager, graphed, exact=False)


def _render_tracking(system, bounded: bool, iterations: int = 6):
    """The render-loss tracker's Adam run against the active submap, for its newest keyframe
    from a pose 2 cm and ~1 degree off -> (pose, initial loss, best loss)."""
    from glc_slam.ops.reference.se3 import se3_exp
    from glc_slam.slam.render_tracker import RenderTracker

    keyframe = system.active_submap.keyframes[-1]
    settings = dataclasses.replace(system.config.tracking.render, bounded_binning=bounded)
    offset = se3_exp(torch.tensor([0.02, -0.01, 0.0, 0.01, 0.015, 0.0], dtype=torch.float64))
    start = offset.numpy() @ np.linalg.inv(keyframe.world_from_cam)
    return RenderTracker(settings).optimise(
        system.active_submap, keyframe.rgb, keyframe.depth, keyframe.K, start, iterations
    )


def _assert_tracking_agrees(a, b, exact: bool) -> None:
    assert a[2] < a[1] and b[2] < b[1]  # the runs did improve the fit: they compare something
    if exact:
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
        return
    # CUDA: the same renders, gradients up to the order of float atomics. Adam's first steps
    # are about lr x sign(gradient) (5e-3 m, 2e-3 rad): the poses must agree to half a step.
    assert np.abs(a[0] - b[0]).max() < 2.5e-3, np.abs(a[0] - b[0]).max()
    assert a[1] == pytest.approx(b[1], rel=1e-4) and a[2] == pytest.approx(b[2], rel=2e-2)


@pytest.mark.parametrize("device", DEVICES)
def test_bounded_render_tracking_matches_a_counted_one(device):
    system = _mapping_system(device)
    counted, bounded = _render_tracking(system, False), _render_tracking(system, True)
    _assert_tracking_agrees(counted, bounded, exact=device == "cpu")


@pytest.mark.cuda
def test_overflowing_render_tracking_is_redone_counted(monkeypatch, caplog):
    from glc_slam.slam import render_tracker

    system = _mapping_system("cuda")
    counted = _render_tracking(system, False)
    monkeypatch.setattr(render_tracker, "InstanceBounds", _TightBounds)
    with caplog.at_level(logging.INFO, logger="glc_slam"):
        redone = _render_tracking(system, True)
    assert "redone counted" in caplog.text
    _assert_tracking_agrees(counted, redone, exact=False)


@pytest.mark.cuda
def test_bounded_render_tracking_does_not_synchronise_in_the_core():
    # Counted, an iteration synchronises in the core (the tile count); bounded, not at all:
    # the pose step runs on the device (glc_slam.ops.pose_adam), so no pose goes up and no
    # gradient comes down. A sync in every iteration would add 6; the one allowed is set-up
    # noise (the mapping count above varied by one between runs on an H200).
    from torch.profiler import ProfilerActivity, profile

    system = _mapping_system("cuda")

    def stream_syncs(bounded: bool, iterations: int) -> int:
        _render_tracking(system, bounded, iterations)  # warm
        with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
            _render_tracking(system, bounded, iterations)
        return sum(e.count for e in prof.key_averages() if e.key == "cudaStreamSynchronize")

    counted = stream_syncs(False, 8) - stream_syncs(False, 2)
    bounded = stream_syncs(True, 8) - stream_syncs(True, 2)
    print(f"stream syncs added by 6 tracking iterations: counted {counted}, bounded {bounded}")
    assert counted >= 6 and bounded <= 1
