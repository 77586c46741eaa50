"""ROS bags as a dataset (glc_slam.datasets.rosbag): bags written with rosbags' own writers
from the synthetic scene, raw and compressed images, both depth encodings, ROS 1 and ROS 2,
read back equal to the folder dataset of the same frames; broken bags give one-line errors."""

from __future__ import annotations

import io

import numpy as np
import pytest

pytest.importorskip("rosbags")

from PIL import Image  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from glc_slam import datasets  # noqa: E402
from glc_slam.datasets import DatasetError  # noqa: E402
from glc_slam.datasets.rosbag import COMPRESSED_DEPTH_HEADER  # noqa: E402

WIDTH, HEIGHT, FRAMES = 48, 36, 4


def _frames():
    """The folder dataset of the synthetic frames (what the bags must read back as)."""
    return list(datasets.Synthetic(width=WIDTH, height=HEIGHT, num_frames=60, max_frames=FRAMES))


class _Bag:
    """Writes one bag with rosbags' writer: ROS 1 (.bag) or ROS 2 (a folder; ros2="mcap" for
    MCAP storage, else sqlite3)."""

    def __init__(self, path, ros2):
        self.ros2 = bool(ros2)
        self.store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
        if ros2:
            from rosbags.rosbag2 import StoragePlugin, Writer

            storage = StoragePlugin.MCAP if ros2 == "mcap" else StoragePlugin.SQLITE3
            self.writer = Writer(path, version=8, storage_plugin=storage)
        else:
            from rosbags.rosbag1 import Writer

            self.writer = Writer(path)
        self.writer.open()
        self.connections = {}

    def header(self, stamp: float, frame_id: str = "camera"):
        Header = self.store.types["std_msgs/msg/Header"]
        Time = self.store.types["builtin_interfaces/msg/Time"]
        sec = int(stamp)
        time = Time(sec=sec, nanosec=int(round((stamp - sec) * 1e9)))
        return Header(stamp=time, frame_id=frame_id) if self.ros2 else Header(0, time, frame_id)

    def write(self, topic: str, message, stamp: float) -> None:
        msgtype = message.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.store
            )
        serialize = self.store.serialize_cdr if self.ros2 else self.store.serialize_ros1
        self.writer.write(self.connections[topic], int(stamp * 1e9), serialize(message, msgtype))

    def image(self, stamp: float, array: np.ndarray, encoding: str):
        Image_ = self.store.types["sensor_msgs/msg/Image"]
        data = np.ascontiguousarray(array)
        step = data.shape[1] * data.itemsize * (data.shape[2] if data.ndim == 3 else 1)
        flat = np.frombuffer(data.tobytes(), dtype=np.uint8)
        return Image_(self.header(stamp), data.shape[0], data.shape[1], encoding, 0, step, flat)

    def compressed(self, stamp: float, payload: bytes, format_: str):
        Compressed = self.store.types["sensor_msgs/msg/CompressedImage"]
        return Compressed(self.header(stamp), format_, np.frombuffer(payload, dtype=np.uint8))

    def camera_info(self, stamp: float, K: np.ndarray, D=(0.0, 0.0, 0.0, 0.0, 0.0)):
        Info = self.store.types["sensor_msgs/msg/CameraInfo"]
        Roi = self.store.types["sensor_msgs/msg/RegionOfInterest"]
        P = np.zeros((3, 4))
        P[:, :3] = K
        return Info(
            self.header(stamp), HEIGHT, WIDTH, "plumb_bob", np.asarray(D, dtype=np.float64),
            K.reshape(-1).astype(np.float64), np.eye(3).reshape(-1), P.reshape(-1), 0, 0,
            Roi(0, 0, 0, 0, False),
        )  # fmt: skip

    def pose(self, stamp: float, world_from_cam: np.ndarray):
        from glc_slam.ops.se3 import quat_xyzw_from_rotation

        types = self.store.types
        x, y, z, w = quat_xyzw_from_rotation(world_from_cam[:3, :3])
        position = types["geometry_msgs/msg/Point"](*world_from_cam[:3, 3])
        orientation = types["geometry_msgs/msg/Quaternion"](x, y, z, w)
        pose = types["geometry_msgs/msg/Pose"](position, orientation)
        return types["geometry_msgs/msg/PoseStamped"](self.header(stamp, "world"), pose)

    def close(self) -> None:
        self.writer.close()


def _png(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


def _write_bag(path, ros2=False, color="rgb8", depth="16UC1", poses=True, extra=None):
    """The synthetic frames as a bag at `path`; color: rgb8 / bgr8 / mono8 / png; depth:
    16UC1 / 32FC1 / compressed16; extra(bag) adds messages."""
    bag = _Bag(path, ros2)
    frames = _frames()
    bag.write("/camera/rgb/camera_info", bag.camera_info(0.0, frames[0].intrinsics.K), 0.0)
    for frame in frames:
        stamp = 100.0 + frame.timestamp
        rgb8 = (np.clip(frame.rgb, 0, 1) * 255 + 0.5).astype(np.uint8)
        if color == "png":
            bag.write("/camera/rgb/image_color", bag.compressed(stamp, _png(rgb8), "png"), stamp)
        elif color == "bgr8":
            bag.write("/camera/rgb/image_color", bag.image(stamp, rgb8[..., ::-1], "bgr8"), stamp)
        else:
            bag.write("/camera/rgb/image_color", bag.image(stamp, rgb8, color), stamp)
        millimetres = np.clip(np.round(frame.depth * 1000), 0, 65535).astype(np.uint16)
        depth_stamp = stamp + 0.005  # a depth image a few milliseconds after its colour
        if depth == "32FC1":
            metres = (millimetres / 1000.0).astype(np.float32)
            message = bag.image(depth_stamp, metres, "32FC1")
        elif depth == "compressed16":
            header = np.zeros(3, dtype="<i4").tobytes()  # format enum + two unused floats
            assert len(header) == COMPRESSED_DEPTH_HEADER
            payload = header + _png(millimetres)
            message = bag.compressed(depth_stamp, payload, "16UC1; compressedDepth png")
        else:
            message = bag.image(depth_stamp, millimetres, depth)
        bag.write("/camera/depth/image", message, depth_stamp)
        if poses:
            bag.write("/groundtruth", bag.pose(stamp, frame.world_from_cam), stamp)
    if extra is not None:
        extra(bag)
    bag.close()
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The same frames through the folder dataset (8-bit colour, millimetre depth)."""
    frames = _frames()
    out = tmp_path_factory.mktemp("folder")
    datasets.write_folder(out, frames, frames[0].intrinsics, depth_scale=1000.0)
    return datasets.open(out)


def _assert_same_frames(bag_sequence, folder_sequence, mono=False):
    assert len(bag_sequence) == len(folder_sequence) == FRAMES
    assert bag_sequence.intrinsics == folder_sequence.intrinsics
    for got, want in zip(bag_sequence, folder_sequence, strict=True):
        if mono:
            np.testing.assert_array_equal(got.rgb[..., 0], got.rgb[..., 2])
        else:
            np.testing.assert_array_equal(got.rgb, want.rgb)
        np.testing.assert_array_equal(got.depth, want.depth)
        assert got.timestamp == pytest.approx(100.0 + want.timestamp, abs=1e-6)


@pytest.mark.parametrize(
    "ros2,color,depth",
    [
        (False, "rgb8", "16UC1"),
        (False, "bgr8", "32FC1"),
        (False, "png", "compressed16"),
        (True, "rgb8", "32FC1"),
        (True, "png", "16UC1"),
        (True, "mono8", "compressed16"),
        ("mcap", "bgr8", "16UC1"),
    ],
)
def test_a_bag_reads_as_the_folder_of_the_same_frames(tmp_path, folder, ros2, color, depth):
    path = _write_bag(tmp_path / ("ros2_bag" if ros2 else "clip.bag"), ros2, color, depth)
    assert datasets.detect(path) == "rosbag"
    sequence = datasets.open(path, pose_topic="/groundtruth")
    _assert_same_frames(sequence, folder, mono=color == "mono8")
    for got, want in zip(sequence, folder, strict=True):
        np.testing.assert_allclose(got.world_from_cam, want.world_from_cam, atol=1e-6)
    assert datasets.open(path)[0].world_from_cam is None  # no pose topic named: no ground truth


def test_a_run_on_a_bag_equals_the_run_on_the_folder(tmp_path):
    """Without ground truth (both start at the identity: a first pose read from text and one
    from a message differ in their last digits, which this tiny run amplifies)."""
    from glc_slam import System, SystemConfig

    path = _write_bag(tmp_path / "clip.bag")
    frames = _frames()
    datasets.write_folder(tmp_path / "folder", frames, frames[0].intrinsics, depth_scale=1000.0)
    (tmp_path / "folder" / "poses.txt").unlink()
    overrides = ["device=cpu", "loop.enabled=false", "mapping.iterations=2"]
    trajectories = []
    for sequence in (datasets.open(path), datasets.open(tmp_path / "folder")):
        system = System(SystemConfig().with_overrides(overrides))
        for frame in sequence:
            system.process(frame)
        trajectories.append(system.trajectory())
    np.testing.assert_array_equal(trajectories[0], trajectories[1])


def test_glc_slam_run_takes_a_bag_with_its_topics(tmp_path):
    from glc_slam.app.run import open_sequence
    from glc_slam.config import SystemConfig

    path = _write_bag(tmp_path / "clip.bag")
    config = SystemConfig().with_overrides(
        ["data.kind=auto", f"data.path={path}", "data.pose_topic=/groundtruth"]
    )
    sequence = open_sequence(config)
    assert len(sequence) == FRAMES and sequence[0].world_from_cam is not None
    wrong = config.with_overrides(["data.kind=folder"])
    with pytest.raises(ValueError, match="data.pose_topic is for ROS bags"):
        open_sequence(wrong)


def test_two_colour_topics_are_an_error_listing_them_until_one_is_chosen(tmp_path, folder):
    def second_camera(bag):
        frame = _frames()[0]
        rgb8 = (frame.rgb * 255).astype(np.uint8)
        bag.write("/camera2/rgb/image_color", bag.image(100.0, rgb8, "rgb8"), 100.0)

    path = _write_bag(tmp_path / "two.bag", extra=second_camera)
    with pytest.raises(DatasetError, match=r"2 color topics \(/camera/rgb/image_color, /camera2"):
        datasets.open(path)
    chosen = datasets.open(path, color_topic="/camera/rgb/image_color")
    _assert_same_frames(chosen, folder)
    with pytest.raises(DatasetError, match="color_topic '/nope' is not in the bag"):
        datasets.open(path, color_topic="/nope")


@pytest.mark.parametrize(
    "case,match",
    [
        ("no_depth", "no depth topic in the bag"),
        ("unknown_encoding", "depth encoding '8UC3' is not read"),
        ("wrong_size", "32x24 pixels, the camera info says 48x36"),
        ("no_camera_info", "no camera info topic in the bag"),
        ("distortion", "distortion model 'equidistant'"),
        ("truncated", "unreadable bag"),
    ],
)
def test_broken_bags_give_one_line_errors(tmp_path, case, match):
    path = tmp_path / "broken.bag"
    if case == "truncated":
        _write_bag(path)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    else:
        bag = _Bag(path, ros2=False)
        frame = _frames()[0]
        if case != "no_camera_info":
            info = bag.camera_info(0.0, frame.intrinsics.K)
            if case == "distortion":
                info.distortion_model, info.D = "equidistant", np.array([0.1, 0.0, 0.0, 0.0])
            bag.write("/camera/rgb/camera_info", info, 0.0)
        rgb8 = (frame.rgb * 255).astype(np.uint8)
        bag.write("/camera/rgb/image_color", bag.image(100.0, rgb8, "rgb8"), 100.0)
        depth = np.full((HEIGHT, WIDTH), 1500, dtype=np.uint16)
        if case == "unknown_encoding":
            message = bag.image(100.0, np.zeros((HEIGHT, WIDTH, 3), np.uint8), "8UC3")
            bag.write("/camera/depth/image", message, 100.0)
            bag.write("/camera/depth2/image", bag.image(100.0, depth, "16UC1"), 100.0)
        elif case == "wrong_size":
            bag.write("/camera/depth/image", bag.image(100.0, depth[:24, :32], "16UC1"), 100.0)
        elif case != "no_depth":
            bag.write("/camera/depth/image", bag.image(100.0, depth, "16UC1"), 100.0)
        bag.close()
    with pytest.raises(DatasetError, match=match) as error:
        sequence = datasets.open(
            path, depth_topic="/camera/depth/image" if case == "unknown_encoding" else ""
        )
        sequence[0]
    assert "\n" not in str(error.value) and str(path) in str(error.value)


def test_a_tum_bag_reads_and_runs_as_its_folder(tmp_path):
    """TUM's own bag layout (rgb8 /camera/rgb/image_color, 32FC1 metres /camera/depth/image,
    a CameraInfo with ROS's default calibration), made here from the shared teddy clip's
    first frames at their recorded times: the frames equal the TUM folder reader's, with TUM's
    calibrated fr3 intrinsics (not the bag's defaults); its /tf ground truth is the folder's,
    and a run on it gives the folder's trajectory."""
    from conftest import TEDDY
    from glc_slam import System, SystemConfig
    from glc_slam.datasets.tum import read_list

    if not TEDDY.is_dir():
        pytest.skip(f"{TEDDY} not found")
    count = 5
    folder = datasets.TumRgbd(TEDDY, max_frames=count)
    rgb_stamps, rgb_rows = read_list(TEDDY / "rgb.txt", 2)
    depth_stamps, depth_rows = read_list(TEDDY / "depth.txt", 2)
    path = tmp_path / "rgbd_dataset_freiburg3_teddy.bag"
    bag = _Bag(path, ros2=False)
    default_K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    info = bag.camera_info(rgb_stamps[0], default_K)
    info.width, info.height = 640, 480
    bag.write("/camera/rgb/camera_info", info, rgb_stamps[0])
    first = folder[0].timestamp  # the folder skips frames before its ground truth starts
    rows = int(np.searchsorted(rgb_stamps, first)) + count + 2
    for stamp, row in list(zip(rgb_stamps, rgb_rows, strict=True))[:rows]:
        rgb8 = np.asarray(Image.open(TEDDY / row[0]).convert("RGB"))
        bag.write("/camera/rgb/image_color", bag.image(stamp, rgb8, "rgb8"), stamp)
    for stamp, row in list(zip(depth_stamps, depth_rows, strict=True))[:rows]:
        metres = (np.asarray(Image.open(TEDDY / row[0])).astype(np.int64) / 5000.0).astype(
            np.float32
        )
        bag.write("/camera/depth/image", bag.image(stamp, metres, "32FC1"), stamp)
    _write_tf(bag, TEDDY / "groundtruth.txt", rgb_stamps[0], rgb_stamps[rows])
    bag.close()
    sequence = datasets.open(path)
    assert sequence.intrinsics == folder.intrinsics  # fr3's calibration
    by_time = {round(frame.timestamp, 4): frame for frame in sequence}
    for want in folder:
        got = by_time[round(want.timestamp, 4)]
        np.testing.assert_array_equal(got.rgb, want.rgb)
        np.testing.assert_array_equal(got.depth, want.depth)
    kept = datasets.open(path, camera="info")
    assert kept.intrinsics.fx == 525.0  # the CameraInfo, when asked for
    # Ground truth from /tf, as TUM's bags hold it (/world -> /kinect at 100 Hz): the folder's.
    posed = datasets.open(path, pose_topic="/tf", pose_frames="world kinect", max_frames=count)
    assert len(posed) == count
    for got, want in zip(posed, folder, strict=True):
        assert got.timestamp == pytest.approx(want.timestamp, abs=1e-6)
        np.testing.assert_array_equal(got.world_from_cam, want.world_from_cam)
    # and the same run: the trajectory of the bag is the folder's
    small = dict(max_frames=count, resize=(160, 120))
    clips = (
        datasets.open(path, pose_topic="/tf", pose_frames="world kinect", **small),
        datasets.TumRgbd(TEDDY, **small),
    )
    trajectories = []
    for clip in clips:
        system = System(SystemConfig().with_overrides(FAST_RUN))
        for frame in clip:
            system.process(frame)
        trajectories.append(system.trajectory())
    np.testing.assert_array_equal(trajectories[0], trajectories[1])
    with pytest.raises(DatasetError, match="name the two with data.pose_frames"):
        datasets.open(path, pose_topic="/tf")
    with pytest.raises(DatasetError, match="no transform from 'world' to 'camera'"):
        datasets.open(path, pose_topic="/tf", pose_frames="world camera")


FAST_RUN = [
    "device=cpu",
    "loop.enabled=false",
    "mapping.iterations=2",
    "mapping.first_iterations=10",
]


def _write_tf(bag, groundtruth, start: float, stop: float) -> None:
    """TUM's ground-truth lines between start and stop as /tf messages (/world -> /kinect), in
    the tf/tfMessage type TUM's bags use (not in rosbags' ROS 1 store: registered here). The
    quaternion goes in normalised as the TUM reader normalises it, so that both give the same
    pose to the last bit."""
    from rosbags.typesys import get_types_from_msg

    bag.store.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf/msg/tfMessage")
    )
    types = bag.store.types
    for line in groundtruth.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        r = np.array([float(v) for v in line.split()])
        if not start - 0.05 <= r[0] <= stop + 0.05:
            continue
        x, y, z, w = r[4:8] / float(np.linalg.norm(r[4:8]))
        transform = types["geometry_msgs/msg/Transform"](
            types["geometry_msgs/msg/Vector3"](*r[1:4]),
            types["geometry_msgs/msg/Quaternion"](x, y, z, w),
        )
        stamped = types["geometry_msgs/msg/TransformStamped"](
            bag.header(r[0], "/world"), "/kinect", transform
        )
        bag.write("/tf", types["tf/msg/tfMessage"]([stamped]), r[0])


def test_a_camera_info_with_distortion_undistorts_both_images(tmp_path, folder):
    """plumb_bob D != 0: colour and depth are remapped to the distortion-free camera (the TUM
    reader's Undistorter: colour bilinear, depth nearest)."""
    from glc_slam.datasets.base import Undistorter

    distortion = [0.08, -0.02, 0.0, 0.0, 0.0]

    def distorted_info(bag):  # a second CameraInfo beside the colour topic's, chosen below
        info = bag.camera_info(0.0, _frames()[0].intrinsics.K, distortion)
        bag.write("/camera/distorted/camera_info", info, 0.0)

    path = _write_bag(tmp_path / "clip.bag", extra=distorted_info)
    sequence = datasets.open(path, camera_info_topic="/camera/distorted/camera_info")
    undistort = Undistorter(folder.intrinsics, distortion)
    got, raw = sequence[0], folder[0]
    assert not np.array_equal(got.rgb, raw.rgb)  # remapped
    np.testing.assert_array_equal(got.rgb, undistort(raw.rgb, False))
    np.testing.assert_array_equal(got.depth, undistort(raw.depth, True))
