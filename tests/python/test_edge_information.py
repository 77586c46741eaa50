"""Pose-graph edge information from an alignment's Hessian (glc_slam.slam.loop.edge_information):
the change of frame against the pose graph's own error, the level set by the sigmas, the
Hessian's shape kept, and the isotropic fallback."""

import numpy as np
from scipy.spatial.transform import Rotation

from glc_slam.ops.se3 import se3_exp
from glc_slam.slam.loop.edge_information import edge_information, isotropic_information


def _edge_error(i_from_j, measured):  # the pose graph's (e_t, e_r), pose_graph_error.h
    e_t = measured[:3, :3].T @ (i_from_j[:3, 3] - measured[:3, 3])
    e_r = Rotation.from_matrix(measured[:3, :3].T @ i_from_j[:3, :3]).as_rotvec()
    return np.concatenate([e_t, e_r])


def _pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    T[:3, 3] = rng.normal(size=3)
    return T


def test_the_cost_of_a_camera_perturbation_is_the_same_in_both_coordinates():
    """Perturbing the aligned camera j by xi costs xi^T H xi in the aligner's coordinates and
    e^T information e in the pose graph's, up to the one level factor: the ratio is the same
    for every direction (a wrong frame change would make it vary)."""
    rng = np.random.default_rng(1)
    world_from_i, world_from_j = _pose(rng), _pose(rng)
    i_from_j = np.linalg.inv(world_from_i) @ world_from_j
    A = rng.normal(size=(6, 6))
    H = A @ A.T + 0.1 * np.eye(6)
    info = edge_information(H, sigma_t=0.02, sigma_r=np.radians(1.0))
    ratios = []
    for _ in range(8):
        xi = 1e-6 * rng.normal(size=6)
        # the aligner's perturbation of camera j: cam_from_world' = exp(xi) cam_from_world
        cam_from_world = se3_exp(xi) @ np.linalg.inv(world_from_j)
        perturbed = np.linalg.inv(world_from_i) @ np.linalg.inv(cam_from_world)
        e = _edge_error(perturbed, i_from_j)
        ratios.append((e @ info @ e) / (xi @ H @ xi))
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-4)


def test_the_best_constrained_direction_gets_the_configured_sigma_and_the_others_less():
    sigma_t, sigma_r = 0.02, np.radians(1.0)
    # A view of a wall: depth constrains z strongly, x and y weakly (100x less).
    H = np.diag([1e6, 1e6, 1e8, 5e7, 5e7, 5e7])
    info = edge_information(H, sigma_t, sigma_r)
    D = np.diag([sigma_t] * 3 + [sigma_r] * 3)
    assert np.isclose(np.linalg.eigvalsh(D @ info @ D).max(), 1.0)
    assert np.isclose(info[2, 2], 1 / sigma_t**2)
    assert np.isclose(info[0, 0] / info[2, 2], 0.01)
    np.testing.assert_allclose(info / info[2, 2], H / H[2, 2])


def test_no_usable_hessian_gives_the_isotropic_information():
    iso = isotropic_information(0.02, 0.1)
    assert np.allclose(np.diag(iso), [2500] * 3 + [100] * 3)
    for H in (None, np.full((6, 6), np.nan), np.zeros((6, 6)), np.eye(3)):
        np.testing.assert_array_equal(edge_information(H, 0.02, 0.1), iso)
