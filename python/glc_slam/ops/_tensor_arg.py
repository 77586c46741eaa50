"""How tensors cross into the core: each as a `_core.TensorArg` (address, shape, element type,
device, contiguity), None where the core takes an absent array, checked on the C++ side by
one helper (csrc/bindings/tensor_arg.h) for every binding and backend; and torch's current
CUDA stream (glc_slam.ops._dispatch picks the binding)."""

from __future__ import annotations

import torch

from glc_slam._ext import _core

_DTYPES = {torch.float32: "float32", torch.int32: "int32", torch.uint8: "uint8"}


def tensor_arg(tensor: torch.Tensor | None):
    """The TensorArg of `tensor` (None stays None). The tensor must stay referenced until the
    core call returns: the core reads its memory, it does not own it."""
    if tensor is None:
        return None
    dtype = _DTYPES.get(tensor.dtype) or str(tensor.dtype).removeprefix("torch.")
    # get_device(): -1 for host memory, the CUDA index otherwise (one call, ~1 us in all).
    return _core.TensorArg(
        tensor.data_ptr(), tensor.shape, dtype, tensor.get_device(), tensor.is_contiguous()
    )


def current_stream(device: torch.device) -> int:
    return torch.cuda.current_stream(device).cuda_stream
