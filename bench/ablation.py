"""The ablation of the paper's Table 7: loop closure on/off x keyframe selection by
uncertainty or at random, reporting ATE RMSE and depth L1 (the final map rendered at every
keyframe's estimated pose against its input depth). Not a test.

    .venv/bin/python bench/ablation.py [CONFIG] [key=value ...]
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from glc_slam.config import SystemConfig
from glc_slam.evaluation import ate_rmse, depth_l1
from glc_slam.render import rasterize
from glc_slam.run import default_config_path, open_sequence
from glc_slam.system import System


def keyframe_depth_l1(system: System) -> float:
    errors = []
    for keyframe_id, keyframe in system.keyframes.items():
        submap = system.submaps[system.keyframe_submap[keyframe_id]]
        view = torch.as_tensor(
            np.linalg.inv(keyframe.world_from_cam), dtype=torch.float32, device=submap.device
        )
        with torch.no_grad():
            out = rasterize(
                **submap.render_args(),
                cam_from_world=view,
                K=keyframe.K,
                width=keyframe.depth.shape[1],
                height=keyframe.depth.shape[0],
            )
        rendered = (out.depth / out.alpha.clamp_min(1e-6)).cpu().numpy()
        errors.append(depth_l1(rendered, keyframe.depth.cpu().numpy()))
    return float(np.mean(errors))


def main() -> None:
    args = sys.argv[1:]
    path = default_config_path()
    if args and args[0].endswith((".yaml", ".yml")):
        path, args = args[0], args[1:]
    print(f"config {path} {' '.join(args)}")
    print("| loop closure | keyframe selection | ATE RMSE cm | depth L1 cm | loops accepted |")
    print("|---|---|---|---|---|")
    for loop in (False, True):
        for selection in ("random", "uncertainty"):
            overrides = [
                *args,
                f"loop.enabled={str(loop).lower()}",
                f"mapping.selection={selection}",
            ]
            config = SystemConfig.from_yaml(path, overrides)
            sequence = open_sequence(config)
            system = System(config)
            for frame in sequence:
                system.process(frame)
            ate = ate_rmse(system.trajectory(), sequence.ground_truth())
            accepted = sum(lp.accepted for lp in system.loops)
            print(
                f"| {'yes' if loop else 'no'} | {selection} | {ate * 100:.2f} | "
                f"{keyframe_depth_l1(system) * 100:.2f} | {accepted} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
