"""Indefinite information matrices against GTSAM: the SE-Sync smallGrid3D graph with a third of
its edges' information made indefinite (one negative eigenvalue each, as 5021 of the published
`cubicle` graph's edges have), written as tests/python/data/smallGrid3D_indefinite.g2o, then
optimised

  (a) by glc_slam (read_g2o projects each such matrix onto the PSD cone),
  (b) by GTSAM's Levenberg-Marquardt given the same projected information (a Gaussian noise
      model from its symmetric square root, in GTSAM's rotation-first order),
  (c) by GTSAM reading the file itself (gtsam.readG2o),

from the file's initial guess with the first node fixed, every solution scored with glc_slam's
cost on the projected graph. (b)'s cost and poses are recorded in
tests/python/data/smallGrid3D_indefinite_gtsam.json, which tests/python/test_posegraph.py
asserts. Not a test; needs the gtsam wheel.

    .venv/bin/python bench/posegraph_indefinite.py [--data ../shared/data/posegraph]
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from glc_slam.ops.posegraph import PoseGraph
from glc_slam.ops.se3 import quat_xyzw_from_rotation

HERE = Path(__file__).parents[1] / "tests" / "python" / "data"


def make_indefinite(source: Path, target: Path, seed: int = 0) -> int:
    """Every third edge's information gets one direction with a negative eigenvalue (-10 %
    of its smallest positive one, along a random unit vector); returns the count."""
    rng = np.random.default_rng(seed)
    graph = PoseGraph.read_g2o(source)
    lines, changed = [], 0

    def pose_fields(T):
        return [*T[:3, 3], *quat_xyzw_from_rotation(T[:3, :3])]

    for id, pose in sorted(graph.poses().items()):
        lines.append(
            " ".join(["VERTEX_SE3:QUAT", str(id), *(repr(float(x)) for x in pose_fields(pose))])
        )
    upper = np.triu_indices(6)
    for k, (i, j, i_from_j, info, _) in enumerate(graph.edges()):
        if k % 3 == 0:
            w, V = np.linalg.eigh(info)
            v = V @ rng.normal(size=6)
            v /= np.linalg.norm(v)
            d = float(v @ info @ v)
            info = info - (d + 0.1 * w.min()) * np.outer(v, v)  # v^T info v = -0.1 w_min
            changed += int(np.linalg.eigvalsh(info).min() < 0)
        fields = [*pose_fields(i_from_j), *info[upper]]
        lines.append(" ".join(["EDGE_SE3:QUAT", str(i), str(j), *(repr(float(x)) for x in fields)]))
    target.write_text("\n".join(lines) + "\n")
    return changed


def _rotation_first(info: np.ndarray) -> np.ndarray:  # (t, r) order -> GTSAM's (r, t)
    order = [3, 4, 5, 0, 1, 2]
    return info[np.ix_(order, order)]


def gtsam_problem(graph: PoseGraph | None, path: Path | None):
    """GTSAM's factors and initial values: (c) its own reading of the file, or (b) glc_slam's
    graph with its (projected) information, reordered to GTSAM's rotation-first error."""
    import gtsam

    if path is not None:
        return gtsam.readG2o(str(path), True)
    factors, initial = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for id, pose in graph.poses().items():
        initial.insert(id, gtsam.Pose3(pose))
    for i, j, i_from_j, info, _ in graph.edges():
        w, V = np.linalg.eigh(_rotation_first(info))
        sqrt_info = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
        model = gtsam.noiseModel.Gaussian.SqrtInformation(sqrt_info)
        factors.add(gtsam.BetweenFactorPose3(i, j, gtsam.Pose3(i_from_j), model))
    return factors, initial


def gtsam_cost(graph: PoseGraph, poses: dict) -> float:
    """GTSAM's own cost (1/2 sum |S Logmap(error)|^2) of a solution on problem (b)."""
    import gtsam

    factors, _ = gtsam_problem(graph, None)
    values = gtsam.Values()
    for id, T in poses.items():
        values.insert(id, gtsam.Pose3(T))
    return float(factors.error(values))


def solve_gtsam(graph: PoseGraph | None, path: Path | None) -> dict:
    import gtsam

    factors, initial = gtsam_problem(graph, path)
    first = min(initial.keys())
    factors.add(gtsam.NonlinearEqualityPose3(first, initial.atPose3(first)))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(200)
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-14)
    result = gtsam.LevenbergMarquardtOptimizer(factors, initial, params).optimize()
    poses = {}
    for k in result.keys():  # noqa: SIM118 (gtsam Values)
        T = result.atPose3(k).matrix()
        u, _, vt = np.linalg.svd(T[:3, :3])
        T[:3, :3] = u @ vt
        poses[int(k)] = T
    return poses


def score(graph_path: Path, poses: dict) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scored = PoseGraph.read_g2o(graph_path)
    for id, T in poses.items():
        scored.set_pose(id, T)
    return scored.cost()


def max_difference(a: dict, b: dict) -> tuple[float, float]:
    """Largest translation (m) and rotation (deg) difference between two solutions."""
    dt = max(np.linalg.norm(a[k][:3, 3] - b[k][:3, 3]) for k in a)
    dr = max(
        np.degrees(np.arccos(np.clip((np.trace(a[k][:3, :3].T @ b[k][:3, :3]) - 1) / 2, -1, 1)))
        for k in a
    )
    return float(dt), float(dr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data", default=str(Path(__file__).parents[1] / ".." / "shared" / "data" / "posegraph")
    )
    args = parser.parse_args()
    path = HERE / "smallGrid3D_indefinite.g2o"
    changed = make_indefinite(Path(args.data) / "smallGrid3D.g2o", path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ours = PoseGraph.read_g2o(path)
    print(f"{path.name}: {changed} indefinite edges; read_g2o: {caught[0].message}")
    projected = PoseGraph.read_g2o(path)
    ours.optimize(max_iterations=200, function_tolerance=1e-14)
    mine = ours.poses()
    with_projection = solve_gtsam(projected, None)
    own_reading = solve_gtsam(None, path)
    rows = {
        "glc_slam (projected)": mine,
        "GTSAM, projected information": with_projection,
        "GTSAM, its own readG2o": own_reading,
    }
    print(
        "| solution | glc_slam's cost | GTSAM's cost (projected information) |"
        " max difference to glc_slam cm / deg |"
    )
    print("|---|---|---|---|")
    for name, poses in rows.items():
        dt, dr = max_difference(poses, mine)
        print(
            f"| {name} | {score(path, poses):.6f} | {gtsam_cost(projected, poses):.6f} | "
            f"{100 * dt:.4f} / {dr:.4f} |"
        )
    reference = {
        "indefinite_edges": changed,
        "gtsam_cost": score(path, with_projection),
        "gtsam_poses": {str(k): T.tolist() for k, T in sorted(with_projection.items())},
    }
    out = HERE / "smallGrid3D_indefinite_gtsam.json"
    out.write_text(json.dumps(reference))
    print(f"wrote {out}")
    # The same two solvers on the unmodified graph: how far apart their error definitions
    # alone put the optimum.
    original = Path(args.data) / "smallGrid3D.g2o"
    plain = PoseGraph.read_g2o(original)
    plain.optimize(max_iterations=200, function_tolerance=1e-14)
    dt, dr = max_difference(solve_gtsam(PoseGraph.read_g2o(original), None), plain.poses())
    print(f"unmodified smallGrid3D: GTSAM vs glc_slam at most {100 * dt:.4f} cm / {dr:.4f} deg")
    # What GTSAM's Gaussian.Information makes of an indefinite matrix.
    import gtsam

    M = np.diag([100.0, 100, 100, 50, 50, 50])
    M[0, 1] = M[1, 0] = 150  # the first 2x2 block has eigenvalues 250 and -50
    R = gtsam.noiseModel.Gaussian.Information(M).R()
    print(
        f"GTSAM Information(M) with M[:2, :2] = [[100, 150], [150, 100]]: R^T R[:2, :2] = "
        f"{np.round((R.T @ R)[:2, :2], 3).tolist()}"
    )


if __name__ == "__main__":
    main()
