"""Adam on the twist of a camera pose, stepped in the core on the pose's device (the math and
its derivation: csrc/pose/pose_adam_impl.h).

The render-loss tracker optimises cam_from_world(xi) = exp(xi^) T0 over the twist xi. Each
iteration the rasterizer writes dL/dpose (4, 4) where the images are; `step` reads it there
and writes the next pose there, so on a GPU the step adds no wait for the device and no copy
across: the host only queues it. The twist of every step and whether a gradient was not
finite are read back once, by `finish`, after the last iteration.
"""

from __future__ import annotations

import numpy as np
import torch

from glc_slam._ext import _core
from glc_slam.ops._dispatch import call
from glc_slam.ops._tensor_arg import tensor_arg


class PoseAdam:
    """torch.optim.Adam's update (no weight decay, no amsgrad) on a twist, one learning rate
    per entry (translation first), for a run of `iterations` steps."""

    def __init__(
        self,
        init_cam_from_world: np.ndarray,  # (4, 4) T0, the pose at xi = 0
        learning_rates,  # (6,) per twist entry
        device: torch.device,
        iterations: int,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ):
        init = np.asarray(init_cam_from_world, dtype=np.float64)
        if init.shape != (4, 4) or not np.isfinite(init).all():
            raise ValueError(
                f"init_cam_from_world must be a finite 4x4 matrix, got shape {init.shape}"
            )
        self._learning_rates = tuple(float(r) for r in learning_rates)
        if len(self._learning_rates) != 6:
            raise ValueError(f"learning_rates must hold 6 numbers, got {len(learning_rates)}")
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 0:
            raise ValueError(f"iterations must be an int >= 0, got {iterations!r}")
        self._adam = (float(betas[0]), float(betas[1]), float(eps))
        self._device = torch.device(device)
        self._layout = _core.POSE_ADAM_STATE
        state = torch.zeros(self._layout["size"], dtype=torch.float64)
        start = self._layout["init"]
        state[start : start + 16] = torch.from_numpy(init.reshape(-1))
        self._state = state.to(self._device)  # (36,) float64, the layout of pose_adam_impl.h
        self._twists = torch.zeros(iterations + 1, 6, dtype=torch.float64, device=self._device)

    def first_pose(self) -> torch.Tensor:  # (4, 4) float32 T0, on the device
        start = self._layout["init"]  # cast on the device from the state: one upload per run
        return self._state[start : start + 16].view(4, 4).float()

    def step(
        self,
        grad_pose: torch.Tensor,  # (4, 4) float32 dL/dpose at the latest pose handed out
        step: int,  # 0, 1, ...: step 0 takes the gradient at first_pose(), step s at step s-1's
    ) -> torch.Tensor:  # (4, 4) float32 the next pose, on the device
        iterations = len(self._twists) - 1
        if not 0 <= step < iterations:
            raise ValueError(f"step must be in [0, {iterations}), got {step}")
        grad_pose = grad_pose.detach().contiguous()
        next_pose = torch.empty(4, 4, dtype=torch.float32, device=self._device)
        # Each tensor stays referenced until the core returns (it reads their memory).
        twist = self._twists[step + 1]  # (6,) row of the twists
        arrays = [tensor_arg(t) for t in (self._state, grad_pose, next_pose, twist)]
        call(
            "pose_adam_step",
            self._device,
            arrays,
            step,
            self._learning_rates,
            self._adam,
            threads=False,
        )
        return next_pose

    def finish(self) -> tuple[np.ndarray, int | None]:
        """(twists (iterations + 1, 6): row s is the twist of the pose step s rendered, the
        first step whose gradient was not finite or None): the run's one read-back."""
        twists = self._twists.cpu().numpy()
        stopped = int(self._state[self._layout["stopped"]].item())
        return twists, (stopped - 1 if stopped else None)
