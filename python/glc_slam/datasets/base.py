"""What every dataset shares: the sequence protocol (len, indexing, iteration, stride,
max_frames, resize) and image readers that fail with the file's name."""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from glc_slam.camera import Intrinsics
from glc_slam.frame import Frame
from glc_slam.ops.arguments import checked_int
from glc_slam.ops.se3 import rigidity_problem


class DatasetError(ValueError):
    """A dataset file is missing, unreadable or inconsistent; the message names it."""


def read_color(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """-> (H, W, 3) float32 in [0, 1]. size: (width, height) the sequence's frames have; a
    file whose header says otherwise is a DatasetError, without decoding it."""
    image = _open_image(path, size)
    if image.mode not in ("RGB", "RGBA", "L", "P"):
        raise DatasetError(f"{path}: colour image has unsupported mode {image.mode}")
    return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def read_depth_png(
    path: Path, scale: float, invalid_values=(0,), size: tuple[int, int] | None = None
) -> np.ndarray:
    """uint16 PNG -> float32 metres (value / scale); `invalid_values` become 0. size: as
    read_color's."""
    image = _open_image(path, size)
    raw = np.asarray(image)
    if raw.dtype not in (np.uint16, np.int32) or raw.ndim != 2:
        raise DatasetError(
            f"{path}: depth must be a single-channel 16-bit PNG, "
            f"got {raw.dtype} with shape {raw.shape}"
        )
    if raw.dtype == np.int32 and (raw.min() < 0 or raw.max() > 65535):
        raise DatasetError(f"{path}: depth values outside the 16-bit range")
    raw = raw.astype(np.int64)
    depth = (raw / float(scale)).astype(np.float32)
    for value in invalid_values:
        depth[raw == value] = 0.0
    return depth


# Pixels a frame may have, read from the file's header before it is decoded: RGB-D sensors
# give at most a few megapixels (4K is 8.3); a header claiming more is a damaged or hostile
# file, and decoding it first would cost gigabytes (a 12000x9000 PNG: 3.4 GB).
MAX_FRAME_PIXELS = 40_000_000


def _open_image(path: Path, size: tuple[int, int] | None = None) -> Image.Image:
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    try:
        with warnings.catch_warnings():  # the size is checked below, against our own bound
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(path)  # reads the header only
        width, height = image.size
        if width * height > MAX_FRAME_PIXELS:
            raise DatasetError(
                f"{path}: its header says {width}x{height} pixels, more than a depth camera's "
                f"frame can have ({MAX_FRAME_PIXELS}); not decoded"
            )
        if size is not None and (width, height) != tuple(size):
            raise DatasetError(
                f"{path}: its header says {width}x{height} pixels, the sequence's frames are "
                f"{size[0]}x{size[1]}; not decoded"
            )
        image.load()  # decodes now: a truncated file raises here, not later
    except (UnidentifiedImageError, OSError, SyntaxError, Image.DecompressionBombError) as error:
        raise DatasetError(f"{path}: unreadable image ({error})") from error
    return image


class Undistorter:
    """Images of a camera with OpenCV distortion (k1, k2, p1, p2, k3[, ...]) remapped to the
    same K without it (colour bilinear, depth nearest: no depth is averaged across an edge);
    the maps are built at the first image. Without distortion images pass as they are."""

    def __init__(self, intrinsics: Intrinsics, distortion):
        self.intrinsics = intrinsics
        self.distortion = np.asarray(distortion, dtype=np.float64)
        self._maps = None

    def __call__(self, image: np.ndarray, nearest: bool) -> np.ndarray:
        if not np.any(self.distortion):
            return image
        import cv2

        if self._maps is None:
            k = self.intrinsics
            self._maps = cv2.initUndistortRectifyMap(
                k.K, self.distortion, None, k.K, (k.width, k.height), cv2.CV_32FC1
            )
        mode = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return np.ascontiguousarray(cv2.remap(image, *self._maps, mode))


def intrinsics_entries(path: Path, entries: dict) -> tuple[Intrinsics, float]:
    """Intrinsics and depth scale from a file's entries, {"fx": (name in the file, value),
    ... "width", "height", "depth_scale"}, each checked with an error naming the file and
    the entry: a number (a numeric string too), finite, fx/fy/sizes/scale > 0, whole-pixel
    sizes (a fractional width would be truncated)."""

    def number(key: str) -> float:
        name, value = entries[key]
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise DatasetError(f"{path}: {name} must be a number, got {value!r}")
        try:
            result = float(value)
        except ValueError:
            raise DatasetError(f"{path}: {name} must be a number, got {value!r}") from None
        if not np.isfinite(result):
            raise DatasetError(f"{path}: {name} must be finite, got {value!r}")
        if key not in ("cx", "cy") and result <= 0:
            raise DatasetError(f"{path}: {name} must be > 0, got {value!r}")
        if key in ("width", "height") and result != int(result):
            raise DatasetError(f"{path}: {name} must be a whole number of pixels, got {value!r}")
        return result

    fx, fy, cx, cy, width, height, depth_scale = (
        number(k) for k in ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")
    )
    for key, focal, size in (("fx", fx, width), ("fy", fy, height)):
        # A field of view between 5 and 170 degrees: focal lengths off by orders of magnitude
        # made every frame "lost (singular normal equations)" without a hint.
        low, high = size / (2 * np.tan(np.radians(85))), size / (2 * np.tan(np.radians(2.5)))
        if not low <= focal <= high:
            name = entries[key][0]
            raise DatasetError(
                f"{path}: {name} = {focal:g} px gives a field of view outside 5-170 degrees "
                f"for {size:g} pixels ({low:.3g} to {high:.3g} px would be): wrong units?"
            )
    for key, centre, size in (("cx", cx, width), ("cy", cy, height)):
        if not 0 <= centre <= size:
            name = entries[key][0]
            raise DatasetError(
                f"{path}: {name} = {centre:g} lies outside the image (0 to {size:g} pixels)"
            )
    return Intrinsics(fx, fy, cx, cy, int(width), int(height)), depth_scale


def intrinsics_from_K(path, K: np.ndarray, width: int, height: int) -> Intrinsics:
    """Intrinsics.from_K whose error names the file K came from."""
    try:
        return Intrinsics.from_K(K, width, height)
    except ValueError as error:
        raise DatasetError(f"{path}: {error}") from None


def read_matrix(path: Path, shape: tuple[int, int]) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    try:
        values = np.loadtxt(path, dtype=np.float64)
    except ValueError as error:
        raise DatasetError(f"{path}: not a matrix of numbers ({error})") from error
    if values.size != shape[0] * shape[1]:
        raise DatasetError(
            f"{path}: expected a {shape[0]}x{shape[1]} matrix, got {values.size} numbers"
        )
    return values.reshape(shape)


class Sequence(ABC):
    """A dataset as a sequence of Frames. Subclasses set self.intrinsics (native resolution)
    and implement `_num_raw()`, `_load(raw_index) -> Frame` and `_pose(raw_index)`."""

    def __init__(
        self,
        path,
        stride: int = 1,
        max_frames: int | None = None,
        resize: tuple[int, int] | None = None,
    ):
        self.path = Path(path)
        stride = checked_int("stride", stride, 1)
        if max_frames is not None:
            max_frames = checked_int("max_frames", max_frames, 1)
        if resize is not None:
            if isinstance(resize, str) or not hasattr(resize, "__len__") or len(resize) != 2:
                raise ValueError(f"resize must be (width, height), got {resize!r}")
            resize = (
                checked_int("resize width", resize[0], 1),
                checked_int("resize height", resize[1], 1),
            )
        self.stride, self.max_frames, self.resize = stride, max_frames, resize
        self._indices: list[int] | None = None

    live = False  # a file dataset: random access, a length (the RealSense source is live)

    # --- for subclasses ---
    intrinsics: Intrinsics
    # Depth file values per metre (uint16 PNG / depth_scale); None where depth is not stored
    # as scaled integers (the synthetic scene, a bag's 32FC1 images).
    depth_scale: float | None = None

    @abstractmethod
    def _num_raw(self) -> int: ...

    @abstractmethod
    def _load(self, raw_index: int) -> Frame: ...

    @abstractmethod
    def _pose(self, raw_index: int) -> np.ndarray | None:
        """Ground-truth world_from_cam (4, 4) without reading any image, or None."""

    def _valid(self, raw_index: int) -> bool:
        return True

    # --- the protocol ---
    @property
    def indices(self) -> list[int]:
        if self._indices is None:
            chosen = [i for i in range(0, self._num_raw(), self.stride) if self._valid(i)]
            self._indices = chosen[: self.max_frames] if self.max_frames else chosen
            if not self._indices:
                raise DatasetError(f"{self.path}: no usable frames")
        return self._indices

    @property
    def output_intrinsics(self) -> Intrinsics:
        return self.intrinsics.resized(*self.resize) if self.resize else self.intrinsics

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> Frame:
        if isinstance(i, slice):
            raise TypeError(
                "a sequence is indexed by one frame number, not a slice (it loads frames "
                "lazily): for part of it pass stride= and max_frames=, or index in a loop"
            )
        i = checked_int("frame index", i, None)
        if not -len(self) <= i < len(self):
            raise IndexError(f"frame {i} out of range for a sequence of {len(self)}")
        frame = self._load(self.indices[i])
        frame.index = i if i >= 0 else len(self) + i
        return frame.resized(*self.resize) if self.resize else frame

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def ground_truth(self) -> np.ndarray | None:  # (N, 4, 4) or None
        """world_from_cam per frame; a pose that is not a finite rigid transform (a scaled or
        reflected matrix, NaN) is NaN here, with a warning naming the frame, and is left out
        of the evaluation."""
        poses = [self._pose(i) for i in self.indices]
        if any(p is None for p in poses):
            return None
        gt = np.stack(poses).astype(np.float64)
        for position, T in enumerate(gt):
            problem = rigidity_problem(T)
            if problem and np.isfinite(T).all():  # NaN ones were reported by the reader
                warn_skip(
                    f"{self.path}: the ground-truth pose of frame {position} (file index "
                    f"{self.indices[position]}) is {problem}; left out of the evaluation"
                )
            if problem:
                gt[position] = np.nan
        return gt

    def describe(self) -> dict:
        """What the sequence holds, read without decoding an image: kind, path, frame count,
        native and output size, intrinsics, depth scale, how many frames have ground truth,
        and what the kind adds (a bag: its topics). `glc-slam inspect PATH` prints it."""
        native, out = self.intrinsics, self.output_intrinsics
        posed = sum(self._pose(i) is not None for i in self.indices)
        return {
            "kind": type(self).__name__,
            "path": str(self.path),
            "frames": len(self),
            "native_size": [native.width, native.height],
            "size": [out.width, out.height],
            "intrinsics": {"fx": out.fx, "fy": out.fy, "cx": out.cx, "cy": out.cy},
            "depth_scale": self.depth_scale,
            "frames_with_ground_truth": posed,
            **self._details(),
        }

    def _details(self) -> dict:
        """describe()'s entries particular to a kind."""
        return {}

    def __repr__(self) -> str:
        k = self.output_intrinsics
        return f"{type(self).__name__}({self.path}, {len(self)} frames, {k.width}x{k.height})"


def warn_skip(message: str) -> None:
    warnings.warn(message, stacklevel=3)


def check_same_size(color: np.ndarray, depth: np.ndarray, color_path, depth_path) -> None:
    if color.shape[:2] != depth.shape:
        raise DatasetError(
            f"{color_path} is {color.shape[1]}x{color.shape[0]} but {depth_path} "
            f"is {depth.shape[1]}x{depth.shape[0]}"
        )
