"""A run folder is the user's data: a folder is a run folder only by its manifest, --overwrite
removes only what the run wrote, and one run at a time writes a folder (its lock)."""

import json
import os

import numpy as np
import pytest

from glc_slam.app import cli
from glc_slam.app import run_folder as rf
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from test_cli_errors import FAST

# test_cli_errors' tiny synthetic run, with a render (renders/ is one of the run's folders)
TINY = [*FAST, "outputs.renders=1", "device=cpu"]


def _config():
    return SystemConfig.from_yaml(default_config_path(), TINY)


def test_a_folder_with_a_config_but_no_manifest_is_not_overwritten(tmp_path, capsys):
    """A user's project folder that happens to hold config.yaml, report.md, plots/ (what the
    old rule took for a run folder, and --overwrite then deleted)."""
    project = tmp_path / "proj"
    (project / "plots").mkdir(parents=True)
    files = {"config.yaml": "mine: 1\n", "report.md": "# my report\n", "plots/figure1.png": "png"}
    for name, text in files.items():
        (project / name).write_text(text)
    argv = ["run", "--out", str(project), "--overwrite", *TINY]
    assert cli.main(argv) == 1
    assert "not a glc_slam run folder (no glc_slam_run.json)" in capsys.readouterr().err
    for name, text in files.items():
        assert (project / name).read_text() == text, name
    assert sorted(p.name for p in project.iterdir()) == ["config.yaml", "plots", "report.md"]


def test_overwrite_removes_the_runs_files_and_keeps_the_users(tmp_path):
    out = tmp_path / "run"
    first = run(_config(), out, progress=None)
    manifest = json.loads((out / rf.MANIFEST).read_text())
    assert manifest["format"] == rf.MANIFEST_FORMAT and manifest["version"] == 1
    assert {"config.yaml", "metrics.json", "submaps/submap_000.ply", "plots/timing.png"} <= set(
        manifest["files"]
    )
    assert not (out / rf.LOCK).exists()  # released when the run ended
    (out / "notes.txt").write_text("mine")
    (out / "plots" / "figure1.png").write_text("mine too")
    (out / "submaps" / "submap_099.ply").write_text("a stale submap of an older run")
    shorter = _config().with_overrides(["data.max_frames=3"])
    second = run(shorter, out, overwrite=True, progress=None)
    assert second["frames"] == 3 and first["frames"] == 4
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "plots" / "figure1.png").read_text() == "mine too"
    assert not (out / "submaps" / "submap_099.ply").exists()  # named as the run names its files
    assert "notes.txt" not in json.loads((out / rf.MANIFEST).read_text())["files"]


def test_a_second_run_into_a_locked_folder_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "run"
    run(_config(), out, progress=None)
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    holder = rf.RunFolderLock(out).acquire()  # as another run holds it while it writes
    try:
        with pytest.raises(FileExistsError, match=r"being written by another glc_slam run \(pid"):
            run(_config(), out, overwrite=True, progress=None)
        assert cli.main(["run", "--out", str(out), "--overwrite", *TINY]) == 1
        error = capsys.readouterr().err
        assert str(out) in error and f"pid {os.getpid()}" in error
        # Nothing of the running run was touched.
        assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != rf.LOCK} == {
            k: v for k, v in before.items() if k != rf.LOCK
        }
        empty = tmp_path / "empty"
        empty.mkdir()
        other = rf.RunFolderLock(empty).acquire()
        with pytest.raises(FileExistsError, match="being written by another glc_slam run"):
            run(_config(), empty, progress=None)
        other.release()
    finally:
        holder.release()
    run(_config(), out, overwrite=True, progress=None)  # free again


def test_a_run_that_stops_early_releases_its_lock(tmp_path):
    out = tmp_path / "run"
    run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, progress=None, stop_after=2)
    assert not (out / rf.LOCK).exists()
    assert rf.is_run_folder(out)  # the manifest is written with the config, before any frame
    run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, progress=None, resume=True)
    assert (out / rf.METRICS).is_file()


def test_eval_never_presents_an_old_metric_it_could_not_recompute(tmp_path):
    """A submap whose means became NaN: the rendering metrics cannot be recomputed, so they
    are null in metrics.json with the reason, and absent from report.md — not the old
    values beside an "unavailable" entry."""
    from glc_slam.io.ply import read_gaussians_ply, write_gaussians_ply

    out = tmp_path / "run"
    before = run(_config(), out, progress=None)
    assert before["psnr_db"] is not None
    ply = out / rf.SUBMAPS / "submap_000.ply"
    gaussians = read_gaussians_ply(ply)
    gaussians["means"][:] = float("nan")
    write_gaussians_ply(ply, **gaussians)
    timings = (out / rf.TIMINGS).read_text().splitlines()
    (out / rf.TIMINGS).write_text("\n".join(timings[:-1]) + "\n")  # and a timing row lost
    assert cli.main(["eval", str(out)]) == 0
    after = json.loads((out / rf.METRICS).read_text())
    assert after["psnr_db"] is None and after["ssim"] is None and after["depth_l1_m"] is None
    # Both reasons kept: the held-out views' (found first) and the keyframe metrics'.
    assert {"keyframe_metrics", "heldout_views"} <= set(after["unavailable"])
    assert after["ate_rmse_m"] == pytest.approx(before["ate_rmse_m"], abs=1e-6)  # recomputed
    assert after["fps"] == before["fps"]  # kept: a timing cannot be recomputed
    assert "PSNR at keyframes" not in (out / rf.REPORT).read_text()


def test_missing_weights_are_found_before_an_overwrite_removes_the_old_run(tmp_path):
    out = tmp_path / "run"
    run(_config(), out, progress=None)
    before = sorted(rf.run_files(out))
    missing = _config().with_overrides(
        ["loop.enabled=true", f"loop.netvlad_checkpoint={tmp_path / 'missing.pth'}"]
    )
    with pytest.raises(FileNotFoundError, match="loop.netvlad_checkpoint: file not found"):
        run(missing, out, overwrite=True, progress=None)
    assert sorted(rf.run_files(out)) == before  # the old run is still there
    with pytest.raises(FileNotFoundError):
        run(missing, tmp_path / "new", progress=None)
    assert not (tmp_path / "new").exists()


def test_an_overwrite_that_fails_at_its_first_frame_gives_the_old_run_back(tmp_path):
    """--overwrite moves the old run aside (.replaced_run/) and deletes it only once the new
    run has processed a frame: a new run that fails at its first frame (weights that only
    the first keyframe reads) leaves the old run as it was, byte for byte."""
    import hashlib

    def files(folder):
        return {
            str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != rf.LOCK
        }

    out = tmp_path / "run"
    run(_config(), out, progress=None)
    (out / rf.PLOTS / "mine.txt").write_text("a user's note")  # not the run's: never moved
    before = files(out)
    damaged = tmp_path / "netvlad.pth"
    damaged.write_bytes(b"")
    failing = _config().with_overrides(["loop.enabled=true", f"loop.netvlad_checkpoint={damaged}"])
    with pytest.raises(ValueError, match="netvlad.pth"):
        run(failing, out, overwrite=True, progress=None)
    assert files(out) == before and not (out / rf.STAGED).exists()
    changed = _config().with_overrides(["mapping.iterations=3"])
    assert run(changed, out, overwrite=True, progress=None)["frames"] == 4
    assert not (out / rf.STAGED).exists()  # the old run is gone now that the new one ran
    assert "iterations: 3" in (out / rf.CONFIG).read_text()
    assert (out / rf.PLOTS / "mine.txt").read_text() == "a user's note"


def test_a_staged_old_run_left_by_a_killed_overwrite_is_never_deleted(tmp_path, capsys):
    out = tmp_path / "run"
    run(_config(), out, progress=None)
    rf.stage_run_files(out)  # what a kill between moving the old run aside and frame 1 leaves
    staged = sorted(p.relative_to(out) for p in (out / rf.STAGED).rglob("*") if p.is_file())
    assert cli.main(["run", "--out", str(out), "--overwrite", *TINY]) == 1
    assert ".replaced_run holds the run an interrupted --overwrite was replacing" in (
        capsys.readouterr().err
    )
    assert sorted(p.relative_to(out) for p in (out / rf.STAGED).rglob("*") if p.is_file()) == staged


def test_a_run_that_fails_at_its_first_frame_leaves_nothing_and_a_retry_runs(tmp_path):
    damaged = tmp_path / "netvlad.pth"
    damaged.write_bytes(b"")  # read when the first keyframe is described
    failing = _config().with_overrides(["loop.enabled=true", f"loop.netvlad_checkpoint={damaged}"])
    out = tmp_path / "run"
    with pytest.raises(ValueError):
        run(failing, out, progress=None)
    assert not out.exists()  # created by the run, empty again: gone
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError):
        run(failing, empty, progress=None)
    assert empty.is_dir() and not any(empty.iterdir())  # the user's empty folder stays
    assert run(_config(), empty, progress=None)["frames"] == 4  # not "holds a run already"


def test_an_empty_checkpoint_is_named_not_an_index_error(tmp_path):
    out = tmp_path / "run"
    run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, progress=None, stop_after=2)
    (out / rf.CHECKPOINT).write_bytes(b"")  # a 0-byte checkpoint.pt (was "list index out of range")
    with pytest.raises(ValueError, match=r"checkpoint.pt: not a glc_slam checkpoint.*EOFError"):
        run(_config(), out, progress=None, resume=True)


def test_eval_export_and_resume_never_write_through_a_link(tmp_path, capsys):
    """A run folder received from someone else whose point_cloud.ply, report.md or plots/ are
    symbolic links to files elsewhere: refused, naming the link; the files elsewhere stay."""
    out = tmp_path / "run"
    run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, progress=None, stop_after=2)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.ply").write_text("not glc_slam's")
    (out / rf.POINT_CLOUD).symlink_to(elsewhere / "precious.ply")
    with pytest.raises(ValueError, match=r"point_cloud.ply is a symbolic link"):
        run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, resume=True)
    assert (elsewhere / "precious.ply").read_text() == "not glc_slam's"
    (out / rf.POINT_CLOUD).unlink()
    run(_config().with_overrides(["outputs.checkpoint_every=2"]), out, resume=True, progress=None)
    for name in (rf.REPORT, rf.PLOTS, rf.POINT_CLOUD):
        target = elsewhere / f"target_of_{name}"
        if (out / name).is_dir():
            (out / name).rename(target)
        else:
            target.write_text("not glc_slam's")
            (out / name).unlink()
        (out / name).symlink_to(target)
        for command in (["eval", str(out)], ["export", str(out)]):
            assert cli.main(command) == 1
            assert f"{out / name} is a symbolic link" in capsys.readouterr().err
        (out / name).unlink()
        if target.is_dir():
            target.rename(out / name)
    assert (elsewhere / f"target_of_{rf.REPORT}").read_text() == "not glc_slam's"
    assert cli.main(["eval", str(out)]) == 0  # links gone: fine again


def test_export_leaves_out_non_finite_gaussians_with_a_warning(tmp_path, caplog):
    """A submap with NaN means (a damaged or hand-edited run): export writes the finite
    Gaussians and says how many it left out, never a PLY of NaNs with exit 0; a map of
    nothing but NaNs is an error."""
    from glc_slam.io.ply import read_gaussians_ply, write_gaussians_ply

    out = tmp_path / "run"
    metrics = run(_config(), out, progress=None)
    ply = out / rf.SUBMAPS / "submap_000.ply"
    gaussians = read_gaussians_ply(ply)
    gaussians["means"][:3] = float("nan")
    gaussians["colors"][3] = float("inf")
    write_gaussians_ply(ply, **gaussians)
    target = tmp_path / "exported.ply"
    with caplog.at_level("WARNING"):
        assert cli.main(["export", str(out), "--out", str(target)]) == 0
    assert f"4 of {metrics['gaussians']} Gaussians have non-finite parameters" in caplog.text
    exported = read_gaussians_ply(target)
    assert len(exported["means"]) == metrics["gaussians"] - 4
    assert all(np.isfinite(v).all() for v in exported.values())
    for submap in (out / rf.SUBMAPS).glob("submap_*.ply"):
        everything = read_gaussians_ply(submap)
        everything["means"][:] = float("nan")
        write_gaussians_ply(submap, **everything)
    assert cli.main(["export", str(out), "--out", str(target), "--overwrite"]) == 1


def test_out_as_a_dangling_symbolic_link_is_named(tmp_path, capsys):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    assert cli.main(["run", *FAST, "data.max_frames=2", "--out", str(link)]) == 1
    error = capsys.readouterr().err
    assert f"--out {link} is a symbolic link to {tmp_path / 'gone'}, which does not exist" in error
    assert not (tmp_path / "gone").exists()


def test_output_at_the_filesystem_root_is_refused_naming_it(capsys):
    assert cli.main(["run", *FAST, "data.max_frames=2", "output=/"]) == 1
    assert "output=/: the filesystem root cannot be a run folder" in capsys.readouterr().err
