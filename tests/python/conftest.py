import os
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

# The shared real-data clips sit beside the checkout; GLC_SLAM_TEST_DATA points elsewhere
# (a GPU machine that receives only the checkout).
SHARED_DATA = Path(
    os.environ.get(
        "GLC_SLAM_TEST_DATA", Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
    )
)


def pytest_collection_modifyitems(config, items):
    cuda_ready = torch.cuda.is_available()
    if cuda_ready:
        import glc_slam

        cuda_ready = glc_slam.has_cuda()
    skip = pytest.mark.skip(reason="needs a CUDA device and glc_slam's CUDA backend")
    for item in items:
        if "cuda" in item.keywords and not cuda_ready:
            item.add_marker(skip)
