"""The ablation of the paper's Table 7: loop closure on/off x keyframe selection by
uncertainty or at random -> ATE RMSE, depth L1 (the final map rendered at every keyframe's
estimated pose against its input depth) and, where the dataset has a ground-truth mesh (the
synthetic scene), the F1 of the TSDF mesh of the rendered depth. Each row is one
`glc_slam.app.run.run` (its run folder is kept under --out). Not a test.

    .venv/bin/python bench/ablation.py [CONFIG] [--out DIR] [key=value ...]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=str(default_config_path()))
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("overrides", nargs="*")
    args, extra = parser.parse_known_args()
    overrides = [*args.overrides, *extra]
    if "=" in args.config and not args.config.endswith((".yaml", ".yml")):
        overrides.insert(0, args.config)  # no config file given, only overrides
        args.config = str(default_config_path())
    out = args.out or Path(tempfile.mkdtemp(prefix="glc_slam_ablation_"))
    print(f"config {args.config} {' '.join(overrides)}; run folders in {out}")
    print("| LC | KF selection | ATE cm | depth L1 cm | F1 % (threshold) | loops accepted | fps |")
    print("|---|---|---|---|---|---|---|")
    for loop in (False, True):
        for selection in ("random", "uncertainty"):
            config = SystemConfig.from_yaml(
                args.config,
                [*overrides, f"loop.enabled={str(loop).lower()}", f"mapping.selection={selection}"],
            )
            m = run(config, out / f"lc_{loop}_{selection}", progress=None)
            f1 = (
                f"{m['mesh_f1'] * 100:.1f} ({m['mesh_threshold'] * 100:.0f} cm)"
                if "mesh_f1" in m
                else "–"
            )
            accepted = sum(lp["accepted"] for lp in m["loops"])
            print(
                f"| {'yes' if loop else 'no'} | {selection} | {m['ate_rmse_m'] * 100:.2f} | "
                f"{m['depth_l1_m'] * 100:.2f} | {f1} | {accepted} | {m['fps']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
