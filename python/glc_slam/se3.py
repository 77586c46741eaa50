"""Relative motion between two poses, for the keyframe and submap decisions (float64 NumPy).
The exponential map and its Jacobian for tracking live in glc_slam.pose_optim."""

from __future__ import annotations

import numpy as np


def relative_motion(a_from_b, c_from_b) -> tuple[float, float]:
    """(translation metres, rotation degrees) between two poses of the same frame b, given
    as numpy (4, 4) world_from_cam style matrices."""
    delta = np.linalg.inv(a_from_b) @ c_from_b
    cos = np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1.0, 1.0)
    return float(np.linalg.norm(delta[:3, 3])), float(np.degrees(np.arccos(cos)))
