"""A pose-graph edge's information matrix from the Gauss-Newton Hessian of a dense alignment.

The aligner's Hessian H (glc_slam.align) is for a twist xi = (v, w) on the left of the
aligned camera's cam_from_world: cam_from_world' = exp(xi) cam_from_world, so
world_from_cam' = world_from_cam exp(-xi). An edge i -> j (i_from_j = (R, t), the aligned
camera is j) then changes as i_from_j' = i_from_j exp(-xi), and its error in the pose graph's
order (csrc/posegraph/pose_graph_error.h: e_t = p_ij - p_m in frame i, e_r = Log(q_m^-1 q_ij)
in frame j) moves to first order by
    e_t = -R v,   e_r = -w,   i.e.  e = -B xi,  B = diag(R, I).
Information transforms with the inverse Jacobian: Lambda_e = B H B^T (the sign cancels).

The Hessian sums hundreds of thousands of pixels as if their errors were independent; they
are not (the map, the depth sensor's bias and the image are correlated over whole regions),
so its absolute scale claims sub-millimetre precision. Its shape is what it knows: which
directions the view constrains (a wall leaves sliding along it free). The edge keeps the shape
and takes its level from the configured sigmas: after whitening by D = diag(sigma_t I,
sigma_r I) the best-constrained direction has unit information, i.e.
    information = Lambda_e / lambda_max(D Lambda_e D),
so that direction is as certain as the sigmas say and the others less, in the Hessian's
proportion. Loop and odometry edges are built the same way, so their weights stay comparable.
"""

from __future__ import annotations

import numpy as np


def isotropic_information(sigma_t: float, sigma_r: float) -> np.ndarray:  # (6, 6)
    return np.diag([1 / sigma_t**2] * 3 + [1 / sigma_r**2] * 3)


def edge_information(
    hessian: np.ndarray | None,  # (6, 6) the aligner's, (v, w) order; None: not available
    i_from_j: np.ndarray,  # (4, 4) the edge's relative pose, j the aligned camera
    sigma_t: float,  # metres, the best-constrained direction's translation sigma
    sigma_r: float,  # radians
) -> np.ndarray:  # (6, 6) in the pose graph's (e_t, e_r) order
    """The edge's information from the alignment's Hessian (module docstring); the isotropic
    one from the sigmas where there is no usable Hessian (another tracker, non-finite)."""
    if hessian is None:
        return isotropic_information(sigma_t, sigma_r)
    H = np.asarray(hessian, np.float64)
    if H.shape != (6, 6) or not np.isfinite(H).all():
        return isotropic_information(sigma_t, sigma_r)
    B = np.eye(6)
    B[:3, :3] = np.asarray(i_from_j, np.float64)[:3, :3]
    Lambda = B @ (0.5 * (H + H.T)) @ B.T
    D = np.diag([sigma_t] * 3 + [sigma_r] * 3)
    largest = float(np.linalg.eigvalsh(D @ Lambda @ D).max())
    if not largest > 0:
        return isotropic_information(sigma_t, sigma_r)
    return Lambda / largest
