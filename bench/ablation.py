"""The ablation of the paper's Table 7: loop closure on/off x keyframe selection by
uncertainty or at random -> ATE RMSE, depth L1 (the final map rendered at every keyframe's
estimated pose against its input depth) and, where the dataset has a ground-truth mesh (the
synthetic scene), the F1 of the TSDF mesh of the rendered depth and that mesh's depth L1 at
random virtual views (the paper's Table 7 "Depth L1"; glc_slam.evaluation.mesh_depth). Each
row is one
`glc_slam.app.run.run` (its run folder is kept under --out). Not a test.

One run per cell cannot tell apart differences smaller than what the run's random draws move
it by; `--seeds 0 1 2` runs every cell once per `seed` (the System's generator: which candidate
pixels seeding picks, and the keyframes random selection picks; the place recognizer's
centres follow `loop.seed`, not changed here) and adds a table of each cell's median and
range over the seeds.

    .venv/bin/python bench/ablation.py [CONFIG] [--out DIR] [--seeds S ...] [key=value ...]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig

CELLS = [(loop, selection) for loop in (False, True) for selection in ("random", "uncertainty")]
# (metrics.json key, column, scale, decimals): what the summary gives a median and range of,
# printed as the per-run rows print it
SUMMARISED = (
    ("ate_rmse_m", "ATE cm", 100.0, 2),
    ("depth_l1_m", "depth L1 cm", 100.0, 2),
    ("mesh_depth_l1_m", "mesh depth L1 cm", 100.0, 2),
    ("mesh_f1", "F1 %", 100.0, 1),
)


def _f1(m: dict) -> str:
    if m.get("mesh_f1") is None:
        return "–"
    return f"{m['mesh_f1'] * 100:.1f} ({m['mesh_threshold'] * 100:.0f} cm)"


def _cm(value) -> str:  # metres (None where the evaluation could not compute it) -> cm
    return "–" if value is None else f"{value * 100:.2f}"


def _spread(values: list[float], decimals: int) -> str:  # one value per seed, >= 2 seeds
    median, low, high = statistics.median(values), min(values), max(values)
    return f"{median:.{decimals}f} ({low:.{decimals}f}–{high:.{decimals}f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=str(default_config_path()))
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="run every cell once per seed"
    )
    parser.add_argument("overrides", nargs="*")
    args, extra = parser.parse_known_args()
    overrides = [*args.overrides, *extra]
    if "=" in args.config and not args.config.endswith((".yaml", ".yml")):
        overrides.insert(0, args.config)  # no config file given, only overrides
        args.config = str(default_config_path())
    if args.seeds is not None and any(o.startswith("seed=") for o in overrides):
        parser.error("give the seeds either as --seeds or as seed=, not both")
    seeds = args.seeds or [None]
    out = args.out or Path(tempfile.mkdtemp(prefix="glc_slam_ablation_"))
    print(f"config {args.config} {' '.join(overrides)}; run folders in {out}")
    print(
        "| LC | KF selection | seed | ATE cm | depth L1 cm | mesh depth L1 cm "
        "| F1 % (threshold) | loops accepted | fps |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    results: dict[tuple, list[dict]] = {cell: [] for cell in CELLS}
    for seed in seeds:
        for loop, selection in CELLS:
            cell_overrides = [
                *overrides,
                f"loop.enabled={str(loop).lower()}",
                f"mapping.selection={selection}",
            ]
            name = f"lc_{loop}_{selection}"
            if seed is not None:
                cell_overrides.append(f"seed={seed}")
                name += f"_seed{seed}"
            m = run(SystemConfig.from_yaml(args.config, cell_overrides), out / name, progress=None)
            results[(loop, selection)].append(m)
            accepted = sum(lp["accepted"] for lp in m["loops"])
            print(
                f"| {'yes' if loop else 'no'} | {selection} | {'–' if seed is None else seed} | "
                f"{_cm(m.get('ate_rmse_m'))} | {_cm(m.get('depth_l1_m'))} | "
                f"{_cm(m.get('mesh_depth_l1_m'))} | {_f1(m)} | "
                f"{accepted} | {m['fps']:.2f} |",
                flush=True,
            )
    if len(seeds) < 2:
        return
    print(f"\nmedian (range) over seeds {' '.join(str(s) for s in seeds)}:\n")
    print("| LC | KF selection | " + " | ".join(c for _, c, _, _ in SUMMARISED) + " |")
    print("|---|---|" + "---|" * len(SUMMARISED))
    for (loop, selection), runs in results.items():
        columns = []
        for key, _, scale, decimals in SUMMARISED:
            values = [m[key] * scale for m in runs if m.get(key) is not None]
            # a metric some run could not compute has no honest median
            columns.append(_spread(values, decimals) if len(values) == len(runs) else "–")
        print(f"| {'yes' if loop else 'no'} | {selection} | " + " | ".join(columns) + " |")


if __name__ == "__main__":
    main()
