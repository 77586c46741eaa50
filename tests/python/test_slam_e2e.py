"""End-to-end SLAM on the CPU: the synthetic loop and the real 7-Scenes clip, with ATE bounds."""

import pytest

from conftest import SEVEN
from glc_slam import datasets
from glc_slam.app.run import default_config_path, run
from glc_slam.config import SystemConfig
from glc_slam.evaluation import ate_rmse
from glc_slam.slam.system import System


def _run(config, sequence):
    system = System(config)
    results = [system.process(frame) for frame in sequence]
    return system, results


def test_synthetic_sequence_tracks_within_bound():
    """30 frames (a third of the loop, ~3 m of travel, 10 cm and 4 degrees between frames) at
    96x72. Tracking that works keeps the error at a few centimetres; a diverging tracker
    leaves the room within a few frames (errors of decimetres). Measured 2.75 cm with the
    Gauss-Newton tracker (2.0 cm with the paper's render tracker, which this tiny image
    suits), 2 CPU threads; bound 4 cm."""
    config = SystemConfig.from_yaml(
        default_config_path(), ["data.max_frames=30", "loop.enabled=false"]
    )
    sequence = datasets.Synthetic(width=96, height=72, num_frames=100, max_frames=30)
    system, results = _run(config, sequence)
    trajectory = system.trajectory()
    gt = sequence.ground_truth()
    ate = ate_rmse(trajectory, gt)
    unaligned = ate_rmse(trajectory, gt, align=False)
    print(
        f"synthetic ATE {ate * 100:.2f} cm (unaligned {unaligned * 100:.2f}), "
        f"keyframes {len(system.keyframes)}"
    )
    assert ate < 0.04  # measured 2.75 cm
    assert sum(r.is_keyframe for r in results) >= 6
    assert len(system.submaps) >= 2  # 3 m of travel crosses the 0.5 m submap threshold
    assert all(s.count > 0 for s in system.submaps)
    assert all(s.tensors["means"].device.type == "cpu" for s in system.submaps)


def test_seven_scenes_clip_tracks_within_bound():
    """The 50 real Kinect frames (redkitchen 150-199) at 160x120. The camera moves ~0.5 m;
    KinectFusion's ground truth itself carries millimetres of error and colour and depth are
    not registered. Measured 1.78 cm with the Gauss-Newton tracker and loop closure on (the
    paper's render tracker: 3.8 cm), 2 CPU threads; Open3D's odometry gets 1.46 cm at this
    size. Bound 2.5 cm."""
    if not SEVEN.exists():
        pytest.skip(f"{SEVEN} not present")
    config = SystemConfig.from_yaml(
        default_config_path().parent / "sevenscenes" / "redkitchen.yaml", ["device=cpu"]
    )
    sequence = datasets.open(SEVEN, resize=(160, 120))
    system, _ = _run(config, sequence)
    ate = ate_rmse(system.trajectory(), sequence.ground_truth())
    print(f"7-Scenes ATE {ate * 100:.2f} cm")
    assert ate < 0.025


def test_loop_closure_on_the_synthetic_loop_closes_the_revisit_and_lowers_the_ate(tmp_path):
    """The built-in default (100 frames, the last ~8 % revisiting the start) with and
    without loop closure. With it, a loop must join a frame of the last lap's end (>= 90)
    to one of the first (<= 10), and the ATE must drop (measured with the Gauss-Newton
    tracker: 2.15 vs 6.73 cm on 2026-12-16, the loop 91 -> 0 registered by the dense aligner
    because PnP found only 8 ORB inliers in the low-texture room; two false candidates that
    the dense aligner "registered" from the match's pose were refused by the plausible-drift
    check (corrections of 1.8 and 2.2 m); with the render tracker: 2.48 vs 6.83 cm).
    """
    ates = {}
    for enabled in (False, True):
        config = SystemConfig.from_yaml(
            default_config_path(), [f"loop.enabled={str(enabled).lower()}"]
        )
        metrics = run(config, tmp_path / str(enabled), progress=None)
        ates[enabled] = metrics["ate_rmse_m"]
        if enabled:
            accepted = [lp for lp in metrics["loops"] if lp["accepted"]]
            assert any(lp["query_frame"] >= 90 and lp["match_frame"] <= 10 for lp in accepted), (
                accepted
            )
            assert all(lp["overlap"] >= config.loop.min_overlap for lp in accepted)
    print(f"ATE without loop closure {ates[False] * 100:.2f} cm, with {ates[True] * 100:.2f} cm")
    assert ates[True] < 0.75 * ates[False]


def test_loop_closure_on_the_real_teddy_clip_closes_its_loop_and_does_not_hurt(tmp_path):
    """TUM fr3/teddy, the first 140 frames at 160x120 (the camera comes back to where it was
    ~60 frames before). With loop closure the loop 133 -> 72 is accepted and the ATE must not
    rise above the run without (measured 1.07 against 1.34 cm; CPU runs are deterministic,
    so there is no run-to-run noise to allow for)."""
    from conftest import TEDDY

    if not TEDDY.exists():
        pytest.skip(f"{TEDDY} not present")
    config_path = default_config_path().parent / "tum" / "fr1_desk.yaml"
    common = [
        f"data.path={TEDDY}",
        "data.width=160",
        "data.height=120",
        "data.max_frames=140",
        "mapping.iterations=10",
        "mapping.first_iterations=40",
        "outputs.renders=0",
        "outputs.mesh_voxel_size=0",
        "device=cpu",
    ]
    metrics = {}
    for enabled in (True, False):
        config = SystemConfig.from_yaml(config_path, [*common, f"loop.enabled={enabled}"])
        metrics[enabled] = run(config, tmp_path / f"loop_{enabled}", progress=None)
    print({k: m["ate_rmse_m"] for k, m in metrics.items()})
    loops = metrics[True]["loops"]
    accepted = [(lp["query_frame"], lp["match_frame"]) for lp in loops if lp["accepted"]]
    assert accepted, "the revisit was not closed"
    assert all(query - match > 30 for query, match in accepted)  # a real revisit, not a neighbour
    assert metrics[True]["ate_rmse_m"] <= metrics[False]["ate_rmse_m"]
