"""A procedural, textured indoor scene, ray-cast analytically in numpy (not rendered with our
Gaussian rasterizer), seen along a smooth loop that returns to its start.

World frame: x right, y DOWN (floor at y = +1.4 m), z forward; cameras are OpenCV. The room is
the box [-3, 3] x [-1.4, 1.4] x [-3, 3] m with a few boxes (furniture) on the floor and spheres.
Every surface carries multi-scale texture (checks at 0.5 m, sines from 2 to 40 cycles per
metre with seeded phases) and Lambert shading from a fixed light, so that photometric
tracking has gradients at several scales.

The camera circles the room centre looking outwards, bobbing and swaying a little, and runs
about 8 % past a full turn, so the last frames revisit the first views (a loop to close).

Sensor model (Kinect-like, Nguyen et al. 2012): axial noise sigma(z) = 0.0012 + 0.0019
(z - 0.4)^2 m, quantisation to steps of 0.0028 z^2 m (disparity), holes where the surface is
seen at a grazing angle (|cos| < 0.2) or beyond 5 m, and 0.5 % random dropouts; colour noise
sigma 0.01. Everything random comes from numpy generators seeded by (seed, frame index).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glc_slam.camera import Intrinsics
from glc_slam.datasets.base import Sequence
from glc_slam.frame import Frame
from glc_slam.ops.arguments import checked_int

ROOM_MIN = np.array([-3.0, -1.4, -3.0])
ROOM_MAX = np.array([3.0, 1.4, 3.0])
LIGHT = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])
MAX_RANGE = 5.0


@dataclass(frozen=True)
class SensorModel:
    noise_base: float = 0.0012
    noise_quadratic: float = 0.0019
    quantisation: float = 0.0028  # step = quantisation * z^2
    grazing_cos: float = 0.2
    max_range: float = MAX_RANGE
    dropout: float = 0.005
    color_sigma: float = 0.01


class _Scene:
    """Surfaces: 0-5 room faces, then boxes, then spheres; each with a base colour."""

    def __init__(self, seed: int):
        rng = np.random.default_rng(seed)
        self.boxes = []
        footprints = [(-2.2, -2.0), (1.9, -1.8), (2.0, 1.9), (-2.0, 2.1), (0.0, 2.4)]
        for cx, cz in footprints:
            size = rng.uniform([0.4, 0.4, 0.4], [1.0, 1.3, 0.9])
            centre = np.array(
                [
                    cx + rng.uniform(-0.2, 0.2),
                    ROOM_MAX[1] - size[1] / 2,
                    cz + rng.uniform(-0.2, 0.2),
                ]
            )
            self.boxes.append((centre - size / 2, centre + size / 2))
        self.spheres = []
        for cx, cz in [(-1.0, -2.4), (2.4, 0.3), (-2.4, 0.2)]:
            radius = rng.uniform(0.25, 0.45)
            self.spheres.append(
                (np.array([cx, ROOM_MAX[1] - radius - rng.uniform(0, 0.6), cz]), radius)
            )
        count = 6 + len(self.boxes) + len(self.spheres)
        self.base_colors = rng.uniform(0.25, 0.85, size=(count, 3))
        self.phases = rng.uniform(0, 2 * np.pi, size=(count, 4, 3))

    def cast(self, origin: np.ndarray, dirs: np.ndarray):
        """dirs (M, 3) with unit camera-Z component in camera frame, rotated to world: the ray
        parameter t is the camera depth. Returns t (M,), surface id (M,), normal (M, 3)."""
        m = len(dirs)
        safe = np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)
        # Room seen from inside: the exit of the box.
        bound = np.where(safe > 0, ROOM_MAX, ROOM_MIN)
        t_axis = (bound - origin) / safe
        axis = np.argmin(t_axis, axis=1)
        t = t_axis[np.arange(m), axis]
        surface = 2 * axis + (safe[np.arange(m), axis] > 0)  # faces: -x,+x,-y,+y,-z,+z
        normal = np.zeros((m, 3))
        normal[np.arange(m), axis] = -np.sign(safe[np.arange(m), axis])
        # Boxes (slab method).
        for k, (lo, hi) in enumerate(self.boxes):
            t1, t2 = (lo - origin) / safe, (hi - origin) / safe
            t_near_axis = np.minimum(t1, t2)
            t_near = t_near_axis.max(axis=1)
            t_far = np.maximum(t1, t2).min(axis=1)
            hit = (t_near <= t_far) & (t_near > 1e-6) & (t_near < t)
            if hit.any():
                face = np.argmax(t_near_axis[hit], axis=1)
                t[hit] = t_near[hit]
                surface[hit] = 6 + k
                n = np.zeros((hit.sum(), 3))
                n[np.arange(len(face)), face] = -np.sign(safe[hit][np.arange(len(face)), face])
                normal[hit] = n
        # Spheres.
        first_sphere = 6 + len(self.boxes)
        for k, (centre, radius) in enumerate(self.spheres):
            oc = origin - centre
            a = (dirs * dirs).sum(1)
            b = 2 * (dirs @ oc)
            c = oc @ oc - radius * radius
            disc = b * b - 4 * a * c
            root = np.sqrt(np.maximum(disc, 0))
            t_hit = (-b - root) / (2 * a)
            hit = (disc > 0) & (t_hit > 1e-6) & (t_hit < t)
            if hit.any():
                t[hit] = t_hit[hit]
                surface[hit] = first_sphere + k
                p = origin + t_hit[hit, None] * dirs[hit]
                normal[hit] = (p - centre) / radius
        return t, surface, normal

    def shade(self, points: np.ndarray, surface: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Multi-scale texture x Lambert shading, (M, 3) in [0, 1]."""
        base = self.base_colors[surface]
        checks = (np.floor(points * 2).sum(1) % 2)[:, None] * 0.18
        texture = np.zeros_like(points)
        phases = self.phases[surface]
        for level, freq in enumerate((2.0, 5.0, 13.0, 40.0)):
            wave = np.sin(freq * points @ np.array([1.0, 0.7, 1.3]) + phases[:, level, 0])
            wave *= np.cos(freq * 0.8 * points @ np.array([-0.6, 1.1, 0.9]) + phases[:, level, 1])
            texture += (0.16 / (1 + 0.5 * level)) * wave[:, None] * np.array([1.0, 0.85, 0.7])
        albedo = np.clip(base + checks - 0.09 + texture, 0.02, 0.98)
        lambert = 0.55 + 0.45 * np.abs(normal @ LIGHT)
        return np.clip(albedo * lambert[:, None], 0, 1)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        vertices, faces = [], []

        def add_box(lo, hi, inward):
            corners = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            quads = [
                (0, 1, 3, 2),
                (4, 6, 7, 5),
                (0, 4, 5, 1),
                (2, 3, 7, 6),
                (0, 2, 6, 4),
                (1, 5, 7, 3),
            ]
            base = sum(len(v) for v in vertices)
            vertices.append(corners)
            for a, b, c, d in quads:
                tris = [(a, b, c), (a, c, d)]
                for tri in tris:
                    faces.append([base + i for i in (tri[::-1] if inward else tri)])

        add_box(ROOM_MIN, ROOM_MAX, inward=True)
        for lo, hi in self.boxes:
            add_box(lo, hi, inward=False)
        for centre, radius in self.spheres:
            rings, segments = 16, 24
            theta = np.linspace(0, np.pi, rings + 1)
            phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
            th, ph = np.meshgrid(theta, phi, indexing="ij")
            pts = centre + radius * np.stack(
                [np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1
            ).reshape(-1, 3)
            base = sum(len(v) for v in vertices)
            vertices.append(pts)
            for r in range(rings):
                for s in range(segments):
                    a, b = r * segments + s, r * segments + (s + 1) % segments
                    c, d = a + segments, b + segments
                    faces.extend([[base + a, base + c, base + b], [base + b, base + c, base + d]])
        return np.concatenate(vertices), np.asarray(faces, dtype=np.int64)


def loop_trajectory(
    num_frames: int,
    overlap: float = 0.08,
    revisit_yaw_deg: float = 0.0,
    revisit_height: float = 0.0,
) -> np.ndarray:
    """(N, 4, 4) world_from_cam: a loop around the room centre looking outwards, `overlap`
    of a turn past the start. revisit_yaw_deg / revisit_height turn the camera and raise it
    (metres, up) over the last 15 % of the turn, so that the revisit sees the start from
    another viewpoint (the hard loop-closure case)."""
    poses = []
    for k in range(num_frames):
        s = k / max(num_frames - 1, 1) * (1.0 + overlap)
        theta = 2 * np.pi * s
        ramp = float(np.clip((s - 0.85) / 0.15, 0.0, 1.0))
        ramp = ramp * ramp * (3 - 2 * ramp)  # smoothstep: no jump in velocity
        position = np.array(
            [
                1.5 * np.cos(theta),
                -0.15 + 0.1 * np.sin(2 * theta) - revisit_height * ramp,  # y points down
                1.1 * np.sin(theta),
            ]
        )
        yaw = theta + 0.35 * np.sin(3 * theta)  # look roughly outwards, swaying
        yaw += np.radians(revisit_yaw_deg) * ramp
        forward = np.array([np.cos(yaw), 0.12 + 0.05 * np.sin(5 * theta), np.sin(yaw)])
        forward /= np.linalg.norm(forward)
        down = np.array([0.0, 1.0, 0.0])
        right = np.cross(down, forward)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        T = np.eye(4)
        T[:3, :3] = np.stack([right, down, forward], axis=1)  # camera axes in world
        T[:3, 3] = position
        poses.append(T)
    return np.stack(poses)


class Synthetic(Sequence):
    """`glc_slam.datasets.Synthetic(seed=0, width=320, height=240, num_frames=120)`."""

    def __init__(
        self,
        seed: int = 0,
        width: int = 320,
        height: int = 240,
        num_frames: int = 120,
        sensor: SensorModel | None = None,
        noise: bool = True,
        revisit_yaw_deg: float = 0.0,
        revisit_height: float = 0.0,
        **options,
    ):
        seed = checked_int("seed", seed, 0)
        width, height = checked_int("width", width, 2), checked_int("height", height, 2)
        super().__init__(Path(f"synthetic://seed{seed}"), **options)
        self.seed, self.num_frames = seed, checked_int("num_frames", num_frames, 2)
        self.noise = noise
        self.sensor = sensor or SensorModel()
        f = 525.0 / 640.0 * width
        self.intrinsics = Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2, width, height)
        self.scene = _Scene(self.seed)
        self.trajectory = loop_trajectory(
            self.num_frames, revisit_yaw_deg=revisit_yaw_deg, revisit_height=revisit_height
        )

    def _num_raw(self) -> int:
        return self.num_frames

    def _pose(self, raw_index: int) -> np.ndarray:
        return self.trajectory[raw_index].copy()

    def render(self, world_from_cam: np.ndarray, rng: np.random.Generator | None = None):
        """rgb (H, W, 3) float32, depth (H, W) float32 of the scene from a pose; with `rng`
        the sensor model is applied."""
        k = self.intrinsics
        v, u = np.mgrid[0 : k.height, 0 : k.width]
        rays_cam = np.stack(
            [(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], -1
        ).reshape(-1, 3)
        R, origin = world_from_cam[:3, :3], world_from_cam[:3, 3]
        dirs = rays_cam @ R.T
        t, surface, normal = self.scene.cast(origin, dirs)
        points = origin + t[:, None] * dirs
        rgb = self.scene.shade(points, surface, normal)
        depth = t.copy()
        if rng is not None:
            s = self.sensor
            cos = np.abs((normal * dirs).sum(1)) / np.linalg.norm(dirs, axis=1)
            sigma = s.noise_base + s.noise_quadratic * (depth - 0.4) ** 2
            depth = depth + sigma * rng.standard_normal(depth.shape)
            step = s.quantisation * depth**2
            depth = np.round(depth / step) * step
            holes = (
                (cos < s.grazing_cos)
                | (depth > s.max_range)
                | (rng.random(depth.shape) < s.dropout)
            )
            depth[holes] = 0.0
            rgb = np.clip(rgb + s.color_sigma * rng.standard_normal(rgb.shape), 0, 1)
        return (
            rgb.reshape(k.height, k.width, 3).astype(np.float32),
            depth.reshape(k.height, k.width).astype(np.float32),
        )

    def _load(self, raw_index: int) -> Frame:
        rng = np.random.default_rng([self.seed, raw_index]) if self.noise else None
        rgb, depth = self.render(self.trajectory[raw_index], rng)
        return Frame(
            raw_index, float(raw_index), rgb, depth, self.intrinsics, self._pose(raw_index)
        )

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth mesh: vertices (V, 3) and triangles (F, 3), world frame."""
        return self.scene.mesh()

    def export_mesh(self, path) -> Path:
        from glc_slam.io.mesh import write_mesh_ply

        return write_mesh_ply(path, *self.mesh())
