"""An Intel RealSense camera, live or played back from one of its recordings, through
`pyrealsense2` (`pip install pyrealsense2`; on Linux it needs libusb-1.0).

Colour and depth streams at the asked size and rate, depth aligned to colour by the SDK
(rs.align), intrinsics from the colour stream and the depth scale from the depth sensor. The
live camera and a recording share all code but the device open: `playback=FILE` opens the
recording (played as fast as it is read, every frame) instead of a camera (by `serial` when
several are plugged in).

Frames are taken as they come; a frame set is used when both its colour and depth frames are
new. If SLAM falls behind a live camera the SDK's frame queue overflows and frames are lost:
they are counted (gaps in the colour frame numbers), never queued without bound. `record=DIR`
writes every frame used as a folder dataset (glc_slam.datasets.folder: colour, depth in the
device's units, intrinsics, timestamps), which reads back as the same Frames, so a live run
can be re-run offline exactly.
"""

from __future__ import annotations

import datetime
import logging
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import DatasetError
from glc_slam.datasets.folder import FolderRecorder
from glc_slam.frame import Frame

log = logging.getLogger("glc_slam")

WAIT_MS = 5000  # a live camera that sends nothing for this long is an error


class RealSense:
    """A stream of Frames from a RealSense device (module docstring). Not a Sequence: it has
    no length and no random access; `frames()` yields until the recording ends, the camera
    stops, or `max_frames` were used (0: no limit)."""

    live = True  # the run loop streams it (glc_slam.app.run)

    def __init__(
        self,
        serial: str = "",
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        playback: str = "",
        record: str = "",
        max_frames: int = 0,
    ):
        try:
            import pyrealsense2 as rs
        except ImportError as error:
            raise DatasetError(
                f"a RealSense camera needs pyrealsense2 (pip install pyrealsense2; {error})"
            ) from None
        self.rs = rs
        self.path = Path(playback) if playback else Path(f"realsense:{serial or 'first'}")
        if playback and not Path(playback).is_file():
            raise DatasetError(f"{playback}: RealSense recording not found")
        config = rs.config()
        if playback:
            config.enable_device_from_file(str(playback), repeat_playback=False)
            config.enable_stream(rs.stream.depth)  # as recorded
            config.enable_stream(rs.stream.color)
        else:
            if serial:
                config.enable_device(serial)
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
            config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        self.pipeline = rs.pipeline()
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as error:
            where = playback or (f"RealSense {serial}" if serial else "a RealSense camera")
            raise DatasetError(f"{where}: cannot start the streams ({error})") from None
        device = profile.get_device()
        if playback:
            # Every frame, as fast as it is read: the playback started in real time with the
            # pipeline and may have passed frames on (and dropped them) meanwhile, so it goes
            # back to the start once it waits for the reader.
            player = device.as_playback()
            player.pause()
            player.set_real_time(False)
            player.seek(datetime.timedelta(0))
            player.resume()
        self.depth_scale = float(device.first_depth_sensor().get_depth_scale())  # metres/unit
        stream = profile.get_stream(rs.stream.color).as_video_stream_profile()
        self.color_format = stream.format()
        if self.color_format not in (rs.format.rgb8, rs.format.bgr8):
            self.pipeline.stop()
            raise DatasetError(
                f"{self.path}: colour stream in {self.color_format} (rgb8 or bgr8 are read)"
            )
        color = stream.get_intrinsics()
        self.intrinsics = Intrinsics(
            color.fx, color.fy, color.ppx, color.ppy, color.width, color.height
        )
        if any(abs(c) > 0 for c in color.coeffs):
            log.warning(
                "%s: the colour stream has distortion %s; frames are used as they come",
                self.path,
                list(color.coeffs),
            )
        self.align = rs.align(rs.stream.color)
        self.max_frames = max_frames
        self.recorder = (
            FolderRecorder(record, self.intrinsics, 1.0 / self.depth_scale) if record else None
        )
        self.used = 0  # frames yielded
        self.dropped = 0  # frames the camera sent that were never used
        self._last = (-1, -1)  # the colour and depth frame numbers last used

    @property
    def output_intrinsics(self) -> Intrinsics:
        return self.intrinsics

    def ground_truth(self):
        return None  # a camera has none

    def frames(self):
        """Frames, index 0, 1, ... (the device's timestamps in seconds), until the stream
        ends; the recording folder is completed when the generator is closed."""
        try:
            while not self.max_frames or self.used < self.max_frames:
                pair = self._next_pair()
                if pair is None:
                    return
                yield self._frame(*pair)
        finally:
            self.close()

    def _next_pair(self):
        """The next (colour, depth) frames that are both new, None when the stream ended."""
        while True:
            ok, frames = self.pipeline.try_wait_for_frames(WAIT_MS)
            if not ok:
                if self.path.is_file():  # a recording: its end
                    return None
                raise DatasetError(f"{self.path}: no frames for {WAIT_MS} ms")
            frames = self.align.process(frames)
            color, depth = frames.get_color_frame(), frames.get_depth_frame()
            if not color or not depth:
                continue
            numbers = (color.get_frame_number(), depth.get_frame_number())
            if numbers[0] <= self._last[0] or numbers[1] <= self._last[1]:
                continue  # one of them was used already (the other stream moved on)
            if self._last[0] >= 0:
                self.dropped += max(0, numbers[0] - self._last[0] - 1)
            self._last = numbers
            return color, depth

    def _frame(self, color, depth) -> Frame:
        rgb8 = np.asanyarray(color.get_data()).copy()  # (H, W, 3) uint8
        if self.color_format == self.rs.format.bgr8:
            rgb8 = np.ascontiguousarray(rgb8[..., ::-1])
        raw = np.asanyarray(depth.get_data()).copy()  # (H, W) uint16 device units
        # As the folder reader divides (value / depth_scale in float64, then float32), so
        # that the recording reads back as the same Frames.
        depth_m = (raw / (1.0 / self.depth_scale)).astype(np.float32)
        stamp = color.get_timestamp() / 1000.0
        frame = Frame(
            self.used, stamp, rgb8.astype(np.float32) / 255.0, depth_m, self.intrinsics, None
        )
        if self.recorder is not None:
            self.recorder.add(self.used, stamp, rgb8, raw)
        self.used += 1
        return frame

    def close(self) -> None:
        if self.pipeline is not None:
            self.pipeline.stop()
            self.pipeline = None
        if self.recorder is not None:
            self.recorder.close()
        if self.dropped:
            log.warning(
                "%s: %d camera frames dropped (SLAM behind the camera)", self.path, self.dropped
            )

    def __repr__(self) -> str:
        k = self.intrinsics
        return f"RealSense({self.path}, {k.width}x{k.height})"
