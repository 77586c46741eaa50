"""Bad input, one test per case: a clear error naming the problem, or a logged skip with the
frame index, and never a non-finite value in the map, the trajectory or an optimiser."""

import dataclasses
import json
import logging

import numpy as np
import pytest
import torch

from conftest import FAST
from glc_slam import datasets
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from glc_slam.evaluation import ate_rmse
from glc_slam.ops.pose_adam import PoseAdam
from glc_slam.slam.slam_map import Correction
from glc_slam.slam.system import FLAWED_FRAMES_LOGGED, System, _sanitised


def _config(*extra):
    return SystemConfig.from_yaml(default_config_path(), [*FAST, *extra])


def _frames(count=8, width=64, height=48):
    return list(datasets.Synthetic(width=width, height=height, num_frames=100, max_frames=count))


def _replace(frame, **changes):
    return dataclasses.replace(frame, **changes)


def _assert_finite(system):
    assert np.isfinite(system.trajectory()).all()
    for submap in system.submaps:
        for name, tensor in submap.tensors.items():
            assert torch.isfinite(tensor).all(), f"submap {submap.id} {name}"


def test_frames_with_nan_empty_or_zero_depth_are_logged_and_kept_out_of_the_map(caplog):
    frames = _frames(8)
    nan_patch = frames[6].depth.copy()
    nan_patch[10:30, 10:40] = np.nan
    rgb = frames[6].rgb.copy()
    rgb[0:5] = np.nan
    frames[3] = _replace(frames[3], depth=np.full_like(frames[3].depth, np.nan))
    frames[4] = _replace(frames[4], depth=np.zeros_like(frames[4].depth))
    frames[6] = _replace(frames[6], depth=nan_patch, rgb=rgb)
    system = System(_config())
    with caplog.at_level(logging.WARNING, logger="glc_slam"):
        results = [system.process(f) for f in frames]
    assert [r.depth_fraction < 0.01 for r in results] == [i in (3, 4) for i in range(8)]
    assert not any(r.is_keyframe for r in results[3:5])  # nothing mapped from them
    messages = caplog.text
    assert "frame 3: only 0.0% of the pixels have depth" in messages
    assert "frame 4: only 0.0% of the pixels have depth" in messages
    assert "frame 6: 320 non-finite colour" in messages  # 5 rows of 64 pixels
    assert len(system.trajectory()) == 8
    _assert_finite(system)
    gt = np.stack([f.world_from_cam for f in frames])
    assert ate_rmse(system.trajectory(), gt) < 0.06  # the CPU e2e bound still holds


def test_changing_a_result_pose_in_place_leaves_the_run_alone():
    """A keyframe's FrameResult once held the map's own pose array: a caller that moved the
    result into its own frame in place moved the keyframe, and every later frame with it."""
    frames = _frames(6)
    untouched = System(_config())
    for frame in frames:
        untouched.process(frame)
    edited = System(_config())
    keyframes = 0
    for frame in frames:
        result = edited.process(frame)
        keyframes += result.is_keyframe
        result.world_from_cam[:3, 3] += 10.0
        result.world_from_cam[:3, :3] = result.world_from_cam[:3, :3].T
    assert keyframes >= 2  # the case that aliased
    assert np.array_equal(untouched.trajectory(), edited.trajectory())


def test_a_source_with_nan_depth_in_every_frame_is_logged_a_few_times_then_counted(caplog):
    """ROS float depth marks missing depth with NaN: every frame has such pixels. The first
    FLAWED_FRAMES_LOGGED frames are logged, the rest counted, the total given by finish()."""
    frames = []
    for frame in _frames(6):
        depth = frame.depth.copy()
        depth[:2] = np.nan  # 2 rows of 64 pixels
        frames.append(_replace(frame, depth=depth))
    system = System(_config())
    with caplog.at_level(logging.WARNING, logger="glc_slam"):
        for frame in frames:
            system.process(frame)
        system.finish()
        system.finish()  # the total once, not once per call
    flawed = [r.getMessage() for r in caplog.records if "treated as unmeasured" in r.getMessage()]
    logged = FLAWED_FRAMES_LOGGED
    assert [m.split(":")[0] for m in flawed[:logged]] == [f"frame {i}" for i in range(logged)]
    assert all("0 non-finite colour and 128 invalid" in m for m in flawed[:logged])
    assert "counted, not logged" in flawed[logged - 1]
    assert flawed[logged:] == [
        f"6 of 6 frames had non-finite colour or invalid depth pixels, treated as unmeasured "
        f"(the first {logged} were logged)"
    ]
    _assert_finite(system)


def test_a_finished_system_refuses_more_frames_and_finishes_again_alike():
    """finish() moves the map to the CPU and removes the spill folder: a frame after it once
    met that state (on a GPU, a map off the tracker's device) instead of a clear error."""
    frames = _frames(5)
    system = System(_config())
    for frame in frames[:4]:
        system.process(frame)
    first = system.finish()
    with pytest.raises(RuntimeError, match=r"process\(frame 4\) after finish\(\)"):
        system.process(frames[4])
    second = system.finish()
    assert len(first.trajectory) == 4 and np.array_equal(first.trajectory, second.trajectory)
    assert first.keyframe_frames == second.keyframe_frames


def test_a_spill_folder_holding_spilled_submaps_is_refused(tmp_path):
    """Two Systems given one spill_dir overwrote each other's submap_NNN.pt (and read the
    other's back as their own); a caller's files of that name were overwritten."""
    config = _config("submaps.offload=true")
    first = System(config, spill_dir=tmp_path / "spill")  # created when missing
    assert (tmp_path / "spill").is_dir() and first.spill_dir == tmp_path / "spill"
    (tmp_path / "spill" / "submap_000.pt").write_bytes(b"someone's")
    with pytest.raises(ValueError, match=r"spill_dir .*spill holds spilled submaps already"):
        System(config, spill_dir=tmp_path / "spill")
    assert (tmp_path / "spill" / "submap_000.pt").read_bytes() == b"someone's"
    (tmp_path / "a_file").write_text("")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        System(config, spill_dir=tmp_path / "a_file")


@pytest.mark.parametrize(
    "change, problem",
    [(np.full((4, 4), np.nan), "NaN or inf"), (np.diag([2.0, 2, 2, 1]), "not a rotation")],
    ids=["nan", "scaled"],
)
def test_a_correction_that_is_not_rigid_is_refused_before_anything_moves(change, problem):
    """A Correction from outside the loop closer (a user's own loop or GPS fix) is checked
    whole before the map moves: a half-applied one would leave the map torn."""
    system = System(_config())
    for frame in _frames(4):
        system.process(frame)
    before = system.trajectory()
    means = {s.id: s.tensors["means"].clone() for s in system.submaps}
    changes = {k: np.eye(4) for k in system.keyframes}
    changes[max(changes)] = change  # the others come first and are fine
    with pytest.raises(ValueError, match=f"keyframe {max(changes)} .*{problem}.*nothing was"):
        system.apply_correction(Correction(changes))
    assert np.array_equal(system.trajectory(), before)
    assert all(torch.equal(s.tensors["means"], means[s.id]) for s in system.submaps)


def test_a_caller_that_refills_one_pair_of_arrays_gets_the_same_run():
    """A camera loop often reuses its image buffers; on the CPU the System once kept views of
    them, so every keyframe showed the newest image."""
    frames = _frames(6)
    fresh = System(_config())
    for frame in frames:
        fresh.process(frame)
    reused = System(_config())
    rgb, depth = np.empty_like(frames[0].rgb), np.empty_like(frames[0].depth)
    for frame in frames:
        np.copyto(rgb, frame.rgb)
        np.copyto(depth, frame.depth)
        reused.process(_replace(frame, rgb=rgb, depth=depth))
    assert np.array_equal(fresh.trajectory(), reused.trajectory())
    kept = [(k.rgb, k.depth) for k in reused.map.keyframes.values()]
    assert len(kept) >= 2
    for (rgb_a, depth_a), keyframe in zip(kept, fresh.map.keyframes.values(), strict=True):
        assert torch.equal(rgb_a, keyframe.rgb) and torch.equal(depth_a, keyframe.depth)


def test_negative_depth_and_infinite_colour_take_the_masked_path():
    """_sanitised's shortcut (finite extremes, no negative depth: the frame as it is) must
    not let through what only the per-pixel masks catch."""
    frame = _frames(1)[0]
    rgb, depth, usable, flaws = _sanitised(frame)
    assert flaws is None
    assert rgb is frame.rgb and depth is frame.depth  # a clean frame is not copied
    assert usable == pytest.approx(float((frame.depth > 0).mean()))
    depth = frame.depth.copy()
    depth[0, :5] = -0.5
    rgb = frame.rgb.copy()
    rgb[1, 2, 0] = -np.inf
    rgb_out, depth_out, _, flaws = _sanitised(_replace(frame, depth=depth, rgb=rgb))
    assert (flaws.colour, flaws.depth) == (1, 5)
    assert (depth_out[0, :5] == 0).all() and depth_out[1, 2] == 0
    assert (rgb_out[1, 2] == 0).all() and np.isfinite(rgb_out).all()
    untouched = np.ones_like(depth, dtype=bool)
    untouched[0, :5] = untouched[1, 2] = False
    assert np.array_equal(depth_out[untouched], frame.depth[untouched])


def test_colour_far_outside_0_1_is_refused_with_the_frame_and_the_likely_fix():
    frame = _frames(1)[0]
    with pytest.raises(ValueError, match=r"frame 0: rgb must be in \[0, 1\].*divide by 255"):
        _replace(frame, rgb=(frame.rgb * 255).astype(np.float32))
    negative = np.full_like(frame.rgb, 0.5)
    negative[3, 4, 1] = -1.0
    with pytest.raises(ValueError, match=r"got values from -1 to 0.5$") as refused:
        _replace(frame, rgb=negative)
    assert "255" not in str(refused.value)
    # A resampling overshoot and non-finite pixels (process() masks those) are accepted.
    _replace(frame, rgb=np.clip(frame.rgb * 1.2 - 0.1, -0.2, 1.2).astype(np.float32))
    rgb = frame.rgb.copy()
    rgb[0, 0] = np.nan
    rgb[0, 1] = np.inf
    _replace(frame, rgb=rgb)
    _replace(frame, rgb=np.full_like(frame.rgb, np.nan))


@pytest.mark.parametrize(
    "change, error, message",
    [
        (
            lambda f: {"rgb": (f.rgb * 255).astype(np.uint8)},
            ValueError,
            r"rgb must be float32, got uint8 \(8-bit colour: rgb.astype\(np.float32\) / 255\)",
        ),
        (
            lambda f: {"depth": (f.depth * 1000).astype(np.uint16)},
            ValueError,
            r"depth must be float32, got uint16 \(16-bit depth in millimetres",
        ),
        (
            lambda f: {"depth": f.depth[..., None]},
            ValueError,
            r"depth must be a float32 numpy array of shape \(48, 64\), "
            r"got a numpy array of shape \(48, 64, 1\)",
        ),
        (
            lambda f: {"rgb": torch.from_numpy(f.rgb)},
            ValueError,
            r"rgb must be a float32 numpy array .* got a Tensor of shape \(48, 64, 3\)",
        ),
        (
            lambda f: {"intrinsics": f.intrinsics.K},
            TypeError,
            r"intrinsics must be a glc_slam.camera.Intrinsics .*from_K.* got ndarray",
        ),
    ],
    ids=["uint8-colour", "uint16-depth", "depth-HxWx1", "torch-colour", "K-matrix"],
)
def test_a_frame_of_the_wrong_kind_is_refused_with_the_argument_and_the_fix(change, error, message):
    frame = _frames(1)[0]
    with pytest.raises(error, match=f"frame 0: {message}"):
        _replace(frame, **change(frame))


def test_intrinsics_take_numpy_scalars_and_refuse_what_is_not_a_pixel_count():
    from glc_slam.camera import Intrinsics

    shape = np.zeros((48, 64)).shape
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]], np.float32)
    intrinsics = Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], np.int64(shape[1]), shape[0])
    assert intrinsics == Intrinsics(50.0, 50.0, 31.5, 23.5, 64, 48)
    assert type(intrinsics.width) is int and type(intrinsics.fx) is float
    good = dict(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width=64, height=48)
    for key, value, message in [
        ("width", 64.5, "width must be an integer, got 64.5"),
        ("height", "48", "height must be an integer, got '48'"),
        ("fx", "50", "fx must be a number, got '50'"),
        ("cy", np.nan, "cy must be finite"),
    ]:
        with pytest.raises(ValueError, match=f"intrinsics: {message}"):
            Intrinsics(**{**good, key: value})
    # Resizing or cropping by a fractional size was truncated; a skew in K was dropped.
    with pytest.raises(TypeError, match="width must be an integer, got 32.5"):
        intrinsics.resized(32.5, 24)
    with pytest.raises(TypeError, match="crop edge must be an integer, got 1.5"):
        intrinsics.cropped(1.5)
    frame = _frames(1, 64, 48)[0]
    with pytest.raises(TypeError, match="width must be an integer, got 32.5"):
        frame.resized(32.5, 24)  # was OpenCV's "Can't parse 'dsize'"
    assert Intrinsics.from_K(np.eye(4) * [50, 50, 1, 1], 64, 48).fx == 50  # ScanNet's 4x4
    skewed = K.copy()
    skewed[0, 1] = 2.0
    with pytest.raises(ValueError, match=r"has a skew \(2.0\)"):
        Intrinsics.from_K(skewed, 64, 48)
    with pytest.raises(ValueError, match="last row must be 0 0 1"):
        Intrinsics.from_K(K * 2, 64, 48)


def test_a_first_frame_without_depth_is_skipped_with_its_index():
    frames = _frames(3)
    frames[0] = _replace(frames[0], depth=np.zeros_like(frames[0].depth))
    system = System(_config())
    first = system.process(frames[0])
    assert first.skipped == "frame 0: only 0.0% of the first frame has depth"
    second = system.process(frames[1])
    assert not second.skipped and second.is_keyframe  # the map starts here instead
    assert len(system.trajectory()) == 1
    assert (first.index, second.index) == (-1, 0)


def test_a_corrupt_image_mid_sequence_is_skipped_and_the_run_finishes(tmp_path):
    sequence = datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=7)
    folder = datasets.write_folder(tmp_path / "data", sequence, sequence.intrinsics)
    broken = folder / "rgb" / "000003.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n this is not an image")
    config = _config("data.kind=folder", f"data.path={folder}")
    metrics = run(config, tmp_path / "out", progress=None)
    assert metrics["frames"] == 6
    [skip] = metrics["skipped_frames"]
    assert skip["frame"] == 3 and "000003.png" in skip["reason"]
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["skipped_frames"] == [skip]
    assert np.isfinite(metrics["ate_rmse_m"]) and metrics["ate_rmse_m"] < 0.06


def test_duplicate_and_decreasing_timestamps_are_refused_with_the_reason():
    frames = _frames(5)
    stamps = [0.0, 1.0, 1.0, 0.5, 2.0]
    frames = [_replace(f, timestamp=t) for f, t in zip(frames, stamps, strict=True)]
    system = System(_config())
    results = [system.process(f) for f in frames]
    assert results[2].skipped == "frame 2: timestamp 1.0 duplicates the previous frame's 1.0"
    assert results[3].skipped == "frame 3: timestamp 0.5 is before the previous frame's 1.0"
    assert [bool(r.skipped) for r in results] == [False, False, True, True, False]
    assert list(system.timestamps) == [0.0, 1.0, 2.0]
    assert len(system.trajectory()) == 3
    # a result's index is its row of the trajectory; a refused frame has none
    assert [r.index for r in results] == [0, 1, -1, -1, 2]
    assert np.array_equal(system.trajectory()[results[4].index], results[4].world_from_cam)
    _assert_finite(system)


def test_a_frame_of_another_size_is_refused_with_both_sizes():
    small, large = _frames(4), _frames(4, width=96, height=72)
    sequence = [small[0], small[1], _replace(large[2], index=2), small[3]]
    system = System(_config())
    results = [system.process(f) for f in sequence]
    assert results[2].skipped == "frame 2: image 96x72, the sequence's frames are 64x48"
    assert [bool(r.skipped) for r in results] == [False, False, True, False]
    assert len(system.trajectory()) == 3
    _assert_finite(system)


@pytest.mark.parametrize("method", ["gauss_newton", "render"])
def test_a_sudden_jump_is_detected_and_nothing_diverges(caplog, method):
    """Frame 6 is replaced by a view from 40 frames later (metres away): the Gauss-Newton
    tracker's quality signal (too few matching pixels), or the render tracker's loss far above
    its running median, flags it; the fallback runs and is logged with its reason."""
    frames = _frames(50)
    sequence = [*frames[:6], _replace(frames[45], index=6, timestamp=frames[6].timestamp)]
    sequence += [_replace(f, index=7 + i) for i, f in enumerate(frames[7:9])]
    system = System(_config(f"tracking.method={method}"))
    with caplog.at_level(logging.WARNING, logger="glc_slam"):
        results = [system.process(f) for f in sequence]
    assert results[6].tracking_fallback
    assert results[6].tracking["status"] in ("recovered", "lost")
    assert results[6].tracking["reason"]
    assert "frame 6: tracking " in caplog.text
    _assert_finite(system)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("tracking.render.iterations=-5", "tracking.render.iterations"),
        ("mapping.ssim_weight=7", "mapping.ssim_weight"),
        ("seeding.radius=nan", "seeding.radius"),
        ("device=tpu", "device"),
        ("tracking.no_such_key=1", "tracking.no_such_key"),
    ],
)
def test_an_absurd_config_value_names_the_key(override, message):
    with pytest.raises((ValueError, TypeError, KeyError), match=message):
        SystemConfig.from_yaml(default_config_path(), [override])


@pytest.mark.parametrize("count", [1, 2])
def test_a_sequence_shorter_than_the_first_submap_still_writes_its_outputs(tmp_path, count):
    config = _config(f"data.max_frames={count}", "data.width=64", "data.height=48")
    metrics = run(config, tmp_path, progress=None)
    assert metrics["frames"] == count and metrics["submaps"] == 1
    assert metrics["ate_rmse_m"] is None  # alignment needs three poses: not a made-up number
    assert (tmp_path / "traj_est.txt").read_text().count("\n") == count
    assert (tmp_path / "point_cloud.ply").stat().st_size > 0
    assert (tmp_path / "report.md").is_file()


def test_no_non_finite_value_reaches_an_optimiser(monkeypatch):
    """Every Adam step (tracking and mapping) is checked: its parameters and gradients are
    finite, although the input has NaN depth, NaN colour and inf depth."""
    steps, bad = [0], []
    original = torch.optim.Adam.step

    def checked_step(self, *args, **kwargs):
        for group in self.param_groups:
            for p in group["params"]:
                if p.grad is not None and not torch.isfinite(p.grad).all():
                    bad.append("gradient")
                if not torch.isfinite(p).all():
                    bad.append("parameter")
        steps[0] += 1
        return original(self, *args, **kwargs)

    pose_steps, original_pose_step = [0], PoseAdam.step

    def checked_pose_step(self, grad_pose, step):  # tracking's Adam on the twist
        pose = original_pose_step(self, grad_pose, step)
        # The core's step refuses a non-finite gradient itself (the run stops there): what
        # must never happen is a non-finite pose.
        if not torch.isfinite(pose).all():
            bad.append("pose")
        pose_steps[0] += 1
        return pose

    monkeypatch.setattr(torch.optim.Adam, "step", checked_step)
    monkeypatch.setattr(PoseAdam, "step", checked_pose_step)
    frames = _frames(6)
    for i in (1, 3, 5):
        depth, rgb = frames[i].depth.copy(), frames[i].rgb.copy()
        depth[::3, ::5] = np.nan
        depth[1::7, ::4] = np.inf
        rgb[::4, 1::3] = np.nan
        frames[i] = _replace(frames[i], depth=depth, rgb=rgb)
    # The render tracker takes Adam steps on the twist; the Gauss-Newton tracker none (its
    # poses are checked by _assert_finite).
    for method, min_pose_steps in (("render", 50), ("gauss_newton", 0)):
        steps[0], pose_steps[0] = 0, 0
        system = System(_config(f"tracking.method={method}"))
        results = [system.process(frame) for frame in frames]
        assert steps[0] > 20 and pose_steps[0] >= min_pose_steps and not bad, method
        assert all(np.isfinite(r.world_from_cam).all() for r in results)
        _assert_finite(system)


def test_a_frame_whose_arrays_were_replaced_after_construction_is_refused_by_process():
    """Frame checks its arrays against its intrinsics when built; a field replaced later (an
    image of another size) is caught by System.process naming the frame and the field, not
    inside the aligner (was "align: live rgb must have shape (48, 64, 3)")."""
    from glc_slam import System, datasets

    frames = list(datasets.Synthetic(width=64, height=48, num_frames=100, max_frames=3))
    system = System(
        {"device": "cpu", "loop": {"enabled": False}, "tracking": {"render": {"iterations": 2}}}
    )
    system.process(frames[0])
    frames[1].rgb = np.zeros((10, 10, 3), np.float32)
    with pytest.raises(
        ValueError, match=r"frame 1: rgb must be .* \(48, 64, 3\), got .*\(10, 10, 3\)"
    ):
        system.process(frames[1])
    frames[2].depth = np.zeros(48, np.float32)
    with pytest.raises(ValueError, match=r"frame 2: depth must be .* \(48, 64\)"):
        system.process(frames[2])
    assert len(system.trajectory()) == 1  # neither became a frame
