"""Unit tests of the SLAM core's pieces with known answers."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from glc_slam.config import SystemConfig
from glc_slam.ops.reference.se3 import se3_exp
from glc_slam.slam.gaussians import WIDTHS, Submap
from glc_slam.slam.keyframes import overlap_ratio
from glc_slam.slam.mapping import _sample_indices, seed_gaussians
from glc_slam.slam.uncertainty import KeyframeSelector, informative_scores


def test_overlap_ratio_is_intersection_over_union():
    a = torch.tensor([1, 1, 1, 0, 0], dtype=torch.bool)
    b = torch.tensor([0, 1, 1, 1, 0], dtype=torch.bool)
    assert overlap_ratio(a, b) == pytest.approx(2 / 4)
    assert overlap_ratio(a, a) == 1.0
    assert overlap_ratio(torch.zeros(5, dtype=torch.bool), torch.zeros(5, dtype=torch.bool)) == 0.0


def test_greedy_selection_follows_uncertainty_and_labels():
    # Five Gaussians, four keyframes; scores are the mean nu over what a keyframe sees,
    # counting only Gaussians still labelled unobserved.
    nu = torch.tensor([5.0, 4.0, 1.0, 1.0, 0.5])
    visibility = torch.tensor(
        [[1, 1, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, 1, 1, 1], [0, 0, 0, 1, 0]], dtype=torch.bool
    )
    scores = informative_scores(nu, visibility, torch.ones(5, dtype=torch.bool))
    assert torch.allclose(scores, torch.tensor([4.5, 5.0, 2.5 / 3, 1.0]))
    selector = KeyframeSelector()
    first = selector.select(nu, visibility, 2)
    assert first == [1, 0]  # 1 scores 5.0 alone; after it, 0 still covers nu=4 (score 2.0)
    assert selector.unobserved.tolist() == [False, False, True, True, True]
    second = selector.select(nu, visibility, 2)
    assert second == [3, 2]  # 3 scores 1/1 against 2's 2.5/3; then 2 covers the rest
    # All Gaussians are now labelled observed: the next call starts afresh.
    third = selector.select(nu, visibility, 1)
    assert third == [1] and selector.unobserved.sum() == 4


def _per_gaussian_selection(nu, visibility, k, unobserved):
    """The selection as the paper states it, one label per Gaussian (the reference)."""
    chosen = []
    for _ in range(min(k, visibility.shape[0])):
        if not bool((unobserved & visibility.any(0)).any()):
            unobserved = torch.ones_like(unobserved)
        scores = informative_scores(nu, visibility, unobserved).double()
        scores[chosen] = -1.0
        best = int(torch.argmax(scores))
        chosen.append(best)
        unobserved = unobserved & ~visibility[best]
    return chosen, unobserved


def test_grouped_selection_matches_the_per_gaussian_one():
    # The selector works on groups of Gaussians with equal visibility and label; over many
    # calls (labels carried along, reset when all are observed) and a change of the window
    # statistics with the Gaussian count unchanged, it picks what per-Gaussian labels pick.
    gen = torch.Generator().manual_seed(3)
    selector = KeyframeSelector()
    unobserved = torch.ones(3000, dtype=torch.bool)
    for window in range(3):
        num_keyframes = 4 + 3 * window
        visibility = torch.rand(num_keyframes, 3000, generator=gen) < 0.25
        visibility[:, :40] = False  # Gaussians no keyframe sees
        nu = torch.rand(3000, generator=gen) ** 3
        for _ in range(12):
            expected, unobserved = _per_gaussian_selection(nu, visibility, 3, unobserved)
            assert selector.select(nu, visibility, 3) == expected
            assert torch.equal(selector.unobserved, unobserved)


def test_seeding_respects_the_radius_in_metres():
    config = SystemConfig().seeding
    config.radius = 0.05
    submap = Submap(0, 0, torch.device("cpu"))
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    depth = torch.full((48, 64), 2.0)
    rgb = torch.rand(48, 64, 3)
    gen = torch.Generator().manual_seed(0)
    added = seed_gaussians(submap, rgb, depth, K, np.eye(4), None, config, 200, 0, gen)
    assert added == 200 and submap.count == 200
    means = submap.tensors["means"].numpy()
    assert np.allclose(means[:, 2], 2.0)
    # Seeding the same view again: every candidate lies within 5 cm of an existing Gaussian
    # (pixels are 4 cm apart at 2 m, and all of them are now covered densely enough)...
    from scipy.spatial import cKDTree

    added_again = seed_gaussians(submap, rgb, depth, K, np.eye(4), None, config, 5000, 1, gen)
    tree = cKDTree(means)
    new = submap.tensors["means"].numpy()[200:]
    assert len(new) == added_again
    assert (tree.query(new)[0] > 0.05).all()  # ...so only points farther than the radius came in
    # Scales are anisotropic: thin along the plane's normal (z), wide in it.
    scales = submap.tensors["log_scales"].exp().numpy()
    assert np.median(scales.min(1) / scales.max(1)) < 0.3
    assert set(submap.keyframe_ids.tolist()) <= {0, 1}


def test_seeding_samples_distinct_candidates_uniformly_and_repeatably():
    # Seeding keeps `size` of `count` candidate pixels: no pixel twice, every pixel equally
    # likely (the candidates are in raster order, so a bias would favour rows of the image),
    # and the same draw from the same seeded generator.
    draws = [_sample_indices(10_000, 2_000, torch.Generator().manual_seed(s)) for s in range(50)]
    for pick in draws:
        assert pick.shape == (2_000,) and len(np.unique(pick)) == 2_000
        assert pick.min() >= 0 and pick.max() < 10_000
    hits = np.bincount(np.concatenate(draws) // 1_000, minlength=10)  # ten blocks of rows
    expected = 50 * 2_000 / 10
    assert np.abs(hits - expected).max() < 5 * np.sqrt(expected)  # 5 sigma
    again = _sample_indices(10_000, 2_000, torch.Generator().manual_seed(0))
    assert np.array_equal(again, draws[0]) and not np.array_equal(draws[0], draws[1])
    gen = torch.Generator().manual_seed(7)
    assert not np.array_equal(
        _sample_indices(10_000, 2_000, gen), _sample_indices(10_000, 2_000, gen)
    )


def test_se3_exp_matches_rodrigues_and_is_differentiable_at_zero():
    xi = torch.tensor([0.1, -0.2, 0.3, 0.0, 0.0, np.pi / 2], dtype=torch.float64)
    T = se3_exp(xi)
    assert torch.allclose(
        T[:3, :3],
        torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64),
        atol=1e-12,
    )
    zero = torch.zeros(6, requires_grad=True)
    se3_exp(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()


def test_non_keyframe_poses_follow_their_keyframe():
    from glc_slam import datasets
    from glc_slam.slam.system import System

    config = SystemConfig().with_overrides(
        [
            "tracking.render.iterations=3",
            "mapping.iterations=1",
            "mapping.first_iterations=2",
            "seeding.first_points=500",
            "seeding.points_per_keyframe=200",
            "keyframes.max_interval=3",
            "keyframes.overlap_threshold=0.0",
        ]
    )
    system = System(config)
    for frame in datasets.Synthetic(width=40, height=30, num_frames=60, max_frames=5):
        system.process(frame)
    before = system.trajectory()
    records = system.records
    assert [r.reference_keyframe for r in records] == [0, 0, 0, 1, 1]
    # Move keyframe 1 (frame 3) by a correction: frame 4 moves with it, frames 0-2 do not.
    correction = np.eye(4)
    correction[:3, 3] = [0.1, 0.0, -0.2]
    system.keyframes[1].world_from_cam = correction @ system.keyframes[1].world_from_cam
    after = system.trajectory()
    assert np.allclose(after[:3], before[:3])
    assert np.allclose(after[3:], correction @ before[3:])


def test_config_validation_names_the_key(tmp_path):
    with pytest.raises(ValueError, match="tracking.render.iterations must be >= 1"):
        SystemConfig.from_dict({"tracking": {"render": {"iterations": 0}}})
    with pytest.raises(ValueError, match="mapping.selection must be one of"):
        SystemConfig.from_dict({"mapping": {"selection": "best"}})
    with pytest.raises(ValueError, match="unknown config key 'tracking.iters'"):
        SystemConfig.from_dict({"tracking": {"iters": 3}})
    base = tmp_path / "base.yaml"
    base.write_text("tracking:\n  render:\n    iterations: 7\n    color_weight: 0.5\n")
    child = tmp_path / "child.yaml"
    child.write_text("inherit_from: base.yaml\ntracking:\n  render:\n    iterations: 9\n")
    config = SystemConfig.from_yaml(child, ["mapping.iterations=4", "device=cpu"])
    assert config.tracking.render.iterations == 9 and config.tracking.render.color_weight == 0.5
    assert config.mapping.iterations == 4 and config.device == "cpu"
    written = config.write(tmp_path / "resolved.yaml")
    assert SystemConfig.from_yaml(written).to_dict() == config.to_dict()


def test_a_config_built_in_python_is_checked_and_copied_by_the_system():
    """A SystemConfig built or changed in Python once reached the System unchecked and
    shared: a bad value failed deep in a run, a typo was dropped, and changing the caller's
    object afterwards changed the running system."""
    from glc_slam import System

    config = SystemConfig()
    config.device = "cpu"
    config.tracking.render.iterations = 0
    with pytest.raises(ValueError, match="tracking.render.iterations must be >= 1"):
        System(config)
    config.tracking.render.iterations = 5
    config.tracking.iteratons = 9  # a typo Python lets through
    with pytest.raises(ValueError, match="unknown config key 'tracking.iteratons'"):
        System(config)
    del config.tracking.iteratons
    with pytest.raises(TypeError, match="config must be a SystemConfig"):
        System(["tracking.render.iterations=5"])

    system = System(config)
    assert system.config == config and system.config is not config
    config.keyframes.overlap_threshold = 0.01
    config.tracking.render.iterations = 1
    assert system.config.keyframes.overlap_threshold == SystemConfig().keyframes.overlap_threshold
    assert system.config.tracking.render.iterations == 5
    assert system.tracker.refiner.config.iterations == 5  # the Gauss-Newton tracker's


def test_a_spilled_submap_reads_back_exactly_on_first_access(tmp_path):
    from glc_slam.slam.gaussians import Keyframe

    submap = Submap(3, 0, torch.device("cpu"))
    gen = torch.Generator().manual_seed(0)
    new = {k: torch.randn(50, w, generator=gen) for k, w in WIDTHS.items()}
    submap.append(new, keyframe_id=7)
    rgb, depth = torch.rand(4, 5, 3, generator=gen), torch.rand(4, 5, generator=gen)
    keyframe = Keyframe(7, 12, np.eye(4), rgb.clone(), depth.clone(), np.eye(3))
    submap.keyframes.append(keyframe)
    before = {k: v.clone() for k, v in submap.tensors.items()}

    submap.spill(tmp_path / "submap_003.pt")
    assert not submap.loaded and submap.count == 50  # the count needs no read
    assert keyframe._rgb is None and keyframe._depth is None  # memory freed
    assert torch.equal(keyframe.depth, depth)  # first access reads the file back
    assert submap.loaded and torch.equal(keyframe.rgb, rgb)
    for k, v in before.items():
        assert torch.equal(submap.tensors[k], v), k
    assert torch.equal(submap.keyframe_ids, torch.full((50,), 7))
    submap.spill(tmp_path / "submap_003.pt")  # and again, after use
    assert torch.equal(submap.render_args()["means"], before["means"])


def test_overrides_read_exponent_numbers_as_numbers():
    """YAML 1.1 reads 1e-4 (no dot) as a string; an override means the number."""
    config = SystemConfig().with_overrides(
        ["mapping.lr_means=1e-4", "tracking.gauss_newton.converged_step=5E-6"]
    )
    assert config.mapping.lr_means == 1e-4
    assert config.tracking.gauss_newton.converged_step == 5e-6
    path_like = SystemConfig().with_overrides(["data.kind=folder", "data.path=1e-4x"])
    assert path_like.data.path == "1e-4x"


def test_a_data_path_with_the_synthetic_kind_is_refused_not_ignored():
    """`glc-slam run --data DIR` with the default (synthetic) config ran the built-in scene
    and never read DIR."""
    with pytest.raises(ValueError, match="data.path is '/data/seq' but data.kind is 'synthetic'"):
        SystemConfig().with_overrides(["data.path=/data/seq"])
    assert SystemConfig().with_overrides(["data.kind=auto", "data.path=/data/seq"]).data.kind


def test_a_submap_takes_new_parameters_only_of_its_own_shape():
    submap = Submap(0, 0, torch.device("cpu"))
    n = 5
    submap.append(
        {
            "means": torch.zeros(n, 3),
            "quats_wxyz": torch.tensor([[1.0, 0, 0, 0]]).repeat(n, 1),
            "log_scales": torch.full((n, 3), -4.0),
            "opacity_logits": torch.zeros(n, 1),
            "colors": torch.full((n, 3), 0.5),
        },
        keyframe_id=0,
    )
    moved = torch.arange(3 * n, dtype=torch.float64).reshape(n, 3).requires_grad_()
    submap.set_parameters({"means": moved})
    assert submap.tensors["means"].dtype == torch.float32
    assert not submap.tensors["means"].requires_grad
    assert torch.equal(submap.tensors["means"], moved.detach().float())
    assert torch.equal(submap.tensors["colors"], torch.full((n, 3), 0.5))  # untouched
    with pytest.raises(ValueError, match=r"means must be \(5, 3\)"):
        submap.set_parameters({"means": torch.zeros(4, 3)})
    with pytest.raises(KeyError, match="unknown parameter"):
        submap.set_parameters({"normals": torch.zeros(n, 3)})


def test_near_view_keeps_every_point_within_the_margin_of_the_frustum():
    from glc_slam.slam.mapping import near_view

    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    rng = np.random.default_rng(0)
    points = rng.uniform(-4, 4, size=(20000, 3))
    kept = near_view(torch.from_numpy(points), np.eye(4), K, 64, 48, 3.0, 0.1).numpy()
    # The frustum sampled densely: pixels (and a pixel beyond each border) at depths 0..3 m.
    u, v, z = np.meshgrid(np.linspace(-1, 64, 67), np.linspace(-1, 48, 51), np.linspace(0, 3, 61))
    frustum = np.stack([(u - 31.5) / 50 * z, (v - 23.5) / 50 * z, z], -1).reshape(-1, 3)
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(frustum).query(points)
    assert kept[distance <= 0.1].all()  # nothing within the margin is dropped
    assert not kept[distance > 0.3].any()  # and the far ones are (the sampling is ~5 cm)
    assert 0.02 < kept.mean() < 0.5


def test_seeding_near_the_view_adds_what_seeding_against_the_whole_submap_adds(monkeypatch):
    """The KD-trees over the Gaussians near the view give the same Gaussians as over all."""
    from glc_slam.slam import mapping

    config = SystemConfig().seeding
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    rng = np.random.default_rng(1)
    depth = torch.from_numpy(rng.uniform(1.0, 3.0, size=(48, 64)).astype(np.float32))
    rgb = torch.rand(48, 64, 3, generator=torch.Generator().manual_seed(0))
    turned = np.eye(4)
    turned[:3, :3] = Rotation.from_euler("y", 40, degrees=True).as_matrix()

    def seeded():
        submap = Submap(0, 0, torch.device("cpu"))
        gen = torch.Generator().manual_seed(0)
        for kf, world_from_cam in enumerate((np.eye(4), turned, np.eye(4))):
            seed_gaussians(submap, rgb, depth, K, world_from_cam, None, config, 500, kf, gen)
        return submap.tensors

    shares = []

    def recorded(means, *args):
        kept = near_view(means, *args)
        shares.append(float(kept.float().mean()) if len(means) else 1.0)
        return kept

    near_view = mapping.near_view
    monkeypatch.setattr(mapping, "near_view", recorded)
    restricted = seeded()
    assert min(shares) < 0.9  # the turned view's Gaussians are partly out of the first view
    monkeypatch.setattr(
        mapping, "near_view", lambda means, *args: torch.ones(len(means), dtype=torch.bool)
    )
    whole = seeded()
    for name in restricted:
        np.testing.assert_allclose(restricted[name], whole[name], atol=1e-6, err_msg=name)


def test_process_from_a_second_thread_while_one_runs_is_refused(monkeypatch):
    import threading

    from glc_slam.datasets import Synthetic
    from glc_slam.slam.system import System

    system = System({"device": "cpu", "loop": {"enabled": False}})
    frames = Synthetic(width=32, height=24, num_frames=3)
    entered, release = threading.Event(), threading.Event()
    real = system._process

    def slow(frame):
        entered.set()
        release.wait(10)
        return real(frame)

    monkeypatch.setattr(system, "_process", slow)
    worker = threading.Thread(target=system.process, args=(frames[0],))
    worker.start()
    assert entered.wait(10)
    with pytest.raises(RuntimeError, match="another call is running"):
        system.process(frames[1])
    release.set()
    worker.join()
    monkeypatch.setattr(system, "_process", real)
    assert system.process(frames[1]).index == 1  # one at a time works: frame 0 was kept


def test_a_frame_of_another_camera_mid_run_is_refused():
    import dataclasses

    from glc_slam.datasets import Synthetic
    from glc_slam.slam.system import System

    system = System({"device": "cpu", "loop": {"enabled": False}})
    frames = Synthetic(width=32, height=24, num_frames=4)
    system.process(frames[0])
    system.process(frames[1])
    other = dataclasses.replace(frames[2].intrinsics, fx=frames[2].intrinsics.fx * 1.2)
    result = system.process(dataclasses.replace(frames[2], intrinsics=other))
    assert result.index == -1 and "intrinsics fx fy cx cy" in result.skipped
    assert "the sequence's are" in result.skipped
    assert system.process(frames[3]).index == 2  # the sequence's camera again: tracked
