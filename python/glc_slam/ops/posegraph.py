"""SE(3) pose graph optimisation on Ceres (see csrc/posegraph/pose_graph_error.h for the
residual), with g2o file I/O (VERTEX_SE3:QUAT / EDGE_SE3:QUAT)."""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glc_slam._ext import _core
from glc_slam.ops.arguments import checked_int
from glc_slam.ops.se3 import check_rigid, quat_xyzw_from_rotation, rigid_from_quat_xyzw

RobustLoss = _core.RobustLoss
log = logging.getLogger("glc_slam")


@dataclass
class PoseGraphSummary:
    """Ceres' summary, plus what makes a solution meaningless although Ceres converged: parts
    of the graph not connected to the fixed (or first) node float freely (usable is False
    then); edges with zero information constrain nothing and do not connect."""

    iterations: int
    initial_cost: float
    final_cost: float
    termination: str
    time_s: float
    usable: bool
    report: str
    components: int = 1  # connected by edges that carry information (1 = all connected)
    uninformative_edges: list = field(default_factory=list)  # (i, j) with zero information
    problems: list = field(default_factory=list)  # sentences: why usable is False


_UPPER = np.triu_indices(6)


class PoseGraph:
    """Nodes are world_from_node poses (4x4), edges relative poses i_from_j with a 6x6
    information matrix in the g2o order (translation, then rotation)."""

    def __init__(self):
        self._graph = _core.PoseGraphCore()

    # Pickling (checkpoints): the Ceres-side graph is rebuilt from its nodes and edges.
    def __getstate__(self) -> dict:
        g = self._graph
        nodes = [(id, *(np.asarray(v) for v in g.pose(id))) for id in g.node_ids()]
        edges = [
            (i, j, *(np.asarray(v) for v in pose), info, r) for i, j, pose, info, r in g.edges()
        ]
        return {"nodes": nodes, "edges": edges, "fixed": list(g.fixed_nodes())}

    def __setstate__(self, state: dict) -> None:
        self._graph = _core.PoseGraphCore()
        for id, quat_xyzw, translation in state["nodes"]:
            self._graph.add_node(id, quat_xyzw, translation)
        for i, j, quat_xyzw, translation, info, robust in state["edges"]:
            self._graph.add_edge(i, j, quat_xyzw, translation, np.asarray(info), robust)
        for id in state["fixed"]:
            self._graph.set_fixed(id, True)

    def add_node(self, id: int, world_from_node) -> None:  # (4, 4)
        id = checked_int("id", id, None)
        T = check_rigid(f"world_from_node of node {id}", world_from_node)
        self._graph.add_node(id, quat_xyzw_from_rotation(T[:3, :3]), T[:3, 3])

    def add_edge(self, i: int, j: int, i_from_j, information=None, robust: bool = False) -> None:
        i, j = checked_int("i", i, None), checked_int("j", j, None)
        T = check_rigid(f"i_from_j of edge ({i}, {j})", i_from_j)
        info = np.eye(6) if information is None else np.asarray(information, dtype=np.float64)
        if info.shape != (6, 6):
            raise ValueError(f"information of edge ({i}, {j}) must be 6x6, got {info.shape}")
        self._graph.add_edge(i, j, quat_xyzw_from_rotation(T[:3, :3]), T[:3, 3], info, bool(robust))

    def set_fixed(self, id: int, fixed: bool = True) -> None:
        self._graph.set_fixed(checked_int("id", id, None), bool(fixed))

    def fixed_nodes(self) -> list[int]:
        return self._graph.fixed_nodes()

    def set_pose(self, id: int, world_from_node) -> None:
        id = checked_int("id", id, None)
        T = check_rigid(f"world_from_node of node {id}", world_from_node)
        self._graph.set_pose(id, quat_xyzw_from_rotation(T[:3, :3]), T[:3, 3])

    def optimize(
        self,
        max_iterations: int = 100,
        robust_loss: str = "cauchy",
        robust_scale: float = 1.0,
        function_tolerance: float = 1e-6,
        num_threads: int = 1,
    ) -> PoseGraphSummary:
        """Levenberg-Marquardt with sparse normal Cholesky (SuiteSparse). Returns iterations,
        initial_cost, final_cost, termination, time_s, usable, report."""
        losses = {"huber": RobustLoss.HUBER, "cauchy": RobustLoss.CAUCHY}
        if robust_loss not in losses:
            raise ValueError(f"robust_loss must be one of {sorted(losses)}, got {robust_loss!r}")
        # Checked here: Ceres answers an invalid option with a log line and FAILURE.
        if not float(function_tolerance) >= 0 or not np.isfinite(function_tolerance):
            raise ValueError(f"function_tolerance must be >= 0, got {function_tolerance}")
        options = _core.PoseGraphOptions()
        options.max_iterations = checked_int("max_iterations", max_iterations, 1)
        options.robust_loss = losses[robust_loss]
        options.robust_scale = float(robust_scale)
        options.function_tolerance = float(function_tolerance)
        options.num_threads = checked_int("num_threads", num_threads, 1)
        core = self._graph.optimize(options)
        summary = PoseGraphSummary(
            core.iterations,
            core.initial_cost,
            core.final_cost,
            core.termination,
            core.time_s,
            core.usable,
            core.report,
        )
        summary.uninformative_edges = [
            (i, j) for i, j, _, info, _ in self._graph.edges() if not _informative(info)
        ]
        summary.components = len(self.components())
        if summary.components > 1:
            summary.problems.append(
                f"the graph has {summary.components} disconnected parts (edges with zero "
                "information do not join): only the one with the fixed (first) node is "
                "anchored, the others float freely"
            )
        if summary.uninformative_edges:
            log.warning(
                "pose graph: %d edges have zero information (first %s) and constrain nothing",
                len(summary.uninformative_edges),
                summary.uninformative_edges[0],
            )
        if summary.problems:
            summary.usable = False
            for problem in summary.problems:
                log.warning("pose graph: %s", problem)
        return summary

    def components(self) -> list[set]:
        """Node ids per connected component (edges with information, either direction),
        largest first."""
        parent = {id: id for id in self._graph.node_ids()}

        def root(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for i, j, _, info, _ in self._graph.edges():
            if _informative(info):
                parent[root(i)] = root(j)
        groups: dict = {}
        for id in parent:
            groups.setdefault(root(id), set()).add(id)
        return sorted(groups.values(), key=len, reverse=True)

    def cost(self) -> float:
        """1/2 sum over edges of e^T information e, without robust losses."""
        return self._graph.cost()

    def pose(self, id: int) -> np.ndarray:  # (4, 4) float64 world_from_node
        return rigid_from_quat_xyzw(*self._graph.pose(checked_int("id", id, None)))

    def poses(self) -> dict[int, np.ndarray]:
        return {id: self.pose(id) for id in self._graph.node_ids()}

    def edge_chi2(self) -> list[tuple[int, int, float, bool]]:
        """(i, j, e^T information e, robust) per edge at the current poses, with the error of
        csrc/posegraph/pose_graph_error.h: e_t = R_m^T (p_ij - p_m), e_r = Log(R_m^T R_ij)."""
        from scipy.spatial.transform import Rotation

        poses = self.poses()
        out = []
        for i, j, measured, info, robust in self.edges():
            estimated = np.linalg.inv(poses[i]) @ poses[j]
            error = np.concatenate(
                [
                    measured[:3, :3].T @ (estimated[:3, 3] - measured[:3, 3]),
                    Rotation.from_matrix(measured[:3, :3].T @ estimated[:3, :3]).as_rotvec(),
                ]
            )
            out.append((i, j, float(error @ np.asarray(info) @ error), bool(robust)))
        return out

    def remove_edge(self, i: int, j: int) -> None:
        """Removes the edge (i, j) (the first one, if there are several)."""
        state = self.__getstate__()
        for k, edge in enumerate(state["edges"]):
            if edge[0] == i and edge[1] == j:
                del state["edges"][k]
                break
        else:
            raise KeyError(f"no edge ({i}, {j}) in the pose graph")
        self.__setstate__(state)

    def edges(self) -> list[tuple[int, int, np.ndarray, np.ndarray, bool]]:
        return [
            (i, j, rigid_from_quat_xyzw(*pose), info, robust)
            for i, j, pose, info, robust in self._graph.edges()
        ]

    # --- g2o ---------------------------------------------------------------------------

    @classmethod
    def read_g2o(cls, path, strict: bool = False) -> PoseGraph:
        """VERTEX_SE3:QUAT / EDGE_SE3:QUAT / FIX records. An edge whose information matrix is
        indefinite (published benchmark graphs have such: SE-Sync's cubicle, 5021 edges) is
        projected onto the positive semi-definite cone, its negative eigenvalues set to 0 (the
        nearest PSD matrix in the Frobenius norm: those directions carry no information),
        with one warning counting them; strict=True refuses it, naming the line."""
        graph = cls()
        path = Path(path)
        projected = []
        if not path.is_file():
            raise FileNotFoundError(f"g2o file not found: {path}")
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            fields = line.split()
            if not fields or fields[0].startswith("#"):
                continue
            try:
                if fields[0] == "VERTEX_SE3:QUAT":
                    values = [float(v) for v in fields[2:9]]
                    if len(values) != 7:
                        raise ValueError("needs id x y z qx qy qz qw")
                    _check_quat_xyzw(values[3:])
                    graph._graph.add_node(
                        int(fields[1]), np.array(values[3:]), np.array(values[:3])
                    )
                elif fields[0] == "EDGE_SE3:QUAT":
                    values = [float(v) for v in fields[3:]]
                    if len(values) != 7 + 21:
                        raise ValueError("needs i j x y z qx qy qz qw and 21 information entries")
                    _check_quat_xyzw(values[3:7])
                    info = np.zeros((6, 6))
                    info[_UPPER] = values[7:]
                    info = info + np.triu(info, 1).T
                    if not np.isfinite(info).all():
                        raise ValueError("the information matrix is not finite")
                    eigenvalues, vectors = np.linalg.eigh(info)
                    if eigenvalues.min() < -1e-9 * max(abs(eigenvalues).max(), 1e-300):
                        if strict:
                            raise ValueError(
                                "the information matrix is indefinite (eigenvalue "
                                f"{eigenvalues.min():.3g})"
                            )
                        info = (vectors * np.clip(eigenvalues, 0, None)) @ vectors.T
                        info = (info + info.T) / 2
                        projected.append(number)
                    graph._graph.add_edge(
                        int(fields[1]),
                        int(fields[2]),
                        np.array(values[3:7]),
                        np.array(values[:3]),
                        info,
                        False,
                    )
                elif fields[0] == "FIX":
                    for id in fields[1:]:
                        graph.set_fixed(int(id))
                else:
                    raise ValueError(f"unsupported record {fields[0]}")
            except ValueError as error:
                raise ValueError(f"{path}:{number}: {error}") from error
        if projected:
            warnings.warn(
                f"{path}: {len(projected)} edges have an indefinite information matrix (first "
                f"on line {projected[0]}); projected onto the positive semi-definite cone "
                "(read_g2o(strict=True) refuses them)",
                stacklevel=2,
            )
        return graph

    def write_g2o(self, path) -> None:
        lines = []
        for id in self._graph.node_ids():
            quat_xyzw, t = self._graph.pose(id)
            lines.append("VERTEX_SE3:QUAT " + " ".join([str(id), *_fmt(t), *_fmt(quat_xyzw)]))
        for i, j, (quat_xyzw, t), info, _ in self._graph.edges():
            fields = [str(i), str(j), *_fmt(t), *_fmt(quat_xyzw), *_fmt(info[_UPPER])]
            lines.append("EDGE_SE3:QUAT " + " ".join(fields))
        Path(path).write_text("\n".join(lines) + "\n")


def _check_quat_xyzw(quat_xyzw) -> None:
    """g2o stores unit quaternions; the core normalises a slightly off one, but one of (near)
    zero norm has no rotation to normalise to."""
    norm = float(np.linalg.norm(quat_xyzw))
    if not np.isfinite(norm) or norm < 1e-6:
        raise ValueError(f"the quaternion qx qy qz qw = {list(quat_xyzw)} has no direction")


def _informative(information) -> bool:
    return bool(np.abs(np.asarray(information)).max() > 0)


def _fmt(values) -> list[str]:
    return [repr(float(v)) for v in values]
