"""Pinhole intrinsics that travel with their image size."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from glc_slam.ops.arguments import checked_int


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        for name in ("width", "height"):  # numpy integers (a shape's entries) become int
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"intrinsics: {name} must be an integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"intrinsics: {name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
            if not math.isfinite(value):
                raise ValueError(f"intrinsics: {name} must be finite, got {value}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics: fx and fy must be > 0, got {self.fx}, {self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"intrinsics: image size must be > 0, got {self.width}x{self.height}")

    @property
    def K(self) -> np.ndarray:  # (3, 3) float64
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def resized(self, width: int, height: int) -> Intrinsics:
        """Intrinsics of the same camera with the image resampled to width x height. With
        pixel centres at integer coordinates, u' = (u + 0.5) * sx - 0.5."""
        width, height = checked_int("width", width, 1), checked_int("height", height, 1)
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        )

    def cropped(self, edge: int) -> Intrinsics:
        """Intrinsics after removing `edge` pixels from every border."""
        edge = checked_int("crop edge", edge, None)
        if edge < 0 or 2 * edge >= min(self.width, self.height):
            raise ValueError(f"crop edge {edge} does not fit a {self.width}x{self.height} image")
        return Intrinsics(
            self.fx,
            self.fy,
            self.cx - edge,
            self.cy - edge,
            self.width - 2 * edge,
            self.height - 2 * edge,
        )

    @classmethod
    def from_K(cls, K, width: int, height: int) -> Intrinsics:
        """From a 3x3 pinhole matrix, or the upper-left 3x3 of a 4x4 one (ScanNet's files).
        A skew or a last row other than 0 0 1 is refused: the model has neither, and
        dropping them would project every pixel elsewhere without a word."""
        K = np.asarray(K, dtype=np.float64)
        if K.ndim != 2 or K.shape[0] < 3 or K.shape[1] < 3:
            raise ValueError(f"intrinsic matrix must be at least 3x3, got {K.shape}")
        if np.isfinite(K[:3, :3]).all():
            scale = max(abs(K[0, 0]), abs(K[1, 1]), 1.0)
            if abs(K[0, 1]) > 1e-9 * scale or abs(K[1, 0]) > 1e-9 * scale:
                raise ValueError(f"intrinsic matrix has a skew ({K[0, 1]}); the model has none")
            if not np.allclose(K[2, :3], [0, 0, 1], atol=1e-9):
                raise ValueError(
                    f"intrinsic matrix's last row must be 0 0 1, got {K[2, :3].tolist()}"
                )
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), width, height)
