"""Pose graph from Python: g2o I/O, bad input, and the public benchmark graphs against the
GTSAM costs recorded by bench/posegraph_bench.py (data/posegraph_gtsam_reference.json)."""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_DATA
from glc_slam.ops.posegraph import PoseGraph
from glc_slam.ops.se3 import quat_xyzw_from_rotation, rigid_from_quat_xyzw, rotation_from_quat_xyzw

GRAPHS = SHARED_DATA / "posegraph"
REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "posegraph_gtsam_reference.json").read_text()
)


def _random_rigid(rng):
    q = rng.normal(size=4)
    return rigid_from_quat_xyzw(q / np.linalg.norm(q), rng.normal(size=3))


def test_quaternion_conversions_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        R = rotation_from_quat_xyzw(q)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(quat_xyzw_from_rotation(R), q, atol=1e-12)


def test_g2o_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    graph = PoseGraph()
    for k in range(5):
        graph.add_node(k, _random_rigid(rng))
    A = rng.normal(size=(6, 6))
    info = A @ A.T + np.eye(6)
    for k in range(4):
        graph.add_edge(k, k + 1, _random_rigid(rng), info)
    graph.write_g2o(tmp_path / "g.g2o")
    back = PoseGraph.read_g2o(tmp_path / "g.g2o")
    for k, pose in graph.poses().items():
        assert np.allclose(back.pose(k), pose, atol=1e-12)
    for (i, j, T, I, _), (i2, j2, T2, I2, _) in zip(graph.edges(), back.edges(), strict=True):
        assert (i, j) == (i2, j2)
        assert np.allclose(T, T2, atol=1e-12) and np.allclose(I, I2)
    assert back.cost() == pytest.approx(graph.cost(), rel=1e-12)


def test_bad_input_is_named(tmp_path):
    graph = PoseGraph()
    graph.add_node(0, np.eye(4))
    with pytest.raises(ValueError, match="world_from_node of node 1: the upper-left 3x3"):
        graph.add_node(1, np.diag([1.0, 2.0, 1.0, 1.0]))
    graph.add_node(1, np.eye(4))
    with pytest.raises(ValueError, match="unknown node 5"):
        graph.add_edge(0, 5, np.eye(4))
    with pytest.raises(ValueError, match="joins a node to itself"):
        graph.add_edge(1, 1, np.eye(4))
    with pytest.raises(ValueError, match="not positive semi-definite"):
        graph.add_edge(0, 1, np.eye(4), -np.eye(6))
    with pytest.raises(ValueError, match="robust_loss must be one of"):
        graph.optimize(robust_loss="tukey")
    # Ceres answered these with a log line and termination FAILURE.
    with pytest.raises(ValueError, match="num_threads must be >= 1, got 0"):
        graph.optimize(num_threads=0)
    with pytest.raises(ValueError, match="function_tolerance must be >= 0"):
        graph.optimize(function_tolerance=-1)
    with pytest.raises(TypeError, match="max_iterations must be an integer, got 1.5"):
        graph.optimize(max_iterations=1.5)
    bad = tmp_path / "bad.g2o"
    bad.write_text("VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nEDGE_SE3:QUAT 0 1 0 0\n")
    with pytest.raises(ValueError, match="bad.g2o:2"):
        PoseGraph.read_g2o(bad)
    with pytest.raises(FileNotFoundError, match="missing.g2o"):
        PoseGraph.read_g2o(tmp_path / "missing.g2o")


def test_a_node_id_that_is_not_an_integer_is_refused_not_truncated(tmp_path):
    graph = PoseGraph()
    graph.add_node(np.int64(0), np.eye(4))  # numpy integers are integers
    for bad in (1.5, "1", True, None):
        with pytest.raises(TypeError, match="id must be an integer"):
            graph.add_node(bad, np.eye(4))
    with pytest.raises(TypeError, match="j must be an integer, got 0.0"):
        graph.add_edge(0, 0.0, np.eye(4))
    with pytest.raises(TypeError, match="id must be an integer"):
        graph.pose(0.5)
    assert list(graph.poses()) == [0]  # nothing was added by the refused calls
    zero_quat = tmp_path / "zero_quat.g2o"
    zero_quat.write_text("VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0 0\n")
    with pytest.raises(ValueError, match=r"zero_quat.g2o:2: the quaternion .* has no direction"):
        PoseGraph.read_g2o(zero_quat)


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_benchmark_graph_matches_gtsam(name):
    path = GRAPHS / f"{name}.g2o"
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/data is beside the checkout only)")
    graph = PoseGraph.read_g2o(path)
    assert graph.cost() == pytest.approx(REFERENCE[name]["initial_cost"], rel=1e-9)
    fixed = graph.fixed_nodes()
    before = graph.pose(fixed[0])
    summary = graph.optimize(max_iterations=200, function_tolerance=1e-12)
    assert summary.usable, summary.report
    assert np.array_equal(graph.pose(fixed[0]), before)
    # No higher than GTSAM's Levenberg-Marquardt from the same start, scored the same way.
    assert graph.cost() <= 1.005 * REFERENCE[name]["gtsam_cost"]
    assert summary.final_cost == pytest.approx(graph.cost(), rel=1e-6)


def _loop_graph(rng, n=6, noise=0.02):
    """A closed loop of n poses with two chords: truth, and noisy relative measurements."""
    from scipy.spatial.transform import Rotation

    truth = []
    for k in range(n):
        angle = 2 * np.pi * k / n
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", angle + np.pi / 2).as_matrix()
        T[:3, 3] = [np.cos(angle), np.sin(angle), 0.1 * k]
        truth.append(T)

    def perturbed(T, sigma):
        D = np.eye(4)
        D[:3, :3] = Rotation.from_rotvec(rng.normal(0, sigma, 3)).as_matrix()
        D[:3, 3] = rng.normal(0, sigma, 3)
        return T @ D

    edges = [(k, (k + 1) % n) for k in range(n)] + [(0, 3), (1, 4)]
    measured = [perturbed(np.linalg.inv(truth[i]) @ truth[j], noise) for i, j in edges]
    start = [truth[0]] + [perturbed(T, 0.1) for T in truth[1:]]
    return truth, start, edges, measured


def test_an_indefinite_information_is_projected_with_a_warning_or_refused_when_strict(tmp_path):
    rng = np.random.default_rng(4)
    truth, start, edges, measured = _loop_graph(rng)
    base = np.diag([100.0] * 3 + [400.0] * 3)
    basis = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    indefinite = basis @ np.diag([100.0, 100, -30, 400, 400, 400]) @ basis.T
    projected = basis @ np.diag([100.0, 100, 0, 400, 400, 400]) @ basis.T

    def write(path, bad_info):
        graph = PoseGraph()
        for k, T in enumerate(start):
            graph.add_node(k, T)
        for e, ((i, j), T) in enumerate(zip(edges, measured, strict=True)):
            graph.add_edge(i, j, T, projected if e in (2, 6) else base)
        graph.write_g2o(path)
        lines = path.read_text().splitlines()
        if bad_info is not None:  # the same file with the indefinite matrices instead
            upper = " ".join(repr(float(v)) for v in bad_info[np.triu_indices(6)])
            for e in (2, 6):
                fields = lines[len(start) + e].split()
                lines[len(start) + e] = " ".join(fields[:10]) + " " + upper
            path.write_text("\n".join(lines) + "\n")
        return path

    clean = write(tmp_path / "clean.g2o", None)
    bad = write(tmp_path / "bad.g2o", indefinite)
    with pytest.raises(ValueError, match=r"bad.g2o:9: the information matrix is indefinite"):
        PoseGraph.read_g2o(bad, strict=True)
    with pytest.warns(UserWarning, match="2 edges have an indefinite information matrix"):
        graph = PoseGraph.read_g2o(bad)
    reference = PoseGraph.read_g2o(clean)  # the projected matrices written out explicitly
    for g in (graph, reference):
        g.set_fixed(0)
        summary = g.optimize(robust_loss="huber", robust_scale=1e6)
        assert summary.usable, summary.problems
    for k in range(len(truth)):
        assert np.allclose(graph.pose(k), reference.pose(k), atol=1e-7)
        assert np.linalg.norm(graph.pose(k)[:3, 3] - truth[k][:3, 3]) < 0.1  # near the truth


def test_disconnected_parts_and_singular_information_make_a_solution_unusable():
    rng = np.random.default_rng(5)
    graph = PoseGraph()
    for k in range(4):
        graph.add_node(k, _random_rigid(rng))
    graph.add_edge(0, 1, _random_rigid(rng))
    graph.add_edge(2, 3, _random_rigid(rng))  # nothing joins {2, 3} to {0, 1}
    summary = graph.optimize()
    assert not summary.usable and summary.components == 2
    assert "2 disconnected parts" in summary.problems[0]
    graph.add_edge(1, 2, _random_rigid(rng), np.zeros((6, 6)))  # joins them, but with nothing
    summary = graph.optimize()
    assert not summary.usable and summary.components == 2
    assert summary.uninformative_edges == [(1, 2)]
    graph.add_edge(1, 2, _random_rigid(rng))
    summary = graph.optimize()
    assert summary.usable and summary.components == 1 and not summary.problems


def test_a_graph_with_indefinite_edges_reaches_the_optimum_gtsam_finds_for_it():
    """smallGrid3D with 99 of its 297 information matrices made indefinite
    (bench/posegraph_indefinite.py wrote the file and GTSAM's solution given the same
    projected information). Each solver minimises its own error definition (GTSAM's Logmap
    differs from ours at second order): measured 475.51 (ours) against 476.40 (GTSAM's
    solution) in our cost, 476.37 against 475.45 in GTSAM's, poses within 2.9 cm / 1.9 deg.
    GTSAM's own readG2o of the file is no reference: its Cholesky of an indefinite matrix
    fails part-way and leaves the unfactored entries in place (cost 772.6 in ours)."""
    data = Path(__file__).parent / "data"
    reference = json.loads((data / "smallGrid3D_indefinite_gtsam.json").read_text())
    with pytest.warns(UserWarning, match="99 edges have an indefinite information matrix"):
        graph = PoseGraph.read_g2o(data / "smallGrid3D_indefinite.g2o")
    for _, _, _, info, _ in graph.edges():
        assert np.linalg.eigvalsh(info).min() > -1e-9 * np.abs(info).max()
    summary = graph.optimize(max_iterations=200, function_tolerance=1e-14)
    assert summary.usable, summary.problems
    ours = graph.cost()
    gtsam_poses = {int(k): np.array(T) for k, T in reference["gtsam_poses"].items()}
    assert ours <= reference["gtsam_cost"] <= 1.005 * ours
    for id, T in gtsam_poses.items():
        mine = graph.pose(id)
        assert np.linalg.norm(mine[:3, 3] - T[:3, 3]) < 0.05, id
        cos = (np.trace(mine[:3, :3].T @ T[:3, :3]) - 1) / 2
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 3.0, id
