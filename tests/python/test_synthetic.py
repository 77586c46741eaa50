"""The synthetic loop scene: determinism, the loop, the sensor model, the mesh, the CLI."""

import numpy as np
import pytest

from glc_slam import datasets
from glc_slam.app.cli import main
from glc_slam.io.mesh import read_mesh_ply, sample_surface


def test_deterministic_from_the_seed():
    a, b = (
        datasets.Synthetic(seed=3, width=64, height=48, num_frames=10),
        datasets.Synthetic(seed=3, width=64, height=48, num_frames=10),
    )
    fa, fb = a[4], b[4]
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
    c = datasets.Synthetic(seed=4, width=64, height=48, num_frames=10)[4]
    assert not np.array_equal(fa.rgb, c.rgb)


def test_trajectory_returns_to_its_start_and_sees_it_again():
    seq = datasets.Synthetic(seed=0, width=80, height=60, num_frames=100)
    poses = seq.ground_truth()
    positions = poses[:, :3, 3]
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert steps.max() < 0.15  # smooth: at most 15 cm between frames
    path_length = steps.sum()
    assert path_length > 7.0  # a full turn around the room
    # The last frames come back within centimetres of the first ones' positions...
    start_distance = np.linalg.norm(positions[-8:, None] - positions[None, :8], axis=-1).min()
    assert start_distance < 0.05
    # ...and see the same surfaces: the frame one full turn after frame 0 (the trajectory
    # runs 8 % past a turn) back-projects onto what frame 0 saw.
    from scipy.spatial import cKDTree

    tree = cKDTree(seq[0].points_world())
    revisit = seq[round(99 / 1.08)]
    near = (tree.query(revisit.points_world())[0] < 0.02).mean()
    assert near > 0.5
    # Halfway round the camera looks the other way and sees something else.
    half = seq[50]
    assert (tree.query(half.points_world())[0] < 0.02).mean() < 0.05


def test_sensor_model_noise_holes_and_range():
    noisy = datasets.Synthetic(seed=1, width=160, height=120, num_frames=4)
    clean = datasets.Synthetic(seed=1, width=160, height=120, num_frames=4, noise=False)
    a, b = noisy[2], clean[2]
    valid = (a.depth > 0) & (b.depth > 0)
    error = a.depth[valid] - b.depth[valid]
    z = b.depth[valid]
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    ratio = np.std(error / np.sqrt(sigma**2 + (0.0028 * z**2) ** 2 / 12))
    assert 0.7 < ratio < 1.3  # noise of the stated size
    assert 0.002 < (a.depth == 0).mean() < 0.2  # holes exist, but few
    assert np.abs(a.rgb - b.rgb).std() > 0.005  # colour noise
    assert (a.depth <= 5.0).all()


def test_mesh_matches_the_rendered_depth(tmp_path):
    seq = datasets.Synthetic(seed=0, width=80, height=60, num_frames=6, noise=False)
    path = seq.export_mesh(tmp_path / "mesh.ply")
    vertices, faces = read_mesh_ply(path)
    assert len(faces) > 12 and faces.max() < len(vertices)
    from scipy.spatial import cKDTree

    surface = cKDTree(sample_surface(vertices, faces, 400_000))
    distances = surface.query(seq[3].points_world())[0]
    assert np.median(distances) < 0.02  # depth points lie on the exported surfaces


def test_cli_synth_writes_a_readable_folder(tmp_path):
    assert (
        main(
            [
                "synth",
                "--out",
                str(tmp_path / "s"),
                "--width",
                "48",
                "--height",
                "36",
                "--frames",
                "5",
            ]
        )
        == 0
    )
    seq = datasets.open(tmp_path / "s")
    assert isinstance(seq, datasets.Folder) and len(seq) == 5
    original = datasets.Synthetic(width=48, height=36, num_frames=5)
    frame, truth = seq[4], original[4]
    assert np.allclose(frame.world_from_cam, truth.world_from_cam, atol=1e-6)
    assert np.abs(frame.depth - truth.depth).max() <= 0.0006  # millimetre PNG quantisation
    assert (tmp_path / "s" / "mesh.ply").exists()


def test_the_hard_loop_revisits_the_start_from_another_viewpoint():
    from glc_slam.datasets.synthetic import loop_trajectory

    plain = loop_trajectory(100)
    hard = loop_trajectory(100, revisit_yaw_deg=30.0, revisit_height=0.15)
    early = int(0.8 * 99 / 1.08)  # before the last 15 % of the turn: unchanged
    assert np.allclose(plain[: early + 1], hard[: early + 1])
    last_plain, last_hard = plain[-1], hard[-1]
    assert last_plain[1, 3] - last_hard[1, 3] == pytest.approx(0.15)  # raised (y is down)
    relative = last_plain[:3, :3].T @ last_hard[:3, :3]
    angle = np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1)))
    assert angle == pytest.approx(30.0, abs=1.0)  # turned about the vertical by ~30 degrees
    steps = np.linalg.norm(np.diff(hard[:, :3, 3], axis=0), axis=1)
    assert steps.max() < 1.5 * np.median(steps)  # smooth: no jump where the turn begins
