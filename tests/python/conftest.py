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


# The real-data clips the tests use.
SEVEN = SHARED_DATA / "7scenes_redkitchen_150-199"
TEDDY = SHARED_DATA / "tum_fr3_teddy_0-199" / "rgbd_dataset_freiburg3_teddy"

# A short CPU run of the default (synthetic) config: the overrides most end-to-end tests use.
FAST = [
    "tracking.render.iterations=15",
    "mapping.iterations=3",
    "mapping.first_iterations=10",
    "loop.enabled=false",
    "device=cpu",
]

# Tests that run on every device: the CPU always, CUDA where it is built and a GPU is seen
# (the `cuda` mark; skipped elsewhere by pytest_collection_modifyitems below).
DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.cuda)]


def on_device(scene: dict, device: str) -> dict:
    """A test scene's tensors on `device` (K stays on the host: the rasterizer reads it)."""
    return {k: (v.to(device) if torch.is_tensor(v) and k != "K" else v) for k, v in scene.items()}


def pytest_collection_modifyitems(config, items):
    cuda_ready = torch.cuda.is_available()
    if cuda_ready:
        import glc_slam

        cuda_ready = glc_slam.has_cuda()
    skip = pytest.mark.skip(reason="needs a CUDA device and glc_slam's CUDA backend")
    for item in items:
        if "cuda" in item.keywords and not cuda_ready:
            item.add_marker(skip)
