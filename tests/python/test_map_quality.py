"""Honest map metrics (held-out frames, depth coverage) and the map refinements that do not
cost on-line time per frame (mapping.freeze_iterations, mapping.final_iterations)."""

import json
import shutil

import numpy as np
import pytest
import torch

from glc_slam.app import cli
from glc_slam.app import run_folder as rf
from glc_slam.app.run import default_config_path, open_sequence, run
from glc_slam.config import SystemConfig
from glc_slam.evaluation import depth_errors, depth_l1, heldout_frames
from glc_slam.slam.system import System

SHORT = [
    "data.max_frames=16",
    "data.width=64",
    "data.height=48",
    "mapping.iterations=2",
    "mapping.first_iterations=5",
    "outputs.renders=0",
    "outputs.mesh_voxel_size=0",
    "outputs.heldout_every=2",
]


def test_heldout_frames_are_every_nth_non_keyframe():
    assert heldout_frames(10, [0, 4, 8], 2) == [1, 3, 6, 9]
    assert heldout_frames(10, [0, 4, 8], 1) == [1, 2, 3, 5, 6, 7, 9]
    assert heldout_frames(10, [0, 4, 8], 0) == []
    assert heldout_frames(3, [0, 1, 2], 1) == []
    with pytest.raises(ValueError, match="every must be an integer >= 0"):
        heldout_frames(10, [0], -1)


def test_depth_errors_split_uncovered_pixels_from_the_error_of_the_covered_ones():
    observed = np.full((4, 5), 2.0)
    observed[0] = 0.0  # no measurement: counts nowhere
    rendered = observed + 0.1
    rendered[1] = 0.0  # the map does not cover this row
    errors = depth_errors(rendered, observed)
    assert errors["coverage"] == pytest.approx(2 / 3)  # 10 of the 15 measured pixels
    assert errors["l1_covered"] == pytest.approx(0.1)
    assert errors["l1"] == pytest.approx((10 * 0.1 + 5 * 2.0) / 15)
    assert depth_l1(rendered, observed) == pytest.approx(errors["l1"])
    assert depth_errors(np.zeros((4, 5)), observed)["l1_covered"] is None


@pytest.fixture(scope="module")
def heldout_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("heldout")
    config = SystemConfig.from_yaml(default_config_path(), SHORT)
    return out, run(config, out, progress=None)


def test_a_run_scores_held_out_frames_that_mapping_never_saw(heldout_run):
    out, metrics = heldout_run
    meta = json.loads((out / rf.KEYFRAMES_META).read_text())["keyframes"]
    keyframe_rows = [kf["frame"] for kf in meta]
    expected = heldout_frames(metrics["frames"], keyframe_rows, 2)
    assert metrics["heldout_frames"] == len(expected) > 0
    assert not set(expected) & set(keyframe_rows)
    for key in ("psnr_db", "ssim", "depth_l1_m", "depth_l1_covered_m", "depth_coverage"):
        assert np.isfinite(metrics[key]), key
        assert np.isfinite(metrics["heldout_" + key]), key
    assert 0 < metrics["heldout_depth_coverage"] <= 1
    assert metrics["depth_coverage"] > 0.5  # the keyframes the map was fitted to
    report = (out / rf.REPORT).read_text()
    assert "PSNR at held-out frames" in report and "depth coverage at keyframes" in report


def test_eval_recomputes_the_held_out_metrics(heldout_run, tmp_path):
    out, metrics = heldout_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    stale = json.loads((copy / rf.METRICS).read_text())
    for key in ("heldout_psnr_db", "heldout_depth_coverage"):
        stale[key] = -1.0
    (copy / rf.METRICS).write_text(json.dumps(stale))
    assert cli.main(["eval", str(copy)]) == 0
    fresh = json.loads((copy / rf.METRICS).read_text())
    assert fresh["heldout_frames"] == metrics["heldout_frames"]
    assert fresh["heldout_psnr_db"] == pytest.approx(metrics["heldout_psnr_db"], abs=1e-3)
    assert fresh["heldout_depth_coverage"] == pytest.approx(
        metrics["heldout_depth_coverage"], abs=1e-6
    )


def test_eval_names_timings_that_do_not_match_the_trajectory(heldout_run, tmp_path):
    out, _ = heldout_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    lines = (copy / rf.TIMINGS).read_text().splitlines()
    (copy / rf.TIMINGS).write_text("\n".join(lines[:-3]) + "\n")  # three rows lost
    assert cli.main(["eval", str(copy)]) == 0  # the other metrics are still recomputed
    fresh = json.loads((copy / rf.METRICS).read_text())
    assert "timing rows for" in fresh["unavailable"]["heldout_views"]
    assert np.isfinite(fresh["psnr_db"])


def _run_system(overrides, frames=16):
    config = SystemConfig.from_yaml(default_config_path(), [*SHORT, *overrides])
    sequence = open_sequence(config)
    system = System(config)
    results = [system.process(sequence[i]) for i in range(frames)]
    return system, results, system.finish()


def _keyframe_psnr(output) -> float:
    from glc_slam.evaluation import psnr

    values = []
    for kf in output.keyframes:
        view = rf.KeyframeView(
            kf.frame_index,
            output.keyframe_submap[kf.id],
            kf.world_from_cam,
            kf.rgb.numpy(),
            kf.depth.numpy(),
            kf.K,
        )
        gaussians = output.submaps[view.submap_id].render_args()
        values.append(psnr(rf.render_view(gaussians, view)[0], view.rgb))
    return float(np.mean(values))


def test_the_final_refinement_improves_the_map_and_is_timed_apart():
    _, results, plain = _run_system([])
    _, refined_results, refined = _run_system(["mapping.final_iterations=40"])
    # The on-line part is the same run (the refinement comes after the last frame) ...
    np.testing.assert_allclose(refined.trajectory, plain.trajectory, atol=1e-6)
    assert plain.refinement_s == 0.0 and refined.refinement_s > 0.0
    # ... and the map it leaves renders its keyframes better.
    assert _keyframe_psnr(refined) > _keyframe_psnr(plain) + 0.5


def test_a_frozen_submap_is_refined_before_it_leaves_and_the_time_is_counted():
    # Submaps every ~20 cm of the synthetic orbit: several freezes in 16 frames.
    overrides = ["submaps.translation_threshold=0.2", "mapping.freeze_iterations=20"]
    system, results, output = _run_system(overrides)
    assert len(output.submaps) >= 2
    new_submap_frames = [r for r in results if r.new_submap and r.index > 0]
    assert new_submap_frames
    assert all(r.timings["freeze_refinement"] > 0 for r in new_submap_frames)
    assert not any("freeze_refinement" in r.timings for r in results if not r.new_submap)
    _, _, plain = _run_system(["submaps.translation_threshold=0.2"])
    assert _keyframe_psnr(output) > _keyframe_psnr(plain)


def test_run_reports_fps_with_the_refinement(tmp_path):
    config = SystemConfig.from_yaml(
        default_config_path(), [*SHORT, "mapping.final_iterations=10", "outputs.heldout_every=0"]
    )
    metrics = run(config, tmp_path / "run", progress=None)
    assert metrics["refinement_s"] > 0
    assert metrics["finish_s"] >= metrics["refinement_s"]
    assert metrics["fps_with_refinement"] < metrics["fps"]
    assert "heldout_frames" not in metrics  # outputs.heldout_every=0: none


def test_the_plain_depth_term_pulls_every_pixel_alike():
    from types import SimpleNamespace

    from glc_slam.slam.mapping import plain_depth_l1

    observed = torch.tensor([[1.0, 2.0], [0.0, 3.0]])  # one pixel without depth
    rendered = torch.tensor([[1.1, 0.0], [5.0, 3.0]], requires_grad=True)  # 0.1 off, 2 m off
    loss = plain_depth_l1(SimpleNamespace(depth=rendered), observed)
    assert float(loss.detach()) == pytest.approx((0.1 + 2.0 + 0.0) / 3)
    loss.backward()
    # The pixel 2 m off is pulled as hard as the one 0.1 m off (Eq. 10's 1 / U would all but
    # ignore it); the pixel without depth not at all.
    np.testing.assert_allclose(rendered.grad.numpy(), [[1 / 3, -1 / 3], [0.0, 0.0]], atol=1e-7)


def test_background_mapping_in_sequence_maps_between_keyframes():
    _, results, plain = _run_system([])
    _, results, background = _run_system(["mapping.background_iterations=4"])
    others = [r for r in results if not r.is_keyframe]
    assert others and all(r.timings["background_mapping"] > 0 for r in others)
    assert not any("background_mapping" in r.timings for r in results if r.is_keyframe)
    assert _keyframe_psnr(background) > _keyframe_psnr(plain) + 0.3


def test_background_mapping_beside_tracking_repeats_itself_with_a_lag():
    """With mapping.concurrent and a lag, a background job is applied at a fixed frame after
    it started, so two runs agree to the last bit (CPU) and the map is better than with
    mapping at keyframes only."""
    concurrent = ["mapping.concurrent=true", "mapping.concurrent_lag=2"]
    _, _, keyframes_only = _run_system(concurrent)
    outputs = [_run_system([*concurrent, "mapping.background_iterations=4"])[2] for _ in range(2)]
    a, b = outputs
    assert np.array_equal(a.trajectory, b.trajectory)
    for x, y in zip(a.submaps, b.submaps, strict=True):
        assert all(torch.equal(x.tensors[k], y.tensors[k]) for k in x.tensors)
    # 16 frames, 11 of them keyframes: few background jobs (0.25 dB measured)
    assert _keyframe_psnr(a) > _keyframe_psnr(keyframes_only) + 0.1
