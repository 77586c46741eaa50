// SE(3) on plain double arrays, for the CPU and CUDA backends alike: the exponential map of
// a twist and the transpose of its left Jacobian applied to a vector (what a gradient with
// respect to the twist needs). glc_slam/ops/se3.py is the same math in NumPy.
//
// A twist xi = (rho, phi) has the translation first (metres), then the rotation (radians),
// and acts on the left of a pose: exp(xi^) T. With K = phi^ and t = |phi|,
//
//   exp(xi^) = [R  V rho; 0 1],   R = I + a K + b K^2,   V = I + b K + c K^2,
//
//   a = sin t / t,  b = (1 - cos t) / t^2,  c = (t - sin t) / t^3.
//
// The left Jacobian, exp((xi + d)^) = exp((J(xi) d)^) exp(xi^) + O(|d|^2), is
//
//   J(xi) = [[V, Q], [0, V]],
//   Q = rho^/2 + c (K P + P K + K P K) + d (K^2 P + P K^2 - 3 K P K) + e (K P K^2 + K^2 P K),
//
// P = rho^, d = (t^2 + 2 cos t - 2) / (2 t^4), e = (2 t - 3 sin t + t cos t) / (2 t^5)
// (Barfoot, "State Estimation for Robotics" (2017), eq. 7.86). Below t = 1e-2 the closed
// forms cancel digits; their Taylor series to t^6 are exact to double rounding there.
// Matrices are row-major.
#pragma once

#include <cmath>

#include "common/host_device.h"

namespace glc::pose {

inline constexpr double kSmallAngle = 1e-2;

struct Se3Coefficients {
  double a, b, c, d, e;
};

GLC_HOST_DEVICE Se3Coefficients CoefficientsOf(double t) {
  const double t2 = t * t;
  if (t < kSmallAngle) {
    const double t4 = t2 * t2, t6 = t4 * t2;
    return {1.0 - t2 / 6.0 + t4 / 120.0 - t6 / 5040.0, 0.5 - t2 / 24.0 + t4 / 720.0 - t6 / 40320.0,
            1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0 - t6 / 362880.0,
            1.0 / 24.0 - t2 / 720.0 + t4 / 40320.0 - t6 / 3628800.0,
            1.0 / 120.0 - t2 / 2520.0 + t4 / 120960.0 - t6 / 9979200.0};
  }
  const double s = sin(t), c = cos(t);
  return {s / t, (1.0 - c) / t2, (t - s) / (t2 * t), (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2),
          (2.0 * t - 3.0 * s + t * c) / (2.0 * t2 * t2 * t)};
}

// out = v^ (3x3).
GLC_HOST_DEVICE void Hat(const double* v, double* out) {
  out[0] = 0.0, out[1] = -v[2], out[2] = v[1];
  out[3] = v[2], out[4] = 0.0, out[5] = -v[0];
  out[6] = -v[1], out[7] = v[0], out[8] = 0.0;
}

// out = A B for n x n matrices (out must not alias A or B).
GLC_HOST_DEVICE void MatMul(const double* A, const double* B, int n, double* out) {
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      double sum = 0.0;
      for (int k = 0; k < n; ++k) sum += A[i * n + k] * B[k * n + j];
      out[i * n + j] = sum;
    }
}

// out = exp(xi^) (4x4).
GLC_HOST_DEVICE void Se3Exp(const double* xi, double* out) {
  const double* rho = xi;
  const double* phi = xi + 3;
  const Se3Coefficients k =
      CoefficientsOf(sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]));
  double K[9], K2[9];
  Hat(phi, K);
  MatMul(K, K, 3, K2);
  for (int i = 0; i < 3; ++i) {
    double t = 0.0;
    for (int j = 0; j < 3; ++j) {
      const double identity = i == j ? 1.0 : 0.0;
      out[4 * i + j] = identity + k.a * K[3 * i + j] + k.b * K2[3 * i + j];
      t += (identity + k.b * K[3 * i + j] + k.c * K2[3 * i + j]) * rho[j];
    }
    out[4 * i + 3] = t;
  }
  out[12] = 0.0, out[13] = 0.0, out[14] = 0.0, out[15] = 1.0;
}

// out = J(xi)^T w (6-vectors).
GLC_HOST_DEVICE void Se3LeftJacobianTransposeTimes(const double* xi, const double* w, double* out) {
  const double* rho = xi;
  const double* phi = xi + 3;
  const Se3Coefficients k =
      CoefficientsOf(sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]));
  double K[9], P[9], KK[9], KP[9], PK[9], KPK[9], KKP[9], PKK[9], KPKK[9], KKPK[9];
  Hat(phi, K);
  Hat(rho, P);
  MatMul(K, K, 3, KK);
  MatMul(K, P, 3, KP);
  MatMul(P, K, 3, PK);
  MatMul(KP, K, 3, KPK);
  MatMul(KK, P, 3, KKP);
  MatMul(P, KK, 3, PKK);
  MatMul(KPK, K, 3, KPKK);
  MatMul(K, KPK, 3, KKPK);
  double V[9], Q[9];
  for (int n = 0; n < 9; ++n) {
    const double identity = n % 4 == 0 ? 1.0 : 0.0;
    V[n] = identity + k.b * K[n] + k.c * KK[n];
    Q[n] = 0.5 * P[n] + k.c * (KP[n] + PK[n] + KPK[n]) + k.d * (KKP[n] + PKK[n] - 3.0 * KPK[n]) +
           k.e * (KPKK[n] + KKPK[n]);
  }
  // J^T = [[V^T, 0], [Q^T, V^T]]: out_rho = V^T w_rho, out_phi = Q^T w_rho + V^T w_phi.
  for (int j = 0; j < 3; ++j) {
    double top = 0.0, bottom = 0.0;
    for (int i = 0; i < 3; ++i) {
      top += V[3 * i + j] * w[i];
      bottom += Q[3 * i + j] * w[i] + V[3 * i + j] * w[3 + i];
    }
    out[j] = top;
    out[3 + j] = bottom;
  }
}

}  // namespace glc::pose
