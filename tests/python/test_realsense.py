"""The RealSense source (glc_slam.datasets.realsense) through pyrealsense2's own playback: no
camera is attached here, so the SDK's software device records the synthetic scene's frames
into a RealSense recording (its own writer, rs.recorder), and the source plays it with the
code a live camera runs but for the device open."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest

rs = pytest.importorskip("pyrealsense2")

from glc_slam import datasets  # noqa: E402
from glc_slam.app import cli  # noqa: E402
from glc_slam.config import default_config_path  # noqa: E402
from glc_slam.datasets.realsense import RealSense  # noqa: E402

WIDTH, HEIGHT, FRAMES = 64, 48, 8
CONFIG = str(default_config_path().parent / "realsense.yaml")
FAST = [
    "loop.enabled=false",
    "mapping.iterations=2",
    "mapping.first_iterations=5",
    "mapping.final_iterations=0",
    "outputs.mesh_voxel_size=0",
    "outputs.renders=0",
    "outputs.heldout_every=1",  # every non-keyframe: read back from the recording
    "keyframes.overlap_threshold=0.3",  # so that there are non-keyframes
    "device=cpu",
]


def _synthetic():
    """The frames the recording holds: 8-bit colour, depth in millimetres."""
    sequence = datasets.Synthetic(width=WIDTH, height=HEIGHT, num_frames=60, max_frames=FRAMES)
    frames = list(sequence)
    colour = [(np.clip(f.rgb, 0, 1) * 255 + 0.5).astype(np.uint8) for f in frames]
    depth = [np.clip(np.round(f.depth * 1000), 0, 65535).astype(np.uint16) for f in frames]
    return frames[0].intrinsics, colour, depth


def _record(path) -> None:
    """A RealSense recording written by the SDK from a software device: a depth sensor (z16,
    1 mm units) and a colour sensor (rgb8), the synthetic camera's intrinsics, 30 fps."""
    K, colour, depth = _synthetic()
    device = rs.software_device()
    sensors = {"depth": device.add_sensor("Depth"), "color": device.add_sensor("Color")}

    def stream(kind, fmt, bpp, uid):
        intrinsics = rs.intrinsics()
        intrinsics.width, intrinsics.height = WIDTH, HEIGHT
        intrinsics.fx, intrinsics.fy, intrinsics.ppx, intrinsics.ppy = K.fx, K.fy, K.cx, K.cy
        intrinsics.model, intrinsics.coeffs = rs.distortion.none, [0.0] * 5
        s = rs.video_stream()
        s.type, s.index, s.uid, s.width, s.height = kind, 0, uid, WIDTH, HEIGHT
        s.fps, s.bpp, s.fmt, s.intrinsics = 30, bpp, fmt, intrinsics
        return s

    profiles = {
        "depth": sensors["depth"].add_video_stream(stream(rs.stream.depth, rs.format.z16, 2, 0)),
        "color": sensors["color"].add_video_stream(stream(rs.stream.color, rs.format.rgb8, 3, 1)),
    }
    sensors["depth"].add_read_only_option(rs.option.depth_units, 0.001)
    recorder = rs.recorder(str(path), device)
    queue = rs.frame_queue(100)
    for name in ("depth", "color"):
        sensors[name].open(profiles[name])
        sensors[name].start(queue)
    time.sleep(1.0)  # the recorder's threads are up before the first frame (most times)
    for n in range(FRAMES):
        for name, image, bpp in (("depth", depth[n], 2), ("color", colour[n], 3)):
            frame = rs.software_video_frame()
            frame.pixels, frame.stride, frame.bpp = image, WIDTH * bpp, bpp
            frame.timestamp = 1000.0 + 1000.0 * n / 30  # milliseconds
            frame.domain, frame.frame_number = rs.timestamp_domain.hardware_clock, n
            frame.profile = profiles[name].as_video_stream_profile()
            sensors[name].on_video_frame(frame)
        time.sleep(0.05)
    for sensor in sensors.values():
        sensor.stop()
        sensor.close()
    del recorder  # the file is complete when the recorder goes


def _recorded_pairs(path) -> int:
    """How many colour/depth frame pairs the recording holds (a .db3 is SQLite: its messages
    per topic). Under load the SDK's recorder may miss a software device's first frames."""
    import sqlite3

    with sqlite3.connect(path) as db:
        counts = dict(
            db.execute(
                "SELECT t.name, COUNT(*) FROM messages m JOIN topics t ON m.topic_id = t.id "
                "GROUP BY t.name"
            ).fetchall()
        )
    images = {
        kind: sum(n for name, n in counts.items() if f"/{kind}_0/image/data" in name)
        for kind in ("Color", "Depth")
    }
    return min(images.values())


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("realsense") / "synthetic.db3"
    _record(path)
    return path


def test_playback_gives_the_recorded_frames_and_the_recording_reads_back_equal(recording, tmp_path):
    K, colour, depth = _synthetic()
    source = RealSense(playback=str(recording), record=str(tmp_path / "recorded"))
    assert source.live and source.intrinsics == K
    assert source.depth_scale == pytest.approx(0.001)
    frames = list(source.frames())
    # Every recorded pair is played back, in order; frames the recorder missed are counted
    # as dropped only between played ones (a gap in the frame numbers).
    assert len(frames) == _recorded_pairs(recording) >= FRAMES // 2
    assert len(frames) + source.dropped <= FRAMES
    for frame in frames:
        n = round((frame.timestamp - 1.0) * 30)  # which synthetic frame it is
        assert frame.timestamp == pytest.approx(1.0 + n / 30, abs=1e-6)
        np.testing.assert_array_equal((frame.rgb * 255).round().astype(np.uint8), colour[n])
        # Depth is aligned to colour by the SDK (rs.align): resampled, not copied, even with
        # the same intrinsics (it maps each depth pixel's corners): most pixels keep a
        # neighbour's value, a few fall into holes.
        truth = depth[n] / 1000.0
        valid = frame.depth > 0
        assert valid.mean() > 0.8
        assert np.median(np.abs(frame.depth - truth)[valid]) < 0.005
    recorded = datasets.open(tmp_path / "recorded")
    assert len(recorded) == len(frames) and recorded.intrinsics == K
    for live, offline in zip(frames, recorded, strict=True):
        np.testing.assert_array_equal(live.rgb, offline.rgb)
        np.testing.assert_array_equal(live.depth, offline.depth)
        assert live.timestamp == offline.timestamp


def test_a_live_run_writes_its_folder_and_reruns_offline_exactly(recording, tmp_path):
    record, live_out, offline_out = tmp_path / "frames", tmp_path / "live", tmp_path / "offline"
    args = ["run", CONFIG, f"data.playback={recording}", *FAST]
    assert cli.main([*args, "--record", str(record), "--out", str(live_out), "-q"]) == 0
    metrics = json.loads((live_out / "metrics.json").read_text())
    seen = (metrics["frames"], metrics["frames_dropped"], metrics["skipped_frames"])
    assert metrics["frames"] == len(datasets.open(record)) == _recorded_pairs(recording), seen
    assert metrics["frames"] + metrics["frames_dropped"] <= FRAMES, seen
    assert metrics["heldout_psnr_db"] is not None  # evaluated from the recording
    offline = ["run", CONFIG, "data.kind=folder", *FAST]
    assert cli.main([*offline, "--data", str(record), "--out", str(offline_out), "-q"]) == 0
    live_traj = (live_out / "traj_est.txt").read_text()
    assert live_traj == (offline_out / "traj_est.txt").read_text()
    # glc-slam eval reads the recording again (config.yaml names it), not the camera
    assert cli.main(["eval", str(live_out), "-q"]) == 0
    again = json.loads((live_out / "metrics.json").read_text())
    assert again["heldout_psnr_db"] == pytest.approx(metrics["heldout_psnr_db"], abs=1e-6)


def test_ctrl_c_finishes_a_live_run_with_the_frames_so_far(
    recording, tmp_path, monkeypatch, capsys
):
    """The first Ctrl-C (a real SIGINT) stops the stream after the frame in progress; the run
    folder is complete, with those frames."""
    frames = RealSense.frames

    def interrupted(self):
        for frame in frames(self):
            if frame.index == 3:
                os.kill(os.getpid(), signal.SIGINT)
            yield frame

    monkeypatch.setattr(RealSense, "frames", interrupted)
    out = tmp_path / "run"
    args = ["run", CONFIG, f"data.playback={recording}", *FAST]
    assert cli.main([*args, "--out", str(out), "-q"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames"] == 4  # frames 0-3: the one in progress completed
    assert len((out / "traj_est.txt").read_text().splitlines()) == 4
    assert "heldout_views" in metrics["unavailable"]  # no recording: nothing to read back
    assert cli.main(["eval", str(out)]) == 1  # its frames were not kept: a clear error
    assert "without data.record: its frames were not kept" in capsys.readouterr().err
    assert cli.main(["eval", str(out), "--no-render", "-q"]) == 0


def test_a_missing_recording_and_a_resumed_live_run_are_clear_errors(tmp_path, capsys):
    args = ["run", CONFIG, f"data.playback={tmp_path / 'none.db3'}"]
    assert cli.main([*args, "--out", str(tmp_path / "run")]) == 1
    assert "none.db3: RealSense recording not found" in capsys.readouterr().err
