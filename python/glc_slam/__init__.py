"""glc_slam: RGB-D Gaussian-Splatting SLAM with global and local loop closure."""

from glc_slam._ext import _core
from glc_slam.camera import Intrinsics
from glc_slam.frame import Frame
from glc_slam.ops import render

__version__ = _core.build_info()["version"]


def build_info() -> dict:
    """What this build contains: version, CUDA (compiled, architectures, devices seen),
    Ceres and Eigen versions, which rasterizer backends exist, and how it was installed:
    "wheel" (a binary wheel from scripts/build_wheel.sh, its shared libraries bundled in
    glc_slam.libs/, listed with their versions in the file names) or "source"."""
    from pathlib import Path

    info = dict(_core.build_info())
    info["cuda_devices"] = _core.cuda_device_count()
    info["raster_backends"] = render.available_backends()
    bundled = Path(__file__).resolve().parent.parent / "glc_slam.libs"  # auditwheel's folder
    libraries = sorted(p.name for p in bundled.glob("*.so*")) if bundled.is_dir() else []
    info["installed_as"] = "wheel" if libraries else "source"
    info["bundled_libraries"] = libraries
    return info


def has_cuda() -> bool:
    """True when the CUDA rasterizer is built and a CUDA device is visible."""
    return render.cuda_usable()


__all__ = [
    "Frame",
    "Intrinsics",
    "System",
    "SystemConfig",
    "__version__",
    "build_info",
    "has_cuda",
    "render",
]


def __getattr__(name: str):
    # System and SystemConfig pull in the SLAM stack (YAML, SciPy, ...); load them on first
    # use so that the rasterizer alone imports with torch and numpy only.
    if name == "System":
        from glc_slam.slam.system import System

        return System
    if name == "SystemConfig":
        from glc_slam.config import SystemConfig

        return SystemConfig
    raise AttributeError(f"module 'glc_slam' has no attribute {name!r}")
