"""glc_slam.ops.sym3_eigen against LAPACK (np.linalg.eigh), including the degenerate cases
seeding meets: flat patches (a zero eigenvalue), in-plane isotropy (a double eigenvalue),
points on a line, a single repeated point (all zero) and scalar matrices."""

import numpy as np
import pytest

from glc_slam.ops.sym3_eigen import symmetric_eigen_3x3


def _random_rotations(rng, m):
    q, _ = np.linalg.qr(rng.normal(size=(m, 3, 3)))
    return q


def _from_spectrum(rng, values):  # (M, 3) -> (M, 3, 3) R diag(values) R^T
    R = _random_rotations(rng, len(values))
    return np.einsum("mij,mj,mkj->mik", R, values, R)


def _check(A, tolerance=1e-10):
    values, vectors = symmetric_eigen_3x3(A)
    reference = np.linalg.eigh(A)[0]
    norm = np.abs(A).max((1, 2))[:, None] + 1e-300
    assert (np.abs(values - reference) <= tolerance * norm).all()
    assert (np.diff(values, axis=1) >= -tolerance * norm).all()  # ascending
    residual = A @ vectors - vectors * values[:, None, :]  # A v_i = lambda_i v_i, per column
    assert (np.abs(residual).max(1) <= tolerance * norm).all()
    gram = vectors.transpose(0, 2, 1) @ vectors
    assert np.abs(gram - np.eye(3)).max() < 1e-12
    assert np.abs(np.linalg.det(vectors) - 1).max() < 1e-12  # a rotation: right-handed
    return values, vectors


def test_random_symmetric_matrices_match_lapack():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(5000, 3, 3))
    values, vectors = _check(M + M.transpose(0, 2, 1))
    # Simple eigenvalues: the same axes up to sign.
    reference = np.linalg.eigh(M + M.transpose(0, 2, 1))[1]
    alignment = np.abs((vectors * reference).sum(1))
    assert np.abs(alignment - 1).max() < 1e-8


@pytest.mark.parametrize(
    "spectrum",
    [
        (0.0, 1.0, 2.0),  # a flat patch: the normal's eigenvalue is zero
        (1e-6, 1.0, 1.0),  # in-plane isotropic: a double eigenvalue
        (1e-6, 1e-6, 1.0),  # points along a line
        (1.0, 1.0, 1.0 + 1e-9),  # three nearly equal
        (0.0, 0.0, 0.0),  # one point repeated
        (3.0, 3.0, 3.0),  # a scalar matrix
    ],
)
def test_degenerate_spectra(spectrum):
    rng = np.random.default_rng(1)
    values = np.tile(np.array(spectrum), (500, 1))
    got, vectors = _check(_from_spectrum(rng, values))
    assert np.isfinite(vectors).all()


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e6])
def test_scale_invariant(scale):
    # Seeding's covariances are ~1e-6 m^2 (millimetre neighbours); any scale must work.
    rng = np.random.default_rng(2)
    values = rng.uniform(0, 1, (1000, 3)) * scale
    _check(_from_spectrum(rng, values))


def test_neighbourhood_normal_is_the_first_axis():
    # Points on the plane z = 0.3 x: the smallest eigenvalue's axis is the plane's normal.
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.01, 0.01, (200, 8, 2))
    points = np.concatenate([xy, 0.3 * xy[..., :1]], -1)
    centred = points - points.mean(1, keepdims=True)
    _, vectors = _check(centred.transpose(0, 2, 1) @ centred / 8)
    normal = np.array([-0.3, 0.0, 1.0]) / np.hypot(0.3, 1.0)
    assert np.abs(np.abs(vectors[:, :, 0] @ normal) - 1).max() < 1e-9


def test_empty_and_bad_shapes():
    values, vectors = symmetric_eigen_3x3(np.zeros((0, 3, 3)))
    assert values.shape == (0, 3) and vectors.shape == (0, 3, 3)
    with pytest.raises(ValueError, match="matrices must be"):
        symmetric_eigen_3x3(np.zeros((4, 2, 2)))
