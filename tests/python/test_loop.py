"""Loop closure pieces: descriptors on real frames, map adjustment, the geometry check."""

import logging

import numpy as np
import pytest
import torch

from conftest import SEVEN
from glc_slam import datasets
from glc_slam.ops.se3 import relative_motion, rigid_from_quat_xyzw
from glc_slam.slam.feature_registration import FeatureRegistration
from glc_slam.slam.gaussians import Submap
from glc_slam.slam.loop.adjustment import adjust_submap
from glc_slam.slam.loop.descriptors import KeyframeDatabase, NetVLAD, PlaceRecognizer


def test_descriptor_prefers_the_neighbouring_frame_on_real_data():
    if not SEVEN.exists():
        pytest.skip(f"{SEVEN} not present")
    seq = datasets.open(SEVEN, stride=2)  # 25 frames, 2 frames apart
    recognizer = PlaceRecognizer(clusters=8)
    recognizer.fit([seq[i].rgb for i in range(0, 25, 4)])
    descriptors = torch.stack([recognizer.describe(f.rgb) for f in seq])
    assert torch.allclose(descriptors.norm(dim=1), torch.ones(len(seq)), atol=1e-5)
    similarity = descriptors @ descriptors.T
    wins = sum(bool(similarity[i, i + 1] > similarity[i, (i + 12) % 25]) for i in range(24))
    assert wins >= 21  # a frame resembles its neighbour more than one 24 frames away


def test_fitting_from_feature_maps_gives_the_descriptors_of_fitting_from_images():
    # The loop closer computes each keyframe's feature map once, as it arrives, and fits the
    # centres on those maps: the descriptors must be those of the image path.
    frames = list(datasets.Synthetic(width=96, height=72, num_frames=30, max_frames=6))
    by_images, by_features = PlaceRecognizer(clusters=4), PlaceRecognizer(clusters=4)
    by_images.fit([f.rgb for f in frames[:5]], seed=3)
    maps = [by_features.features(f.rgb) for f in frames]
    by_features.fit_features(maps[:5], seed=3)
    assert torch.equal(by_images.vlad.centres, by_features.vlad.centres)
    for frame, feature_map in zip(frames, maps, strict=True):
        assert torch.allclose(
            by_images.describe(frame.rgb), by_features.describe_features(feature_map)
        )
    with pytest.raises(RuntimeError, match="fit"):
        PlaceRecognizer(clusters=4).describe_features(maps[0])


def test_a_checkpointed_recognizer_keeps_its_centres_and_rebuilds_its_backbone():
    """In a checkpoint (glc_slam.io.plain_state) the recognizer is its fitted centres; the
    backbone comes from the package again: the same descriptors after the round trip."""
    from glc_slam.app.checkpoint import checkpoint_classes
    from glc_slam.io.plain_state import PlainDecoder, PlainEncoder

    frames = list(datasets.Synthetic(width=96, height=72, num_frames=30, max_frames=6))
    recognizer = PlaceRecognizer(clusters=4)
    recognizer.fit([f.rgb for f in frames[:5]], seed=3)
    encoded = PlainEncoder(checkpoint_classes()).encode(recognizer)
    stored = dict((key, value) for key, value in encoded["state"]["items"])
    assert set(stored) == {"device", "input_width", "centres", "initialised"}
    resumed = PlainDecoder(checkpoint_classes()).decode(encoded)
    assert resumed.backbone is not recognizer.backbone and resumed.vlad.initialised
    assert torch.equal(resumed.describe(frames[5].rgb), recognizer.describe(frames[5].rgb))


def test_netvlad_layer_shapes_and_normalisation():
    layer = NetVLAD(clusters=4, dim=8)
    layer.init_centres(torch.nn.functional.normalize(torch.randn(100, 8), dim=1))
    out = layer(torch.randn(2, 8, 5, 6))
    assert out.shape == (2, 32) and torch.allclose(out.norm(dim=1), torch.ones(2))
    intra = out.reshape(2, 4, 8).norm(dim=2)
    assert torch.allclose(intra, torch.full((2, 4), 0.5), atol=1e-5)  # 4 unit blocks / 2


def test_database_returns_the_most_similar_keyframe():
    db = KeyframeDatabase()
    basis = torch.eye(4)
    for k in range(4):
        db.add(k, basis[k])
    query = torch.nn.functional.normalize(torch.tensor([0.1, 0.9, 0.4, 0.0]), dim=0)
    assert db.best(query)[0] == 1
    assert db.best(query, exclude=[1])[0] == 2


def test_map_adjustment_moves_each_gaussian_by_its_keyframe_correction():
    rng = np.random.default_rng(0)
    submap = Submap(0, 0, torch.device("cpu"))
    for keyframe in range(3):
        n = 10
        submap.append(
            dict(
                means=torch.randn(n, 3),
                quats_wxyz=torch.nn.functional.normalize(torch.randn(n, 4), dim=1),
                log_scales=torch.zeros(n, 3),
                opacity_logits=torch.zeros(n, 1),
                colors=torch.rand(n, 3),
            ),
            keyframe,
        )
    before_means = submap.tensors["means"].clone()
    before_quats = submap.tensors["quats_wxyz"].clone()
    corrections = {
        0: rigid_from_quat_xyzw(rng.normal(size=4) / 2, rng.normal(size=3)),
        2: np.eye(4),
    }
    corrections[0][:3, :3] = rigid_from_quat_xyzw(np.array([0.1, 0.2, 0.3, 0.9]), [0, 0, 0])[:3, :3]
    moved = adjust_submap(submap, corrections)
    assert moved == 20
    C = corrections[0]
    expected = before_means[:10].double().numpy() @ C[:3, :3].T + C[:3, 3]
    assert np.allclose(submap.tensors["means"][:10].numpy(), expected, atol=1e-5)
    assert torch.equal(submap.tensors["means"][10:], before_means[10:])  # keyframe 1: untouched
    # Rotations: R(q') = C_R R(q).
    from glc_slam.ops.reference.renderer import quat_wxyz_to_rotation

    R_new = quat_wxyz_to_rotation(
        torch.nn.functional.normalize(submap.tensors["quats_wxyz"][:10], dim=1)
    ).double()
    R_old = quat_wxyz_to_rotation(torch.nn.functional.normalize(before_quats[:10], dim=1)).double()
    assert torch.allclose(R_new, torch.as_tensor(C[:3, :3]) @ R_old, atol=1e-5)


def _short_run(frames=14, extra=(), seed=0):
    from glc_slam.app.run import default_config_path
    from glc_slam.config import SystemConfig
    from glc_slam.slam.system import System

    config = SystemConfig.from_yaml(
        default_config_path(),
        [
            "loop.enabled=true",
            "loop.fit_keyframes=2",
            "tracking.render.iterations=10",
            "mapping.iterations=3",
            "mapping.first_iterations=10",
            *extra,
        ],
    )
    system = System(config)
    sequence = datasets.Synthetic(seed=seed, width=96, height=72, num_frames=60, max_frames=frames)
    for frame in sequence:
        system.process(frame)
    return system


def test_false_loop_candidate_is_rejected_and_forced_false_edge_is_downweighted():
    system = _short_run()
    closer = system.loop_closer
    first, last = system.keyframes[0], system.keyframes[max(system.keyframes)]
    # The last keyframe looks ~80 degrees away from the first: not the same place.
    verdict = closer.verify(system.map, last, first.id, similarity=0.9, kind="local")
    assert not verdict.loop.accepted and verdict.edge is None
    # No features in common and the dense aligner lost from both starts: refused at the first
    # check, registration.
    assert (
        verdict.loop.reason == "registration failed (too few PnP inliers: 0; dense alignment lost)"
    )
    # Force a grossly wrong loop edge (2 m off) into the graph as a robust edge: the Cauchy
    # loss keeps the keyframe poses where the sequential edges put them.
    before = closer.graph.poses()
    wrong = np.linalg.inv(first.world_from_cam) @ last.world_from_cam
    wrong[:3, 3] += [2.0, 0.0, -1.0]
    info = np.diag([2500.0] * 3 + [3000.0] * 3)
    closer.graph.add_edge(first.id, last.id, wrong, info, robust=True)
    closer.graph.optimize(robust_loss="cauchy", robust_scale=1.0)
    after = closer.graph.poses()
    shift = max(np.linalg.norm(after[k][:3, 3] - before[k][:3, 3]) for k in before)
    assert shift < 0.05


def test_official_netvlad_checkpoint_loader(tmp_path):
    """A checkpoint in the public PyTorch port's layout, written here with random weights
    (the real one cannot be downloaded): every tensor lands where it belongs and the model
    produces unit descriptors."""
    from glc_slam.slam.loop.netvlad_vgg16 import OfficialNetVLAD, OfficialRecognizer, vgg16_encoder

    gen = torch.Generator().manual_seed(0)
    encoder = vgg16_encoder()
    state = {
        f"encoder.{k}": torch.randn(v.shape, generator=gen) * 0.05
        for k, v in encoder.state_dict().items()
    }
    state["pool.conv.weight"] = torch.randn(8, 512, 1, 1, generator=gen)
    state["pool.centroids"] = torch.randn(8, 512, generator=gen)
    path = tmp_path / "netvlad.pth.tar"
    torch.save({"epoch": 1, "state_dict": state}, path)
    model = OfficialNetVLAD.from_checkpoint(path)
    assert torch.equal(model.encoder[28].weight, state["encoder.28.weight"])  # conv5_3
    assert torch.equal(model.centroids, state["pool.centroids"])
    recognizer = OfficialRecognizer(path, input_width=64)
    d = recognizer.describe(np.random.default_rng(0).random((48, 64, 3)).astype(np.float32))
    assert d.shape == (8 * 512,) and torch.isclose(d.norm(), torch.tensor(1.0))
    # In a run's checkpoint the recognizer is its weights file's path (plain data), read
    # again on resume: the same descriptors.
    from glc_slam.app.checkpoint import checkpoint_classes
    from glc_slam.io.plain_state import PlainDecoder, PlainEncoder

    encoded = PlainEncoder(checkpoint_classes()).encode(recognizer)
    assert encoded["state"]["items"][0] == ["checkpoint", {"~": "path", "value": str(path)}]
    resumed = PlainDecoder(checkpoint_classes()).decode(encoded)
    image = np.random.default_rng(1).random((48, 64, 3)).astype(np.float32)
    assert torch.equal(resumed.describe(image), recognizer.describe(image))

    # Damaged files name themselves and the tensor: were a state_dict error naming no file.
    for name, match in [
        (
            "pool.conv.weight",
            r"pool.conv.weight must be a tensor of shape \(8, 512, 1, 1\), got none",
        ),
        ("encoder.28.weight", r"not a NetVLAD VGG16 checkpoint \(.*Missing key.*28.weight"),
    ]:
        damaged = tmp_path / f"without_{name}.pth.tar"
        torch.save({"state_dict": {k: v for k, v in state.items() if k != name}}, damaged)
        with pytest.raises(ValueError, match=rf"without_{name}.pth.tar: {match}"):
            OfficialNetVLAD.from_checkpoint(damaged)
    misshapen = tmp_path / "misshapen.pth.tar"
    torch.save({**state, "pool.conv.weight": torch.zeros(8, 256, 1, 1)}, misshapen)
    with pytest.raises(
        ValueError, match=r"misshapen.pth.tar: pool.conv.weight must be .* got \(8, 256"
    ):
        OfficialNetVLAD.from_checkpoint(misshapen)
    torch.save({"state_dict": {"foo": torch.zeros(1)}}, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="not a NetVLAD checkpoint"):
        OfficialNetVLAD.from_checkpoint(tmp_path / "bad.pth")


class _Payload:
    """Unpickling this runs code (writes a marker file): what a crafted checkpoint does."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


def test_netvlad_checkpoint_never_runs_code(tmp_path):
    from glc_slam.slam.loop.netvlad_vgg16 import OfficialNetVLAD

    marker = tmp_path / "ran.txt"
    path = tmp_path / "evil.pth.tar"
    torch.save({"state_dict": {"pool.centroids": torch.zeros(2, 512)}, "x": _Payload(marker)}, path)
    with pytest.raises(ValueError, match="evil.pth.tar"):
        OfficialNetVLAD.from_checkpoint(path)
    assert not marker.exists()
    truncated = tmp_path / "truncated.pth.tar"
    truncated.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="truncated.pth.tar"):
        OfficialNetVLAD.from_checkpoint(truncated)


def test_netvlad_checkpoint_with_numpy_scalars_loads(tmp_path):
    """The public port stores its best score as a numpy scalar next to the state_dict."""
    from glc_slam.slam.loop.netvlad_vgg16 import OfficialNetVLAD, vgg16_encoder

    state = {f"encoder.{k}": v for k, v in vgg16_encoder().state_dict().items()}
    state["pool.conv.weight"] = torch.zeros(4, 512, 1, 1)
    state["pool.centroids"] = torch.ones(4, 512)
    path = tmp_path / "netvlad.pth.tar"
    torch.save({"epoch": 3, "best_score": np.float64(0.87), "state_dict": state}, path)
    model = OfficialNetVLAD.from_checkpoint(path)
    assert torch.equal(model.centroids, state["pool.centroids"])


def test_a_pair_without_enough_features_is_registered_densely_and_correctly(monkeypatch):
    """PnP made to fail (what low texture or small images do): the dense aligner registers two
    keyframes that do see the same place, and the loop edge agrees with the ground truth."""
    import glc_slam.slam.loop.closer as closer_module

    system = _short_run()
    closer = system.loop_closer
    ids = sorted(system.keyframes)
    query, match = system.keyframes[ids[-1]], system.keyframes[ids[-2]]
    monkeypatch.setattr(
        closer_module,
        "register_features",
        lambda *args, **kw: FeatureRegistration(None, 3, 20),
    )
    verdict = closer.verify(system.map, query, match.id, similarity=0.9, kind="local")
    loop = verdict.loop
    assert loop.accepted, loop.reason
    assert loop.registration in ("query_pose", "match_pose") and loop.inliers == 3
    sequence = datasets.Synthetic(width=96, height=72, num_frames=60, max_frames=14)
    truth = sequence.ground_truth()
    match_from_query = verdict.edge.match_from_query
    true = np.linalg.inv(truth[match.frame_index]) @ truth[query.frame_index]
    assert np.linalg.norm(match_from_query[:3, 3] - true[:3, 3]) < 0.03


def test_a_correction_beyond_plausible_drift_is_refused():
    from glc_slam.slam.loop.closer import implausible_correction

    system = _short_run()
    closer = system.loop_closer
    ids = sorted(system.keyframes)
    query, match = system.keyframes[ids[-1]], system.keyframes[ids[0]]
    near = query.world_from_cam.copy()
    near[:3, 3] += [0.01, 0.0, 0.0]
    keyframes = system.map.keyframes
    assert implausible_correction(closer.config, keyframes, query, match, near) == ""
    far = query.world_from_cam.copy()
    far[:3, 3] += [1.5, 0.0, 0.0]  # 1.5 m after well under a metre of path: not drift
    reason = implausible_correction(closer.config, keyframes, query, match, far)
    assert reason.startswith("correction 150.0 cm") and "plausible over" in reason


def test_an_inconsistent_loop_edge_is_switched_off_and_the_graph_re_solved():
    from glc_slam.slam.loop.closer import Loop

    system = _short_run()
    closer = system.loop_closer
    ids = sorted(system.keyframes)
    first, last = system.keyframes[ids[0]], system.keyframes[ids[-1]]
    before = {k: kf.world_from_cam.copy() for k, kf in system.keyframes.items()}
    wrong = np.linalg.inv(first.world_from_cam) @ last.world_from_cam
    wrong[:3, 3] += [0.5, 0.0, -0.3]  # 58 cm off what odometry says
    closer.graph.add_edge(first.id, last.id, wrong, np.diag([2500.0] * 3 + [3000.0] * 3), True)
    loop = Loop(last.id, first.id, last.frame_index, first.frame_index, "global", 0.9, 0.5, 40,
                0.0, True)  # fmt: skip
    closer.loops.append(loop)
    system.apply_correction(closer.optimise_graph(system.map))
    assert not loop.accepted and loop.reason.startswith("switched off: chi-square")
    loop_edges = [(i, j) for i, j, _, _, robust in closer.graph.edges() if robust]
    assert (first.id, last.id) not in loop_edges
    shift = max(
        np.linalg.norm(system.keyframes[k].world_from_cam[:3, 3] - before[k][:3, 3]) for k in before
    )
    assert shift < 0.01  # without the bad edge the odometry chain is left as it was


def test_a_failed_pose_graph_solve_moves_nothing(monkeypatch, caplog):
    """A solver FAILURE (or a pose that is not finite) was applied as a correction like any
    other: the map would have been moved by a solution that is not one."""
    system = _short_run()
    closer = system.loop_closer
    before = {k: kf.world_from_cam.copy() for k, kf in system.keyframes.items()}
    graph_before = closer.graph.poses()
    solve = closer.graph.optimize

    def failing(**options):
        summary = solve(**options)
        summary.termination, summary.report = "FAILURE", "numerical failure (test)"
        return summary

    monkeypatch.setattr(closer.graph, "optimize", failing)
    with caplog.at_level(logging.WARNING, logger="glc_slam"):
        assert closer.optimise_graph(system.map) is None
    assert "loop closure not applied: the pose-graph solver failed" in caplog.text
    for k, pose in closer.graph.poses().items():
        assert np.allclose(pose, graph_before[k], atol=1e-9)
    for k, kf in system.keyframes.items():
        assert np.array_equal(kf.world_from_cam, before[k])


def test_the_final_search_queries_the_newest_keyframes_against_the_older_submaps(monkeypatch):
    """Which keyframes the search at the end queries, and against which: the newest
    final_search_keyframes keyframes but a submap's first (searched when the submap began),
    newest first, each against the submaps older than its own minus the recent ones and not
    against the keyframes within temporal_gap of it; it stops
    after final_max_loops accepted loops. Place recognition is replaced by a stub that always
    offers the oldest keyframe."""
    from glc_slam.slam.loop.closer import Loop, Verdict

    system = _short_run(frames=20, extra=["submaps.translation_threshold=0.3"])
    closer = system.loop_closer
    closer.config.final_search_keyframes = 6
    closer.config.candidates_registered = 1
    submap_of = system.keyframe_submap
    first_of = {s: min(k for k, t in submap_of.items() if t == s) for s in submap_of.values()}
    expected = [k for k in sorted(submap_of, reverse=True)[:6] if first_of[submap_of[k]] != k]
    expected = [
        k
        for k in expected
        if min(submap_of.values()) < submap_of[k] - closer.config.exclude_recent_submaps
    ]
    assert len(expected) >= 2, "the run needs older submaps and submaps of several keyframes"
    excluded, queried = [], []

    def ranked(query, exclude=(), count=3):
        excluded.append(set(exclude))
        return [(min(submap_of), 1.0)]

    def verify(system_, query, match_id, similarity, kind, accept=False):
        queried.append((query.id, match_id, kind))
        return Verdict(Loop(query.id, match_id, query.frame_index, 0, kind, similarity, 0.0,
                            0, 0.0, accept, "stub"))  # fmt: skip

    monkeypatch.setattr(closer.all_db, "ranked", ranked)
    monkeypatch.setattr(closer, "verify", verify)
    found = closer.final_search(system.map).loops
    assert [q for q, _, _ in queried] == expected  # newest first
    assert all(kind == "final" for _, _, kind in queried)
    for (query_id, _, _), exclude in zip(queried, excluded, strict=True):
        newest = submap_of[query_id] - closer.config.exclude_recent_submaps
        gap = closer.config.temporal_gap
        assert exclude == {
            k for k, s in submap_of.items() if s >= newest or abs(query_id - k) <= gap
        }
    assert len(found) == len(queried)

    # Accepted loops: the search stops after final_max_loops of them and closes the graph.
    queried.clear()
    closer.config.final_max_loops = 1
    monkeypatch.setattr(closer, "optimise_graph", lambda slam_map: "closed")
    monkeypatch.setattr(closer, "verify", lambda *a: verify(*a, accept=True))
    search = closer.final_search(system.map)
    assert [q for q, _, _ in queried] == expected[:1] and search.correction == "closed"


def test_lower_ranked_candidates_are_registered_until_one_is_accepted(monkeypatch):
    """candidates_registered: rank 2 is verified when rank 1 is refused, and not when rank 1
    is accepted; the others go on record unregistered, with their rank."""
    from glc_slam.slam.loop.closer import Loop, Verdict

    system = _short_run()
    closer = system.loop_closer
    keyframe = system.keyframes[max(system.keyframes)]
    ids = sorted(system.keyframes)[:3]
    verified = []

    def run(accept_rank):
        verified.clear()

        def verify(slam_map, query, match_id, similarity, kind):
            verified.append(match_id)
            accept = ids.index(match_id) + 1 == accept_rank
            return Verdict(Loop(query.id, match_id, query.frame_index, 0, kind, similarity,
                                0.0, 0, 0.0, accept, ""))  # fmt: skip

        monkeypatch.setattr(closer, "verify", verify)
        monkeypatch.setattr(
            closer.all_db, "ranked", lambda q, exclude=(), count=3: [(k, 0.9) for k in ids]
        )
        return closer._search(system.map, keyframe, closer.all_db, [], 0.5, "global")

    closer.config.candidates_registered = 2
    found = run(accept_rank=1)
    assert verified == ids[:1] and [lp.rank for lp in found] == [1, 2, 3]
    assert [lp.registered for lp in found] == [True, False, False]
    found = run(accept_rank=2)
    assert verified == ids[:2] and [lp.accepted for lp in found] == [False, True, False]
    found = run(accept_rank=0)
    assert verified == ids[:2] and "only the first 2" in found[2].reason


def test_frozen_submaps_the_loop_moved_are_refined_not_only_moved():
    """A correction that moves one frozen submap's keyframes by 3 cm (System.apply_correction,
    what an accepted loop does): that submap's Gaussians move with them and then get a few
    mapping iterations of their own (loop.frozen_refine_iterations); with none they only
    move, rigidly."""
    from glc_slam.slam.slam_map import Correction

    def moved_and_refined(iterations: int):
        system = _short_run(extra=["submaps.translation_threshold=0.1"])
        system.config.loop.frozen_refine_iterations = iterations
        frozen = system.submaps[:-1]
        assert frozen, "the run needs a frozen submap"
        target = frozen[0]
        before = target.render_args()["means"].clone()
        shift = np.eye(4)
        shift[:3, 3] = [0.03, 0.0, 0.0]
        moved = {kf.id for kf in target.keyframes}
        correction = Correction({k: shift if k in moved else np.eye(4) for k in system.keyframes})
        refined = system.apply_correction(correction)
        after = target.render_args()["means"]
        assert target.device.type == "cpu"  # a frozen submap goes back off the device
        offset = (after - before - torch.tensor([0.03, 0.0, 0.0])).abs().max()
        return refined, target.id, float(offset)

    refined, target, offset = moved_and_refined(5)
    assert refined == [target]  # only the submap that moved
    assert offset > 1e-4  # refined beyond the rigid move
    refined, _, offset = moved_and_refined(0)
    assert refined == [] and offset < 1e-6  # moved rigidly, nothing else


def test_a_room_shaped_like_the_mapped_one_but_looking_different_is_refused():
    """Perceptual aliasing: the synthetic room with another seed has the same walls (depth
    alone aligns perfectly) but other textures. Its keyframes, offered as loop candidates of
    the first room's keyframes at the same poses, must all be refused (measured: intensity
    correlation -0.04 to 0.43 there, against 0.96 for the true revisit of the synthetic loop)."""
    from types import SimpleNamespace

    mapped = _short_run(frames=10)
    other = _short_run(frames=10, seed=1)
    closer = mapped.loop_closer
    for k in sorted(other.keyframes)[:4]:
        seen = other.keyframes[k]
        match = min(
            mapped.keyframes.values(),
            key=lambda kf: np.linalg.norm(kf.world_from_cam[:3, 3] - seen.world_from_cam[:3, 3]),
        )
        query = SimpleNamespace(
            id=10_000 + k, rgb=seen.rgb.clone(), depth=seen.depth.clone(), K=seen.K,
            world_from_cam=seen.world_from_cam.copy(), frame_index=seen.frame_index,
        )  # fmt: skip
        verdict = closer.verify(mapped.map, query, match.id, similarity=0.9, kind="local")
        assert not verdict.loop.accepted, (k, verdict.loop)
        assert verdict.loop.reason and verdict.edge is None  # no edge for the pose graph


@pytest.mark.parametrize("mode", ["isotropic", "hessian"])
def test_sequential_edges_take_their_weights_from_the_configured_source(mode):
    """isotropic: the odometry sigmas in every direction; hessian: the keyframe's tracking
    Hessian moved into the edge's frame at the same level (glc_slam.slam.loop.edge_information)."""
    from glc_slam.slam.loop.edge_information import edge_information, isotropic_information

    system = _short_run(frames=8, extra=[f"loop.edge_information={mode}"])
    cfg = system.config.loop
    iso = isotropic_information(cfg.odometry_sigma_m, np.radians(cfg.odometry_sigma_deg))
    edges = system.loop_closer.graph.edges()
    assert len(edges) == len(system.keyframes) - 1 >= 2
    for _, j, _pose, info, _robust in edges:
        hessian = system.keyframes[j].tracking_information
        assert hessian is not None and hessian.shape == (6, 6)
        if mode == "isotropic":
            np.testing.assert_allclose(info, iso)
        else:
            expected = edge_information(
                hessian, cfg.odometry_sigma_m, np.radians(cfg.odometry_sigma_deg)
            )
            np.testing.assert_allclose(info, expected, rtol=1e-6, atol=1e-6 * expected.max())
            assert not np.allclose(info, np.diag(np.diag(info)))  # shaped, not isotropic


def test_the_loop_edge_is_measured_against_the_match_keyframe_where_it_overlaps():
    """The edge joins two keyframe poses, so after the submap registration it is measured
    against the match keyframe's own RGB-D: for two neighbouring keyframes it agrees with the
    ground truth to a centimetre. When the match keyframe's images share nothing with the
    query (here replaced by the view of a camera turned 90 degrees; its submap still holds the
    place) that alignment is not trusted and the edge is the submap registration."""
    system = _short_run()
    closer = system.loop_closer
    ids = sorted(system.keyframes)
    query, match = system.keyframes[ids[-1]], system.keyframes[ids[-2]]
    sequence = datasets.Synthetic(width=96, height=72, num_frames=60, max_frames=14)
    truth = sequence.ground_truth()
    true = np.linalg.inv(truth[match.frame_index]) @ truth[query.frame_index]
    errors = {}
    for turned in (False, True):
        if turned:
            turn = np.eye(4)
            turn[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
            rgb, depth = sequence.render(truth[match.frame_index] @ turn)
            match.rgb = torch.from_numpy(rgb).to(match.rgb.device)
            match.depth = torch.from_numpy(depth).to(match.depth.device)
        verdict = closer.verify(system.map, query, match.id, similarity=0.9, kind="local")
        loop = verdict.loop
        print(loop)
        assert loop.accepted, loop.reason
        match_from_query = verdict.edge.match_from_query
        errors[turned] = (loop, *relative_motion(true, match_from_query))
        print(f"edge vs truth: {100 * errors[turned][1]:.2f} cm / {errors[turned][2]:.2f} deg")
    loop, metres, degrees = errors[False]
    assert loop.edge_measured == "keyframe"
    assert loop.keyframe_inlier_ratio >= system.config.loop.min_keyframe_inlier_ratio
    assert metres < 0.01 and degrees < 0.5
    loop, metres, degrees = errors[True]
    assert loop.edge_measured == "submap"
    assert loop.keyframe_inlier_ratio < system.config.loop.min_keyframe_inlier_ratio
    assert metres < 0.03
