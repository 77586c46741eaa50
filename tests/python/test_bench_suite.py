"""`glc-slam bench SUITE` (glc_slam.app.bench_suite): a suite of tiny runs on the synthetic
scene and the shared 7-Scenes clip, locally, in child processes and through a local Ray
instance, giving the same table; a killed suite resumes without re-running finished runs; a
missing dataset is reported before anything runs; a failing run is reported in the table."""

from __future__ import annotations

import csv

import pytest
import yaml

from conftest import SEVEN
from glc_slam.app import bench_suite, cli
from glc_slam.app import run_folder as rf

TINY = [
    "device=cpu",
    "loop.enabled=false",
    "mapping.iterations=2",
    "mapping.first_iterations=5",
    "mapping.final_iterations=0",
    "outputs.mesh_voxel_size=0",
    "outputs.renders=0",
    "data.width=48",
    "data.height=36",
]
# What does not depend on the machine's speed (fps and time columns differ between runs).
STABLE = ("scene", "setting", "ATE cm", "PSNR dB", "SSIM", "depth L1 cm", "runs", "error")


def _suite_file(tmp_path, runs, repeats=1, name="tiny", warmup=0) -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": name,
                "download": "put the clip at DATA_ROOT/7scenes_redkitchen_150-199",
                "repeats": repeats,
                "warmup": warmup,
                "overrides": TINY,
                "runs": runs,
            }
        )
    )
    return str(path)


SYNTHETIC = [
    {"scene": "synthetic", "setting": "light", "config": "synthetic.yaml",
     "overrides": ["data.max_frames=8"]},
    {"scene": "synthetic", "setting": "heavier", "config": "synthetic.yaml",
     "overrides": ["data.max_frames=8", "mapping.iterations=4"]},
]  # fmt: skip
CLIP = {
    "scene": "redkitchen",
    "setting": "light",
    "config": "sevenscenes/redkitchen.yaml",
    "data": SEVEN.name,
    "overrides": ["data.max_frames=6", "data.width=80", "data.height=60"],
}


def _stable(table_path) -> list[dict]:
    with open(table_path) as handle:
        return [{k: row[k] for k in STABLE} for row in csv.DictReader(handle)]


def test_a_suite_runs_writes_its_tables_and_resumes_without_rerunning(tmp_path):
    runs = SYNTHETIC + ([CLIP] if SEVEN.is_dir() else [])
    suite = bench_suite.load_suite(_suite_file(tmp_path, runs), SEVEN.parent)
    out = tmp_path / "out"
    # Killed after its first run: that one finished, the second was cut off mid-run (its
    # folder holds a checkpoint, no metrics).
    first = bench_suite.run_suite(bench_suite.Suite("tiny", "", suite.runs[:1]), out)
    assert [o.status for o in first] == ["done"]
    from glc_slam.app.run import run
    from glc_slam.config import SystemConfig

    cut = suite.runs[1]
    config = SystemConfig.from_yaml(cut.config, [*cut.overrides, "outputs.checkpoint_every=2"])
    run(config, out / cut.name, progress=None, stop_after=3)
    assert (out / cut.name / rf.CHECKPOINT).is_file()
    finished = (out / suite.runs[0].name / rf.METRICS).stat().st_mtime_ns
    outcomes = bench_suite.run_suite(suite, out)
    assert [o.status for o in outcomes] == ["finished before"] + ["done"] * (len(runs) - 1)
    assert (out / suite.runs[0].name / rf.METRICS).stat().st_mtime_ns == finished
    assert not (out / cut.name / rf.CHECKPOINT).exists()  # run again to its end
    markdown, table = bench_suite.write_tables(suite, outcomes, out)
    rows = _stable(table)
    assert [(r["scene"], r["setting"]) for r in rows][:2] == [
        ("synthetic", "light"),
        ("synthetic", "heavier"),
    ]
    assert rows[-1]["scene"] == "average" and all(r["error"] == "" for r in rows)
    for row in rows[: len(runs)]:
        assert 0 < float(row["ATE cm"]) < 20 and 5 < float(row["PSNR dB"]) < 60
    assert "| scene | setting | ATE cm |" in markdown.read_text()
    again = bench_suite.run_suite(suite, out)  # nothing left to do
    assert {o.status for o in again} == {"finished before"}


def test_child_processes_and_a_local_ray_instance_give_the_same_table(tmp_path):
    """jobs=2 (each run in its own process) and Ray tasks (a local instance) against the runs
    made one after another in this process: the same table but for the speeds."""
    pytest.importorskip("ray")
    path = _suite_file(tmp_path, SYNTHETIC)
    suite = bench_suite.load_suite(path, tmp_path)
    tables = []
    for name, options in (
        ("here", {}),
        ("jobs", {"jobs": 2}),
        ("ray", {"ray_address": "local"}),
    ):
        outcomes = bench_suite.run_suite(suite, tmp_path / name, **options)
        assert [o.status for o in outcomes] == ["done", "done"], [o.error for o in outcomes]
        tables.append(_stable(bench_suite.write_tables(suite, outcomes, tmp_path / name)[1]))
    # The same runs; across processes the last digit may differ (float reductions in another
    # process's thread pool), so values agree to 2 %.
    for other in tables[1:]:
        assert len(other) == len(tables[0])
        for mine, theirs in zip(tables[0], other, strict=True):
            for key in STABLE:
                if key in ("scene", "setting", "runs", "error") or not mine[key]:
                    assert mine[key] == theirs[key], key
                else:
                    assert float(theirs[key]) == pytest.approx(float(mine[key]), rel=0.02), key


def test_a_missing_dataset_is_reported_before_anything_runs(tmp_path, capsys):
    path = _suite_file(tmp_path, [*SYNTHETIC, {**CLIP, "data": "no_such_clip"}])
    out = tmp_path / "out"
    code = cli.main(["bench", path, "--data-root", str(tmp_path), "--out", str(out)])
    assert code == 1
    error = capsys.readouterr().err
    assert "1 dataset folders missing" in error and "no_such_clip" in error
    assert "put the clip at DATA_ROOT" in error  # the suite's download note
    assert not out.exists()  # nothing ran
    code = cli.main(
        ["bench", path, "--data-root", str(tmp_path), "--out", str(out), "--skip-missing", "-q"]
    )
    assert code == 0
    rows = _stable(out / "tiny.csv")
    missing = [r for r in rows if r["scene"] == "redkitchen"]
    assert missing[0]["runs"] == "0/1" and "no data at" in missing[0]["error"]


def test_a_failing_run_is_reported_in_the_table_and_the_others_run(tmp_path):
    broken = {**SYNTHETIC[0], "setting": "broken", "overrides": ["data.stride=0"]}
    suite = bench_suite.load_suite(_suite_file(tmp_path, [broken, SYNTHETIC[0]]), tmp_path)
    outcomes = bench_suite.run_suite(suite, tmp_path / "out")
    assert [o.status for o in outcomes] == ["failed", "done"]
    assert "data.stride must be >= 1" in outcomes[0].error
    rows = _stable(bench_suite.write_tables(suite, outcomes, tmp_path / "out")[1])
    assert rows[0]["runs"] == "0/1" and "data.stride" in rows[0]["error"]
    assert rows[1]["ATE cm"] != ""


def test_suite_files_are_checked_naming_the_entry(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nruns:\n  - {scene: a, config: synthetic.yaml}\n")
    with pytest.raises(ValueError, match="bad.yaml: run 1: missing setting"):
        bench_suite.load_suite(bad, tmp_path)
    bad.write_text("name: x\nruns:\n  - {scene: a, setting: b, config: nope.yaml}\n")
    with pytest.raises(ValueError, match="run 1: config nope.yaml not found"):
        bench_suite.load_suite(bad, tmp_path)
    for name in ("shared_clips", "shared_clips.yaml", "suites/shared_clips.yaml"):
        shipped = bench_suite.load_suite(name, tmp_path)  # a shipped one, from configs/
        assert len(shipped.runs) == 6 and bench_suite.missing_data(shipped)
    with pytest.raises(FileNotFoundError, match="suite file not found: nope"):
        bench_suite.load_suite("nope", tmp_path)


def test_every_shipped_suite_loads_with_unique_runs_and_existing_configs(tmp_path):
    suites = sorted((bench_suite.configs_dir() / "suites").glob("*.yaml"))
    assert {p.stem for p in suites} >= {"replica", "tum", "scannet", "sevenscenes"}
    for path in suites:
        suite = bench_suite.load_suite(path, tmp_path)
        settings = {(s.scene, s.setting) for s in suite.runs}
        assert {s for _, s in settings} == {"realtime", "accuracy"}, path
        assert suite.download, path  # a missing dataset says where it comes from


def test_a_warm_up_run_comes_first_and_leaves_only_the_measured_run(tmp_path, monkeypatch):
    import glc_slam.app.run as run_module

    frames_run = []
    real_run = run_module.run

    def counted(config, out_dir, **options):
        frames_run.append(config.data.max_frames)
        return real_run(config, out_dir, **options)

    monkeypatch.setattr(run_module, "run", counted)
    path = _suite_file(tmp_path, SYNTHETIC[:1], warmup=3, repeats=2)
    suite = bench_suite.load_suite(path, tmp_path)
    outcomes = bench_suite.run_suite(suite, tmp_path / "out")
    assert [o.status for o in outcomes] == ["done", "done"]
    assert frames_run == [3, 8, 3, 8]  # each run after its own warm-up of 3 frames
    assert [o.metrics["frames"] for o in outcomes] == [8, 8]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "synthetic-light-seed0",
        "synthetic-light-seed1",
    ]
    rows = _stable(bench_suite.write_tables(suite, outcomes, tmp_path / "out")[1])
    assert rows[0]["runs"] == "2/2" and "±" in rows[0]["ATE cm"]  # two seeds: mean ± spread
