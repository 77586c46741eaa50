"""Pose graph from Python: g2o I/O, bad input, and the public benchmark graphs against the
GTSAM costs recorded by bench/posegraph_bench.py (data/posegraph_gtsam_reference.json)."""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_DATA
from glc_slam.geometry import quat_xyzw_from_rotation, rigid_from_quat_xyzw, rotation_from_quat_xyzw
from glc_slam.posegraph import PoseGraph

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
    bad = tmp_path / "bad.g2o"
    bad.write_text("VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nEDGE_SE3:QUAT 0 1 0 0\n")
    with pytest.raises(ValueError, match="bad.g2o:2"):
        PoseGraph.read_g2o(bad)
    with pytest.raises(FileNotFoundError, match="missing.g2o"):
        PoseGraph.read_g2o(tmp_path / "missing.g2o")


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
