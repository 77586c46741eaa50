"""A finished run keeps its outputs whatever its evaluation does (issue 14): bad ground truth
is left out of the ATE with a warning naming the file and line, a metric that cannot be
computed is null with its reason, and the trajectory and map are on disk regardless."""

import dataclasses
import json

import numpy as np
import pytest

from conftest import FAST as ROBUSTNESS_FAST
from glc_slam import datasets
from glc_slam.app import run_folder
from glc_slam.app.run import default_config_path, evaluate_run, run
from glc_slam.config import SystemConfig
from glc_slam.datasets.synthetic import Synthetic

FAST = [*ROBUSTNESS_FAST, "outputs.renders=0"]


def _folder(tmp_path, frames, **options):
    sequence = datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=1)
    return datasets.write_folder(tmp_path / "data", frames, sequence.intrinsics, **options)


def _run(tmp_path, folder, *extra):
    config = SystemConfig.from_yaml(
        default_config_path(), [*FAST, "data.kind=folder", f"data.path={folder}", *extra]
    )
    return run(config, tmp_path / "out", progress=None)


def _assert_outputs(out):
    assert (out / run_folder.TRAJ_EST).read_text().count("\n") > 0
    assert list((out / run_folder.SUBMAPS).glob("submap_*"))
    metrics = json.loads((out / run_folder.METRICS).read_text())  # valid JSON: no NaN
    return metrics


def test_a_static_camera_keeps_its_outputs_and_says_why_there_is_no_ate(tmp_path):
    first = next(iter(datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=1)))
    frames = [dataclasses.replace(first, index=i, timestamp=float(i)) for i in range(6)]
    metrics = _run(tmp_path, _folder(tmp_path, frames))
    saved = _assert_outputs(tmp_path / "out")
    assert metrics["ate_rmse_m"] is None and saved["ate_rmse_m"] is None
    assert "ate_rmse_m" in saved["unavailable"]  # evo's alignment is degenerate: the reason
    assert (tmp_path / "out" / "report.md").is_file()


def test_bad_ground_truth_lines_are_left_out_of_the_ate_naming_file_and_line(tmp_path):
    frames = list(datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=8))
    folder = _folder(tmp_path, frames)
    lines = (folder / "poses.txt").read_text().splitlines()
    fields = lines[2].split()
    lines[2] = " ".join(fields[:1] + ["nan"] + fields[2:])  # line 3: NaN position
    fields = lines[4].split()
    lines[4] = " ".join(fields[:4] + ["0", "0", "0", "0"])  # line 5: zero quaternion
    (folder / "poses.txt").write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning) as caught:
        metrics = _run(tmp_path, folder)
    messages = " ".join(str(w.message) for w in caught)
    assert "poses.txt:3" in messages and "poses.txt:5" in messages
    assert metrics["ate_frames"] == 6
    assert np.isfinite(metrics["ate_rmse_m"]) and metrics["ate_rmse_m"] < 0.06
    again = evaluate_run(tmp_path / "out", render=False)  # the run folder reads back the same
    assert again["ate_frames"] == 6
    assert again["ate_rmse_m"] == pytest.approx(metrics["ate_rmse_m"], rel=1e-6)


def test_a_scaled_or_reflected_ground_truth_matrix_is_refused_for_evaluation():
    class Scaled(Synthetic):
        def _pose(self, raw_index):
            pose = super()._pose(raw_index).copy()
            if raw_index == 2:
                pose[:3, :3] *= 2.0
            if raw_index == 3:
                pose[:3, 0] *= -1.0
            return pose

    sequence = Scaled(width=32, height=24, num_frames=100, max_frames=6)
    with pytest.warns(UserWarning) as caught:  # both warnings caught, neither re-emitted
        gt = sequence.ground_truth()
    messages = [str(w.message) for w in caught]
    assert any("frame 2 " in m and "not a rotation" in m for m in messages), messages
    assert any("frame 3 " in m and "reflection" in m for m in messages), messages
    assert np.isnan(gt[2]).all() and np.isnan(gt[3]).all() and np.isfinite(gt[[0, 1, 4, 5]]).all()


def test_an_empty_map_from_a_wrong_depth_scale_still_writes_the_outputs(tmp_path):
    frames = list(datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=6))
    folder = _folder(tmp_path, frames)
    info = json.loads((folder / "intrinsics.json").read_text())
    info["depth_scale"] = 1.0  # millimetres read as metres
    (folder / "intrinsics.json").write_text(json.dumps(info))
    _run(tmp_path, folder)
    saved = _assert_outputs(tmp_path / "out")
    assert saved["frames"] >= 1
