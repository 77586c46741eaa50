"""Two builds of glc_slam side by side: bench/slam_bench.py of each, run in alternation on
the same machine in one call, and the ratios new / baseline. Not a test.

A speed claim against earlier code is only fair on the same card in the same call (GPU
clocks, host load and driver state drift between calls), so the runs alternate
(baseline, new, baseline, new, ...) and each ratio uses the medians over the repeats.

The baseline is an earlier commit: with --baseline-rev the script exports it (`git archive`)
and builds it into a folder of its own (pip --target with the current compilers; the build
backend, scikit-build-core and pybind11, from this environment where it has them, else pip's
isolated build fetches them, as `scripts/install.sh`'s build does); without git (a copied
tree) pass the exported tree and its installed package with --baseline-tree and
--baseline-site. The new build is the glc_slam this Python imports (install the working tree
first). Each build runs its own bench/slam_bench.py with its own configs, so the module
layouts may differ; CONFIG and the overrides must mean the same in both.

    python bench/compare_builds.py --baseline-rev 468e3ea --repeats 2 \
        configs/sevenscenes/redkitchen.yaml --device cuda --warmup 50 \
        data.path=PATH data.width=640 data.height=480
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def parse_bench_output(text: str) -> dict:
    """slam_bench's Markdown header and row -> column name -> value (floats where they
    parse), plus "median frame ms" from its summary line. Raises ValueError naming what is
    missing, with the output's tail."""
    lines = [line.strip() for line in text.splitlines()]
    header_index = next((i for i, line in enumerate(lines) if line.startswith("| config |")), None)
    if header_index is None or header_index + 1 >= len(lines):
        raise ValueError("slam_bench printed no result table; its output ends:\n" + text[-2000:])
    names = [c.strip() for c in lines[header_index].strip("|").split("|")]
    values = [c.strip() for c in lines[header_index + 1].strip("|").split("|")]
    if len(names) != len(values):
        raise ValueError(
            f"slam_bench's result row has {len(values)} cells for {len(names)} columns"
        )
    result: dict = {}
    for name, value in zip(names, values, strict=True):
        try:
            result[name] = float(value)
        except ValueError:
            result[name] = value
    for line in lines:
        if line.startswith("median frame "):
            result["median frame ms"] = float(line.split()[2])
    return result


def build_baseline(rev: str) -> tuple[Path, Path]:
    """Exports `rev` of this repository into a new temporary folder's tree/ and installs it
    into its site/ (CUDA architectures from $CMAKE_CUDA_ARCHITECTURES when set).
    -> (tree, site)."""
    try:
        exported = subprocess.run(
            ["git", "-C", str(REPO), "archive", "--format=tar", rev], capture_output=True
        )
    except FileNotFoundError:
        raise SystemExit(f"--baseline-rev {rev}: git is not installed") from None
    if exported.returncode != 0:
        message = exported.stderr.decode(errors="replace").strip()
        raise SystemExit(f"--baseline-rev {rev}: git archive failed: {message}")
    archive = exported.stdout
    work = Path(tempfile.mkdtemp(prefix="glc_baseline_"))
    tree, site = work / "tree", work / "site"
    tree.mkdir()
    subprocess.run(["tar", "xf", "-", "-C", str(tree)], input=archive, check=True)
    command = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps"]
    if all(importlib.util.find_spec(m) for m in ("scikit_build_core", "pybind11")):
        command.append("--no-build-isolation")  # offline machines: the backend is here
    arch = os.environ.get("CMAKE_CUDA_ARCHITECTURES")
    if arch:
        command.append(f"-Ccmake.define.CMAKE_CUDA_ARCHITECTURES={arch}")
    command += ["--target", str(site), str(tree)]
    print(f"building {rev} into {site} ...", flush=True)
    subprocess.run(command, check=True)
    return tree, site


def run_bench(tree: Path, site: Path | None, bench_args: list[str]) -> dict:
    """One slam_bench run of the build in `tree` (its package from `site`, or the installed
    one when site is None). -> parse_bench_output's dict."""
    env = dict(os.environ)
    if site is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
    done = subprocess.run(
        [sys.executable, "bench/slam_bench.py", *bench_args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(
            f"slam_bench of {tree} failed (exit {done.returncode}):\n{done.stderr[-3000:]}"
        )
    return parse_bench_output(done.stdout)


COLUMNS = (
    "tracking ms",
    "keyframe_check ms",
    "seeding ms",
    "mapping ms",
    "loop_closure ms",
    "total ms",
    "median frame ms",
    "fps",
    "peak MiB",
    "ATE cm",
)


def summarise(runs: dict[str, list[dict]]) -> str:
    """Markdown: every run of both builds, then the medians and new / baseline."""
    lines = ["| build | run | " + " | ".join(COLUMNS) + " |"]
    lines.append("|---|---|" + "---|" * len(COLUMNS))
    for build, results in runs.items():
        for k, result in enumerate(results, 1):
            cells = [_cell(result.get(c)) for c in COLUMNS]
            lines.append(f"| {build} | {k} | " + " | ".join(cells) + " |")
    medians = {
        build: {c: _median([r.get(c) for r in results]) for c in COLUMNS}
        for build, results in runs.items()
    }
    for build in runs:
        cells = [_cell(medians[build][c]) for c in COLUMNS]
        lines.append(f"| {build} | median | " + " | ".join(cells) + " |")
    ratios = []
    for c in COLUMNS:
        base, new = medians["baseline"][c], medians["new"][c]
        ratios.append(f"{new / base:.2f}" if base and new is not None else "–")
    lines.append("| new / baseline | | " + " | ".join(ratios) + " |")
    return "\n".join(lines)


def _median(values: list) -> float | None:
    numbers = [v for v in values if isinstance(v, float)]
    return statistics.median(numbers) if numbers else None


def _cell(value) -> str:
    return "–" if value is None else f"{value:.2f}" if isinstance(value, float) else str(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", help="a commit of this repository to build and compare")
    parser.add_argument("--baseline-tree", type=Path, help="an exported tree of the baseline")
    parser.add_argument("--baseline-site", type=Path, help="where the baseline is installed")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each build")
    args, bench_args = parser.parse_known_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if bool(args.baseline_rev) == bool(args.baseline_tree):
        parser.error("give --baseline-rev, or --baseline-tree with --baseline-site")
    if args.baseline_tree and not args.baseline_site:
        parser.error("--baseline-tree needs --baseline-site (where that tree is installed)")
    if not bench_args:
        parser.error("give slam_bench's arguments: CONFIG [--device ...] [overrides]")
    if args.baseline_rev:
        tree, site = build_baseline(args.baseline_rev)
    else:
        tree, site = args.baseline_tree.resolve(), args.baseline_site.resolve()
        if not (tree / "bench" / "slam_bench.py").is_file():
            parser.error(f"--baseline-tree {tree} has no bench/slam_bench.py")
    runs: dict[str, list[dict]] = {"baseline": [], "new": []}
    for k in range(args.repeats):
        for build, (build_tree, build_site) in (("baseline", (tree, site)), ("new", (REPO, None))):
            print(f"run {k + 1}/{args.repeats}: {build}", flush=True)
            runs[build].append(run_bench(build_tree, build_site, bench_args))
    print(f"baseline: {args.baseline_rev or tree}; new: {REPO}")
    print(summarise(runs))


if __name__ == "__main__":
    main()
