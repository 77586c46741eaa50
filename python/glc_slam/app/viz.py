"""Live view of a run in rerun (optional extra: `pip install .[viz]`, rerun-sdk).

Streams per frame: the camera (pose and pinhole), the input colour and depth, the estimated
trajectory; per keyframe: the map rendered at the keyframe and the active submap's Gaussian
centres. With `spawn=True` a viewer window opens; otherwise (no display) everything goes to
an .rrd file that `rerun FILE.rrd` opens later. rerun is imported only when a viewer is made.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch


class RerunViewer:
    def __init__(self, rrd_path=None, spawn: bool = False, max_points: int = 50_000):
        try:
            import rerun as rr
        except ImportError as error:
            raise ImportError(
                "--viz rerun needs rerun-sdk: pip install 'glc_slam[viz]' (or rerun-sdk)"
            ) from error
        self.rr, self.max_points = rr, max_points
        rr.init("glc_slam", spawn=spawn)
        self.rrd_path = None
        if not spawn:
            self.rrd_path = Path(rrd_path or "glc_slam.rrd")
            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            rr.save(str(self.rrd_path))
        rr.log("world", rr.ViewCoordinates.RDF, static=True)  # OpenCV camera convention
        self.positions: list[np.ndarray] = []

    def log_frame(self, frame, result, system) -> None:
        rr = self.rr
        rr.set_time("frame", sequence=result.index)
        world_from_cam = result.world_from_cam
        k = frame.intrinsics
        rr.log(
            "world/camera",
            rr.Transform3D(translation=world_from_cam[:3, 3], mat3x3=world_from_cam[:3, :3]),
        )
        rr.log(
            "world/camera/image",
            rr.Pinhole(image_from_camera=k.K, width=k.width, height=k.height),
        )
        rr.log("world/camera/image/rgb", rr.Image(_u8(frame.rgb)))
        rr.log("world/camera/image/depth", rr.DepthImage(np.nan_to_num(frame.depth), meter=1.0))
        self.positions.append(world_from_cam[:3, 3].copy())
        rr.log("world/trajectory", rr.LineStrips3D([np.asarray(self.positions)]))
        if result.is_keyframe:
            self._log_keyframe(system, world_from_cam, frame)

    def _log_keyframe(self, system, world_from_cam, frame) -> None:
        from glc_slam.ops.render import rasterize

        rr, submap = self.rr, system.active_submap
        if submap is None or submap.count == 0:
            return
        view = torch.as_tensor(np.linalg.inv(world_from_cam), dtype=torch.float32)
        with torch.no_grad():
            out = rasterize(
                **submap.render_args(),
                cam_from_world=view.to(submap.device),
                K=frame.intrinsics.K,
                width=frame.width,
                height=frame.height,
            )
        rr.log("world/camera/image/render", rr.Image(_u8(out.color.clamp(0, 1).cpu().numpy())))
        means = submap.tensors["means"].detach().cpu().numpy()
        colors = submap.tensors["colors"].detach().clamp(0, 1).cpu().numpy()
        if len(means) > self.max_points:
            pick = np.linspace(0, len(means) - 1, self.max_points).astype(np.int64)
            means, colors = means[pick], colors[pick]
        rr.log(f"world/map/submap_{submap.id:03d}", rr.Points3D(means, colors=_u8(colors)))

    def close(self) -> None:
        self.rr.disconnect()


def _u8(image: np.ndarray) -> np.ndarray:
    return (np.clip(np.nan_to_num(image), 0, 1) * 255).astype(np.uint8)
