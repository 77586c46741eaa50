"""SE(3) and rotations in one place (float64 NumPy): the exponential map and its left
Jacobian (tracking's twist), rigid-transform checks and the nearest rigid transform, the
relative motion between two poses, and the rotation / quaternion conversions with the
quaternion order in every name.

Twists are xi = (rho, phi): translation first (metres), rotation (radians), on the left of a
pose: exp(xi^) T. Quaternions are unit, Hamilton; `quat_xyzw` is the order of TUM/g2o files
and Eigen's coeffs(), `quat_wxyz` the order of our Gaussians and 3DGS PLY files. The
exponential map: exp(xi^) = [R V rho; 0 1], R = I + a K + b K^2, V = I + b K + c K^2,
K = phi^, with a, b, c below; its left Jacobian J(xi) = [[J_so3, Q], [0, J_so3]], J_so3 = V,
Q as in Barfoot, "State Estimation for Robotics" (2017), eq. 7.86. Taylor series replace the
closed forms below |phi| = 1e-2, where their cancellations lose digits. The core has the same
math for its backends (csrc/common/se3_impl.h: the aligner's steps, the tracker's pose step).
"""

from __future__ import annotations

import numpy as np

_SMALL_ANGLE = 1e-2


def hat(v: np.ndarray) -> np.ndarray:  # (3,) -> (3, 3)
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _coefficients(theta: float) -> tuple[float, float, float, float, float]:
    """a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3,
    d = (t^2 + 2 cos t - 2) / (2 t^4), e = (2 t - 3 sin t + t cos t) / (2 t^5)."""
    t2 = theta * theta
    if theta < _SMALL_ANGLE:  # to t^6: exact to float64 rounding below the switch
        t4, t6 = t2 * t2, t2 * t2 * t2
        return (
            1.0 - t2 / 6.0 + t4 / 120.0 - t6 / 5040.0,
            0.5 - t2 / 24.0 + t4 / 720.0 - t6 / 40320.0,
            1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0 - t6 / 362880.0,
            1.0 / 24.0 - t2 / 720.0 + t4 / 40320.0 - t6 / 3628800.0,
            1.0 / 120.0 - t2 / 2520.0 + t4 / 120960.0 - t6 / 9979200.0,
        )
    s, c = np.sin(theta), np.cos(theta)
    return (
        s / theta,
        (1.0 - c) / t2,
        (theta - s) / (t2 * theta),
        (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2),
        (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t2 * t2 * theta),
    )


def se3_exp(xi: np.ndarray) -> np.ndarray:  # (6,) -> (4, 4)
    """exp(xi^) = [R V rho; 0 1], R = I + a K + b K^2, V = I + b K + c K^2, K = phi^."""
    rho, phi = np.asarray(xi[:3], dtype=np.float64), np.asarray(xi[3:], dtype=np.float64)
    a, b, c, _, _ = _coefficients(float(np.linalg.norm(phi)))
    K = hat(phi)
    K2 = K @ K
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + a * K + b * K2
    out[:3, 3] = (np.eye(3) + b * K + c * K2) @ rho
    return out


def se3_left_jacobian(xi: np.ndarray) -> np.ndarray:  # (6,) -> (6, 6)
    rho, phi = np.asarray(xi[:3], dtype=np.float64), np.asarray(xi[3:], dtype=np.float64)
    _, b, c, d, e = _coefficients(float(np.linalg.norm(phi)))
    P, R = hat(phi), hat(rho)
    PP = P @ P
    PR, RP = P @ R, R @ P
    PRP = PR @ P
    Q = 0.5 * R + c * (PR + RP + PRP) + d * (PP @ R + R @ PP - 3.0 * PRP) + e * (PRP @ P + P @ PRP)
    J = np.zeros((6, 6))
    J[:3, :3] = J[3:, 3:] = np.eye(3) + b * P + c * PP
    J[:3, 3:] = Q
    return J


def orthonormalised(T: np.ndarray) -> np.ndarray:
    """The nearest rigid transform: float32 products drift off SO(3) by ~1e-6 per frame."""
    u, _, vt = np.linalg.svd(T[:3, :3])
    out = T.copy()
    out[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out


def relative_motion(a_from_b, c_from_b) -> tuple[float, float]:
    """(translation metres, rotation degrees) between two poses of the same frame b, given
    as numpy (4, 4) world_from_cam style matrices."""
    delta = np.linalg.inv(a_from_b) @ c_from_b
    cos = np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1.0, 1.0)
    return float(np.linalg.norm(delta[:3, 3])), float(np.degrees(np.arccos(cos)))


def quat_xyzw_from_rotation(R: np.ndarray) -> np.ndarray:  # (3, 3) -> (4,)
    """Shepperd's method: picks the largest of w, x, y, z to divide by, for stability."""
    R = np.asarray(R, dtype=np.float64)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    candidates = [trace, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        w = 0.5 * np.sqrt(1.0 + trace)
        x, y, z = (
            (R[2, 1] - R[1, 2]) / (4 * w),
            (R[0, 2] - R[2, 0]) / (4 * w),
            (R[1, 0] - R[0, 1]) / (4 * w),
        )
    elif k == 1:
        x = 0.5 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, y, z = (
            (R[2, 1] - R[1, 2]) / (4 * x),
            (R[0, 1] + R[1, 0]) / (4 * x),
            (R[0, 2] + R[2, 0]) / (4 * x),
        )
    elif k == 2:
        y = 0.5 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        w, x, z = (
            (R[0, 2] - R[2, 0]) / (4 * y),
            (R[0, 1] + R[1, 0]) / (4 * y),
            (R[1, 2] + R[2, 1]) / (4 * y),
        )
    else:
        z = 0.5 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        w, x, y = (
            (R[1, 0] - R[0, 1]) / (4 * z),
            (R[0, 2] + R[2, 0]) / (4 * z),
            (R[1, 2] + R[2, 1]) / (4 * z),
        )
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def rotation_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:  # (4,) -> (3, 3)
    x, y, z, w = np.asarray(quat_xyzw, dtype=np.float64) / np.linalg.norm(quat_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def check_rigid(name: str, matrix) -> np.ndarray:
    """Returns `matrix` as a (4, 4) float64 rigid transform, or raises naming `name`."""
    T = np.asarray(matrix, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise ValueError(f"{name} contains NaN or inf")
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
        raise ValueError(f"{name}: the last row must be 0 0 0 1")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: the upper-left 3x3 block is not a rotation")
    return T


def rigidity_problem(matrix, atol: float = 1e-3) -> str:
    """Why `matrix` is not a rigid transform ("" when it is, within atol: datasets' poses are
    orthonormal only to ~1e-4, 7-Scenes' KinectFusion ones for instance)."""
    T = np.asarray(matrix, dtype=np.float64)
    if T.shape != (4, 4):
        return f"shape {T.shape}, not (4, 4)"
    if not np.isfinite(T).all():
        return "NaN or inf"
    if not np.allclose(T[3], [0, 0, 0, 1], atol=atol):
        return "last row is not 0 0 0 1"
    R = T[:3, :3]
    scale = float(np.cbrt(abs(np.linalg.det(R))))
    if np.linalg.det(R) < 0:
        return "a reflection (determinant < 0)"
    if not np.allclose(R @ R.T, np.eye(3), atol=atol):
        return f"not a rotation (scale ~{scale:.3g})" if scale > 0 else "not a rotation"
    return ""


def rigid_from_quat_xyzw(quat_xyzw, translation) -> np.ndarray:  # -> (4, 4)
    T = np.eye(4)
    T[:3, :3] = rotation_from_quat_xyzw(quat_xyzw)
    T[:3, 3] = translation
    return T


def quat_wxyz_from_rotations(R: np.ndarray) -> np.ndarray:  # (M, 3, 3) -> (M, 4)
    """Vectorised rotation -> unit quaternion (w >= 0), by the same largest-component rule."""
    R = np.asarray(R, dtype=np.float64)
    m = len(R)
    trace = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    diag = np.stack([trace, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    k = np.argmax(diag, axis=1)
    q = np.empty((m, 4))
    s = np.sqrt(np.maximum(1.0 + 2 * diag[np.arange(m), k] - trace, 1e-12)) * 2  # = 4 * comp
    c0, c1, c2, c3 = k == 0, k == 1, k == 2, k == 3
    q[c0] = np.stack(
        [
            s[c0] / 4,
            (R[c0, 2, 1] - R[c0, 1, 2]) / s[c0],
            (R[c0, 0, 2] - R[c0, 2, 0]) / s[c0],
            (R[c0, 1, 0] - R[c0, 0, 1]) / s[c0],
        ],
        1,
    )
    q[c1] = np.stack(
        [
            (R[c1, 2, 1] - R[c1, 1, 2]) / s[c1],
            s[c1] / 4,
            (R[c1, 0, 1] + R[c1, 1, 0]) / s[c1],
            (R[c1, 0, 2] + R[c1, 2, 0]) / s[c1],
        ],
        1,
    )
    q[c2] = np.stack(
        [
            (R[c2, 0, 2] - R[c2, 2, 0]) / s[c2],
            (R[c2, 0, 1] + R[c2, 1, 0]) / s[c2],
            s[c2] / 4,
            (R[c2, 1, 2] + R[c2, 2, 1]) / s[c2],
        ],
        1,
    )
    q[c3] = np.stack(
        [
            (R[c3, 1, 0] - R[c3, 0, 1]) / s[c3],
            (R[c3, 0, 2] + R[c3, 2, 0]) / s[c3],
            (R[c3, 1, 2] + R[c3, 2, 1]) / s[c3],
            s[c3] / 4,
        ],
        1,
    )
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)
