"""Hierarchical loop closure (the paper's section IV-C).

For every keyframe: a NetVLAD descriptor goes into the local database (keyframes of the
active submap) and, for a submap's first keyframe, into the global one. A node and a
sequential edge (its relative pose to the previous keyframe) go into the pose graph, which is
kept across triggers and only grows.

Detection:
- global, when a new submap starts: the most similar keyframe of an older submap (the most
  recent `exclude_recent_submaps` and the keyframes within `temporal_gap` excluded), accepted
  above the dynamic threshold s_global = the minimum similarity between the new global
  keyframe and the keyframes of the submap just finished;
- local, for other keyframes: the most similar keyframe of the active submap that is not a
  temporal neighbour, accepted above s_local.
  The paper searches the global keyframes (one per submap) only; on the synthetic loop the
  revisited view's nearest keyframe was never a submap's first one (the true match ranked
  first among all keyframes, but no global keyframe scored above false ones), so the search
  covers every keyframe of the older submaps; the global database keeps the global ones.
The `candidates_registered` best-ranked candidates above the threshold are verified in rank
order until one is accepted (the true revisit is not always ranked first); the rest of the
ranking goes on record. When the sequence ends, the newest keyframes that had no global
search are searched once more (`final_search`).
Registration: ORB matches (OpenCV) lifted to 3D with the candidate's depth give an absolute
pose by LO-RANSAC + refinement (pycolmap, glc_slam.slam.feature_registration); it is refined
by tracking the keyframe against the candidate's submap (the tracker: Gauss-Newton RGB-D
alignment by default); from there the edge itself is measured by aligning the keyframe to
the candidate keyframe's own RGB-D (the submap, fused over several drifted keyframes, biases
it) where that alignment passes the tracker's checks and explains min_keyframe_inlier_ratio
of the query's depth pixels, else it is the submap registration. With too few PnP inliers
(low texture, small images) the tracker alone registers, started from the keyframe's own
estimate and from the candidate's pose; an alignment the tracker reports as lost registers
nothing. Appearance check: the keyframe's
intensity must correlate with the candidate's submap rendered at the registered pose
(NCC >= min_photometric_ncc: depth alone cannot tell an identically shaped room apart).
Drift check: the correction must be within what odometry can have drifted. Geometry check:
the overlap ratio r_o of the Gaussians the two keyframes observe in the candidate's submap
after registration must exceed min_overlap. Accepted loops become robust edges (Cauchy)
with the information of loop_sigma_* scaled by the number of PnP inliers (a dense-only
registration counts as min_inliers), sequential edges that of odometry_sigma_*; with
edge_information: hessian each is shaped by its Gauss-Newton Hessian (the dense
registration's, the keyframe's tracking) at that level (glc_slam.slam.loop.edge_information). The
graph is optimised (Ceres LM), every keyframe takes its optimised pose, and every submap's
Gaussians follow their keyframes (Eq. 15); non-keyframe poses follow through their reference
keyframes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import torch

from glc_slam.ops.align import Alignment, View, align, pyramid
from glc_slam.ops.posegraph import PoseGraph
from glc_slam.ops.se3 import relative_motion
from glc_slam.slam.feature_registration import register_features
from glc_slam.slam.gauss_newton_tracker import align_settings, alignment_failure
from glc_slam.slam.keyframes import observed_gaussians, overlap_ratio
from glc_slam.slam.loop.descriptors import KeyframeDatabase, PlaceRecognizer
from glc_slam.slam.loop.edge_information import edge_information
from glc_slam.slam.slam_map import Correction
from glc_slam.slam.tracking import Motion, make_tracker, render_view

log = logging.getLogger("glc_slam")


@dataclass
class Loop:
    query_keyframe: int
    match_keyframe: int
    query_frame: int
    match_frame: int
    kind: str  # "global", "local" or "final" (the search when the sequence ends)
    similarity: float
    overlap: float
    inliers: int
    residual: float  # the registration's final tracking loss
    accepted: bool
    reason: str = ""
    # how the registration started: "pnp" (feature PnP), or where the dense aligner started
    # when PnP had too few inliers: "query_pose" (the query's own estimate), "match_pose"
    registration: str = ""
    # For accepted loops, after the pose graph was optimised: how far the query keyframe moved
    # (the correction applied) and the loop edge's chi-square e^T information e.
    # Normalised cross-correlation of the query's intensity with the match's submap rendered
    # at the registered pose (covered pixels with depth): does the place look the same?
    photometric_ncc: float = float("nan")
    rank: int = 1  # place recognition's rank of the match
    registered: bool = True  # False: on record only (see LoopCloser._search)
    # The loop edge's alignment against the match keyframe's own RGB-D: the share of the
    # query's depth pixels it explains, and what the edge was measured against: "keyframe"
    # (that alignment, when it explains min_keyframe_inlier_ratio or more) or "submap".
    keyframe_inlier_ratio: float = float("nan")
    edge_measured: str = ""
    correction_cm: float = float("nan")
    correction_deg: float = float("nan")
    edge_chi2: float = float("nan")


@dataclass
class LoopSearch:
    """One search's loop candidates (accepted or not) and, when one was accepted, the
    correction the optimised pose graph asks of the map (None otherwise)."""

    loops: list
    correction: Correction | None = None


@dataclass
class LoopEdge:
    """An accepted loop's pose-graph edge: the match keyframe to the query keyframe."""

    match_id: int
    query_id: int
    match_from_query: np.ndarray  # (4, 4)
    information: np.ndarray  # (6, 6)


@dataclass
class Verdict:
    """A candidate's verification: its record, and its edge when it was accepted."""

    loop: Loop
    edge: LoopEdge | None = None


@dataclass
class _Pending:
    keyframes: list = field(default_factory=list)


class LoopCloser:
    """Loop detection and pose-graph optimisation beside the map (module docstring): its own
    state is the place-recognition databases, the pose graph and the loop record. It reads
    the SlamMap (keyframes, submaps) and never writes it: an accepted loop comes back as a
    LoopSearch whose Correction the System applies."""

    def __init__(self, config, tracking_config, observed_weight: float, device: torch.device):
        self.config, self.observed_weight, self.device = config, observed_weight, device
        self.tracker = make_tracker(tracking_config)
        # The edge measurement aligns with the Gauss-Newton settings whatever the tracker.
        self.align_config = tracking_config.gauss_newton
        # Loaded here, with the System, not at the first keyframe: a model read from disk is
        # start-up, not a stall in the middle of the stream (and a bad checkpoint fails early).
        self.recognizer = self._load_recognizer()
        self.global_db, self.local_db = KeyframeDatabase(), KeyframeDatabase()
        self.all_db = KeyframeDatabase()
        self.descriptors: dict[int, torch.Tensor] = {}
        self.graph = PoseGraph()
        self.pending = _Pending()
        self.loops: list[Loop] = []
        self.previous_keyframe: int | None = None

    # --- descriptors ---
    def _load_recognizer(self):
        cfg = self.config
        if cfg.netvlad_checkpoint:
            from glc_slam.slam.loop.netvlad_vgg16 import OfficialRecognizer

            return OfficialRecognizer(cfg.netvlad_checkpoint, self.device)
        return PlaceRecognizer(cfg.clusters, self.device)

    def _describe_pending(self) -> None:
        cfg = self.config
        pending = self.pending.keyframes  # [keyframe, is_global, feature map or None]
        if not self.recognizer.vlad.initialised:
            # Until the centres are fitted, each keyframe goes through the network once, when
            # it arrives; the fit and the first descriptors reuse those feature maps, so the
            # keyframe that completes the fit does not pay for all of them at once.
            for entry in pending:
                if entry[2] is None:
                    entry[2] = self.recognizer.features(entry[0].rgb)
            if len(pending) < cfg.fit_keyframes:
                return
            self.recognizer.fit_features([features for _, _, features in pending], seed=cfg.seed)
        for kf, is_global, features in pending:
            # One host copy, shared by the databases, in float16: 40 KB instead of 80 per
            # keyframe (the only per-keyframe memory a long run keeps); similarities are
            # computed in float32 (error ~1e-5 on unit vectors of this size).
            if features is None:
                d = self.recognizer.describe(kf.rgb)
            else:
                d = self.recognizer.describe_features(features)
            d = d.detach().cpu().half()
            self.descriptors[kf.id] = d
            self.all_db.add(kf.id, d)
            if is_global:
                self.global_db.add(kf.id, d)
        pending.clear()

    # --- pose graph ---
    def _add_to_graph(self, keyframe, keyframes: dict) -> None:
        """The keyframe's node and its odometry edge from the previous keyframe (keyframes:
        the map's, id -> Keyframe)."""
        self.graph.add_node(keyframe.id, keyframe.world_from_cam)
        if self.previous_keyframe is not None:
            previous = keyframes[self.previous_keyframe]
            relative = np.linalg.inv(previous.world_from_cam) @ keyframe.world_from_cam
            info = edge_information(
                self._hessian(keyframe.tracking_information),
                self.config.odometry_sigma_m,
                np.radians(self.config.odometry_sigma_deg),
            )
            self.graph.add_edge(previous.id, keyframe.id, relative, info)
        self.previous_keyframe = keyframe.id

    def _hessian(self, information):
        """An alignment's Hessian where edges take their shape from it, else None."""
        return information if self.config.edge_information == "hessian" else None

    # --- the per-keyframe entry point ---
    def add_keyframe(self, slam_map, keyframe, new_submap: bool) -> LoopSearch:
        """The keyframe just added to the map (`slam_map`: the SlamMap, read only) into the
        pose graph and the databases, and its loop search; an accepted loop closes the graph
        and the result carries the correction for the caller to apply."""
        self._add_to_graph(keyframe, slam_map.keyframes)
        self.pending.keyframes.append([keyframe, new_submap, None])
        self._describe_pending()
        if keyframe.id not in self.descriptors:
            return LoopSearch([])
        query = self.descriptors[keyframe.id]
        submap_of = slam_map.keyframe_submap
        active = submap_of[keyframe.id]
        found = []
        if new_submap and active >= 1 + self.config.exclude_recent_submaps:
            finished = [
                k for k, s in submap_of.items() if s == active - 1 and k in self.descriptors
            ]
            threshold = min(
                (float(query.float() @ self.descriptors[k].float()) for k in finished),
                default=1.0,
            )
            newest = active - self.config.exclude_recent_submaps
            recent = self._too_recent(submap_of, keyframe.id, newest)
            found += self._search(slam_map, keyframe, self.all_db, recent, threshold, "global")
        elif not new_submap:
            neighbours = [
                k for k in self.local_db.ids if abs(k - keyframe.id) <= self.config.temporal_gap
            ]
            found += self._search(
                slam_map, keyframe, self.local_db, neighbours, self.config.s_local, "local"
            )
        if new_submap:
            self.local_db = KeyframeDatabase()
        self.local_db.add(keyframe.id, query)
        accepted = [loop for loop in found if loop.accepted]
        for loop in accepted:
            log.info(
                "loop accepted: frame %d -> %d (%s, %s registration, NCC %.2f)",
                loop.query_frame,
                loop.match_frame,
                loop.kind,
                loop.registration,
                loop.photometric_ncc,
            )
        self.loops.extend(found)
        return LoopSearch(found, self.optimise_graph(slam_map) if accepted else None)

    def final_search(self, slam_map) -> LoopSearch:
        """When the sequence ends: the newest `final_search_keyframes` keyframes that had no
        global search (a submap's first had it when the submap began), newest first, against
        the submaps older than their own minus the recent ones, as the global search does it,
        so that a revisit at the very end is found although no new submap follows. Threshold:
        the query must be more similar to the match than to the least similar keyframe of its
        own submap (of the one before when it is its submap's only keyframe). Up to
        `final_max_loops` loops are accepted (several edges pin the end of the trajectory
        better than one); the graph is closed once."""
        cfg = self.config
        self._describe_pending()
        submap_of = slam_map.keyframe_submap
        if not submap_of or cfg.final_search_keyframes == 0:
            return LoopSearch([])
        first_of_submap = {}
        for k, s in sorted(submap_of.items()):
            first_of_submap.setdefault(s, k)
        newest_first = sorted((k for k in submap_of if k in self.descriptors), reverse=True)
        queries = newest_first[: cfg.final_search_keyframes]
        queries = [k for k in queries if first_of_submap[submap_of[k]] != k]
        found, accepted = [], 0
        for query_id in queries:
            own_submap = submap_of[query_id]
            newest = own_submap - cfg.exclude_recent_submaps
            if not any(submap_of[k] < newest for k in self.all_db.ids):
                continue
            threshold = self._own_submap_threshold(submap_of, query_id)
            if threshold is None:
                continue
            recent = self._too_recent(submap_of, query_id, newest)
            keyframe = slam_map.keyframes[query_id]
            found += self._search(slam_map, keyframe, self.all_db, recent, threshold, "final")
            accepted = sum(loop.accepted for loop in found)
            if accepted >= cfg.final_max_loops:
                break
        self.loops.extend(found)
        return LoopSearch(found, self.optimise_graph(slam_map) if accepted else None)

    def _too_recent(self, submap_of, query_id: int, newest_submap: int) -> list[int]:
        """Keyframes a global search leaves out: those of submap newest_submap and later, and
        those within temporal_gap keyframes of the query (with fast motion submaps are short,
        and a "loop" to a keyframe a few steps back only repeats the odometry, with the
        registration's error added)."""
        gap = self.config.temporal_gap
        return [
            k for k in self.all_db.ids if submap_of[k] >= newest_submap or abs(query_id - k) <= gap
        ]

    def _own_submap_threshold(self, submap_of, query_id: int) -> float | None:
        """The least similarity between the query and the other keyframes of its submap (of the
        previous submap when it has no other); None when there is none to compare with."""
        query = self.descriptors[query_id].float()
        for submap in (submap_of[query_id], submap_of[query_id] - 1):
            others = [
                k
                for k, s in submap_of.items()
                if s == submap and k != query_id and k in self.descriptors
            ]
            if others:
                return min(float(query @ self.descriptors[k].float()) for k in others)
        return None

    def _search(self, slam_map, keyframe, database, exclude, threshold: float, kind: str):
        """The keyframe's `candidates_registered` most similar candidates in `database`
        (outside `exclude`) that reach `threshold` are verified, best first, until one is
        accepted (its edge goes into the pose graph); the rest of the `candidates_recorded`
        ranked go on record, unregistered. -> the Loop records."""
        cfg = self.config
        query = self.descriptors[keyframe.id]
        count = max(cfg.candidates_recorded, cfg.candidates_registered)
        ranked = database.ranked(query, exclude=exclude, count=count)
        if not ranked or ranked[0][1] < threshold:
            return []
        found = []
        for rank, (match_id, similarity) in enumerate(ranked, start=1):
            accepted = any(lp.accepted for lp in found)
            if rank <= cfg.candidates_registered and similarity >= threshold and not accepted:
                verdict = self.verify(slam_map, keyframe, match_id, similarity, kind)
                loop, edge = verdict.loop, verdict.edge
                if edge is not None:
                    self.graph.add_edge(
                        edge.match_id,
                        edge.query_id,
                        edge.match_from_query,
                        edge.information,
                        robust=True,
                    )
            else:
                loop = _candidate(keyframe, slam_map.keyframes[match_id], kind, similarity)
                loop.registered = False
                if accepted:
                    why = "a better-ranked candidate was accepted"
                elif similarity < threshold:
                    why = f"similarity below the threshold {threshold:.2f}"
                else:
                    why = f"only the first {cfg.candidates_registered} are"
                loop.reason = f"rank {rank} in place recognition: not registered ({why})"
            loop.rank = rank
            found.append(loop)
        return found

    def verify(self, slam_map, query, match_id: int, similarity: float, kind: str) -> Verdict:
        """Whether keyframe `query` revisits keyframe `match_id` of `slam_map` (place
        recognition's `similarity`; `kind` goes on record). The map and the pose graph are not
        changed: the caller adds the edge. The checks, in order: registration (PnP, else dense
        alignment), the edge's measurement, overlap, appearance, plausibility. -> the verdict:
        the Loop record (the reason it was refused), and the edge when it was accepted."""
        cfg = self.config
        match = slam_map.keyframes[match_id]
        submap = slam_map.submaps[slam_map.keyframe_submap[match_id]]
        loop = _candidate(query, match, kind, similarity)
        device = submap.device
        rgb, depth = query.rgb.to(device), query.depth.to(device)
        pnp, result = self._register(loop, submap, query, match, rgb, depth)
        if result is None:
            return Verdict(loop)
        loop.residual = result.final_loss
        cam_from_query, information = self._edge_measurement(loop, query, match, result, rgb, depth)
        world_from_query = np.linalg.inv(cam_from_query)
        seen_query = observed_gaussians(
            submap, world_from_query, query.K, query.depth.shape, self.observed_weight
        )
        seen_match = observed_gaussians(
            submap, match.world_from_cam, match.K, match.depth.shape, self.observed_weight
        )
        loop.overlap = overlap_ratio(seen_query, seen_match)
        if loop.overlap < cfg.min_overlap:
            loop.reason = f"geometry check: overlap {loop.overlap:.2f} < {cfg.min_overlap}"
            return Verdict(loop)
        loop.photometric_ncc = photometric_agreement(
            submap, world_from_query, query, self.align_config.max_distance
        )
        if not loop.photometric_ncc >= cfg.min_photometric_ncc:
            loop.reason = (
                f"appearance check: intensity correlation {loop.photometric_ncc:.2f} < "
                f"{cfg.min_photometric_ncc} with the match's submap at the registered pose"
            )
            return Verdict(loop)
        implausible = implausible_correction(
            cfg, slam_map.keyframes, query, match, world_from_query
        )
        if implausible:
            loop.reason = implausible
            return Verdict(loop)
        # A dense registration counts as a PnP one with the fewest inliers accepted.
        scale = np.sqrt(100.0 / max(loop.inliers if pnp else cfg.min_inliers, 1))
        sigma_t, sigma_r = cfg.loop_sigma_m * scale, np.radians(cfg.loop_sigma_deg) * scale
        info = edge_information(self._hessian(information), sigma_t, sigma_r)
        loop.accepted = True
        match_from_query = np.linalg.inv(match.world_from_cam) @ world_from_query
        return Verdict(loop, LoopEdge(match_id, query.id, match_from_query, info))

    def _register(self, loop: Loop, submap, query, match, rgb, depth):
        """The query registered to the match's submap: tracked from the PnP pose, or, with too
        few features for PnP (low texture, small images), from the query's own, drifted
        estimate and from the match's pose (place recognition says the two views are close),
        the best attempt that is not lost. -> (PnP used, TrackingResult or None with
        loop.reason set)."""
        cfg = self.config
        features = register_features(
            query, match, cfg.min_inliers, cfg.pnp_max_error_px, seed=cfg.seed
        )
        query_from_match, loop.inliers = features.query_from_match, features.inliers
        if query_from_match is not None:
            starts = {"pnp": match.world_from_cam @ np.linalg.inv(query_from_match)}
        else:
            # Only an alignment that passes the tracker's quality checks registers the loop;
            # the overlap check follows.
            starts = {"query_pose": query.world_from_cam, "match_pose": match.world_from_cam}
        result = None
        for name, world_from_start in starts.items():
            start = np.linalg.inv(world_from_start)
            attempt = self.tracker.track(submap, View(rgb, depth), query.K, Motion(start, start))
            if attempt.status == "lost":
                continue
            if result is None or attempt.inlier_ratio > result.inlier_ratio:
                result, loop.registration = attempt, name
        if result is None:
            loop.reason = (
                "registration failed (tracking against the match's submap lost)"
                if query_from_match is not None
                else "registration failed (too few PnP inliers: "
                f"{loop.inliers}; dense alignment lost)"
            )
        return query_from_match is not None, result

    def _edge_measurement(self, loop: Loop, query, match, result, rgb, depth):
        """The edge's measurement: the query aligned to the match keyframe itself when that
        alignment fits (and enough of it agrees), else the registration to the submap.
        -> (cam_from_query (4, 4), its information (6, 6))."""
        edge = self._align_to_keyframe(query, match, result.cam_from_world, rgb, depth)
        loop.keyframe_inlier_ratio = edge.inlier_ratio
        keyframe_fits = not alignment_failure(edge, self.align_config, result.cam_from_world)
        if keyframe_fits and edge.inlier_ratio >= self.config.min_keyframe_inlier_ratio:
            loop.edge_measured = "keyframe"
            return edge.cam_from_world, edge.information
        loop.edge_measured = "submap"
        return result.cam_from_world, result.information

    def _align_to_keyframe(self, query, match, start, rgb, depth) -> Alignment:
        """The loop edge's measurement: the query keyframe aligned to the match keyframe's own
        RGB-D, from `start` (cam_from_world, the registration against the submap). The edge
        joins the two keyframes' poses; the submap is fused from several keyframes at their
        own, drifted estimates, and a pose registered to it is biased by their disagreement
        (on the hard synthetic loop 1-2.5 cm against 0.2-0.5 cm: BENCHMARKS.md, loop closure)."""
        device = rgb.device
        reference = View(
            match.rgb.to(device), match.depth.to(device), np.linalg.inv(match.world_from_cam)
        )
        settings = align_settings(self.align_config, tuple(depth.shape))
        return align(
            View(rgb, depth), [reference], np.asarray(query.K, np.float64), start, settings
        )

    def optimise_graph(self, slam_map) -> Correction | None:
        """Optimises the pose graph; a loop edge still inconsistent afterwards (chi-square above
        max_loop_chi2) is switched off, worst first, and the graph re-solved from the poses
        before. -> the correction that takes every keyframe to its optimised pose (the caller
        applies it: SlamMap.apply_correction), or None, with a warning and the graph's poses
        put back, when the solver fails or leaves a pose that is not finite (the map must
        not be moved by a solution that is not one)."""
        before = {k: kf.world_from_cam.copy() for k, kf in slam_map.keyframes.items()}
        loops = {(lp.match_keyframe, lp.query_keyframe): lp for lp in self.loops if lp.accepted}
        while True:
            summary = self.graph.optimize(
                max_iterations=100, robust_loss="cauchy", robust_scale=self.config.robust_scale
            )
            problem = _unusable_solution(summary, self.graph.poses())
            if problem:
                log.warning("loop closure not applied: %s; the map is left as it was", problem)
                for k, pose in before.items():
                    if k in self.graph.poses():
                        self.graph.set_pose(k, pose)
                return None
            chi2 = {(i, j): c for i, j, c, robust in self.graph.edge_chi2() if robust}
            inconsistent = {e: c for e, c in chi2.items() if c > self.config.max_loop_chi2}
            if not inconsistent:
                break
            worst = max(inconsistent, key=inconsistent.get)
            self.graph.remove_edge(*worst)
            if worst in loops:
                loop = loops.pop(worst)
                loop.accepted = False
                loop.reason = (
                    f"switched off: chi-square {inconsistent[worst]:.1f} > "
                    f"{self.config.max_loop_chi2:g} after optimisation (inconsistent with the "
                    "rest of the graph)"
                )
                log.warning("loop %d -> %d %s", loop.query_frame, loop.match_frame, loop.reason)
            nodes = self.graph.poses().keys()
            for k, pose in before.items():  # re-solve from where the graph started
                if k in nodes:
                    self.graph.set_pose(k, pose)
        optimised = self.graph.poses()
        for (match_id, query_id), loop in loops.items():
            if np.isnan(loop.edge_chi2):  # this trigger's loops: what it did to their query
                moved_m, moved_deg = relative_motion(before[query_id], optimised[query_id])
                loop.correction_cm, loop.correction_deg = 100 * moved_m, moved_deg
                loop.edge_chi2 = chi2.get((match_id, query_id), float("nan"))
        return Correction({k: optimised[k] @ np.linalg.inv(before[k]) for k in slam_map.keyframes})


def implausible_correction(cfg, keyframes: dict, query, match, world_from_query) -> str:
    """Why moving the query keyframe to world_from_query (4, 4) is more than odometry can have
    drifted since the match ("" when it is not): a floor plus a share of the path the
    keyframes (id -> Keyframe) travelled from the match to the query. cfg: the LoopConfig."""
    ids = sorted(k for k in keyframes if match.id <= k <= query.id)
    path = sum(
        float(
            np.linalg.norm(keyframes[b].world_from_cam[:3, 3] - keyframes[a].world_from_cam[:3, 3])
        )
        for a, b in zip(ids, ids[1:], strict=False)
    )
    moved_m, moved_deg = relative_motion(query.world_from_cam, world_from_query)
    limit_m = cfg.plausible_drift_m + cfg.plausible_drift_ratio * path
    limit_deg = cfg.plausible_drift_deg + cfg.plausible_drift_deg_per_m * path
    if moved_m > limit_m or moved_deg > limit_deg:
        return (
            f"correction {100 * moved_m:.1f} cm / {moved_deg:.1f} deg exceeds the drift "
            f"plausible over {path:.2f} m of path ({100 * limit_m:.1f} cm / "
            f"{limit_deg:.1f} deg)"
        )
    return ""


def _unusable_solution(summary, poses: dict) -> str:
    """Why a pose-graph solution must not move the map ("" when it may)."""
    if summary.termination == "FAILURE":
        return f"the pose-graph solver failed ({summary.report})"
    if not summary.usable:
        return "the pose graph is not usable: " + "; ".join(summary.problems)
    bad = [k for k, pose in poses.items() if not np.isfinite(pose).all()]
    if bad:
        return f"the pose-graph solution of keyframe {bad[0]} is not finite"
    return ""


def photometric_agreement(submap, world_from_query: np.ndarray, query, depth_jump: float) -> float:
    """NCC between the query keyframe's intensity and the submap rendered at world_from_query,
    over pixels the render covers (alpha > 0.9) where the query has depth. Both intensities
    come from the aligner's pyramid (level 0: luma, and for the render its division by
    alpha). Same geometry in a different-looking place (perceptual aliasing, which depth
    alignment alone cannot see) correlates weakly; a true revisit strongly (measured: 0.95
    for a keyframe against its own submap, -0.04 to 0.43 for an identically shaped room with
    other textures)."""
    device = submap.device
    live = View(query.rgb.to(device), query.depth.to(device))
    rendered = render_view(
        submap, query.K, tuple(live.depth.shape), np.linalg.inv(world_from_query)
    )
    # depth_jump (metres) is the pyramid's edge test between levels, unused on level 0.
    rendered_level = pyramid(rendered, 1, depth_jump, reference=False)[0]
    observed = pyramid(live, 1, depth_jump, reference=False)[0]["intensity"]
    used = (rendered.alpha > 0.9) & (live.depth > 0)
    if int(used.sum()) < 100:
        return float("nan")
    x = rendered_level["intensity"][used] - rendered_level["intensity"][used].mean()
    y = observed[used] - observed[used].mean()
    return float((x * y).sum() / (x.norm() * y.norm()).clamp(min=1e-12))


def _candidate(query, match, kind: str, similarity: float) -> Loop:
    """A candidate pair, not (yet) verified."""
    return Loop(
        query.id, match.id, query.frame_index, match.frame_index, kind, similarity,
        float("nan"), 0, float("nan"), False,
    )  # fmt: skip
