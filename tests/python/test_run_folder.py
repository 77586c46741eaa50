"""The run folder of `glc-slam run` (layout in glc_slam.app.run_folder), `glc-slam eval`,
`glc-slam export` and the rerun viewer, on a short synthetic run."""

import json
import shutil

import numpy as np
import pytest

from glc_slam.app import cli
from glc_slam.app import run_folder as rf
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from glc_slam.io.ply import read_gaussians_ply
from glc_slam.io.tum import read_tum

SHORT = [
    "data.max_frames=8",
    "data.width=64",
    "data.height=48",
    "tracking.render.iterations=10",
    "mapping.iterations=3",
    "mapping.first_iterations=10",
    "outputs.renders=3",
    "outputs.mesh_voxel_size=0.05",
    "outputs.mesh_depth_views=40",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    config = SystemConfig.from_yaml(default_config_path(), SHORT)
    metrics = run(config, out, progress=None)
    return out, metrics


def test_run_folder_has_every_output(run_dir):
    out, metrics = run_dir
    for name in (
        rf.CONFIG,
        rf.TRAJ_EST,
        rf.TRAJ_GT,
        rf.KEYFRAMES,
        rf.KEYFRAMES_META,
        rf.TIMINGS,
        rf.METRICS,
        rf.POINT_CLOUD,
        rf.MESH,
        rf.REPORT,
        "plots/trajectory.png",
        "plots/error.png",
        "plots/timing.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert not (out / rf.CHECKPOINT).exists()  # a finished run leaves no checkpoint

    timestamps, est = read_tum(out / rf.TRAJ_EST)
    assert est.shape == (8, 4, 4) and np.isfinite(est).all()
    _, keyframe_poses = read_tum(out / rf.KEYFRAMES)
    assert len(keyframe_poses) == metrics["keyframes"]
    assert len(rf.read_timings(out)) == 8

    merged = read_gaussians_ply(out / rf.POINT_CLOUD)
    assert len(merged["means"]) == metrics["gaussians"] > 0
    submaps = rf.read_submaps(out)
    assert len(submaps) == metrics["submaps"]
    assert sum(len(g["means"]) for g, _ in submaps) == metrics["gaussians"]
    frames = sorted(f for _, info in submaps for f in info["keyframe_frames"])
    meta = json.loads((out / rf.KEYFRAMES_META).read_text())["keyframes"]
    assert frames == sorted(kf["frame"] for kf in meta)

    renders = sorted((out / rf.RENDERS).glob("*.png"))
    assert len(renders) == min(3, metrics["keyframes"])
    report = (out / rf.REPORT).read_text()
    assert f"{metrics['ate_rmse_m'] * 100:.4g}" in report
    assert "plots/timing.png" in report and renders[0].name in report
    for key in ("ate_rmse_m", "psnr_db", "depth_l1_m", "mesh_f1", "mesh_depth_l1_m", "fps"):
        assert np.isfinite(metrics[key]), key
    assert metrics["mesh_depth_views"] == 40 and 0 < metrics["mesh_depth_coverage"] <= 1
    assert "mesh depth L1" in report
    assert metrics["psnr_db"] > 15  # the map renders the keyframes it was fitted to
    assert metrics["depth_l1_m"] < 0.1


def test_eval_recomputes_the_metrics(run_dir, tmp_path):
    out, metrics = run_dir
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    stale = json.loads((copy / rf.METRICS).read_text())
    for key in ("ate_rmse_m", "psnr_db", "depth_l1_m"):
        stale[key] = -1.0
    (copy / rf.METRICS).write_text(json.dumps(stale))
    (copy / rf.REPORT).unlink()
    assert cli.main(["eval", str(copy)]) == 0
    fresh = json.loads((copy / rf.METRICS).read_text())
    assert fresh["ate_rmse_m"] == pytest.approx(metrics["ate_rmse_m"], abs=1e-6)
    # Re-rendered from the PLY files and the dataset's frames: the same numbers.
    assert fresh["psnr_db"] == pytest.approx(metrics["psnr_db"], abs=1e-3)
    assert fresh["depth_l1_m"] == pytest.approx(metrics["depth_l1_m"], abs=1e-5)
    assert fresh["seconds_per_frame"] == metrics["seconds_per_frame"]  # kept, not recomputed
    assert (copy / rf.REPORT).is_file()


def test_eval_and_export_name_a_folder_that_is_not_a_run(tmp_path, capsys):
    for command in ("eval", "export"):
        assert cli.main([command, str(tmp_path)]) == 1
        error = capsys.readouterr().err
        assert f"glc-slam: error: {tmp_path} is not a glc_slam run folder" in error
        with pytest.raises(FileNotFoundError, match="not a glc_slam run folder"):
            cli.main([command, str(tmp_path), "--debug"])


def test_eval_takes_the_ground_truth_mesh_from_data_gt_mesh(run_dir, tmp_path):
    """data.gt_mesh (a Replica or ScanNet mesh) replaces the dataset's own: here the synthetic
    scene's own mesh as a file gives the same mesh metrics, and a missing file is found
    before a run starts."""
    import yaml

    from glc_slam.datasets import Synthetic

    out, metrics = run_dir
    assert "mesh_f1" in metrics
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    mesh = Synthetic().export_mesh(tmp_path / "gt_mesh.ply")
    values = yaml.safe_load((copy / rf.CONFIG).read_text())
    values["data"]["gt_mesh"] = str(mesh)
    (copy / rf.CONFIG).write_text(yaml.safe_dump(values))
    assert cli.main(["eval", str(copy)]) == 0
    fresh = json.loads((copy / rf.METRICS).read_text())
    for key in ("mesh_f1", "mesh_accuracy", "mesh_completion"):  # the file: 6 decimals (µm)
        assert fresh[key] == pytest.approx(metrics[key], rel=1e-5, abs=1e-6), key
    assert fresh["mesh_depth_l1_m"] == pytest.approx(metrics["mesh_depth_l1_m"], abs=1e-5)
    missing = SystemConfig.from_yaml(default_config_path(), [*SHORT, "data.gt_mesh=/no/mesh.ply"])
    with pytest.raises(FileNotFoundError, match="data.gt_mesh: mesh file not found"):
        run(missing, tmp_path / "new", progress=None)
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize(
    ("command", "name", "content", "fault"),
    [
        ("eval", rf.METRICS, "{bad", "metrics.json: not valid JSON"),
        ("eval", rf.METRICS, "[1, 2]", "metrics.json: must hold a JSON object, got list"),
        ("eval", rf.KEYFRAMES_META, '{"keyframes": 5}', "keyframes.json: 'keyframes' must be"),
        (
            "eval",
            rf.KEYFRAMES_META,
            '{"keyframes": [{"frame": 99, "dataset_index": 0, "submap": 0}]}',
            "keyframes.json: keyframe 0 is frame 99, but the trajectory has 8 frames",
        ),
        ("eval", rf.CONFIG, "tracking: [\n", r"config.yaml:2: not valid YAML"),
        ("eval", rf.CONFIG, "trackingx: 1\n", "config.yaml: unknown config key 'trackingx'"),
        ("export", f"{rf.SUBMAPS}/submap_000.json", "{bad", "submap_000.json: not valid JSON"),
    ],
)
def test_a_damaged_run_folder_file_is_named_in_one_line(
    run_dir, tmp_path, capsys, command, name, content, fault
):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir[0], copy)
    (copy / name).write_text(content)
    assert cli.main([command, str(copy)] + (["--no-render"] if command == "eval" else [])) == 1
    error = capsys.readouterr().err.splitlines()
    assert error[0].startswith(f"glc-slam: error: {copy}/") and fault in error[0], error


@pytest.mark.parametrize("index", [-1, 10**6])
def test_a_keyframe_dataset_index_outside_the_sequence_is_named(run_dir, tmp_path, capsys, index):
    """Was the last frame rendered as keyframe -1's, or NumPy's IndexError."""
    copy = tmp_path / "copy"
    shutil.copytree(run_dir[0], copy)
    meta = json.loads((copy / rf.KEYFRAMES_META).read_text())
    meta["keyframes"][0]["dataset_index"] = index
    (copy / rf.KEYFRAMES_META).write_text(json.dumps(meta))
    assert cli.main(["eval", str(copy)]) == 1
    error = capsys.readouterr().err.splitlines()[0]
    assert f"keyframes.json: keyframe 0 is dataset frame {index}, but " in error, error


def test_export_merges_the_submaps(run_dir, tmp_path):
    out, metrics = run_dir
    target = tmp_path / "merged.ply"
    assert cli.main(["export", str(out), "--out", str(target)]) == 0
    merged = read_gaussians_ply(target)
    assert len(merged["means"]) == metrics["gaussians"]
    original = read_gaussians_ply(out / rf.POINT_CLOUD)
    assert np.array_equal(merged["means"], original["means"])


def test_export_replaces_an_existing_file_only_when_told(run_dir, tmp_path, capsys):
    out, metrics = run_dir
    target = tmp_path / "notes" / "mine.ply"
    target.parent.mkdir()
    target.write_text("somebody's file")
    assert cli.main(["export", str(out), "--out", str(target)]) == 1
    assert "the file exists; pass --overwrite" in capsys.readouterr().err
    assert target.read_text() == "somebody's file"
    assert cli.main(["export", str(out), "--out", str(tmp_path)]) == 1
    assert "is a folder" in capsys.readouterr().err
    assert cli.main(["export", str(out), "--out", str(target), "--overwrite"]) == 0
    assert len(read_gaussians_ply(target)["means"]) == metrics["gaussians"]
    nested = tmp_path / "new" / "folder" / "map.ply"  # parent folders are made
    assert cli.main(["export", str(out), "--out", str(nested)]) == 0 and nested.is_file()


def test_rerun_viewer_writes_a_recording(tmp_path):
    pytest.importorskip("rerun", reason="the viz extra (rerun-sdk) is not installed")
    from glc_slam.app.viz import RerunViewer

    rrd = tmp_path / "run.rrd"
    config = SystemConfig.from_yaml(
        default_config_path(), [*SHORT, "data.max_frames=3", "loop.enabled=false"]
    )
    run(config, tmp_path / "out", progress=None, viewer=RerunViewer(rrd))
    assert rrd.stat().st_size > 10_000  # images, poses and the map of three frames


def test_eval_and_the_report_show_the_loop_candidates(run_dir, tmp_path, capsys):
    out, _ = run_dir
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    metrics = json.loads((copy / rf.METRICS).read_text())
    accepted = {
        "query_keyframe": 7, "match_keyframe": 0, "query_frame": 7, "match_frame": 0,
        "kind": "final", "similarity": 0.8, "overlap": 0.6, "inliers": 40, "residual": 0.01,
        "accepted": True, "reason": "", "registration": "pnp", "rank": 1, "registered": True,
        "correction_cm": 3.2, "correction_deg": 1.1, "edge_chi2": 0.4,
        "edge_measured": "keyframe", "keyframe_inlier_ratio": 0.7,
    }  # fmt: skip
    ranked = {**accepted, "accepted": False, "rank": 2, "registered": False,
              "correction_cm": None, "reason": "rank 2 in place recognition"}  # fmt: skip
    metrics["loops"] = [accepted, ranked]
    (copy / rf.METRICS).write_text(json.dumps(metrics))
    assert cli.main(["eval", str(copy), "--no-render"]) == 0
    printed = capsys.readouterr().out
    assert "loops: 2 candidates, 1 registered, 1 accepted" in printed
    assert "frame 7 -> 0 (final, pnp), corrected 3.2 cm / 1.1 deg" in printed
    report = (copy / rf.REPORT).read_text()
    row = "| 7 | 0 | final | 1 | 0.8 | 40 | 0.6 | pnp | keyframe (0.7) | True | 3.2 / 1.1 | 0.4 |"
    assert row in report
    assert "| 2 |" in report and "rank 2 in place recognition" in report
