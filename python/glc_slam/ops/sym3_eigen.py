"""Eigen-decomposition of many symmetric 3x3 matrices at once, in closed form.

Seeding fits a Gaussian to every new point's neighbourhood (20-40 k covariances a keyframe);
LAPACK's per-matrix call behind np.linalg.eigh costs about a microsecond a matrix there, which
vectorised closed-form arithmetic does in a fraction of that (bench/seeding_bench.py prints
both). Derivation:

Eigenvalues (trigonometric form of the characteristic cubic). With q = tr(A)/3, B = A - qI and
p = sqrt(tr(B^2)/6), the matrix C = B/p has tr C = 0 and tr C^2 = 6, so its eigenvalues are
2cos(phi), 2cos(phi + 2pi/3), 2cos(phi + 4pi/3) with cos(3phi) = det(C)/2. Hence
lambda_max = q + 2p cos(phi), lambda_min = q + 2p cos(phi + 2pi/3) and lambda_mid from the
trace. The eigenvalues carry an error of up to ~sqrt(eps) * p (acos is steep where two of
them meet), which only the first eigenvector below sees.

Eigenvectors. A vector v with (A - lambda I) v = 0 is orthogonal to every row of A - lambda I,
so it is the cross product of two rows; the pair with the largest cross product is taken
(rank 2 holds for a simple eigenvalue). Its accuracy is the eigenvalue's error over the
eigenvalue's distance to the nearest other one, so it is computed only for the end eigenvalue
(min or max) that stands farther from the middle one: that gap is at least half the spread,
so the vector is good to ~sqrt(eps). The other two eigenvectors lie in the plane orthogonal
to it; in an orthonormal basis (u, w) of that plane A restricts to the 2x2 symmetric
[[a, b], [b, c]], whose major eigenvector is (cos t, sin t) with t = atan2(2b, a - c) / 2 --
exact even when the two eigenvalues coincide (any basis of the plane is then right).
A matrix with three equal eigenvalues (p = 0) gets the identity's axes.

The eigenvalues returned are the Rayleigh quotients v^T A v of the returned vectors (as
accurate as the vectors, consistent with them), and the vectors form a right-handed
orthonormal frame (det +1), so the frame is a rotation.
"""

from __future__ import annotations

import numpy as np

# The arithmetic runs on one contiguous (M,) array per component (a vector is a tuple of
# three): elementwise NumPy on such arrays is several times faster than on (M, 3) stacks.


def _cross(a: tuple, b: tuple) -> tuple:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def _dot(a: tuple, b: tuple) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _select(mask: np.ndarray, a: tuple, b: tuple) -> tuple:  # a where mask, else b
    return tuple(np.where(mask, x, y) for x, y in zip(a, b, strict=True))


def _unit(v: tuple, fallback: tuple) -> tuple:
    """v / |v|, and `fallback` (a unit vector) where v vanishes."""
    norm = np.sqrt(_dot(v, v))
    ok = norm > 0
    inverse = 1.0 / np.where(ok, norm, 1.0)
    return tuple(np.where(ok, x * inverse, f) for x, f in zip(v, fallback, strict=True))


def _null_vector(m00, m01, m02, m11, m12, m22) -> tuple:
    """The unit vector orthogonal to the rows of the symmetric [[m00, m01, m02], [., m11,
    m12], [., ., m22]] (rank 2): the largest of the three row-pair cross products."""
    r0, r1, r2 = (m00, m01, m02), (m01, m11, m12), (m02, m12, m22)
    c01, c02, c12 = _cross(r0, r1), _cross(r0, r2), _cross(r1, r2)
    n01, n02, n12 = _dot(c01, c01), _dot(c02, c02), _dot(c12, c12)
    best = _select((n01 >= n02) & (n01 >= n12), c01, _select(n02 >= n12, c02, c12))
    return _unit(best, (1.0, 0.0, 0.0))


def symmetric_eigen_3x3(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3, 3) symmetric -> eigenvalues (M, 3) ascending and eigenvectors (M, 3, 3) as
    columns (column i belongs to eigenvalue i), each frame right-handed (det +1). Only the
    upper triangle is read: pass symmetric matrices."""
    A = np.asarray(matrices, dtype=np.float64)
    if A.ndim != 3 or A.shape[1:] != (3, 3):
        raise ValueError(f"matrices must be (M, 3, 3), got {A.shape}")
    a00, a01, a02 = (np.ascontiguousarray(A[:, 0, j]) for j in range(3))
    a11, a12, a22 = (np.ascontiguousarray(A[:, i, j]) for i, j in ((1, 1), (1, 2), (2, 2)))
    q = (a00 + a11 + a22) / 3
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6)
    isotropic = p <= 1e-300
    inverse = 1.0 / np.where(isotropic, 1.0, p)
    c00, c11, c22 = b00 * inverse, b11 * inverse, b22 * inverse
    c01, c02, c12 = a01 * inverse, a02 * inverse, a12 * inverse
    det = (
        c00 * (c11 * c22 - c12 * c12)
        - c01 * (c01 * c22 - c12 * c02)
        + c02 * (c01 * c12 - c11 * c02)
    )
    phi = np.arccos(np.clip(det / 2, -1.0, 1.0)) / 3
    lam_max = q + 2 * p * np.cos(phi)
    lam_min = q + 2 * p * np.cos(phi + 2 * np.pi / 3)
    lam_mid = 3 * q - lam_max - lam_min

    # The end eigenvalue farther from the middle one: its eigenvector by cross products.
    from_max = (lam_max - lam_mid) >= (lam_mid - lam_min)
    lam_end = np.where(from_max, lam_max, lam_min)
    end = _null_vector(a00 - lam_end, a01, a02, a11 - lam_end, a12, a22 - lam_end)
    # An orthonormal basis (u, w) of the plane orthogonal to it.
    use_x = np.abs(end[0]) < 0.9
    helper = (np.where(use_x, 1.0, 0.0), np.where(use_x, 0.0, 1.0), 0.0)
    u = _unit(_cross(end, helper), (0.0, 0.0, 1.0))
    w = _cross(end, u)

    def times_a(v: tuple) -> tuple:
        return (
            a00 * v[0] + a01 * v[1] + a02 * v[2],
            a01 * v[0] + a11 * v[1] + a12 * v[2],
            a02 * v[0] + a12 * v[1] + a22 * v[2],
        )

    Aw = times_a(w)
    t = 0.5 * np.arctan2(2 * _dot(u, Aw), _dot(u, times_a(u)) - _dot(w, Aw))
    cos_t, sin_t = np.cos(t), np.sin(t)
    # The plane's eigenvectors: of its larger eigenvalue, then of its smaller one.
    major = tuple(cos_t * x + sin_t * y for x, y in zip(u, w, strict=True))
    minor = tuple(cos_t * y - sin_t * x for x, y in zip(u, w, strict=True))

    v0 = _select(from_max, minor, end)
    v1 = _select(from_max, major, minor)
    v2 = _select(from_max, end, major)
    v0, v1, v2 = (
        _select(isotropic, axis, v) for axis, v in zip(np.eye(3), (v0, v1, v2), strict=True)
    )
    left_handed = _dot(v0, _cross(v1, v2)) < 0
    v1 = tuple(np.where(left_handed, -x, x) for x in v1)
    values = np.stack([_dot(v, times_a(v)) for v in (v0, v1, v2)], 1)
    vectors = np.stack([np.stack(v, 1) for v in (v0, v1, v2)], 2)  # columns
    return values, vectors
