"""A pose-graph edge's information matrix from the Gauss-Newton Hessian of a dense alignment.

The aligner's Hessian H (glc_slam.ops.align) is for a twist xi = (v, w) on the left of the
aligned camera's cam_from_world: cam_from_world' = exp(xi) cam_from_world, so
world_from_cam' = world_from_cam exp(-xi). An edge i -> j (i_from_j = (R, t), the aligned
camera is j) then changes as i_from_j' = i_from_j exp(-xi) = (R (I - [w]x), t - R v) to first
order, and its error in the pose graph (csrc/posegraph/pose_graph_error.h, at the measurement
(R_m, t_m) = (R, t): e_t = R_m^T (p_ij - p_m), e_r = Log(R_m^T R_ij), both in frame j) moves by
    e_t = R^T (-R v) = -v,   e_r = -w,   i.e.  e = -xi.
The aligner's coordinates are the edge's: Lambda_e = H (the sign cancels).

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
    # of the edge's camera j; e = -xi whatever the edge's relative pose (module docstring)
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
    Lambda = 0.5 * (H + H.T)
    D = np.diag([sigma_t] * 3 + [sigma_r] * 3)
    largest = float(np.linalg.eigvalsh(D @ Lambda @ D).max())
    if not largest > 0:
        return isotropic_information(sigma_t, sigma_r)
    return Lambda / largest
