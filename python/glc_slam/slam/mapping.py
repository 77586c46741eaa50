"""Local mapping (the paper's section IV-B): seeding new Gaussians and optimising the active
submap with the loss of Eq. 10-13 on k selected keyframes per iteration."""

from __future__ import annotations

import logging

import numpy as np
import torch
from scipy.spatial import cKDTree

from glc_slam.config import MappingConfig, SeedingConfig
from glc_slam.ops.instance_bounds import InstanceBounds
from glc_slam.ops.losses import mapping_color_depth_loss
from glc_slam.ops.render import rasterize
from glc_slam.ops.se3 import quat_wxyz_from_rotations
from glc_slam.ops.ssim import ssim
from glc_slam.ops.sym3_eigen import symmetric_eigen_3x3
from glc_slam.slam.mapping_graph import graph_ready, iterate_graphed
from glc_slam.slam.uncertainty import KeyframeSelector, window_statistics

log = logging.getLogger("glc_slam")


def densification_mask(out, depth: torch.Tensor, config: SeedingConfig) -> torch.Tensor:
    """Pixels to seed: valid depth within range, and rendered alpha below alpha_threshold or
    a rendered depth far (> factor x median error) behind the observed one."""
    valid = (depth > 0) & (depth < config.max_depth)
    if out is None:
        return valid
    alpha = out.alpha.detach()
    depth_hat = out.depth.detach() / alpha.clamp_min(1e-6)
    error = (depth_hat - depth).abs()
    covered = valid & (alpha > 0.5)
    median = error[covered].median() if bool(covered.any()) else torch.tensor(0.0)
    behind = (depth_hat > depth) & (error > config.depth_error_factor * median)
    return valid & ((alpha < config.alpha_threshold) | behind)


def _kd_tree(points: np.ndarray) -> cKDTree:
    """A KD-tree built for one round of queries: sliding-midpoint splits without the bounding-box
    shrink build in about half the time of the median-split default (a one-off check on 100 k
    surface points: 23 against 47 ms) and answer the same exact queries (the tree's shape does
    not change which points are nearest). Seeding builds two per keyframe, single-threaded."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


# How far outside the keyframe's view frustum the neighbours of a new Gaussian are looked
# for (seed_gaussians); a new point whose k-th neighbour may lie beyond is looked up among all.
NEIGHBOUR_MARGIN = 0.1  # metres


def inside_frustum(cam, K, width: int, height: int, max_depth: float) -> torch.Tensor:
    """(N,) signed distance, metres, of camera-frame points `cam` (N, 3) into the view
    frustum (image borders one pixel out, depth 0 .. max_depth): > 0 inside, < 0 outside.

    Each side of the frustum is a plane through the camera centre: u >= u_min is
    fx x + (cx - u_min) z >= 0, so n = (fx, 0, cx - u_min) / |.| is its unit inward normal
    and n . p the signed distance; likewise u <= u_max, v >= v_min, v <= v_max; the near and
    far planes are z = 0 and z = max_depth. The minimum over the six is a lower bound of the
    distance to the frustum's outside (exact for points near a face)."""
    fx, fy, cx, cy = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    u_min, u_max, v_min, v_max = -1.0, width, -1.0, height
    normals = torch.tensor(
        [
            [fx, 0.0, cx - u_min],
            [-fx, 0.0, u_max - cx],
            [0.0, fy, cy - v_min],
            [0.0, -fy, v_max - cy],
        ],
        dtype=cam.dtype,
        device=cam.device,
    )
    normals = normals / normals.norm(dim=1, keepdim=True)
    sides = (cam @ normals.T).amin(1)
    return torch.minimum(sides, torch.minimum(cam[:, 2], max_depth - cam[:, 2]))


def near_view(means, cam_from_world, K, width: int, height: int, max_depth: float, margin: float):
    """(N,) bool: the points `means` (N, 3, world) within `margin` metres of the camera's view
    frustum (inside_frustum >= -margin), on means' device. A point left out lies, along the
    plane it is outside of, more than margin + d from any point d inside the frustum (signed
    distances to a plane change no faster than position): a radius or nearest-neighbour
    search from a point d inside misses none of them within margin + d."""
    R = torch.as_tensor(cam_from_world[:3, :3], dtype=means.dtype, device=means.device)
    t = torch.as_tensor(cam_from_world[:3, 3], dtype=means.dtype, device=means.device)
    return inside_frustum(means @ R.T + t, K, width, height, max_depth) >= -margin


def _sample_indices(count: int, size: int, generator: torch.Generator) -> np.ndarray:
    """`size` distinct indices of range(count), each subset equally likely, drawn from
    `generator` (a seeded run repeats). NumPy's choice without replacement and without the
    final shuffle is a partial Fisher-Yates shuffle, `size` draws; torch.randperm permutes all
    `count` (bench/seeding_bench.py times both)."""
    seed = int(torch.randint(2**62, (1,), generator=generator))
    return np.random.default_rng(seed).choice(count, size, replace=False, shuffle=False)


def _nearest(tree: cKDTree, queries: np.ndarray, k: int, skip_first: bool = False):
    """The k nearest points of `tree` to each query (M, 3) -> distances (M, k) ascending and
    points (M, k, 3); inf distances (and the query itself as the point) where the tree holds
    fewer than k. skip_first drops the first hit (a query that is one of the tree's points)."""
    distance, index = tree.query(queries, k=k, workers=-1)  # on all cores
    distance, index = distance.reshape(len(queries), k), index.reshape(len(queries), k)
    if skip_first:
        distance, index = distance[:, 1:], index[:, 1:]
    missing = index >= tree.n
    points = tree.data[np.where(missing, 0, index)]
    points[missing] = np.broadcast_to(queries[:, None], points.shape)[missing]
    return distance, points


def _merge_nearest(first, second, k: int):
    """The k nearest of two (distances (M, a), points (M, a, 3)) candidate sets."""
    distance = np.concatenate([first[0], second[0]], 1)
    points = np.concatenate([first[1], second[1]], 1)
    order = np.argsort(distance, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(distance, order, 1), np.take_along_axis(points, order[..., None], 1)


def seed_gaussians(
    submap,
    rgb,
    depth,
    K,
    world_from_cam,
    out,
    config: SeedingConfig,
    max_points: int,
    keyframe_id: int,
    generator: torch.Generator,
) -> int:
    """Adds Gaussians at back-projected pixels of the densification mask that have no
    Gaussian of the submap within config.radius metres (a KD-tree query). Each new Gaussian
    is anisotropic: its axes and scales come from a PCA of its `neighbours` nearest points
    (old and new), the thin axis along the surface normal. Returns how many were added."""
    mask = densification_mask(out, depth, config)
    v, u = torch.nonzero(mask, as_tuple=True)
    if len(v) == 0:
        return 0
    if len(v) > max_points:
        pick = torch.from_numpy(_sample_indices(len(v), max_points, generator)).to(v.device)
        v, u = v[pick], u[pick]
    z = depth[v, u].double().cpu().numpy()
    un, vn = u.cpu().numpy(), v.cpu().numpy()
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    cam = np.stack([(un - cx) / fx * z, (vn - cy) / fy * z, z], -1)
    points = cam @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]
    colors = rgb[v, u].cpu().numpy()
    # Only the submap's Gaussians near this view can be within the radius of a new point or
    # among its nearest neighbours (near_view): the KD-trees are built over those, not over
    # the whole submap (most of seeding's time was building them).
    all_means = submap.tensors["means"].detach()
    margin = max(config.radius, NEIGHBOUR_MARGIN)
    height, width = depth.shape
    near = near_view(
        all_means, np.linalg.inv(world_from_cam), K, width, height, config.max_depth, margin
    )
    existing = all_means[near].cpu().numpy().astype(np.float64)
    # One tree over them, for the radius test and the neighbours.
    existing_tree = _kd_tree(existing) if len(existing) else None
    if existing_tree is not None and config.radius > 0:
        distance, _ = existing_tree.query(points, distance_upper_bound=config.radius, workers=-1)
        fresh = ~np.isfinite(distance)  # inf: nothing within the radius
        points, colors, cam = points[fresh], colors[fresh], cam[fresh]
    if len(points) == 0:
        return 0
    k = min(config.neighbours, len(all_means) + len(points) - 1)
    if k < 3:
        return 0
    inside = inside_frustum(torch.from_numpy(cam), K, width, height, config.max_depth).numpy()
    far_from = margin + inside  # a neighbour farther than this may be one near_view left out
    neighbours = _neighbours(points, k, existing_tree, all_means, ~near, far_from)
    submap.append(_gaussians_at(points, colors, neighbours, config), keyframe_id)
    return len(points)


def _neighbours(points, k: int, existing_tree, all_means, left_out, far_from) -> np.ndarray:
    """(M, k, 3): the k nearest of each new point among the others and the submap's
    Gaussians: the k nearest among the new points (the first hit, itself, dropped) merged with
    the k nearest among those near the view (existing_tree), one KD-tree per set instead of one
    over their union. Exact where the k-th is nearer than `far_from` (every Gaussian near_view
    left out is farther); the rest also look among those (all_means[left_out]: a third,
    lazily built tree)."""
    distance, neighbours = _nearest(_kd_tree(points), points, k + 1, skip_first=True)
    if existing_tree is not None:
        distance, neighbours = _merge_nearest(
            (distance, neighbours), _nearest(existing_tree, points, k), k
        )
    far = distance[:, -1] > far_from
    if far.any() and bool(left_out.any()):
        others = all_means[left_out].cpu().numpy().astype(np.float64)
        distance[far], neighbours[far] = _merge_nearest(
            (distance[far], neighbours[far]), _nearest(_kd_tree(others), points[far], k), k
        )
    return neighbours


def _gaussians_at(points, colors, neighbours, config: SeedingConfig) -> dict:
    """New Gaussians (name -> (M, width) float32) at `points`, shaped by a PCA of their
    `neighbours` (M, k, 3): axes the eigenvectors (ascending, the normal first, a right-handed
    frame), scales their square roots clipped to [0.1, 1] x the typical neighbour distance."""
    k = neighbours.shape[1]
    offsets = neighbours - points[:, None]
    mean_sq = (offsets**2).sum(-1).mean(1)
    spread = np.sqrt(mean_sq)  # typical neighbour distance
    centred = neighbours - neighbours.mean(1, keepdims=True)
    cov = centred.transpose(0, 2, 1) @ centred / k
    eigenvalues, eigenvectors = symmetric_eigen_3x3(cov)
    scales = np.clip(np.sqrt(np.maximum(eigenvalues, 0)), 0.1 * spread[:, None], spread[:, None])
    quats = quat_wxyz_from_rotations(eigenvectors)
    logit = float(np.log(config.initial_opacity / (1 - config.initial_opacity)))
    return dict(
        means=torch.from_numpy(points).float(),
        quats_wxyz=torch.from_numpy(quats).float(),
        log_scales=torch.from_numpy(np.log(np.maximum(scales, 1e-6))).float(),
        opacity_logits=torch.full((len(points), 1), logit),
        colors=torch.from_numpy(colors).float(),
    )


def mapping_pixel_terms(out, rgb, depth, config: MappingConfig) -> torch.Tensor:
    """lambda_d L_depth + (1 - lambda) lambda_c L1 of mapping_loss: one fused core call."""
    return mapping_color_depth_loss(
        out,
        rgb,
        depth,
        color_l1_weight=config.color_weight * (1 - config.ssim_weight),
        depth_weight=config.depth_weight,
        uncertainty_floor=config.uncertainty_floor,
    )


def mapping_loss(out, rgb, depth, log_scales, config: MappingConfig) -> torch.Tensor:
    """Eq. 13: lambda_color L_color + lambda_depth L_depth + lambda_reg L_reg with
    L_depth = mean over valid pixels of |D - D_hat| / max(U, floor), the weights normalised
    to mean 1 (so that the loss scale does not depend on how well the map already fits);
    L_color = (1 - lambda) L1 + lambda (1 - SSIM) (glc_slam.ops.ssim: torchmetrics' definition,
    separable and with a cached window); L_reg = mean |s - mean_axes(s)|. The per-pixel
    terms (L_depth and the L1) are one fused core call (glc_slam.ops.losses,
    csrc/loss/mapping_loss_impl.h); glc_slam/ops/reference/losses.py holds the torch form."""
    pixel_terms = mapping_pixel_terms(out, rgb, depth, config)
    structure = ssim(out.color, rgb)
    scales = log_scales.exp()
    reg = (scales - scales.mean(1, keepdim=True)).abs().mean() if len(scales) else 0.0
    loss = (
        pixel_terms
        + config.color_weight * config.ssim_weight * (1 - structure)
        + config.reg_weight * reg
    )
    if config.depth_l1_weight > 0:
        loss = loss + config.depth_l1_weight * plain_depth_l1(out, depth)
    return loss


def plain_depth_l1(out, depth: torch.Tensor) -> torch.Tensor:
    """Mean |sum w Z - D| over pixels with depth (D > 0), every pixel weighted alike.

    Eq. 10 weights a pixel by 1 / U with U = sum w (Z - D)^2 (Eq. 4): where the render's depth
    is off by e, U ~ e^2 and the pixel's pull on the depth falls as 1 / e. A Gaussian that
    grows over a depth edge (the bear's fur over the floor 2 m behind) is then hardly pulled
    back, and many iterations over the same keyframes (a refinement) let colour fits spread
    such wrong depth (BENCHMARKS.md, map quality). This term pulls every pixel alike. No host
    sync: the count stays on the device (a CUDA graph captures it)."""
    valid = (depth > 0).to(out.depth.dtype)
    return ((out.depth - depth).abs() * valid).sum() / valid.sum().clamp_min(1.0)


class SubmapOptimiser:
    """Runs the mapping iterations of one submap; keeps the selection labels across calls."""

    def __init__(self, config: MappingConfig, observed_weight: float, generator: torch.Generator):
        self.config, self.observed_weight, self.generator = config, observed_weight, generator
        self.selector = KeyframeSelector()

    def choose(self, keyframes, nu, visibility, include_current: bool | None = None) -> list[int]:
        """The k keyframes of one iteration; include_current (default: the config's) puts the
        newest among them every time."""
        cfg = self.config
        count = len(keyframes)
        k = min(cfg.keyframes_per_iteration, count)
        if include_current is None:
            include_current = cfg.include_current
        forced = [count - 1] if include_current else []
        if cfg.selection == "random":
            pool = torch.randperm(count - len(forced), generator=self.generator).tolist()
            return forced + pool[: k - len(forced)]
        chosen = self.selector.select(nu, visibility, k)
        if forced and forced[0] not in chosen:
            chosen = forced + chosen[: k - 1]
        return chosen

    def optimise(
        self, submap, iterations: int, prune: bool = True, include_current: bool | None = None
    ) -> dict:
        """`iterations` mapping iterations on `submap`, then its low-opacity Gaussians pruned
        (unless prune is False): run() followed by apply()."""
        return self.apply(submap, self.run(submap, iterations, include_current), prune)

    def run(self, submap, iterations: int, include_current: bool | None = None) -> dict | None:
        """The mapping iterations, on copies: the submap itself is not written (so that
        tracking may read it meanwhile, glc_slam.slam.mapping_worker). include_current: the
        newest keyframe in every iteration (default: mapping.include_current; a refinement
        over the whole submap passes False). -> the optimised parameters (name -> tensor)
        and the iteration count, None when there is nothing to do; apply() puts them into
        the submap."""
        cfg = self.config
        if iterations == 0 or submap.count == 0:
            return None
        keyframes = list(submap.keyframes)
        nu = visibility = None
        if cfg.selection == "uncertainty":
            nu, visibility = window_statistics(submap, keyframes, self.observed_weight)
        # The selection does not depend on the parameters being optimised, so the whole run's
        # is made first: a run redone (below) renders the same keyframes in the same order.
        schedule = [
            self.choose(keyframes, nu, visibility, include_current) for _ in range(iterations)
        ]
        cuda = submap.device.type == "cuda"
        bounded = cuda and (cfg.bounded_binning or cfg.cuda_graph)  # a graph needs the bound
        bounds = InstanceBounds(submap.device) if bounded else None
        graphed = cuda and cfg.cuda_graph and graph_ready(keyframes, schedule)
        try:
            params = self._iterate(submap, keyframes, schedule, bounds, graphed)
        except RuntimeError as error:
            if not graphed:
                raise
            log.warning("mapping: CUDA graph capture failed (%s); the run redone eagerly", error)
            bounds = InstanceBounds(submap.device)
            params = self._iterate(submap, keyframes, schedule, bounds, False)
        if bounds is not None and bounds.overflowed():
            log.info(
                "mapping: a render exceeded its Gaussian-tile bound; the %d iterations redone "
                "with exact counts",
                iterations,
            )
            params = self._iterate(submap, keyframes, schedule, None, False)
        return {"params": params, "iterations": iterations}

    def _iterate(self, submap, keyframes, schedule, bounds, graphed: bool) -> dict:
        """Adam on copies of the submap's parameters, one iteration per entry of `schedule`
        (the keyframe indices it renders), eagerly or (graphed) replayed from a CUDA graph.
        bounds: an InstanceBounds, or None to count every render. -> name -> optimised
        tensor (detached)."""
        cfg = self.config
        params = {
            k: v.detach().clone().requires_grad_(True) for k, v in submap.render_args().items()
        }
        cuda = submap.device.type == "cuda"
        optimiser = torch.optim.Adam(
            [
                {"params": [params["means"]], "lr": cfg.lr_means},
                {"params": [params["colors"]], "lr": cfg.lr_colors},
                {"params": [params["opacity_logits"]], "lr": cfg.lr_opacity},
                {"params": [params["log_scales"]], "lr": cfg.lr_scales},
                {"params": [params["quats_wxyz"]], "lr": cfg.lr_quats},
            ],
            fused=cuda,  # one kernel for all five tensors on a GPU
            capturable=graphed,
        )
        poses = [
            torch.as_tensor(
                np.linalg.inv(kf.world_from_cam), dtype=torch.float32, device=submap.device
            )
            for kf in keyframes
        ]
        if graphed:

            def loss_of(out, rgb, depth):
                return mapping_loss(out, rgb, depth, params["log_scales"], cfg)

            return iterate_graphed(params, optimiser, loss_of, keyframes, poses, schedule, bounds)
        for chosen in schedule:
            optimiser.zero_grad(set_to_none=True)
            # The loss is a mean over keyframes: each keyframe's term is back-propagated as
            # soon as it is rendered (gradients accumulate), so that only one render's
            # autograd graph is alive at a time instead of k of them.
            for index in chosen:
                kf = keyframes[index]
                out = rasterize(
                    **params,
                    cam_from_world=poses[index],
                    K=kf.K,
                    width=kf.depth.shape[1],
                    height=kf.depth.shape[0],
                    instance_bound=None if bounds is None else bounds.view(index),
                )
                loss = mapping_loss(out, kf.rgb, kf.depth, params["log_scales"], cfg)
                (loss / len(chosen)).backward()
            for p in params.values():  # a non-finite gradient never reaches Adam's moments
                if p.grad is not None:
                    p.grad.nan_to_num_(nan=0.0, posinf=0.0, neginf=0.0)
            optimiser.step()
        return {k: v.detach() for k, v in params.items()}

    def apply(self, submap, result: dict | None, prune: bool = True) -> dict:
        """run()'s parameters into the submap, then the pruning. -> what was done."""
        if result is None:
            return {"iterations": 0, "pruned": 0}
        submap.set_parameters(result["params"])
        keep = torch.sigmoid(submap.tensors["opacity_logits"][:, 0]) >= self.config.pruning_opacity
        if not prune:
            keep[:] = True
        pruned = int((~keep).sum())
        if pruned:
            submap.keep(keep)
        return {"iterations": result["iterations"], "pruned": pruned}
