"""A mapping run's iterations replayed from one CUDA graph (mapping.cuda_graph).

An iteration (k renders, their losses and backward passes, the gradient clean-up and Adam's
step) launches a few hundred kernels from Python; at 640x480 that host work, not the GPU,
sets its time. Captured once as a CUDA graph, an iteration is one launch. What makes the
shapes static:

- the Gaussian count is fixed during a run (seeding before it, pruning after it);
- the k keyframes of an iteration are read from stacked poses and images through a device
  index (`chosen`), refreshed from the precomputed schedule by a device-to-device copy;
- the rasterizer bins with one instance bound for every view (glc_slam.ops.instance_bounds:
  the largest of the keyframes' counted renders x margin), so no render reads its tile
  count back and every buffer has the same size at every replay;
- Adam runs with `capturable=True` (its step count on the device).

The run's first two iterations run eagerly on a side stream (they create Adam's state and
warm torch's caches, as torch.cuda.graphs asks), the third is captured and every iteration
from the third on is a replay. The results are those of the eager run up to the order of
the backward pass's float atomics (which differs between any two CUDA runs). The run ends
with one synchronisation (the graph's memory is released after it), and the caller reads
the overflow flag, as for an eager bounded run.
"""

from __future__ import annotations

import contextlib

import numpy as np
import torch

from glc_slam.ops.instance_bounds import InstanceBounds
from glc_slam.ops.render import rasterize

GRAPH_VIEW = "all keyframes"  # the bound shared by every render of the graph
WARMUP_ITERATIONS = 2


def graph_ready(keyframes, schedule) -> bool:
    """Whether a run can be captured: one intrinsics matrix and image size for all its
    keyframes, the same number of keyframes in every iteration, more iterations than the
    eager warm-up."""
    if len(schedule) <= WARMUP_ITERATIONS or len({len(c) for c in schedule}) != 1:
        return False
    first = keyframes[0]
    return all(
        kf.depth.shape == first.depth.shape
        and np.array_equal(np.asarray(kf.K), np.asarray(first.K))
        for kf in keyframes
    )


def iterate_graphed(params, optimiser, loss_of, keyframes, poses, schedule, bounds):
    """Runs `schedule` (a list of k-lists of keyframe indices) on `params` (name -> leaf
    tensor, on the GPU) with `optimiser` (Adam, capturable) and `loss_of(out, rgb, depth)`;
    `poses` are the keyframes' cam_from_world (4, 4) tensors, `bounds` an InstanceBounds."""
    device = params["means"].device
    first = keyframes[0]
    height, width = first.depth.shape
    K = np.asarray(first.K)
    pose_stack = torch.stack(poses)  # (K_f, 4, 4)
    rgb_stack = torch.stack([kf.rgb for kf in keyframes])  # (K_f, H, W, 3)
    depth_stack = torch.stack([kf.depth for kf in keyframes])  # (K_f, H, W)
    plan = torch.tensor(schedule, dtype=torch.int64, device=device)  # (iterations, k)
    chosen = plan[0].clone()  # (k,) the keyframes of the iteration being run
    k = plan.shape[1]
    used = sorted({index for chosen_k in schedule for index in chosen_k})
    _learn_shared_bound(params, pose_stack, used, K, width, height, bounds)

    def iteration():
        for j in range(k):
            index = chosen[j : j + 1]
            out = rasterize(
                **params,
                cam_from_world=pose_stack.index_select(0, index)[0],
                K=K,
                width=width,
                height=height,
                instance_bound=bounds.view(GRAPH_VIEW),
            )
            rgb = rgb_stack.index_select(0, index)[0]
            depth = depth_stack.index_select(0, index)[0]
            (loss_of(out, rgb, depth) / k).backward()
        for p in params.values():  # a non-finite gradient never reaches Adam's moments
            if p.grad is not None:
                p.grad.nan_to_num_(nan=0.0, posinf=0.0, neginf=0.0)
        optimiser.step()

    side = torch.cuda.Stream(device)
    side.wait_stream(torch.cuda.current_stream(device))
    with torch.cuda.stream(side):
        for it in range(WARMUP_ITERATIONS):
            chosen.copy_(plan[it])
            optimiser.zero_grad(set_to_none=True)
            iteration()
    torch.cuda.current_stream(device).wait_stream(side)

    graph = torch.cuda.CUDAGraph()
    optimiser.zero_grad(set_to_none=True)  # the captured backward passes create the grads
    _capture(graph, side, iteration)  # records only: nothing new runs on `side`
    for it in range(WARMUP_ITERATIONS, len(schedule)):
        chosen.copy_(plan[it])
        graph.replay()
    # The graph and its memory pool go when this returns: the replays must be done by then
    # (the caller reads the overflow flag next, a synchronisation anyway).
    torch.cuda.current_stream(device).synchronize()
    return {name: p.detach() for name, p in params.items()}


def _capture(graph: torch.cuda.CUDAGraph, stream: torch.cuda.Stream, work) -> None:
    """Captures `work()` on `stream` (one already warmed up by it) into `graph`.

    capture_begin/capture_end, not the `torch.cuda.graph` context: that context first
    synchronises the whole device and empties torch's allocator cache and host cache, once
    per mapping run, which with mapping.concurrent stalls tracking and makes every cached
    block be allocated again. Neither is needed here: the stream already follows the work
    queued before (wait_stream), and the graph draws on its own memory pool.
    thread_local: with mapping.concurrent the main thread keeps tracking (and may
    synchronise) meanwhile; only this thread's calls are checked."""
    with torch.cuda.stream(stream):
        graph.capture_begin(capture_error_mode="thread_local")
        try:
            work()
        except BaseException:
            with contextlib.suppress(RuntimeError):  # the capture is broken; the cause matters
                graph.capture_end()
            raise
        graph.capture_end()


def _learn_shared_bound(params, pose_stack, used, K, width, height, bounds: InstanceBounds) -> None:
    """Counts the render of every keyframe the schedule uses once (no gradient) and gives
    GRAPH_VIEW the largest bound, so that one capacity holds whichever of them a replay
    renders."""
    with torch.no_grad():
        for i in used:
            rasterize(
                **params,
                cam_from_world=pose_stack[i],
                K=K,
                width=width,
                height=height,
                instance_bound=bounds.view(("probe", i)),
            )
    bounds.share(GRAPH_VIEW, [("probe", i) for i in used])
