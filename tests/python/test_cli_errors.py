"""The CLI and the run folder with bad input (issue 14): one clear line per error and a
non-zero exit (--debug: the traceback), overrides anywhere, numbers read as numbers, and
--out that never mixes runs or writes into a dataset."""

import json

import pytest

from glc_slam import datasets
from glc_slam.app import cli
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig

FAST = [
    "data.max_frames=4",
    "data.width=48",
    "data.height=36",
    "tracking.render.iterations=5",
    "mapping.iterations=2",
    "mapping.first_iterations=4",
    "loop.enabled=false",
    "outputs.renders=0",
    "outputs.mesh_voxel_size=0",
]


def _error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and lines[0].startswith("glc-slam: error: ")
    assert "Traceback" not in "\n".join(lines)
    return lines[0]


def test_overrides_after_options_work_and_numbers_are_numbers(tmp_path):
    """The README's form: options first, then overrides; 1e-4 is a float, not a string."""
    out = tmp_path / "run"
    argv = ["run", "--device", "cpu", "--out", str(out), *FAST, "mapping.lr_means=1e-4"]
    assert cli.main(argv) == 0
    saved = SystemConfig.from_yaml(out / "config.yaml")
    assert saved.mapping.lr_means == pytest.approx(1e-4)
    assert saved.data.max_frames == 4


def test_an_existing_run_is_refused_unless_overwrite_which_removes_stale_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", "--device", "cpu", "--out", str(out), *FAST]) == 0
    stale = out / "submaps" / "submap_099.ply"
    stale.write_text("from an older run")
    assert cli.main(["run", "--device", "cpu", "--out", str(out), *FAST]) == 1
    assert "--overwrite" in _error_line(capsys)
    assert cli.main(["run", "--device", "cpu", "--out", str(out), "--overwrite", *FAST]) == 0
    assert not stale.exists()  # the old run's files went first
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames"] == 4


def test_a_folder_with_other_files_or_the_dataset_is_refused(tmp_path):
    other = tmp_path / "notes"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    config = SystemConfig.from_yaml(default_config_path(), [*FAST, "device=cpu"])
    with pytest.raises(FileExistsError, match="not empty and not a glc_slam run folder"):
        run(config, other, progress=None)
    assert (other / "thesis.tex").read_text() == "precious"
    sequence = datasets.Synthetic(width=48, height=36, num_frames=100, max_frames=4)
    data = datasets.write_folder(tmp_path / "data", sequence, sequence.intrinsics)
    config = SystemConfig.from_yaml(
        default_config_path(), [*FAST, "device=cpu", "data.kind=folder", f"data.path={data}"]
    )
    with pytest.raises(ValueError, match="inside the dataset folder"):
        run(config, data, progress=None)
    with pytest.raises(ValueError, match="inside the dataset folder"):
        run(config, data / "out", progress=None)


def test_the_default_output_never_replaces_an_earlier_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["run", "--device", "cpu", *FAST, "output=runs/synthetic"]
    assert cli.main(argv) == 0 and cli.main(argv) == 0
    assert (tmp_path / "runs" / "synthetic" / "metrics.json").is_file()
    assert (tmp_path / "runs" / "synthetic-2" / "metrics.json").is_file()


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"fx": "abc"}, "intrinsics.json: fx must be a number, got 'abc'"),
        ({"depth_scale": 0}, "intrinsics.json: depth_scale must be > 0, got 0"),
        ({"width": 47.5}, "intrinsics.json: width must be a whole number"),
    ],
)
def test_bad_intrinsics_name_the_file_and_key_in_one_line(tmp_path, capsys, change, expected):
    sequence = datasets.Synthetic(width=48, height=36, num_frames=100, max_frames=4)
    data = datasets.write_folder(tmp_path / "data", sequence, sequence.intrinsics)
    info = json.loads((data / "intrinsics.json").read_text())
    (data / "intrinsics.json").write_text(json.dumps({**info, **change}))
    argv = ["run", "--device", "cpu", "--data", str(data), "--out", str(tmp_path / "o")]
    assert cli.main([*argv, *FAST, "data.kind=folder"]) == 1
    assert expected in _error_line(capsys)


def test_data_with_the_default_synthetic_config_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["run", "--data", str(tmp_path), "--out", str(out)]) == 1
    line = _error_line(capsys)
    assert "data.kind is 'synthetic' (the built-in scene reads no files)" in line
    assert "data.kind=auto" in line and not out.exists()


def test_resume_of_a_folder_that_is_not_a_run_or_with_other_settings(tmp_path, capsys):
    assert cli.main(["run", "--resume", str(tmp_path / "none")]) == 1
    assert "none is not a glc_slam run folder (no config.yaml)" in _error_line(capsys)
    with pytest.raises(SystemExit) as usage:  # a usage error: argparse's exit code 2
        cli.main(["run", "--resume", str(tmp_path), "tracking.render.iterations=3"])
    assert usage.value.code == 2
    assert "--resume RUN_DIR takes the run's own config.yaml" in capsys.readouterr().err


def test_errors_are_one_line_and_debug_shows_the_traceback(tmp_path, capsys):
    argv = ["run", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]
    assert cli.main(argv) == 1
    assert "missing.yaml" in _error_line(capsys)
    with pytest.raises(FileNotFoundError):
        cli.main([*argv, "--debug"])
    assert cli.main(["run", "--device", "cpu", *FAST, "mapping.lr_means=5"]) == 1
    assert "mapping.lr_means" in _error_line(capsys)


def test_a_misscaled_depth_is_named_with_the_likely_factor(tmp_path, caplog):
    sequence = datasets.Synthetic(width=48, height=36, num_frames=100, max_frames=4)
    data = datasets.write_folder(tmp_path / "data", sequence, sequence.intrinsics)
    info = json.loads((data / "intrinsics.json").read_text())
    (data / "intrinsics.json").write_text(json.dumps({**info, "depth_scale": 1.0}))
    config = SystemConfig.from_yaml(
        default_config_path(), [*FAST, "device=cpu", "data.kind=folder", f"data.path={data}"]
    )
    with caplog.at_level("WARNING", logger="glc_slam"):
        run(config, tmp_path / "o", progress=None)
    assert "depth scale is likely off by 0.001" in caplog.text


def test_exponent_numbers_in_a_yaml_file_are_numbers_and_tags_are_refused(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(f"inherit_from: {default_config_path()}\nmapping:\n  lr_means: 1e-4\n")
    assert SystemConfig.from_yaml(path).mapping.lr_means == pytest.approx(1e-4)
    path.write_text("seed: !!python/object/apply:os.system ['touch pwned']\n")
    with pytest.raises(Exception, match="python/object"):
        SystemConfig.from_yaml(path)
    assert not (tmp_path / "pwned").exists()


def test_verbosity_flags_anywhere_and_one_channel_for_warnings(capsys):
    import logging
    import warnings

    from glc_slam.app.cli import _verbosity, configure_logging

    assert _verbosity(["run", "-v", "x=1"]) == (1, ["run", "x=1"])
    assert _verbosity(["-vv", "run"]) == (2, ["run"])
    assert _verbosity(["run", "--quiet"]) == (-1, ["run"])
    assert _verbosity(["run", "--viz", "rerun"]) == (0, ["run", "--viz", "rerun"])
    log = logging.getLogger("glc_slam")
    try:
        configure_logging(1)
        log.info("an info line")
        warnings.warn("a loader's warning", stacklevel=1)
        err = capsys.readouterr().err
        assert "glc-slam INFO: an info line" in err
        assert "glc-slam WARNING:" in err and "a loader's warning" in err
        configure_logging(-1)
        log.warning("not shown")
        assert "not shown" not in capsys.readouterr().err
    finally:
        configure_logging(0)
        logging.captureWarnings(False)
