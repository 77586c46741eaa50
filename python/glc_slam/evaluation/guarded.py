"""Metrics that can never lose a finished run: each is computed inside a guard; one that
fails becomes null in metrics.json with its reason under "unavailable", and a warning. Ground
truth that is not a finite rigid transform is left out of the trajectory metrics, counted."""

from __future__ import annotations

import logging
import math

import numpy as np

from glc_slam.ops.se3 import rigidity_problem

log = logging.getLogger("glc_slam")


def guarded(metrics: dict, name: str, compute):
    """compute() or, when it raises, None with the reason in metrics["unavailable"][name]."""
    try:
        return compute()
    except Exception as error:  # noqa: BLE001 - a metric must not cost the run's outputs
        reason = f"{type(error).__name__}: {error}"
        log.warning("%s could not be computed: %s", name, reason)
        metrics.setdefault("unavailable", {})[name] = reason
        return None


def valid_ground_truth(gt: np.ndarray) -> np.ndarray:  # (N, 4, 4) -> (N,) bool
    return np.array([not rigidity_problem(T) for T in gt], dtype=bool)


def trajectory_metrics(trajectory: np.ndarray, gt: np.ndarray | None) -> dict:
    """ATE RMSE (rigidly aligned) and unaligned, over the frames whose ground truth is a finite
    rigid transform; `ate_frames` says how many those are."""
    from glc_slam.evaluation.trajectory import ate_rmse

    metrics: dict = {}
    if gt is None:
        return metrics
    valid = valid_ground_truth(gt)
    metrics["ate_frames"] = int(valid.sum())
    if not valid.all():
        log.warning(
            "%d of %d ground-truth poses are not finite rigid transforms: left out of the ATE",
            int((~valid).sum()),
            len(gt),
        )
    if valid.sum() < 3:
        metrics["ate_rmse_m"] = metrics["ate_rmse_unaligned_m"] = None
        metrics.setdefault("unavailable", {})["ate_rmse_m"] = (
            f"{int(valid.sum())} frames with a valid ground-truth pose; the alignment needs 3"
        )
        return metrics
    est, truth = trajectory[valid], gt[valid]
    metrics["ate_rmse_m"] = guarded(metrics, "ate_rmse_m", lambda: ate_rmse(est, truth))
    metrics["ate_rmse_unaligned_m"] = guarded(
        metrics, "ate_rmse_unaligned_m", lambda: ate_rmse(est, truth, align=False)
    )
    return metrics


def running_ate(trajectory: np.ndarray, gt: np.ndarray, valid: np.ndarray) -> float | None:
    """The aligned ATE for a progress display: over the frames with valid ground truth
    (`valid`, from valid_ground_truth once per run), None when it cannot be computed; no
    warning (the final metrics report why)."""
    from glc_slam.evaluation.trajectory import ate_rmse

    if valid.sum() < 3:
        return None
    try:
        return ate_rmse(trajectory[valid], gt[valid])
    except Exception:  # noqa: BLE001 - a display value only
        return None


def jsonable(value):
    """metrics with non-finite floats as null (json.dumps would write NaN, which is not JSON)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value
