"""Dataset loaders on the shared real data and on tiny fixtures written here; bad input."""

import json
import warnings

import numpy as np
import pytest
from PIL import Image

from conftest import SEVEN, SHARED_DATA
from glc_slam import datasets
from glc_slam.datasets import DatasetError
from glc_slam.io.tum import write_tum

REPLICA = SHARED_DATA / "replica_room0_first20"


def _need(path):
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/data is beside the checkout only)")


def _png16(path, array):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(array, dtype=np.uint16)).save(path)


def _rgb(path, h=24, w=32, value=100):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((h, w, 3), value, np.uint8)).save(path)


def test_seven_scenes_shared_clip():
    _need(SEVEN)
    seq = datasets.open(SEVEN)
    assert isinstance(seq, datasets.SevenScenes) and len(seq) == 50
    frame = seq[0]
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.float32
    assert frame.rgb.min() >= 0 and frame.rgb.max() <= 1
    assert frame.depth.dtype == np.float32 and 0.3 < np.median(frame.depth[frame.depth > 0]) < 5
    assert frame.intrinsics.fx == 585 and frame.intrinsics.cx == 320
    assert frame.world_from_cam.shape == (4, 4) and frame.timestamp == 150.0
    small = datasets.open(SEVEN, stride=5, max_frames=4, resize=(320, 240))
    assert len(small) == 4 and small[3].timestamp == 165.0
    assert small[0].rgb.shape == (240, 320, 3) and small[0].intrinsics.fx == pytest.approx(292.5)
    assert small.ground_truth().shape == (4, 4, 4)


def test_replica_shared_clip():
    _need(REPLICA)
    seq = datasets.open(REPLICA)
    assert isinstance(seq, datasets.Replica) and len(seq) == 20
    frame = seq[19]
    assert frame.rgb.shape == (680, 1200, 3) and frame.intrinsics.cx == 599.5
    assert frame.index == 19 and np.allclose(frame.world_from_cam[3], [0, 0, 0, 1])
    assert frame.depth.max() < 20


def test_replica_pairs_colour_and_depth_by_frame_number(tmp_path):
    _need(REPLICA)
    copy = tmp_path / "room0"
    (copy / "results").mkdir(parents=True)
    for name in ("cam_params.json", "traj.txt"):
        (copy / name).symlink_to((REPLICA / name).resolve())
    for path in (REPLICA / "results").iterdir():
        if path.name not in ("frame000003.jpg", "depth000007.png"):  # one missing on each side
            (copy / "results" / path.name).symlink_to(path.resolve())
    with pytest.warns(UserWarning, match="2 frame numbers have only a colour or only a depth"):
        seq = datasets.open(copy)
    whole = datasets.open(REPLICA)
    assert len(seq) == 18
    frame = seq[6]  # frame number 8: after both gaps
    assert frame.timestamp == 8.0
    assert np.array_equal(frame.depth, whole[8].depth) and np.array_equal(frame.rgb, whole[8].rgb)
    assert np.allclose(seq.ground_truth()[6], whole.ground_truth()[8])


def test_a_bad_replica_camera_or_trajectory_file_is_named(tmp_path):
    _need(REPLICA)
    copy = tmp_path / "room0"
    copy.mkdir()
    (copy / "results").symlink_to((REPLICA / "results").resolve())
    camera = json.loads((REPLICA / "cam_params.json").read_text())["camera"]
    (copy / "traj.txt").symlink_to((REPLICA / "traj.txt").resolve())
    for change, fault in (
        ({"fx": "a"}, "cam_params.json: fx must be a number, got 'a'"),
        ({"w": 1200.5}, "cam_params.json: w must be a whole number of pixels"),
        ({"scale": 0}, "cam_params.json: scale must be > 0, got 0"),
    ):
        (copy / "cam_params.json").write_text(json.dumps({"camera": {**camera, **change}}))
        with pytest.raises(DatasetError, match=fault):
            datasets.open(copy)
    (copy / "cam_params.json").write_text(json.dumps({"camera": camera}))
    (copy / "traj.txt").unlink()
    (copy / "traj.txt").write_text("1 0 0 x\n")
    with pytest.raises(DatasetError, match="traj.txt: not rows of numbers"):
        datasets.open(copy)


def test_back_projected_depth_agrees_across_frames():
    """World points of a frame lie on the surface seen by another frame: the median distance
    to the other frame's nearest back-projected point measures depth + pose consistency.
    Replica (rendered depth, exact poses): measured 3.9 mm, about the sampling spacing of the
    subsampled clouds, bound 1 cm; 7-Scenes (Kinect depth noise of ~1 cm at 2 m plus the
    millimetres of KinectFusion pose error): measured 7.5-12.5 mm, bound 2.5 cm. With the
    wrong pose (another frame's) the same measure is 6-10 cm, so the bounds have teeth."""
    from scipy.spatial import cKDTree

    cases = []
    if REPLICA.exists():
        cases.append((datasets.open(REPLICA), [(0, 10), (5, 19)], 0.01))
    if SEVEN.exists():
        cases.append((datasets.open(SEVEN), [(0, 10), (20, 35), (30, 49)], 0.025))
    if not cases:
        pytest.skip("no shared data")
    for seq, pairs, bound in cases:
        for i, j in pairs:
            a, b = seq[i], seq[j]
            points_a = a.points_world()[::7]
            tree = cKDTree(b.points_world()[::3])
            median = float(np.median(tree.query(points_a)[0]))
            assert median < bound, f"{seq.path.name} frames {i},{j}: median {median:.4f} m"
            wrong = a.points_cam()[::7] @ b.world_from_cam[:3, :3].T + b.world_from_cam[:3, 3]
            assert float(np.median(tree.query(wrong)[0])) > 3 * median


def test_tum_fixture_association_and_crop(tmp_path):
    root = tmp_path / "rgbd_dataset_freiburg3_fixture"
    rgb_lines, depth_lines = ["# rgb"], ["# depth"]
    for k in range(4):
        t = 100.0 + 0.1 * k
        _rgb(root / f"rgb/{t:.6f}.png", 480, 640, 50 + k)
        _png16(root / f"depth/{t + 0.005:.6f}.png", np.full((480, 640), 5000 * (1 + k)))
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + 0.005:.6f} depth/{t + 0.005:.6f}.png")
    depth_lines.append("200.000000 depth/orphan.png")  # no colour within max_dt: ignored
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, 0, 3] = [0.0, 0.1, 0.2]
    write_tum(
        root / "groundtruth.txt", np.array([100.0, 100.1, 100.2]), poses
    )  # no pose for frame 4
    seq = datasets.open(root, crop_edge=8)
    assert isinstance(seq, datasets.TumRgbd) and seq.camera == "fr3"
    assert len(seq) == 3  # the frame without a ground-truth pose is skipped
    frame = seq[2]
    assert frame.rgb.shape == (464, 624, 3)
    assert frame.intrinsics.cx == pytest.approx(320.1 - 8)
    assert np.allclose(frame.depth, 3.0) and frame.world_from_cam[0, 3] == pytest.approx(0.2)
    assert frame.timestamp == pytest.approx(100.2)
    # A zero quaternion: that frame's ground truth is NaN (kept out of the ATE), named once.
    lines = (root / "groundtruth.txt").read_text().splitlines()
    lines[-1] = lines[-1].rsplit(" ", 4)[0] + " 0 0 0 0"
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match=rf"groundtruth.txt:{len(lines)}: the pose has a zero"):
        seq = datasets.open(root)
    assert len(seq) == 3 and np.isnan(seq.ground_truth()[2]).all()
    assert np.isfinite(seq.ground_truth()[:2]).all()
    lines[-1] = lines[-1].split()[0] + " a b c d e f g"
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=rf"groundtruth.txt:{len(lines)}: could not convert"):
        datasets.open(root)
    with pytest.raises(TypeError, match="crop_edge must be an integer, got 1.5"):
        datasets.open(root, crop_edge=1.5)
    with pytest.raises(ValueError, match="max_dt must be >= 0"):
        datasets.open(root, max_dt=-1)
    # Ground truth whose clock is shifted past every frame: said so, with both time spans.
    write_tum(root / "groundtruth.txt", np.array([5000.0, 5000.1, 5000.2]), poses)
    with pytest.raises(
        DatasetError,
        match=r"groundtruth.txt: no pose within 0.02 s of any frame \(its timestamps "
        r"5000.000-5000.200 s, the frames' 100.000-100.300 s\): shifted timestamps",
    ):
        datasets.open(root)


def test_tum_fr1_is_undistorted(tmp_path):
    root = tmp_path / "rgbd_dataset_freiburg1_fixture"
    grid = (np.indices((480, 640)).sum(0) // 20 % 2 * 255).astype(np.uint8)
    root.mkdir()
    Image.fromarray(np.stack([grid] * 3, -1)).save(root / "c.png")
    _png16(root / "d.png", np.full((480, 640), 10000))
    (root / "rgb.txt").write_text("1.0 c.png\n")
    (root / "depth.txt").write_text("1.0 d.png\n")
    frame = datasets.open(root)[0]
    assert not np.allclose(frame.rgb[..., 0], grid / 255.0)  # the remap moved pixels
    assert set(np.unique(frame.depth)) <= {0.0, 2.0}  # nearest: no invented depth values


def test_scannet_fixture_resizes_colour_and_skips_bad_poses(tmp_path):
    (tmp_path / "pose").mkdir()
    (tmp_path / "intrinsic").mkdir()
    for k in range(3):
        _rgb(tmp_path / f"color/{k}.jpg", 48, 64)
        _png16(tmp_path / f"depth/{k}.png", np.full((24, 32), 1500))
        pose = np.eye(4) if k != 1 else np.full((4, 4), -np.inf)
        np.savetxt(tmp_path / "pose" / f"{k}.txt", pose)
    np.savetxt(
        tmp_path / "intrinsic/intrinsic_depth.txt",
        np.diag([30.0, 30.0, 1.0, 1.0])
        + np.array([[0, 0, 15.5, 0], [0, 0, 11.5, 0], [0, 0, 0, 0], [0, 0, 0, 0]]),
    )
    with pytest.warns(UserWarning, match="1.txt: pose has inf/nan"):
        seq = datasets.open(tmp_path)
        assert len(seq) == 2
    frame = seq[1]
    assert frame.rgb.shape == (24, 32, 3) and frame.timestamp == 2.0
    assert np.allclose(frame.depth, 1.5) and frame.intrinsics.cx == 15.5


def _folder(tmp_path, n=3, h=24, w=32):
    for k in range(n):
        _rgb(tmp_path / f"rgb/{k:04d}.png", h, w)
        _png16(tmp_path / f"depth/{k:04d}.png", np.full((h, w), 2000))
    info = dict(fx=30, fy=30, cx=15.5, cy=11.5, width=w, height=h, depth_scale=1000)
    (tmp_path / "intrinsics.json").write_text(json.dumps(info))
    return tmp_path


def _intrinsics(root, **changes):
    info = json.loads((root / "intrinsics.json").read_text())
    (root / "intrinsics.json").write_text(json.dumps({**info, **changes}))


def test_generic_folder(tmp_path):
    root = _folder(tmp_path)
    seq = datasets.open(root)
    assert isinstance(seq, datasets.Folder) and len(seq) == 3
    assert np.allclose(seq[2].depth, 2.0) and seq[2].world_from_cam is None


def test_write_folder_round_trips_and_never_mixes_into_another_dataset(tmp_path):
    sequence = datasets.Synthetic(width=32, height=24, num_frames=100, max_frames=3)
    frames = list(sequence)
    frames[1].depth[0, :4] = [np.nan, np.inf, -np.inf, -1.0]  # no measurement, all of them
    root = datasets.write_folder(tmp_path / "data", frames, sequence.intrinsics)
    back = datasets.open(root)
    assert len(back) == 3 and (back[1].depth[0, :4] == 0).all()
    assert np.abs(back[2].depth - frames[2].depth).max() < 0.6e-3  # millimetre steps
    assert np.allclose(back.ground_truth(), sequence.ground_truth(), atol=1e-6)
    with pytest.raises(FileExistsError, match="holds a dataset already"):
        datasets.write_folder(root, frames[:1], sequence.intrinsics)
    assert len(datasets.open(root)) == 3  # untouched
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "linked").mkdir()
    (tmp_path / "linked" / "rgb").symlink_to(elsewhere)
    with pytest.raises(FileExistsError, match=r"linked/rgb is a symbolic link"):
        datasets.write_folder(tmp_path / "linked", frames[:1], sequence.intrinsics)
    assert not any(elsewhere.iterdir())  # nothing written through the link


@pytest.mark.parametrize(
    "breakage,match",
    [
        (
            lambda r: (r / "depth/0001.png").unlink(),
            r"depth: no depth image 0001.png for .*0001.png",
        ),
        (lambda r: (r / "rgb/0001.png").unlink(), r"rgb: no colour image named 0001"),
        (
            lambda r: (r / "rgb/0002.png").write_bytes((r / "rgb/0002.png").read_bytes()[:60]),
            r"0002.png: unreadable image",
        ),
        (
            lambda r: _rgb(r / "rgb/0002.png", 20, 32),
            r"0002.png: its header says 32x20 pixels, the sequence's frames are 32x24",
        ),
        (
            lambda r: _rgb(r / "rgb/0001.jpg"),
            r"rgb/0001.png and .*rgb/0001.jpg: two colour images for frame 0001",
        ),
        (
            lambda r: Image.fromarray(np.zeros((24, 32), np.uint8)).save(r / "depth/0000.png"),
            r"0000.png: depth must be a single-channel 16-bit PNG",
        ),
        (lambda r: (r / "intrinsics.json").write_text('{"fx": 30}'), r"missing entry 'fy'"),
        (
            lambda r: _intrinsics(r, fx=1e-30),
            r"intrinsics.json: fx = 1e-30 px gives a field of view outside 5-170 degrees",
        ),
        (lambda r: _intrinsics(r, fy=1e30), r"intrinsics.json: fy = 1e\+30 px gives a field"),
        (lambda r: _intrinsics(r, cx=5000), r"intrinsics.json: cx = 5000 lies outside the image"),
    ],
)
def test_bad_folder_input_names_the_file(tmp_path, breakage, match):
    root = _folder(tmp_path)
    breakage(root)
    with pytest.raises(DatasetError, match=match):
        seq = datasets.open(root, kind="folder")
        list(seq)


def test_empty_and_unknown_folders(tmp_path):
    with pytest.raises(DatasetError, match="not a known RGB-D layout"):
        datasets.open(tmp_path)
    (tmp_path / "depth").mkdir()
    (tmp_path / "intrinsics.json").write_text(
        json.dumps(dict(fx=1, fy=1, cx=0, cy=0, width=4, height=4, depth_scale=1000))
    )
    with pytest.raises(DatasetError, match="no .png depth images"):
        datasets.open(tmp_path)
    with pytest.raises(ValueError, match="kind must be one of"):
        datasets.open(tmp_path, kind="kitti")


def test_sequence_options_are_checked(tmp_path):
    root = _folder(tmp_path)
    with pytest.raises(ValueError, match="stride must be >= 1"):
        datasets.open(root, stride=0)
    with pytest.raises(IndexError, match="out of range"):
        datasets.open(root)[5]
    with pytest.raises(IndexError, match="out of range"):
        datasets.open(root)[-9]
    # A float would be truncated (a stride of 1.5 read as 1), a string fail much later.
    with pytest.raises(TypeError, match=r"stride must be an integer, got 1.5"):
        datasets.open(root, stride=1.5)
    with pytest.raises(TypeError, match="max_frames must be an integer"):
        datasets.open(root, max_frames="2")
    with pytest.raises(TypeError, match="resize width must be an integer, got 320.5"):
        datasets.open(root, resize=(320.5, 240))
    with pytest.raises(ValueError, match=r"resize must be \(width, height\), got '320x240'"):
        datasets.open(root, resize="320x240")
    with pytest.raises(TypeError, match="not a slice"):
        datasets.open(root)[0:2]
    with pytest.raises(TypeError, match="frame index must be an integer"):
        datasets.open(root)[1.0]
    assert datasets.open(root, stride=np.int64(1), resize=[np.int32(4), 4])[np.int64(-1)].index == 2
    with pytest.raises(ValueError, match="width must be >= 2, got 0"):
        datasets.Synthetic(width=0)
    with pytest.raises(TypeError, match="seed must be an integer, got 'a'"):
        datasets.Synthetic(seed="a")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(datasets.open(root, max_frames=2)) == 2


def _png_claiming(path, width: int, height: int):
    """A 57-byte PNG whose header claims width x height pixels (and holds none)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b""))
    return path


def test_a_frame_of_another_size_than_the_sequences_is_refused_from_its_header(tmp_path):
    """A frame whose header differs from intrinsics.json's size is a DatasetError naming it
    before decoding (the header-only file would be "unreadable" if it were decoded)."""
    root = _folder(tmp_path / "data", n=3)
    _png_claiming(root / "depth/0002.png", 640, 480)
    with pytest.raises(DatasetError, match=r"0002.png: its header says 640x480 pixels, the seq"):
        datasets.open(root)[2]


def test_a_frame_whose_header_claims_a_huge_image_is_skipped_undecoded(tmp_path):
    from glc_slam.app.run import default_config_path, run
    from glc_slam.config import SystemConfig
    from glc_slam.datasets.base import read_color

    bomb = _png_claiming(tmp_path / "bomb.png", 20000, 20000)
    with pytest.raises(datasets.DatasetError, match=r"bomb.png: unreadable image .*bomb"):
        read_color(bomb)  # was Pillow's DecompressionBombError, which stopped the run
    large = _png_claiming(tmp_path / "large.png", 12000, 9000)  # under Pillow's limit
    with pytest.raises(datasets.DatasetError, match=r"large.png: its header says 12000x9000"):
        read_color(large)  # was decoded (3.4 GB) before the frame was skipped for its size
    sequence = datasets.Synthetic(width=48, height=36, num_frames=100, max_frames=4)
    data = datasets.write_folder(tmp_path / "data", sequence, sequence.intrinsics)
    second = sorted((data / "rgb").iterdir())[1]
    _png_claiming(second, 20000, 20000)
    config = SystemConfig.from_yaml(
        default_config_path(),
        [
            "data.kind=folder",
            f"data.path={data}",
            "device=cpu",
            "loop.enabled=false",
            "mapping.iterations=2",
            "mapping.first_iterations=4",
            "outputs.mesh_voxel_size=0",
            "outputs.renders=0",
        ],
    )
    metrics = run(config, tmp_path / "run", progress=None)
    assert metrics["frames"] == 3
    assert [s["frame"] for s in metrics["skipped_frames"]] == [1]
    assert "decompression bomb" in metrics["skipped_frames"][0]["reason"]
