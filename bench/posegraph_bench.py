"""Pose-graph benchmark: glc_slam (Ceres LM, SuiteSparse) against GTSAM's Levenberg-Marquardt
on the SE-Sync benchmark graphs, from the same initial guess, in the same run. Both solutions
are scored with one cost function (glc_slam's PoseGraph.cost: 1/2 sum e^T information e,
rotation error = rotation vector). Needs the gtsam wheel (a benchmark dependency only).

    .venv/bin/python bench/posegraph_bench.py [--data ../shared/data/posegraph] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from glc_slam.ops.posegraph import PoseGraph

GRAPHS = ("tinyGrid3D", "smallGrid3D", "parking-garage")


def solve_gtsam(path: Path, max_iterations: int):
    import gtsam

    graph, initial = gtsam.readG2o(str(path), True)
    first = min(initial.keys())
    graph.add(gtsam.NonlinearEqualityPose3(first, initial.atPose3(first)))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(max_iterations)
    params.setRelativeErrorTol(1e-10)
    params.setAbsoluteErrorTol(1e-12)
    start = time.perf_counter()
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()
    elapsed = time.perf_counter() - start
    return {int(k): result.atPose3(k).matrix() for k in result.keys()}, elapsed  # noqa: SIM118 (gtsam Values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--data", default=str(Path(__file__).parents[1] / ".." / "shared" / "data" / "posegraph")
    )
    parser.add_argument("--max-iterations", type=int, default=200)
    parser.add_argument("--json", help="also write the numbers here")
    args = parser.parse_args()
    rows = {}
    print(
        "| graph | nodes | edges | initial cost | glc_slam cost | GTSAM cost | cost ratio |"
        " glc_slam s | GTSAM s | time ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in GRAPHS:
        path = Path(args.data) / f"{name}.g2o"
        ours = PoseGraph.read_g2o(path)
        initial_cost = ours.cost()
        summary = ours.optimize(max_iterations=args.max_iterations, function_tolerance=1e-12)
        ours_cost = ours.cost()

        gtsam_poses, gtsam_s = solve_gtsam(path, args.max_iterations)
        scored = PoseGraph.read_g2o(path)
        for id, world_from_node in gtsam_poses.items():
            R = world_from_node[:3, :3]
            u, _, vt = np.linalg.svd(R)  # re-orthonormalise GTSAM's float64 rotation
            world_from_node[:3, :3] = u @ vt
            scored.set_pose(id, world_from_node)
        gtsam_cost = scored.cost()
        rows[name] = dict(
            nodes=len(ours.poses()),
            edges=len(ours.edges()),
            initial_cost=initial_cost,
            glc_slam_cost=ours_cost,
            gtsam_cost=gtsam_cost,
            glc_slam_s=summary.time_s,
            gtsam_s=gtsam_s,
            iterations=summary.iterations,
            termination=summary.termination,
        )
        r = rows[name]
        print(
            f"| {name} | {r['nodes']} | {r['edges']} | {initial_cost:.6g} | {ours_cost:.6g} | "
            f"{gtsam_cost:.6g} | {ours_cost / gtsam_cost:.4f} | {summary.time_s:.3f} | "
            f"{gtsam_s:.3f} | {summary.time_s / gtsam_s:.2f} |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
