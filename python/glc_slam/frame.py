"""One RGB-D frame: what every dataset yields and what System.process consumes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glc_slam.camera import Intrinsics


@dataclass
class Frame:
    index: int
    timestamp: float  # seconds (or the frame index where a dataset has no clock)
    rgb: np.ndarray  # (H, W, 3) float32 in [0, 1] (COLOUR_RANGE refused beyond)
    depth: np.ndarray  # (H, W) float32 metres, 0 = invalid
    intrinsics: Intrinsics
    world_from_cam: np.ndarray | None = None  # (4, 4) float64 ground truth, OpenCV camera

    def __post_init__(self):
        self.check_layout()
        _check_colour_range(self.index, self.rgb)
        if self.world_from_cam is not None:
            self.world_from_cam = np.asarray(self.world_from_cam, dtype=np.float64)
            if self.world_from_cam.shape != (4, 4):
                raise ValueError(f"frame {self.index}: world_from_cam must be 4x4")

    def check_layout(self) -> None:
        """ValueError / TypeError naming the frame and the field unless rgb and depth are
        float32 arrays of the intrinsics' size. Run at construction and again by
        System.process: a Frame's fields may be replaced after it was built."""
        if not isinstance(self.intrinsics, Intrinsics):
            raise TypeError(
                f"frame {self.index}: intrinsics must be a glc_slam.camera.Intrinsics "
                f"(Intrinsics.from_K(K, width, height) takes a 3x3 K), "
                f"got {type(self.intrinsics).__name__}"
            )
        h, w = self.intrinsics.height, self.intrinsics.width
        for name, shape in (("rgb", (h, w, 3)), ("depth", (h, w))):
            image = getattr(self, name)
            if not isinstance(image, np.ndarray) or image.shape != shape:
                raise ValueError(
                    f"frame {self.index}: {name} must be a float32 numpy array of shape "
                    f"{shape}, got {_described(image)}"
                )
            if image.dtype != np.float32:
                raise ValueError(
                    f"frame {self.index}: {name} must be float32, got {image.dtype}"
                    f"{_DTYPE_HINTS.get((name, image.dtype.kind), '')}"
                )

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    def resized(self, width: int, height: int) -> Frame:
        """Colour resampled with area averaging, depth with nearest neighbour (so that no
        depth is invented across edges); intrinsics rescaled."""
        import cv2

        intrinsics = self.intrinsics.resized(width, height)  # checks width and height first
        if (width, height) == (self.width, self.height):
            return self
        rgb = cv2.resize(self.rgb, (width, height), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(self.depth, (width, height), interpolation=cv2.INTER_NEAREST)
        return Frame(
            self.index,
            self.timestamp,
            rgb.astype(np.float32),
            depth.astype(np.float32),
            intrinsics,
            self.world_from_cam,
        )

    def points_world(self) -> np.ndarray:  # (M, 3) back-projected valid depth, world frame
        if self.world_from_cam is None:
            raise ValueError(f"frame {self.index} has no world_from_cam")
        return transform_points(self.world_from_cam, self.points_cam())

    def points_cam(self) -> np.ndarray:  # (M, 3) back-projected valid depth, camera frame
        v, u = np.nonzero(self.depth > 0)
        z = self.depth[v, u].astype(np.float64)
        k = self.intrinsics
        return np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], -1)


# What an integer image most likely is, and its conversion (TUM's depth PNGs hold 5000 per
# metre, most other sensors' 1000).
_DTYPE_HINTS = {
    ("rgb", "u"): " (8-bit colour: rgb.astype(np.float32) / 255)",
    ("depth", "u"): " (16-bit depth in millimetres: depth.astype(np.float32) / 1000)",
}


def _described(value) -> str:
    shape = getattr(value, "shape", None)
    if shape is None:
        return type(value).__name__
    kind = "a numpy array" if isinstance(value, np.ndarray) else f"a {type(value).__name__}"
    return f"{kind} of shape {tuple(shape)}"


# Colour is in [0, 1]. Resampling may overshoot that a little (cubic kernels); 8-bit or
# 16-bit colour passed as is (0-255, 0-65535) does not fit this margin, and would otherwise
# run as a white image without a word.
COLOUR_RANGE = (-0.5, 1.5)


def _check_colour_range(index: int, rgb: np.ndarray) -> None:
    """Raises ValueError for colour far outside [0, 1]; non-finite pixels are left to
    System.process (they become "no measurement" there, with a warning)."""
    low, high = float(rgb.min()), float(rgb.max())  # NaN when any pixel is NaN
    if not (np.isfinite(low) and np.isfinite(high)):
        finite = rgb[np.isfinite(rgb)]
        if finite.size == 0:
            return
        low, high = float(finite.min()), float(finite.max())
    if COLOUR_RANGE[0] <= low and high <= COLOUR_RANGE[1]:
        return
    hint = " (8-bit colour: divide by 255)" if 1.5 < high <= 255.0 else ""
    raise ValueError(
        f"frame {index}: rgb must be in [0, 1], got values from {low:.4g} to {high:.4g}{hint}"
    )


def transform_points(b_from_a: np.ndarray, points_a: np.ndarray) -> np.ndarray:
    return points_a @ b_from_a[:3, :3].T + b_from_a[:3, 3]
