"""Tracking on top of the aligner (glc_slam.slam.tracking): the Gauss-Newton tracker and the
paper's render tracker through System, the quality signal and the fallback on a frame that
cannot be tracked, and its record in metrics.json."""

from __future__ import annotations

import json

import numpy as np

from glc_slam import datasets
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from glc_slam.frame import Frame
from glc_slam.ops.se3 import relative_motion
from glc_slam.slam.system import System


def _config(*overrides):
    return SystemConfig.from_yaml(
        default_config_path(), ["loop.enabled=false", "device=cpu", *overrides]
    )


def _translation_errors(system, sequence):
    est = system.trajectory()
    gt = sequence.ground_truth()[: len(est)]
    return np.linalg.norm(est[:, :3, 3] - gt[:, :3, 3], axis=1)


def test_both_methods_track_the_first_synthetic_frames():
    """Eight frames of the loop (10 cm, 4 degrees apart) at 96x72, against a map that is still
    sparse: both trackers stay within centimetres of the truth (measured at frame 7: 3.6 cm
    Gauss-Newton, 4.7 cm render, 2 CPU threads; a diverging tracker is off by decimetres
    within a few frames) and neither needed a retry."""
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=8)
    for method in ("gauss_newton", "render"):
        system = System(_config(f"tracking.method={method}"))
        results = [system.process(frame) for frame in sequence]
        errors = _translation_errors(system, sequence)
        print(method, np.round(errors * 100, 2))
        assert errors.max() < 0.06
        assert all(not r.tracking for r in results)  # no retry needed


original_getitem = datasets.Synthetic.__getitem__


def _foreign_frame(sequence, index):
    """A frame at `index` whose images are from the opposite side of the room (the camera
    turned by 180 degrees): nothing in the map matches it."""
    frame = original_getitem(sequence, index)
    turned = frame.world_from_cam.copy()
    turn = np.eye(4)
    turn[:3, :3] = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
    rgb, depth = sequence.render(turned @ turn)
    return Frame(frame.index, frame.timestamp, rgb, depth, frame.intrinsics, frame.world_from_cam)


def test_an_untrackable_frame_is_retried_and_reported_not_silently_accepted():
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=6)
    system = System(_config())
    results = [system.process(sequence[i]) for i in range(5)]
    bad = system.process(_foreign_frame(sequence, 5))
    print(bad.tracking)
    assert all(not r.tracking for r in results)
    assert bad.tracking["status"] in ("recovered", "lost")
    assert any(
        word in bad.tracking["reason"] for word in ("inlier ratio", "residuals", "moved", "cost")
    )
    assert bad.tracking_fallback
    attempts = bad.tracking["attempts"]
    assert list(attempts) == ["map", "previous_pose", "coarser", "frame_to_frame"]
    assert attempts["map"] == bad.tracking["reason"]


def test_tracking_issues_are_in_metrics_json(tmp_path, monkeypatch):
    """run() lists the frames that needed a retry, with the reason."""
    config = _config(
        "data.synthetic_frames=100",
        "data.max_frames=6",
        "data.width=96",
        "data.height=72",
        "mapping.iterations=2",
        "outputs.mesh_voxel_size=0",
    )
    original = datasets.Synthetic.__getitem__

    def with_foreign(self, position):
        return _foreign_frame(self, position) if position == 4 else original(self, position)

    monkeypatch.setattr(datasets.Synthetic, "__getitem__", with_foreign)
    metrics = run(config, tmp_path / "run", progress=None)
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["tracking_method"] == "gauss_newton"
    issues = saved["tracking_issues"]
    assert [i["frame"] for i in issues] == [4], issues
    assert issues[0]["status"] in ("recovered", "lost") and issues[0]["reason"]
    assert metrics["frames_lost"] == sum(i["status"] == "lost" for i in issues)


def test_small_images_get_fewer_pyramid_levels():
    from glc_slam.slam.gauss_newton_tracker import align_settings

    cfg = _config().tracking.gauss_newton
    assert len(align_settings(cfg, (480, 640)).iterations) == cfg.levels == 3
    assert len(align_settings(cfg, (30, 40)).iterations) == 2  # 15x20 is the coarsest
    assert len(align_settings(cfg, (10, 12)).iterations) == 1
    assert align_settings(cfg, (480, 640), levels=2).iterations == (10, 10, 0)


def test_the_render_tracker_reports_a_pose_where_the_map_renders_nothing_as_lost():
    """The camera placed far outside the room looking away: no Gaussian is in view, the
    render loss is exactly 0, and that is reported as lost, not as a perfect fit."""
    from glc_slam.ops.align import View
    from glc_slam.slam.render_tracker import RenderTracker
    from glc_slam.slam.tracking import Motion

    sequence = datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=2)
    system = System(_config("tracking.method=render", "tracking.render.iterations=3"))
    first, second = sequence[0], sequence[1]
    system.process(first)
    away = np.eye(4)
    away[:3, 3] = [0.0, 0.0, -50.0]  # cam_from_world: the world is 50 m behind the camera
    keyframe = system.active_submap.keyframes[0]
    result = RenderTracker(system.config.tracking.render).track(
        system.active_submap,
        View(keyframe.rgb, keyframe.depth),
        second.intrinsics.K,
        Motion(away, away),
    )
    assert result.status == "lost" and "renders nothing" in result.reason


def test_the_render_tracker_reports_a_frame_its_retries_cannot_fit_as_lost():
    """A frame from the other side of the room: its render loss stays far above the running
    median after the retries, so it is lost (with the numbers), not "recovered"."""
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=6)
    system = System(_config("tracking.method=render", "tracking.render.iterations=15"))
    results = [system.process(sequence[i]) for i in range(5)]
    bad = system.process(_foreign_frame(sequence, 5))
    print(bad.tracking)
    assert all(not r.tracking for r in results)
    assert bad.tracking["status"] == "lost"
    assert "after the retries" in bad.tracking["reason"] and "median" in bad.tracking["reason"]


def _turned_frame(sequence, index, degrees):
    """Frame `index` seen by a camera turned `degrees` about its own vertical axis: a sudden
    pan the constant-velocity prediction knows nothing about."""
    frame = original_getitem(sequence, index)
    angle = np.radians(degrees)
    turn = np.eye(4)
    turn[:3, :3] = [
        [np.cos(angle), 0, np.sin(angle)],
        [0, 1, 0],
        [-np.sin(angle), 0, np.cos(angle)],
    ]
    world_from_cam = frame.world_from_cam @ turn
    rgb, depth = sequence.render(world_from_cam)
    return Frame(frame.index, frame.timestamp, rgb, depth, frame.intrinsics, world_from_cam)


def test_a_sudden_pan_beyond_the_aligners_basin_is_recovered_from_features():
    """A 35-degree pan between two frames: every alignment from the motion model converges
    tens of degrees off and the frame is lost; ORB + PnP against the previous frame gives a
    start from which the alignment passes (measured at 96x72: 1.2 cm / 0.43 deg from the
    truth with the recovery, 41 cm / 38 deg without)."""
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=6)
    outcomes = {}
    for recovery in (True, False):
        system = System(_config(f"tracking.gauss_newton.feature_recovery={str(recovery).lower()}"))
        for i in range(5):
            system.process(sequence[i])
        turned = _turned_frame(sequence, 5, 35.0)
        result = system.process(turned)
        error = relative_motion(turned.world_from_cam, system.trajectory()[-1])
        outcomes[recovery] = (result.tracking, error)
        print(recovery, result.tracking, np.round(error, 4))
    tracking, (metres, degrees) = outcomes[True]
    assert tracking["status"] == "recovered" and tracking["attempt"] == "features"
    assert tracking["attempts"]["features"] == "ok"
    assert metres < 0.03 and degrees < 1.5
    tracking, (metres, degrees) = outcomes[False]
    assert "features" not in tracking["attempts"]
    assert degrees > 10  # without the recovery the frame really is beyond the aligner


def test_the_refinement_at_a_lower_resolution_sees_the_same_pixels():
    """tracking.gauss_newton.refine_scale: the images are point-sampled every f-th pixel and K
    moved to those pixels. The map rendered with the small K matches the full render at those pixels
    better than with K off by a quarter or half pixel either way (not exactly: the
    rasterizer's screen-space dilation is in pixels; measured at factor 2: 0.009 mean colour
    error against 0.014-0.025 shifted); a refinement on them tracks as well."""
    import torch

    from glc_slam.ops.render import rasterize
    from glc_slam.scenes import room_camera, room_scene
    from glc_slam.slam.tracking import downscaled

    width, height = 128, 96
    cam_from_world, K = room_camera(width, height)
    scene = room_scene(3000, seed=0, clear_of=cam_from_world)
    full = rasterize(**scene, cam_from_world=cam_from_world, K=K, width=width, height=height)

    def error(rgb, small_K, shift):  # mean colour error against the full render's samples
        moved = small_K.copy()
        moved[:2, 2] += shift
        small = rasterize(
            **scene,
            cam_from_world=cam_from_world,
            K=torch.as_tensor(moved, dtype=torch.float32),
            width=rgb.shape[1],
            height=rgb.shape[0],
        )
        return float((small.color - rgb).abs().mean())

    for factor in (2, 3):
        rgb, depth, small_K = downscaled(full.color, full.depth, K, factor)
        rows, columns = range(factor // 2, height, factor), range(factor // 2, width, factor)
        assert rgb.shape[:2] == depth.shape == (len(rows), len(columns))
        shifted = min(error(rgb, small_K, s) for s in (-0.5, -0.25, 0.25, 0.5))
        assert error(rgb, small_K, 0.0) < shifted, factor
    assert downscaled(full.color, full.depth, K, 1)[2] is K  # factor 1: the inputs as they are
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=8)
    system = System(
        _config(
            "tracking.gauss_newton.refine_iterations=10", "tracking.gauss_newton.refine_scale=2"
        )
    )
    for frame in sequence:
        system.process(frame)
    assert _translation_errors(system, sequence).max() < 0.06
