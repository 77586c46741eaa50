"""bench/compare_builds.py: two builds' slam_bench runs side by side (issue 17's "previous code
and new code in the same call"). Here both builds are this one, so the two must agree."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import glc_slam

REPO = Path(__file__).resolve().parents[2]


def _module():
    path = REPO / "bench" / "compare_builds.py"
    spec = importlib.util.spec_from_file_location("compare_builds", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HEADER = (
    "| config | frames | tracking ms | keyframe_check ms | seeding ms | mapping ms "
    "| loop_closure ms | total ms | fps | peak MiB | ATE cm | keyframes | Gaussians |"
)
ROW = "| configs/synthetic.yaml 48x36 | 6 | 10.0 | 1.0 | 2.0 | 30.0 | 0.0 | 43.0 | 23.26 | 358 "
ROW += "| 1.12 | 2 | 900 |"
SAMPLE = "\n".join(
    [
        "warm-up run: 5 frames in 3.1 s",
        "device: cpu; torch 2.13.0; run folder /tmp/x",
        "median frame 41.5 ms; per keyframe (frame: mapping / loop closure ms): 0: 90 / 0",
        HEADER,
        ROW,
    ]
)


def test_the_bench_row_is_read_by_its_header():
    result = _module().parse_bench_output(SAMPLE)
    assert result["config"] == "configs/synthetic.yaml 48x36"
    assert result["tracking ms"] == 10.0 and result["fps"] == 23.26
    assert result["median frame ms"] == 41.5 and result["Gaussians"] == 900.0


def test_output_without_a_result_table_is_an_error_that_shows_the_output():
    with pytest.raises(ValueError, match="(?s)no result table.*Traceback"):
        _module().parse_bench_output("device: cpu\nTraceback (most recent call last): ...")


def test_the_ratio_row_divides_medians():
    module = _module()
    runs = {
        "baseline": [{"fps": 10.0, "tracking ms": 4.0}, {"fps": 12.0, "tracking ms": 6.0}],
        "new": [{"fps": 22.0, "tracking ms": 2.0}, {"fps": 22.0, "tracking ms": 3.0}],
    }
    table = module.summarise(runs).splitlines()
    header = [c.strip() for c in table[0].strip("|").split("|")]
    ratio = [c.strip() for c in table[-1].strip("|").split("|")]
    assert ratio[header.index("fps")] == "2.00"  # 22 / median(10, 12)
    assert ratio[header.index("tracking ms")] == "0.50"  # 2.5 / 5
    assert ratio[header.index("ATE cm")] == "–"  # in neither


def test_one_build_against_itself_gives_the_same_trajectory():
    """The whole command on a tiny synthetic run, this build as both baseline (its tree and
    installed package passed explicitly) and new: sequential CPU runs are deterministic, so
    the ATE ratio is exactly 1."""
    site = Path(glc_slam.__file__).resolve().parents[1]
    done = subprocess.run(
        [
            sys.executable,
            "bench/compare_builds.py",
            "--baseline-tree",
            str(REPO),
            "--baseline-site",
            str(site),
            "--repeats",
            "1",
            "configs/synthetic.yaml",
            "--device",
            "cpu",
            "data.max_frames=4",
            "data.width=48",
            "data.height=36",
            "mapping.first_iterations=3",
            "mapping.iterations=2",
            "loop.enabled=false",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ")]
    header = [c.strip() for c in rows[0].strip("|").split("|")]
    by_build = {tuple(c.strip() for c in r.strip("|").split("|"))[:2]: r for r in rows[1:]}
    assert ("baseline", "1") in by_build and ("new", "1") in by_build
    ratio = [c.strip() for c in rows[-1].strip("|").split("|")]
    assert ratio[0] == "new / baseline"
    assert ratio[header.index("ATE cm")] == "1.00"
    assert float(ratio[header.index("fps")]) > 0


def test_a_baseline_must_be_named():
    done = subprocess.run(
        [sys.executable, "bench/compare_builds.py", "configs/synthetic.yaml"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "--baseline-rev" in done.stderr


def test_an_unknown_baseline_commit_is_named_in_the_error():
    done = subprocess.run(
        [
            sys.executable,
            "bench/compare_builds.py",
            "--baseline-rev",
            "no-such-commit-0123",
            "configs/synthetic.yaml",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "--baseline-rev no-such-commit-0123" in done.stderr
