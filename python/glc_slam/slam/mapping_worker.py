"""Mapping beside tracking (`mapping.concurrent: true`): one keyframe's mapping iterations
run on a background thread — on their own CUDA stream on a GPU — while the main thread
tracks the next frames.

The rule for what each side sees:
- The worker only computes (SubmapOptimiser.run works on copies); the submap, the keyframes
  and the pose graph are written by the main thread only.
- Until a keyframe's mapping has been applied, tracking and the keyframe check see the
  submap as it was when that mapping started: with the keyframe's new Gaussians seeded, not
  yet optimised.
- A keyframe's mapping is applied — and its loop search run — by the main thread at the L-th
  frame after the keyframe (`mapping.concurrent_lag: L`, default 2), waiting for the worker
  there if need be, or with L = 0 at the first frame that finds the worker done; in
  both cases at the latest before the next keyframe is seeded and before System.finish(). So
  at most one keyframe's mapping is in flight, and the loop search of keyframe k sees the same
  mapped submap as in sequential mode, only a few frames later.
- Between keyframes (mapping.background_iterations) the idle worker gets background jobs:
  iterations over all the active submap's keyframes, applied by the same rule (a frame `lag`
  after the job started, or when done with lag 0) but without a loop search; a keyframe
  first completes the background job in flight.
- A checkpoint waits for the worker but does not apply its result: the finished mapping goes
  into the checkpoint as still pending (snapshot / restore), so a resumed run applies it at
  the same frame as the uninterrupted one would, and the two repeat each other.
Which frame applies the mapping decides what tracking sees: with lag 0 that depends on how
fast the worker is, so two runs may differ; with a lag it does not, and runs repeat (on the CPU
exactly; on a GPU up to the rasterizer's float atomics, as sequential runs). Sequential mode
(the default) runs the same two steps back to back in process().
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import torch


@dataclass
class MappingJob:
    """One keyframe's mapping in flight and what the main thread does when it completes."""

    future: Future
    optimiser: object  # the submap's SubmapOptimiser
    submap: object
    keyframe: object  # None for a background job (no loop search follows it)
    new_submap: bool
    submitted_at: int  # the frame it started at (System's frame counter)
    done_event: object = None  # torch.cuda.Event recorded on the worker's stream


# What a checkpoint keeps of a pending MappingJob besides its result (the future and the CUDA
# event belong to this process).
_SAVED_FIELDS = ("optimiser", "submap", "keyframe", "new_submap", "submitted_at")


class MappingWorker:
    """A single background thread that runs SubmapOptimiser.run; one job at a time. lag:
    mapping.concurrent_lag, the frames after its keyframe at which a job is due (0: as soon
    as it is done)."""

    def __init__(self, device: torch.device, lag: int):
        if lag < 0:
            raise ValueError(f"MappingWorker: lag must be >= 0 frames, got {lag}")
        self.device = device
        self.lag = lag
        self.executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="glc-mapping")
        self.stream = torch.cuda.Stream(device) if device.type == "cuda" else None
        self.job: MappingJob | None = None

    def submit(
        self,
        optimiser,
        submap,
        iterations: int,
        keyframe,
        new_submap: bool,
        frame: int,
        include_current: bool | None = None,
    ) -> None:
        """keyframe None: a background job. include_current: SubmapOptimiser.run's."""
        if self.job is not None:
            raise RuntimeError("MappingWorker.submit: the previous keyframe's mapping is pending")
        if self.stream is None:
            future = self.executor.submit(optimiser.run, submap, iterations, include_current)
            self.job = MappingJob(future, optimiser, submap, keyframe, new_submap, frame)
            return
        # The worker's stream starts after what the main stream queued so far (the seeding).
        self.stream.wait_stream(torch.cuda.current_stream(self.device))
        done = torch.cuda.Event()

        def on_stream():
            with torch.cuda.stream(self.stream):
                result = optimiser.run(submap, iterations, include_current)
                done.record(self.stream)
            return result

        future = self.executor.submit(on_stream)
        self.job = MappingJob(future, optimiser, submap, keyframe, new_submap, frame, done)

    @property
    def pending(self) -> bool:
        return self.job is not None

    def ready(self) -> bool:
        """The pending job's thread has finished (its kernels may still be queued)."""
        return self.job is not None and self.job.future.done()

    def due(self, frame: int) -> bool:
        """Whether the main thread applies the pending job before tracking `frame`: lag 0,
        when the worker has finished; else at `lag` frames after the keyframe's."""
        if self.job is None:
            return False
        return self.ready() if self.lag == 0 else frame - self.job.submitted_at >= self.lag

    def snapshot(self) -> dict | None:
        """The pending job, finished, as plain state for a checkpoint (None when there is
        none): waits for the worker, leaves the job pending here. restore() on a new worker
        makes it pending there."""
        job = self.job
        if job is None:
            return None
        result = job.future.result()  # re-raises an exception of the worker here
        if job.done_event is not None:
            job.done_event.synchronize()  # the result's kernels, before it is serialised
        return {"result": result, **{name: getattr(job, name) for name in _SAVED_FIELDS}}

    def restore(self, snapshot: dict | None) -> None:
        """snapshot()'s job as this worker's pending one (already finished)."""
        if snapshot is None:
            return
        if self.job is not None:
            raise RuntimeError("MappingWorker.restore: a keyframe's mapping is pending")
        future = Future()
        future.set_result(snapshot["result"])
        self.job = MappingJob(future, **{name: snapshot[name] for name in _SAVED_FIELDS})

    def take(self) -> tuple[MappingJob, dict | None]:
        """Waits for the pending job; -> (job, SubmapOptimiser.run's result). The main stream
        waits for the worker's kernels before it reads the result."""
        job, self.job = self.job, None
        result = job.future.result()  # re-raises an exception of the worker here
        if job.done_event is not None:
            main = torch.cuda.current_stream(self.device)
            main.wait_event(job.done_event)
            if result is not None:  # allocated on the worker's stream, used on the main one
                for tensor in result["params"].values():
                    tensor.record_stream(main)
        return job, result
