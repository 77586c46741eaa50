"""The dense RGB-D aligner (glc_slam.ops.align over csrc/align/): recovery of known motions on the
synthetic scene and on a real 7-Scenes frame warped by a known pose, convergence from
5 cm / 5 degrees off, the second reference where the map has no data, the information
matrix, determinism, bad input. The Jacobians are checked against central differences in
tests/cpp/align_test.cc; CUDA against the CPU in test_cuda_parity.py."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from conftest import SEVEN
from glc_slam.datasets.synthetic import Synthetic
from glc_slam.ops.align import AlignSettings, View, align, evaluate


def offset(translation_m, rotation_deg, axis=(0.3, 1.0, 0.2)) -> np.ndarray:  # (4, 4)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(np.radians(rotation_deg) * axis).as_matrix()
    out[:3, 3] = translation_m
    return out


def pose_error(cam_from_world: np.ndarray, world_from_cam_true: np.ndarray):
    """-> (translation m, rotation deg) of the estimate against the truth."""
    d = cam_from_world @ world_from_cam_true
    return np.linalg.norm(d[:3, 3]), np.degrees(Rotation.from_matrix(d[:3, :3]).magnitude())


@pytest.fixture(scope="module")
def synthetic_pair():
    seq = Synthetic(width=160, height=120, num_frames=60)
    rng = np.random.default_rng(1)
    world_from_ref = seq.trajectory[12]
    world_from_live = world_from_ref @ offset([0.035, -0.025, 0.025], 5.0)  # 5 cm, 5 deg
    ref = seq.render(world_from_ref, rng)
    live = seq.render(world_from_live, rng)
    return seq.intrinsics.K, world_from_ref, world_from_live, ref, live


def views(pair, alpha=None):
    K, world_from_ref, _, (rgb_r, d_r), (rgb_l, d_l) = pair
    ref = View(torch.from_numpy(rgb_r), torch.from_numpy(d_r), np.linalg.inv(world_from_ref), alpha)
    return ref, View(torch.from_numpy(rgb_l), torch.from_numpy(d_l))


def test_recovers_five_cm_five_degrees_on_the_synthetic_scene(synthetic_pair):
    K, world_from_ref, world_from_live, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    start_t, start_r = pose_error(np.linalg.inv(world_from_ref), world_from_live)
    assert start_t > 0.045 and start_r > 4.9
    result = align(live, [ref], K, np.linalg.inv(world_from_ref))
    t_err, r_err = pose_error(result.cam_from_world, world_from_live)
    print(f"synthetic: {t_err * 100:.3f} cm, {r_err:.3f} deg, {result.iterations} steps")
    assert t_err < 0.003 and r_err < 0.1
    assert not result.failure
    assert result.inlier_ratio > 0.7
    assert np.isfinite(result.condition) and result.condition < 1e5


def test_information_is_the_hessian_at_the_result(synthetic_pair):
    K, world_from_ref, _, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    result = align(live, [ref], K, np.linalg.inv(world_from_ref))
    info = result.information
    assert np.allclose(info, info.T)
    assert np.linalg.eigvalsh(info).min() > 0
    sums = evaluate(live, [ref], K, result.cam_from_world)
    upper = info[np.triu_indices(6)]
    assert np.allclose(sums[:21], upper, rtol=1e-12)
    # At the optimum the gradient is small against what one step of the Hessian scales.
    step = np.linalg.solve(info, sums[21:27])
    assert np.linalg.norm(step[:3]) < 1e-4 and np.linalg.norm(step[3:]) < 1e-4


def test_second_reference_covers_what_the_map_does_not(synthetic_pair):
    """The map covers only the left half (alpha 0 on the right): those pixels go to the
    second reference, and the pose is as good as with full coverage."""
    K, world_from_ref, world_from_live, _, _ = synthetic_pair
    alpha = torch.ones(120, 160)
    alpha[:, 80:] = 0.0
    half, live = views(synthetic_pair, alpha)
    full, _ = views(synthetic_pair)
    only_half = align(live, [half], K, np.linalg.inv(world_from_ref))
    both = align(live, [half, full], K, np.linalg.inv(world_from_ref))
    assert only_half.secondary_pixels == 0
    assert both.secondary_pixels > 0.2 * both.live_pixels
    assert both.geometric_residuals > 1.4 * only_half.geometric_residuals
    t_err, r_err = pose_error(both.cam_from_world, world_from_live)
    assert t_err < 0.003 and r_err < 0.1


def test_deterministic(synthetic_pair):
    K, world_from_ref, _, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    a = align(live, [ref], K, np.linalg.inv(world_from_ref))
    b = align(live, [ref], K, np.linalg.inv(world_from_ref))
    assert np.array_equal(a.cam_from_world, b.cam_from_world)
    assert np.array_equal(a.information, b.information)


def _warp(rgb, depth, K, live_from_ref):
    """Forward-warps an RGB-D frame to a camera at live_from_ref with a z-buffer (nearest
    pixel); unseen pixels get depth 0."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    z = depth.reshape(-1)
    valid = z > 0
    rays = np.stack(
        [(u.reshape(-1) - K[0, 2]) / K[0, 0], (v.reshape(-1) - K[1, 2]) / K[1, 1], np.ones(h * w)],
        -1,
    )
    points = rays[valid] * z[valid, None]
    q = points @ live_from_ref[:3, :3].T + live_from_ref[:3, 3]
    x = np.round(K[0, 0] * q[:, 0] / q[:, 2] + K[0, 2]).astype(int)
    y = np.round(K[1, 1] * q[:, 1] / q[:, 2] + K[1, 2]).astype(int)
    inside = (q[:, 2] > 0.1) & (x >= 0) & (x < w) & (y >= 0) & (y < h)
    index = (y * w + x)[inside]
    zq = q[inside, 2]
    colours = rgb.reshape(-1, 3)[valid][inside]
    order = np.argsort(-zq)  # far first, so the nearest write wins
    out_depth = np.zeros(h * w, np.float32)
    out_rgb = np.zeros((h * w, 3), np.float32)
    out_depth[index[order]] = zq[order]
    out_rgb[index[order]] = colours[order]
    return out_rgb.reshape(h, w, 3), out_depth.reshape(h, w)


def test_recovers_a_known_warp_of_a_real_frame():
    if not SEVEN.is_dir():
        pytest.skip(f"{SEVEN} not present (../shared/data is beside the checkout only)")
    from glc_slam import datasets

    frame = datasets.open(SEVEN, resize=(320, 240))[10]
    K = frame.intrinsics.K
    live_from_ref = np.linalg.inv(offset([0.02, 0.015, -0.02], 3.0, axis=(0.2, 1.0, 0.1)))
    rgb_l, d_l = _warp(frame.rgb, frame.depth, K, live_from_ref)
    ref = View(torch.from_numpy(frame.rgb.copy()), torch.from_numpy(frame.depth.copy()), np.eye(4))
    live = View(torch.from_numpy(rgb_l), torch.from_numpy(d_l))
    result = align(live, [ref], K, np.eye(4))
    t_err, r_err = pose_error(result.cam_from_world, np.linalg.inv(live_from_ref))
    print(f"7-Scenes warp: {t_err * 100:.3f} cm, {r_err:.3f} deg")
    assert t_err < 0.003 and r_err < 0.15
    assert result.inlier_ratio > 0.6


def test_geometry_alone_moves_towards_the_truth(synthetic_pair):
    """ICP alone (photometric_weight 0) uses no intensity residual and still halves the
    rotation error; the combined cost is what recovers the motion fully (above)."""
    K, world_from_ref, world_from_live, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    start = pose_error(np.linalg.inv(world_from_ref), world_from_live)
    geometric = align(
        live, [ref], K, np.linalg.inv(world_from_ref), AlignSettings(photometric_weight=0.0)
    )
    assert pose_error(geometric.cam_from_world, world_from_live)[1] < 0.5 * start[1]
    assert geometric.photometric_residuals == 0 and geometric.geometric_residuals > 0


def test_bad_input_names_the_argument(synthetic_pair):
    K, world_from_ref, _, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    init = np.linalg.inv(world_from_ref)
    with pytest.raises(ValueError, match="reference 0 depth"):
        align(live, [View(ref.rgb, ref.depth[:, :-1], ref.cam_from_world)], K, init)
    with pytest.raises(ValueError, match="too small"):
        align(live, [ref], K, init, AlignSettings(iterations=(5,) * 6))
    with pytest.raises(ValueError, match="rigid"):
        align(live, [ref], K, 2.0 * init)
    with pytest.raises(ValueError, match="1 or 2 references"):
        align(live, [], K, init)
    with pytest.raises(ValueError, match="cam_from_world"):
        align(live, [View(ref.rgb, ref.depth)], K, init)
    with pytest.raises(ValueError, match="intensity_sigma"):
        align(live, [ref], K, init, AlignSettings(intensity_sigma=0.0))


def test_no_depth_reports_a_failure_not_a_pose(synthetic_pair):
    K, world_from_ref, _, _, _ = synthetic_pair
    ref, live = views(synthetic_pair)
    empty = View(live.rgb, torch.zeros_like(live.depth))
    init = np.linalg.inv(world_from_ref)
    result = align(empty, [ref], K, init)
    assert "residuals" in result.failure
    assert result.live_pixels == 0
    assert np.array_equal(result.cam_from_world, init)
