"""Absolute trajectory error through evo, so numbers equal what `evo_ape tum gt est -a`
prints (translation part, Umeyama SE(3) alignment without scale)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _evo_pair(est_world_from_cam, gt_world_from_cam, align: bool):
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D

    est, gt = np.asarray(est_world_from_cam, float), np.asarray(gt_world_from_cam, float)
    for name, poses in (("est_world_from_cam", est), ("gt_world_from_cam", gt)):
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise ValueError(f"{name} must be (N, 4, 4), got {poses.shape}")
        if not np.isfinite(poses).all():
            raise ValueError(f"{name} contains NaN or inf")
    if len(est) != len(gt):
        raise ValueError(f"{len(est)} estimated poses but {len(gt)} ground-truth poses")
    if len(est) < 3 and align:
        raise ValueError("alignment needs at least 3 poses")
    stamps = np.arange(len(gt), dtype=float)
    traj_gt = PoseTrajectory3D(poses_se3=list(gt), timestamps=stamps)
    traj_est = PoseTrajectory3D(poses_se3=list(est), timestamps=stamps)
    if align:
        from evo.core.geometry import GeometryException

        try:
            traj_est.align(traj_gt, correct_scale=False)
        except GeometryException as error:  # evo's own words name no cause a user can act on
            raise ValueError(
                f"the rigid alignment is degenerate ({error}): the positions are static or on "
                "one line, which leaves a rotation free; align=False gives the unaligned error"
            ) from error
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((traj_gt, traj_est))
    return ape, traj_est


def ate_rmse(est_world_from_cam, gt_world_from_cam, align: bool = True) -> float:
    """ATE RMSE in metres of (N, 4, 4) trajectories, frame i against frame i."""
    ape, _ = _evo_pair(est_world_from_cam, gt_world_from_cam, align)
    from evo.core.metrics import StatisticsType

    return float(ape.get_statistic(StatisticsType.rmse))


def ate_statistics(est_world_from_cam, gt_world_from_cam, align: bool = True) -> dict:
    """evo's statistics (rmse, mean, median, std, min, max, sse) in metres, and the per-frame
    errors and aligned estimate for plotting."""
    ape, aligned = _evo_pair(est_world_from_cam, gt_world_from_cam, align)
    stats = {k: float(v) for k, v in ape.get_all_statistics().items()}
    stats["errors"] = np.asarray(ape.error)
    stats["aligned_est_world_from_cam"] = np.stack(aligned.poses_se3)
    return stats


def plot_trajectory(
    path,
    est_world_from_cam,
    gt_world_from_cam,
    align: bool = True,
    title: str = "",
    loops: list[tuple[int, int]] | None = None,
) -> Path:
    """PNG with the top view (x-z, the floor plane of OpenCV-style worlds) of ground truth and
    the (aligned) estimate, and the translation error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = ate_statistics(est_world_from_cam, gt_world_from_cam, align)
    est, gt = stats["aligned_est_world_from_cam"], np.asarray(gt_world_from_cam)
    fig, (top, err) = plt.subplots(1, 2, figsize=(11, 4.5))
    top.plot(gt[:, 0, 3], gt[:, 2, 3], "k-", label="ground truth")
    top.plot(est[:, 0, 3], est[:, 2, 3], "r-", label="estimate" + (" (aligned)" if align else ""))
    for i, j in loops or []:
        top.plot([est[i, 0, 3], est[j, 0, 3]], [est[i, 2, 3], est[j, 2, 3]], "b--", lw=0.8)
    top.set_xlabel("x [m]")
    top.set_ylabel("z [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.legend()
    top.set_title(title or "trajectory, top view")
    err.plot(stats["errors"], "r-")
    err.set_xlabel("frame")
    err.set_ylabel("translation error [m]")
    err.set_title(f"ATE RMSE {stats['rmse'] * 100:.2f} cm")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
