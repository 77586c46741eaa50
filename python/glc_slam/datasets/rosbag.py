"""ROS 1 `.bag` files and ROS 2 bag folders (sqlite3 or mcap), read with `rosbags` (pure
Python; no ROS installation).

Topics: colour (`sensor_msgs/Image` rgb8, bgr8, rgba8, bgra8, mono8, or
`sensor_msgs/CompressedImage` jpeg / png), depth (`sensor_msgs/Image` 16UC1 in millimetres or
32FC1 in metres, or a `compressedDepth` CompressedImage), intrinsics from a
`sensor_msgs/CameraInfo`, and optionally ground truth from a pose topic
(`geometry_msgs/PoseStamped`, `PoseWithCovarianceStamped`, `TransformStamped` or
`nav_msgs/Odometry`: world_from_cam, the message's frame to its child; or `/tf` with
`pose_frames` "world camera": the transforms between those two frames). Each is found by
itself when the bag holds one of its kind (an image topic's kind is read from its first
message: a depth encoding or not) and named with `color_topic`, `depth_topic`,
`camera_info_topic`, `pose_topic` otherwise; an ambiguous choice is an error listing the
candidates. Colour and depth are paired by header timestamp, nearest within max_dt (as TUM's
lists), and each pair with the nearest pose within max_dt. A CameraInfo with non-zero
distortion (plumb_bob) undistorts both images (colour bilinear, depth nearest), as the TUM
reader does for fr1/fr2. TUM RGB-D's own bags (`rgbd_dataset_freiburgN_*.bag`) carry ROS's
default calibration in their CameraInfo; for them the TUM camera's calibrated intrinsics and
distortion are used instead (glc_slam.datasets.tum.CAMERAS), so that a TUM bag reads as its
folder version does (`camera=` names one, or "info" keeps the CameraInfo).

Opening a bag reads every message of the chosen topics once, for their timestamps (nothing
of the images is kept); a frame is read again by its record time when it is loaded.
"""

from __future__ import annotations

import io
import logging
import re
import threading
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import MAX_FRAME_PIXELS, DatasetError, Sequence, Undistorter
from glc_slam.datasets.tum import CAMERAS, associate
from glc_slam.frame import Frame
from glc_slam.ops.se3 import rigid_from_quat_xyzw

log = logging.getLogger("glc_slam")

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POSE_TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/TransformStamped",
    "nav_msgs/msg/Odometry",
    # /tf, with pose_frames: the transforms from one frame to the other (tf/tfMessage in
    # older ROS 1 bags, TUM's among them)
    "tf2_msgs/msg/TFMessage",
    "tf/msg/tfMessage",
)
TF_TYPES = POSE_TYPES[-2:]
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16uc1", "mono16", "32fc1")


def looks_like(path: Path) -> bool:
    """A ROS 1 bag file, or a ROS 2 bag folder (metadata.yaml beside .db3 / .mcap files)."""
    path = Path(path)
    if path.is_file():
        return path.suffix == ".bag"
    if not (path / "metadata.yaml").is_file():
        return False
    return any(path.glob("*.db3")) or any(path.glob("*.mcap"))


def _stamp(message) -> float:
    """A message's header time, seconds."""
    stamp = message.header.stamp
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class RosBag(Sequence):
    """A recorded RGB-D stream (module docstring). Options besides Sequence's: color_topic,
    depth_topic, camera_info_topic, pose_topic ("" = found by itself; for the pose topic:
    none), max_dt seconds."""

    def __init__(
        self,
        path,
        color_topic: str = "",
        depth_topic: str = "",
        camera_info_topic: str = "",
        pose_topic: str = "",
        max_dt: float = 0.02,
        camera: str | None = None,
        pose_frames: str = "",
        **options,
    ):
        try:
            from rosbags.highlevel import AnyReader
        except ImportError:  # a dependency of glc_slam; missing from a hand-made environment
            raise DatasetError(
                f"{path}: reading ROS bags needs rosbags (pip install rosbags)"
            ) from None

        super().__init__(path, **options)
        if not max_dt >= 0:
            raise ValueError(f"max_dt must be >= 0 seconds, got {max_dt}")
        if camera is None:
            match = re.search(r"freiburg([123])", self.path.name)
            camera = f"fr{match.group(1)}" if match else "info"
        if camera != "info" and camera not in CAMERAS:
            raise ValueError(f"camera must be 'info' or one of {sorted(CAMERAS)}, got {camera!r}")
        self.camera = camera
        if not self.path.exists():
            raise DatasetError(f"{self.path}: not found")
        if not looks_like(self.path):
            raise DatasetError(
                f"{self.path}: not a ROS bag (a .bag file, or a ROS 2 bag folder with "
                "metadata.yaml and .db3 / .mcap files)"
            )
        try:
            self.reader = AnyReader([self.path])
            self.reader.open()
        except Exception as error:  # rosbags raises its own error types per format
            raise DatasetError(f"{self.path}: unreadable bag ({error})") from None
        self._lock = threading.Lock()  # the prefetch thread and the caller share the reader
        try:
            frames = pose_frames.split()
            if pose_frames and len(frames) != 2:
                raise DatasetError(f"pose_frames must be 'PARENT CHILD', got {pose_frames!r}")
            self._pose_frames = [f.strip("/") for f in frames]
            self._index(color_topic, depth_topic, camera_info_topic, pose_topic, max_dt)
        except DatasetError:
            self.reader.close()
            raise
        except Exception as error:  # a truncated or damaged bag fails while it is read
            self.reader.close()
            raise DatasetError(f"{self.path}: unreadable bag ({error})") from None

    # --- opening -------------------------------------------------------------------------
    def _index(self, color_topic, depth_topic, camera_info_topic, pose_topic, max_dt) -> None:
        by_topic = {c.topic: c for c in self.reader.connections}
        images = {t: c for t, c in by_topic.items() if c.msgtype in (IMAGE, COMPRESSED)}
        kinds = {topic: self._image_kind(connection) for topic, connection in images.items()}
        self.color = self._choose(
            "color_topic", color_topic, [t for t, k in kinds.items() if k == "color"], by_topic
        )
        self.depth = self._choose(
            "depth_topic", depth_topic, [t for t, k in kinds.items() if k == "depth"], by_topic
        )
        infos = [t for t, c in by_topic.items() if c.msgtype == CAMERA_INFO]
        if not camera_info_topic and len(infos) > 1:
            beside = [t for t in infos if t.rsplit("/", 1)[0] == self.color.topic.rsplit("/", 1)[0]]
            infos = beside if len(beside) == 1 else infos
        self.camera_info = self._choose("camera_info_topic", camera_info_topic, infos, by_topic)
        self._read_camera_info()
        color_times, color_stamps = self._times(self.color)
        depth_times, depth_stamps = self._times(self.depth)
        pair = associate(color_stamps, depth_stamps, max_dt)
        self.entries = [
            (color_stamps[i], color_times[i], depth_times[j]) for i, j in enumerate(pair) if j >= 0
        ]
        if not self.entries:
            raise DatasetError(
                f"{self.path}: no colour/depth pair within {max_dt} s ({self.color.topic}: "
                f"{len(color_stamps)} images, {self.depth.topic}: {len(depth_stamps)})"
            )
        self.gt = None
        self.pose_topic = pose_topic
        if pose_topic:
            if pose_topic not in by_topic or by_topic[pose_topic].msgtype not in POSE_TYPES:
                poses = [t for t, c in by_topic.items() if c.msgtype in POSE_TYPES]
                raise DatasetError(
                    f"{self.path}: pose_topic {pose_topic!r} is not a pose topic of the bag "
                    f"(pose topics: {', '.join(poses) or 'none'})"
                )
            self.gt = self._ground_truth(by_topic[pose_topic], max_dt)
        self._undistorter = Undistorter(
            self.intrinsics, [] if self.distortion is None else self.distortion
        )

    def _image_kind(self, connection) -> str:
        """ "color" or "depth" from the topic's first message; "" for other encodings."""
        for _, _, raw in self.reader.messages(connections=[connection]):
            message = self.reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == COMPRESSED:
                return "depth" if "compresseddepth" in message.format.lower() else "color"
            encoding = message.encoding.lower()
            if encoding in DEPTH_ENCODINGS:
                return "depth"
            return "color" if encoding in COLOR_ENCODINGS else ""
        return ""

    def _choose(self, option: str, named: str, candidates: list, by_topic: dict):
        """The connection of the topic the option names, else the only candidate."""
        what = option.removesuffix("_topic").replace("_", " ")
        if named:
            if named not in by_topic:
                raise DatasetError(
                    f"{self.path}: {option} {named!r} is not in the bag (its topics: "
                    f"{', '.join(sorted(by_topic))})"
                )
            return by_topic[named]
        if len(candidates) == 1:
            return by_topic[candidates[0]]
        if not candidates:
            raise DatasetError(
                f"{self.path}: no {what} topic in the bag (its topics: "
                f"{', '.join(f'{t} ({c.msgtype})' for t, c in sorted(by_topic.items()))})"
            )
        raise DatasetError(
            f"{self.path}: {len(candidates)} {what} topics ({', '.join(sorted(candidates))}): "
            f"choose one with data.{option}"
        )

    def _read_camera_info(self) -> None:
        for _, _, raw in self.reader.messages(connections=[self.camera_info]):
            info = self.reader.deserialize(raw, self.camera_info.msgtype)
            break
        else:
            raise DatasetError(f"{self.path}: {self.camera_info.topic} holds no message")
        where = f"{self.path}: {self.camera_info.topic}"
        # ROS 1 names the matrices K, D; ROS 2 k, d.
        K = np.asarray(getattr(info, "K", None) if hasattr(info, "K") else info.k, np.float64)
        D = np.asarray(getattr(info, "D", None) if hasattr(info, "D") else info.d, np.float64)
        if K.size != 9:
            raise DatasetError(f"{where}: K has {K.size} entries, not 9")
        K = K.reshape(3, 3)
        width, height = int(info.width), int(info.height)
        if width <= 0 or height <= 0 or width * height > MAX_FRAME_PIXELS:
            raise DatasetError(f"{where}: image size {width}x{height} is not a camera's")
        try:
            self.intrinsics = Intrinsics.from_K(K, width, height)
        except ValueError as error:
            raise DatasetError(f"{where}: {error}") from None
        self.distortion = None
        if self.camera != "info":  # a TUM camera: its calibration, not the bag's defaults
            (fx, fy, cx, cy), distortion = CAMERAS[self.camera]
            self.intrinsics = Intrinsics(fx, fy, cx, cy, width, height)
            self.distortion = np.array(distortion) if any(distortion) else None
            log.info("%s: TUM %s calibration used, not %s", self.path, self.camera, where)
            return
        if D.size and np.any(D != 0):
            model = info.distortion_model
            if model not in ("plumb_bob", "rational_polynomial") or not np.isfinite(D).all():
                raise DatasetError(
                    f"{where}: distortion model {model!r} with D = {D.tolist()} cannot be "
                    "undistorted here (plumb_bob or rational_polynomial): rectify the images "
                    "first or publish them rectified"
                )
            self.distortion = D

    def _times(self, connection) -> tuple[list[int], np.ndarray]:
        """Each message's record time (ns, to read it again) and header stamp (s)."""
        times, stamps = [], []
        for _, time, raw in self.reader.messages(connections=[connection]):
            times.append(time)
            stamps.append(_stamp(self.reader.deserialize(raw, connection.msgtype)))
        return times, np.asarray(stamps)

    def _ground_truth(self, connection, max_dt: float) -> list:
        stamps, poses = [], []
        tf = connection.msgtype in TF_TYPES
        if tf and not self._pose_frames:
            raise DatasetError(
                f"{self.path}: {connection.topic} holds transforms between many frames: name "
                "the two with data.pose_frames='WORLD CAMERA'"
            )
        for _, _, raw in self.reader.messages(connections=[connection]):
            message = self.reader.deserialize(raw, connection.msgtype)
            for pose in message.transforms if tf else [message]:
                if tf and [pose.header.frame_id.strip("/"), pose.child_frame_id.strip("/")] != (
                    self._pose_frames
                ):
                    continue
                stamps.append(_stamp(pose))
                poses.append(_world_from_cam(pose))
        if tf and not poses:
            raise DatasetError(
                f"{self.path}: {connection.topic}: no transform from "
                f"{self._pose_frames[0]!r} to {self._pose_frames[1]!r}"
            )
        match = associate(np.array([e[0] for e in self.entries]), np.asarray(stamps), max_dt)
        gt = [None if j < 0 else poses[j] for j in match]
        if all(pose is None for pose in gt):
            raise DatasetError(
                f"{self.path}: {connection.topic}: no pose within {max_dt} s of any frame"
            )
        return gt

    # --- the Sequence ------------------------------------------------------------------------
    def _num_raw(self) -> int:
        return len(self.entries)

    def _pose(self, raw_index: int) -> np.ndarray | None:
        return None if self.gt is None else self.gt[raw_index]

    def _valid(self, raw_index: int) -> bool:
        return self.gt is None or self.gt[raw_index] is not None

    def _message(self, connection, time: int):
        with self._lock:
            for _, at, raw in self.reader.messages(
                connections=[connection], start=time, stop=time + 1
            ):
                if at == time:
                    return self.reader.deserialize(raw, connection.msgtype)
        raise DatasetError(f"{self.path}: {connection.topic}: no message at {time} ns")

    def _load(self, raw_index: int) -> Frame:
        stamp, color_time, depth_time = self.entries[raw_index]
        size = (self.intrinsics.width, self.intrinsics.height)
        where = f"{self.path}: {self.color.topic} at {stamp:.6f} s"
        rgb = color_image(self._message(self.color, color_time), where, size)
        where = f"{self.path}: {self.depth.topic} at {stamp:.6f} s"
        depth = depth_image(self._message(self.depth, depth_time), where, size)
        if self.distortion is not None:
            undistort = self._undistorter
            rgb, depth = undistort(rgb, False), undistort(depth, True)
        return Frame(raw_index, float(stamp), rgb, depth, self.intrinsics, self._pose(raw_index))

    def _details(self) -> dict:
        chosen = {
            "color": self.color.topic,
            "depth": self.depth.topic,
            "camera_info": self.camera_info.topic,
        }
        if self.pose_topic:
            chosen["pose"] = self.pose_topic
        topics = {
            c.topic: {"type": c.msgtype, "messages": c.msgcount} for c in self.reader.connections
        }
        calibration = "CameraInfo" if self.camera == "info" else f"TUM {self.camera}"
        return {"topics_used": chosen, "calibration": calibration, "topics": topics}

    def close(self) -> None:
        self.reader.close()


def _world_from_cam(message) -> np.ndarray:
    """(4, 4) from a pose message: its position and orientation (x, y, z, w)."""
    if hasattr(message, "transform"):  # TransformStamped
        position, q = message.transform.translation, message.transform.rotation
    else:
        pose = message.pose.pose if hasattr(message.pose, "pose") else message.pose
        position, q = pose.position, pose.orientation
    return rigid_from_quat_xyzw(
        np.array([q.x, q.y, q.z, q.w]), np.array([position.x, position.y, position.z])
    )


def _checked_size(message, where: str, size: tuple[int, int]) -> None:
    if (int(message.width), int(message.height)) != tuple(size):
        raise DatasetError(
            f"{where}: {message.width}x{message.height} pixels, the camera info says "
            f"{size[0]}x{size[1]}"
        )


def _pixels(message, where: str, dtype, channels: int) -> np.ndarray:
    """A raw Image's data as (H, W[, channels]) of dtype, honouring step and byte order."""
    height, width = int(message.height), int(message.width)
    item = np.dtype(dtype).itemsize * channels
    data = np.asarray(message.data, dtype=np.uint8)
    if message.step < width * item or data.size < height * message.step:
        raise DatasetError(
            f"{where}: {data.size} bytes for {width}x{height} {message.encoding} "
            f"(step {message.step}): truncated"
        )
    rows = data[: height * message.step].reshape(height, message.step)[:, : width * item]
    order = ">" if message.is_bigendian else "<"
    values = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder(order))
    shape = (height, width, channels) if channels > 1 else (height, width)
    return values.reshape(shape).astype(dtype)


def color_image(message, where: str, size: tuple[int, int]) -> np.ndarray:
    """An Image or CompressedImage -> (H, W, 3) float32 in [0, 1]."""
    if hasattr(message, "format"):  # CompressedImage
        rgb = _decoded(message.data, where, "RGB")
    else:
        _checked_size(message, where, size)
        encoding = message.encoding.lower()
        if encoding not in COLOR_ENCODINGS:
            raise DatasetError(
                f"{where}: colour encoding {message.encoding!r} is not read (one of "
                f"{', '.join(COLOR_ENCODINGS)})"
            )
        channels = {"mono8": 1, "rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}[encoding]
        rgb = _pixels(message, where, np.uint8, channels)
        if channels == 1:
            rgb = np.repeat(rgb[..., None], 3, axis=2)
        elif encoding.startswith("bgr"):
            rgb = rgb[..., 2::-1]
        else:
            rgb = rgb[..., :3]
    if rgb.shape[1::-1] != tuple(size):
        raise DatasetError(
            f"{where}: {rgb.shape[1]}x{rgb.shape[0]} pixels, the camera info says "
            f"{size[0]}x{size[1]}"
        )
    return np.ascontiguousarray(rgb, dtype=np.float32) / 255.0


def depth_image(message, where: str, size: tuple[int, int]) -> np.ndarray:
    """An Image (16UC1 millimetres, 32FC1 metres) or compressedDepth CompressedImage ->
    (H, W) float32 metres, 0 where there is no measurement (0, NaN, inf)."""
    if hasattr(message, "format"):
        depth = _compressed_depth(message, where)
    else:
        _checked_size(message, where, size)
        encoding = message.encoding.lower()
        if encoding in ("16uc1", "mono16"):
            # As read_depth_png divides: in float64, then to float32 (the same metres).
            depth = (_pixels(message, where, np.uint16, 1) / 1000.0).astype(np.float32)
        elif encoding == "32fc1":
            depth = _pixels(message, where, np.float32, 1)
        else:
            raise DatasetError(
                f"{where}: depth encoding {message.encoding!r} is not read (16UC1 in "
                "millimetres or 32FC1 in metres)"
            )
    if depth.shape[::-1] != tuple(size):
        raise DatasetError(
            f"{where}: {depth.shape[1]}x{depth.shape[0]} depth pixels, the camera info says "
            f"{size[0]}x{size[1]}"
        )
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
    return np.ascontiguousarray(depth, dtype=np.float32)


# compressed_depth_image_transport's header before the PNG: a 4-byte format enum and two
# float32 quantisation parameters (depth = a / (value - b) for quantised 32FC1 inverse depth).
COMPRESSED_DEPTH_HEADER = 12


def _compressed_depth(message, where: str) -> np.ndarray:
    data = np.asarray(message.data, dtype=np.uint8).tobytes()
    encoding = message.format.split(";")[0].strip().lower()
    if len(data) <= COMPRESSED_DEPTH_HEADER:
        raise DatasetError(f"{where}: compressedDepth message of {len(data)} bytes: truncated")
    raw = _decoded(data[COMPRESSED_DEPTH_HEADER:], where, None)
    if raw.dtype != np.uint16 and raw.dtype != np.int32:
        raise DatasetError(f"{where}: compressedDepth PNG is {raw.dtype}, not 16-bit")
    raw = raw.astype(np.float64)
    if encoding in ("16uc1", "mono16"):
        return (raw / 1000.0).astype(np.float32)
    if encoding == "32fc1":
        a, b = np.frombuffer(data[4:COMPRESSED_DEPTH_HEADER], dtype="<f4").astype(np.float64)
        with np.errstate(divide="ignore"):
            depth = np.where(raw > 0, a / (raw - b), 0.0)
        return depth.astype(np.float32)
    raise DatasetError(f"{where}: compressedDepth of {message.format!r} is not read")


def _decoded(data, where: str, mode: str | None) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        image = Image.open(io.BytesIO(bytes(data)))
        if image.size[0] * image.size[1] > MAX_FRAME_PIXELS:
            raise DatasetError(f"{where}: a compressed image of {image.size} pixels: not decoded")
        image.load()
    except (UnidentifiedImageError, OSError, SyntaxError) as error:
        raise DatasetError(f"{where}: undecodable compressed image ({error})") from None
    return np.asarray(image.convert(mode) if mode else image)
