"""One way to reach the core: a core function's CPU or CUDA binding, chosen by the device the
tensors are on, and the arguments the two bindings differ in.

Every function of the core has two bindings, `<name>_cpu` and `<name>_cuda`, that take the
same arguments up to their last ones (csrc/bindings/): the CPU binding ends with a thread
count, the CUDA one with what it needs on the device (an allocator or a workspace, where it
has one) and the stream. `call(name, device, *args, cuda=(...))` passes them.
"""

from __future__ import annotations

import torch

from glc_slam._ext import _core
from glc_slam.ops._tensor_arg import current_stream


def call(name: str, device: torch.device, *args, cuda: tuple = (), threads: bool = True):
    """_core.<name>_cuda(*args, *cuda, stream) on a CUDA device, else
    _core.<name>_cpu(*args, thread count) (no thread count with threads=False)."""
    if device.type == "cuda":
        return getattr(_core, f"{name}_cuda")(*args, *cuda, current_stream(device))
    tail = (torch.get_num_threads(),) if threads else ()
    return getattr(_core, f"{name}_cpu")(*args, *tail)


class DeviceBuffers:
    """Allocator handed to the CUDA core for buffers whose size it only learns while it runs
    (tile lists, sort scratch): each call returns the address of a new uint8 tensor from
    torch's caching allocator (so torch.cuda.max_memory_allocated accounts for it), alive as
    long as this object is."""

    def __init__(self, device: torch.device):
        self.device = device
        self.tensors: list[torch.Tensor] = []

    def __call__(self, nbytes: int) -> int:
        buffer = torch.empty(max(int(nbytes), 1), dtype=torch.uint8, device=self.device)
        self.tensors.append(buffer)
        return buffer.data_ptr()


def workspace(device: torch.device, nbytes: int) -> torch.Tensor:
    """A CUDA binding's fixed-size scratch (uint8)."""
    return torch.empty(nbytes, dtype=torch.uint8, device=device)
