"""How tensors cross into the core: raw data pointers (0 = absent) and torch's current CUDA
stream. Shared by render.py, render_cuda.py and losses.py."""

from __future__ import annotations

import torch


def ptr(tensor: torch.Tensor | None) -> int:
    return 0 if tensor is None else tensor.data_ptr()


def current_stream(device: torch.device) -> int:
    return torch.cuda.current_stream(device).cuda_stream
