import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

SHARED_DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def pytest_collection_modifyitems(config, items):
    cuda_ready = torch.cuda.is_available()
    if cuda_ready:
        import glc_slam

        cuda_ready = glc_slam.has_cuda()
    skip = pytest.mark.skip(reason="needs a CUDA device and glc_slam's CUDA backend")
    for item in items:
        if "cuda" in item.keywords and not cuda_ready:
            item.add_marker(skip)
