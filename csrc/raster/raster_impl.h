// The rasterizer's math, written once and used by the CPU reference and the CUDA kernels.
//
// THE MODEL (later checks assume exactly this; change it only together with every backend
// and the pure-torch reference in tests/python/reference_renderer.py):
//
//   per Gaussian i, with parameters mean (3), quat_wxyz (4, any norm > 0), log_scale (3),
//   opacity_logit (1), color (3):
//     opacity o      = sigmoid(opacity_logit)
//     scale s        = exp(log_scale)
//     R              = rotation of quat_wxyz / |quat_wxyz|
//     Sigma          = R S S^T R^T,                 S = diag(s)
//     p_cam (X,Y,Z)  = W mean + t,                  cam_from_world = [W t; 0 1]
//     culled when Z < 0.01 m (kNearPlane), when the mean lies outside the view frustum widened
//       by 30 % (|X/Z| > 1.3 max(cx + 0.5, W - 0.5 - cx) / fx, likewise for Y/Z with fy, cy, H;
//       without it a splat just in front of the camera plane but far off-axis projects to an
//       ellipse that covers the whole image), or when any projected quantity is not finite
//     J              = [fx/Z, 0, -fx X/Z^2; 0, fy/Z, -fy Y/Z^2]     (pinhole Jacobian at p_cam)
//     Sigma_2d       = J W Sigma W^T J^T + 0.3 I   (EWA splatting with a low-pass filter)
//     conic          = Sigma_2d^-1 = [a b; b c]
//     mean_2d (u, v) = (fx X/Z + cx, fy Y/Z + cy)  (OpenCV: integer coordinates are pixel
//                                                    centres; pixel (row py, column px) is
//                                                    evaluated at the point (px, py))
//     extent r       = 3 sqrt(lambda_max(Sigma_2d)); the Gaussian is binned into every 16x16
//                      tile that intersects the square [u - r, u + r] x [v - r, v + r] and is
//                      evaluated on the pixels of those tiles only.
//   per pixel, over the binned Gaussians in increasing Z of their means (ties: lower index):
//     d              = (u - px, v - py)
//     power          = -1/2 (a dx^2 + 2 b dx dy + c dy^2)
//     alpha_i        = min(0.99, o exp(power)); skipped when alpha_i < 1/255
//     T_1 = 1, T_{i+1} = T_i (1 - alpha_i); blending stops before the first Gaussian whose
//                      T_{i+1} would be < 1e-4 (that Gaussian is not blended)
//     w_i            = alpha_i T_i
//     color          = sum w_i color_i + T_final background
//     depth          = sum w_i Z_i        (not divided by alpha)
//     depth_sq       = sum w_i Z_i^2
//     alpha          = sum w_i
#pragma once

#include <cmath>
#include <cstdint>

#include "common/host_device.h"

namespace glc::raster {

inline constexpr int kTileSize = 16;
inline constexpr double kNearPlane = 0.01;
inline constexpr double kLowPass = 0.3;
inline constexpr double kAlphaMax = 0.99;
inline constexpr double kAlphaMin = 1.0 / 255.0;
inline constexpr double kTransmittanceMin = 1e-4;
inline constexpr double kExtentSigmas = 3.0;
inline constexpr double kFrustumMargin = 1.3;

// Pinhole camera. cam_from_world is row-major 3x4 [W | t] (the last row of the 4x4 is 0 0 0 1).
template <typename T>
struct Camera {
  T cam_from_world[12];
  T fx, fy, cx, cy;
  int width, height;

  GLC_HOST_DEVICE int TilesX() const { return (width + kTileSize - 1) / kTileSize; }
  GLC_HOST_DEVICE int TilesY() const { return (height + kTileSize - 1) / kTileSize; }
};

// What projection keeps of one Gaussian. tile_min/tile_max is the half-open tile rectangle;
// the Gaussian is visible iff it is non-empty.
template <typename T>
struct Projected {
  T u, v;         // mean_2d, pixels
  T a, b, c;      // conic [a b; b c]
  T depth;        // Z of the mean in the camera frame, metres
  T opacity;      // sigmoid(opacity_logit)
  T power_floor;  // log(1/255 / opacity): where power is below it, alpha < 1/255 (no exp)
  int32_t tile_min_x, tile_min_y, tile_max_x, tile_max_y;

  GLC_HOST_DEVICE bool Visible() const {
    return tile_min_x < tile_max_x && tile_min_y < tile_max_y;
  }
};

// Gradient of the loss w.r.t. the projected quantities of one Gaussian, summed over pixels.
template <typename T>
struct ProjectedGrad {
  T u = 0, v = 0;
  T a = 0, b = 0, c = 0;  // w.r.t. the conic parameters (b counted once, as in `power`)
  T depth = 0;            // through the depth and depth_sq channels
  T opacity = 0;
};

// ---------------------------------------------------------------------------------------------
// Small fixed-size helpers (row-major arrays).

// Precision-preserving math: float arguments stay float (expf, not exp) on host and device.
GLC_HOST_DEVICE float Exp(float x) { return expf(x); }
GLC_HOST_DEVICE double Exp(double x) { return exp(x); }
GLC_HOST_DEVICE float Sqrt(float x) { return sqrtf(x); }
GLC_HOST_DEVICE double Sqrt(double x) { return sqrt(x); }
GLC_HOST_DEVICE float Floor(float x) { return floorf(x); }
GLC_HOST_DEVICE float Log(float x) { return logf(x); }
GLC_HOST_DEVICE double Log(double x) { return log(x); }
GLC_HOST_DEVICE double Floor(double x) { return floor(x); }

template <typename T>
GLC_HOST_DEVICE T Sigmoid(T x) {
  return T(1) / (T(1) + Exp(-x));
}

// R from a unit quaternion (w, x, y, z).
template <typename T>
GLC_HOST_DEVICE void RotationFromUnitQuat(const T q[4], T R[3][3]) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  R[0][0] = 1 - 2 * (y * y + z * z);
  R[0][1] = 2 * (x * y - w * z);
  R[0][2] = 2 * (x * z + w * y);
  R[1][0] = 2 * (x * y + w * z);
  R[1][1] = 1 - 2 * (x * x + z * z);
  R[1][2] = 2 * (y * z - w * x);
  R[2][0] = 2 * (x * z - w * y);
  R[2][1] = 2 * (y * z + w * x);
  R[2][2] = 1 - 2 * (x * x + y * y);
}

// Sigma = M M^T with M = R diag(s).
template <typename T>
GLC_HOST_DEVICE void CovarianceWorld(const T R[3][3], const T s[3], T M[3][3], T Sigma[3][3]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) M[i][j] = R[i][j] * s[j];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k) sum += M[i][k] * M[j][k];
      Sigma[i][j] = sum;
    }
}

// out = A B A^T for a 3x3 (or 2x3 with rows=2) A and a symmetric 3x3 B.
template <typename T, int Rows>
GLC_HOST_DEVICE void Sandwich(const T A[Rows][3], const T B[3][3], T out[Rows][Rows]) {
  T AB[Rows][3];
  for (int i = 0; i < Rows; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k) sum += A[i][k] * B[k][j];
      AB[i][j] = sum;
    }
  for (int i = 0; i < Rows; ++i)
    for (int j = 0; j < Rows; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k) sum += AB[i][k] * A[j][k];
      out[i][j] = sum;
    }
}

template <typename T>
GLC_HOST_DEVICE bool IsFinite(T x) {
  return x - x == T(0);  // false for inf and NaN; works in device code and with fast-math off
}

template <typename T>
GLC_HOST_DEVICE int32_t ClampTile(T value, int32_t upper) {
  // value is a (possibly huge or negative) tile coordinate; clamp before converting.
  if (!(value > T(0))) return 0;
  if (value > T(upper)) return upper;
  return static_cast<int32_t>(value);
}

// ---------------------------------------------------------------------------------------------
// Forward projection of one Gaussian. Returns a Projected whose tile rectangle is empty when
// the Gaussian is culled.

template <typename T>
GLC_HOST_DEVICE Projected<T> ProjectGaussian(const T mean[3], const T quat_wxyz[4],
                                             const T log_scale[3], T opacity_logit,
                                             const Camera<T>& cam) {
  Projected<T> out{};
  out.tile_min_x = out.tile_min_y = out.tile_max_x = out.tile_max_y = 0;
  const T* P = cam.cam_from_world;
  const T X = P[0] * mean[0] + P[1] * mean[1] + P[2] * mean[2] + P[3];
  const T Y = P[4] * mean[0] + P[5] * mean[1] + P[6] * mean[2] + P[7];
  const T Z = P[8] * mean[0] + P[9] * mean[1] + P[10] * mean[2] + P[11];
  if (!(Z >= T(kNearPlane)) || !IsFinite(X) || !IsFinite(Y) || !IsFinite(Z)) return out;
  const T half_w = cam.cx + T(0.5) > T(cam.width) - T(0.5) - cam.cx
                       ? cam.cx + T(0.5)
                       : T(cam.width) - T(0.5) - cam.cx;
  const T half_h = cam.cy + T(0.5) > T(cam.height) - T(0.5) - cam.cy
                       ? cam.cy + T(0.5)
                       : T(cam.height) - T(0.5) - cam.cy;
  const T x_over_z = X / Z, y_over_z = Y / Z;
  if (!(x_over_z * cam.fx <= T(kFrustumMargin) * half_w &&
        -x_over_z * cam.fx <= T(kFrustumMargin) * half_w) ||
      !(y_over_z * cam.fy <= T(kFrustumMargin) * half_h &&
        -y_over_z * cam.fy <= T(kFrustumMargin) * half_h))
    return out;

  const T qnorm = Sqrt(quat_wxyz[0] * quat_wxyz[0] + quat_wxyz[1] * quat_wxyz[1] +
                       quat_wxyz[2] * quat_wxyz[2] + quat_wxyz[3] * quat_wxyz[3]);
  if (!(qnorm > T(0)) || !IsFinite(qnorm)) return out;
  const T q[4] = {quat_wxyz[0] / qnorm, quat_wxyz[1] / qnorm, quat_wxyz[2] / qnorm,
                  quat_wxyz[3] / qnorm};
  T R[3][3], M[3][3], Sigma[3][3];
  RotationFromUnitQuat(q, R);
  const T s[3] = {Exp(log_scale[0]), Exp(log_scale[1]), Exp(log_scale[2])};
  CovarianceWorld(R, s, M, Sigma);

  const T W[3][3] = {{P[0], P[1], P[2]}, {P[4], P[5], P[6]}, {P[8], P[9], P[10]}};
  T Sigma_cam[3][3];
  Sandwich<T, 3>(W, Sigma, Sigma_cam);
  const T inv_z = T(1) / Z;
  const T J[2][3] = {{cam.fx * inv_z, 0, -cam.fx * X * inv_z * inv_z},
                     {0, cam.fy * inv_z, -cam.fy * Y * inv_z * inv_z}};
  T S2[2][2];
  Sandwich<T, 2>(J, Sigma_cam, S2);
  S2[0][0] += T(kLowPass);
  S2[1][1] += T(kLowPass);
  const T det = S2[0][0] * S2[1][1] - S2[0][1] * S2[0][1];
  if (!(det > T(0)) || !IsFinite(det)) return out;

  out.u = cam.fx * X * inv_z + cam.cx;
  out.v = cam.fy * Y * inv_z + cam.cy;
  out.a = S2[1][1] / det;
  out.b = -S2[0][1] / det;
  out.c = S2[0][0] / det;
  out.depth = Z;
  out.opacity = Sigmoid(opacity_logit);
  if (!IsFinite(out.u) || !IsFinite(out.v) || !(out.opacity > T(0))) return out;
  out.power_floor = Log(T(kAlphaMin) / out.opacity);

  const T mid = T(0.5) * (S2[0][0] + S2[1][1]);
  const T disc = mid * mid - det;
  const T lambda_max = mid + Sqrt(disc > T(0) ? disc : T(0));
  const T radius = T(kExtentSigmas) * Sqrt(lambda_max);
  const int32_t tiles_x = cam.TilesX(), tiles_y = cam.TilesY();
  out.tile_min_x = ClampTile(Floor((out.u - radius) / T(kTileSize)), tiles_x);
  out.tile_max_x = ClampTile(Floor((out.u + radius) / T(kTileSize)) + T(1), tiles_x);
  out.tile_min_y = ClampTile(Floor((out.v - radius) / T(kTileSize)), tiles_y);
  out.tile_max_y = ClampTile(Floor((out.v + radius) / T(kTileSize)) + T(1), tiles_y);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Per-pixel evaluation.
//
// Returns alpha for pixel (px, py), or 0 when the Gaussian is skipped there (alpha < 1/255).
// `clamped` tells whether the 0.99 cap was hit (alpha then has no gradient).
template <typename T>
GLC_HOST_DEVICE T PixelAlpha(const Projected<T>& g, T px, T py, T* power_out, bool* clamped) {
  const T dx = g.u - px, dy = g.v - py;
  const T power = T(-0.5) * (g.a * dx * dx + g.c * dy * dy) - g.b * dx * dy;
  *power_out = power;
  *clamped = false;
  // The early-out only skips work: a Gaussian that passes it still meets the exact test.
  if (power > T(0) || power < g.power_floor) return T(0);
  T alpha = g.opacity * Exp(power);
  if (alpha > T(kAlphaMax)) {
    alpha = T(kAlphaMax);
    *clamped = true;
  }
  return alpha < T(kAlphaMin) ? T(0) : alpha;
}

// Back-propagates dL/dalpha of one pixel into the projected quantities.
//   alpha = o exp(power) (unclamped), power = -1/2 (a dx^2 + c dy^2) - b dx dy,
//   dx = u - px, dy = v - py
//   dalpha/do = exp(power) = alpha / o,  dalpha/dpower = alpha
//   dpower/du = -(a dx + b dy), dpower/dv = -(b dx + c dy),
//   dpower/da = -dx^2 / 2, dpower/db = -dx dy, dpower/dc = -dy^2 / 2
template <typename T>
GLC_HOST_DEVICE void PixelAlphaBackward(const Projected<T>& g, T px, T py, T alpha, T d_alpha,
                                        ProjectedGrad<T>* grad) {
  const T dx = g.u - px, dy = g.v - py;
  const T d_power = d_alpha * alpha;
  grad->opacity += d_alpha * alpha / g.opacity;
  grad->u += -d_power * (g.a * dx + g.b * dy);
  grad->v += -d_power * (g.b * dx + g.c * dy);
  grad->a += T(-0.5) * d_power * dx * dx;
  grad->b += -d_power * dx * dy;
  grad->c += T(-0.5) * d_power * dy * dy;
}

// ---------------------------------------------------------------------------------------------
// Compositing: one step front to back (forward and statistics passes) and its inverse back
// to front (backward pass). Every pass calls these, so they blend the same Gaussians.
//
// A pixel's Gaussians, in depth order, are blended front to back:
//   out = sum_i w_i f_i + T_final (background, 0, 0, 0),   f_i = (color_i, Z_i, Z_i^2, 1),
//   w_i = alpha_i T_i,   T_i = prod_{j<i} (1 - alpha_j),
// and blending stops at the first Gaussian whose step would take the transmittance below
// kTransmittanceMin: that Gaussian and every one behind it are left out (T_final is the
// transmittance before it).
template <typename T>
struct BlendStep {
  T weight;              // w_i = alpha_i T_i
  T next_transmittance;  // T_{i+1} = T_i (1 - alpha_i)
  bool stop;             // T_{i+1} < kTransmittanceMin: this Gaussian is not blended
};

template <typename T>
GLC_HOST_DEVICE BlendStep<T> BlendFrontToBack(T transmittance, T alpha) {
  const T next = transmittance * (T(1) - alpha);
  return {alpha * transmittance, next, next < T(kTransmittanceMin)};
}

// Backward, per pixel with upstream gradient g = (g_color (3), g_depth, g_depth_sq, g_alpha):
//   dL/dalpha_i = T_i (g . f_i) - S_i / (1 - alpha_i),
//   S_i = sum_{j>i} w_j (g . f_j) + T_final (g_color . background)
// because every later weight w_j and T_final carry the factor (1 - alpha_i). Walking the list
// back to front from T_final, S is a running scalar ("later": S_i before the step, the caller
// adds w_i (g . f_i) after it) and T_i = T_{i+1} / (1 - alpha_i) (alpha <= kAlphaMax keeps
// the division finite). The other gradients follow from w_i:
//   dL/dcolor_i = w_i g_color,  dL/dZ_i = w_i (g_depth + 2 Z_i g_depth_sq),
//   dL/dbackground = sum over pixels of T_final g_color.
template <typename T>
struct UnblendStep {
  T transmittance;  // T_i, in front of this Gaussian
  T weight;         // w_i
  T d_alpha;        // dL/dalpha_i
};

template <typename T>
GLC_HOST_DEVICE UnblendStep<T> UnblendBackToFront(T transmittance_behind, T alpha, T g_dot_f,
                                                  T later) {
  const T transmittance = transmittance_behind / (T(1) - alpha);
  return {transmittance, alpha * transmittance, transmittance * g_dot_f - later / (T(1) - alpha)};
}

// ---------------------------------------------------------------------------------------------
// Backward of ProjectGaussian.
//
// Given G = dL/d(projected quantities), produces dL/d(mean, quat_wxyz, log_scale,
// opacity_logit) and adds dL/dW (3x3) and dL/dt (3) of cam_from_world = [W t] into d_W, d_t.
//
// Derivation (symmetric-matrix gradients; for a symmetric parameter matrix A the gradient
// G_A is the symmetric matrix with dL = tr(G_A dA)):
//   conic A = Sigma_2d^-1, with the parameter b appearing twice in A:
//       G_A = [dL/da, dL/db / 2; dL/db / 2, dL/dc]
//       dA = -A dSigma_2d A              =>  G_Sigma2d = -A G_A A
//   Sigma_2d = J Sigma_cam J^T + 0.3 I   =>  G_Sigma_cam = J^T G_Sigma2d J,
//                                            G_J = 2 G_Sigma2d J Sigma_cam
//   Sigma_cam = W Sigma W^T              =>  G_Sigma = W^T G_Sigma_cam W,
//                                            G_W += 2 G_Sigma_cam W Sigma
//   Sigma = M M^T, M = R diag(s)         =>  G_M = 2 G_Sigma M,
//                                            G_R[i][j] = G_M[i][j] s_j,
//                                            dL/ds_j = sum_i G_M[i][j] R[i][j]
//   s = exp(log_scale)                   =>  dL/dlog_scale = dL/ds * s
//   R(q_unit) — the entries of RotationFromUnitQuat differentiated one by one;
//   q_unit = q / |q|                     =>  dL/dq = (G_qu - q_unit (q_unit . G_qu)) / |q|
//   J(X, Y, Z): J00 = fx/Z, J02 = -fx X/Z^2, J11 = fy/Z, J12 = -fy Y/Z^2
//   u = fx X/Z + cx, v = fy Y/Z + cy
//   p_cam = W mean + t                   =>  dL/dmean = W^T dL/dp_cam, G_W += dL/dp_cam mean^T,
//                                            dL/dt += dL/dp_cam
//   o = sigmoid(logit)                   =>  dL/dlogit = dL/do o (1 - o)
template <typename T>
GLC_HOST_DEVICE void ProjectGaussianBackward(const T mean[3], const T quat_wxyz[4],
                                             const T log_scale[3], const Camera<T>& cam,
                                             const Projected<T>& proj, const ProjectedGrad<T>& G,
                                             T d_mean[3], T d_quat[4], T d_log_scale[3],
                                             T* d_opacity_logit, T d_W[3][3], T d_t[3]) {
  const T* P = cam.cam_from_world;
  const T W[3][3] = {{P[0], P[1], P[2]}, {P[4], P[5], P[6]}, {P[8], P[9], P[10]}};
  const T X = P[0] * mean[0] + P[1] * mean[1] + P[2] * mean[2] + P[3];
  const T Y = P[4] * mean[0] + P[5] * mean[1] + P[6] * mean[2] + P[7];
  const T Z = P[8] * mean[0] + P[9] * mean[1] + P[10] * mean[2] + P[11];

  const T qnorm = Sqrt(quat_wxyz[0] * quat_wxyz[0] + quat_wxyz[1] * quat_wxyz[1] +
                       quat_wxyz[2] * quat_wxyz[2] + quat_wxyz[3] * quat_wxyz[3]);
  const T q[4] = {quat_wxyz[0] / qnorm, quat_wxyz[1] / qnorm, quat_wxyz[2] / qnorm,
                  quat_wxyz[3] / qnorm};
  T R[3][3], M[3][3], Sigma[3][3], Sigma_cam[3][3];
  RotationFromUnitQuat(q, R);
  const T s[3] = {Exp(log_scale[0]), Exp(log_scale[1]), Exp(log_scale[2])};
  CovarianceWorld(R, s, M, Sigma);
  Sandwich<T, 3>(W, Sigma, Sigma_cam);
  const T inv_z = T(1) / Z;
  const T J[2][3] = {{cam.fx * inv_z, 0, -cam.fx * X * inv_z * inv_z},
                     {0, cam.fy * inv_z, -cam.fy * Y * inv_z * inv_z}};

  // Conic -> Sigma_2d.
  const T A[2][2] = {{proj.a, proj.b}, {proj.b, proj.c}};
  const T GA[2][2] = {{G.a, T(0.5) * G.b}, {T(0.5) * G.b, G.c}};
  T AGA[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      T sum = 0;
      for (int k = 0; k < 2; ++k)
        for (int l = 0; l < 2; ++l) sum += A[i][k] * GA[k][l] * A[l][j];
      AGA[i][j] = -sum;
    }
  // Sigma_2d -> Sigma_cam and J.
  T G_Sigma_cam[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 2; ++k)
        for (int l = 0; l < 2; ++l) sum += J[k][i] * AGA[k][l] * J[l][j];
      G_Sigma_cam[i][j] = sum;
    }
  T G_J[2][3];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 2; ++k)
        for (int l = 0; l < 3; ++l) sum += AGA[i][k] * J[k][l] * Sigma_cam[l][j];
      G_J[i][j] = 2 * sum;
    }
  // Sigma_cam -> Sigma and W.
  T G_Sigma[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) sum += W[k][i] * G_Sigma_cam[k][l] * W[l][j];
      G_Sigma[i][j] = sum;
    }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) sum += G_Sigma_cam[i][k] * W[k][l] * Sigma[l][j];
      d_W[i][j] += 2 * sum;
    }
  // Sigma -> M -> (R, s).
  T G_M[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      T sum = 0;
      for (int k = 0; k < 3; ++k) sum += G_Sigma[i][k] * M[k][j];
      G_M[i][j] = 2 * sum;
    }
  T G_R[3][3];
  for (int j = 0; j < 3; ++j) {
    T ds = 0;
    for (int i = 0; i < 3; ++i) {
      G_R[i][j] = G_M[i][j] * s[j];
      ds += G_M[i][j] * R[i][j];
    }
    d_log_scale[j] = ds * s[j];
  }
  // R -> unit quaternion -> quaternion.
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  const T gw = 2 * (-z * G_R[0][1] + y * G_R[0][2] + z * G_R[1][0] - x * G_R[1][2] - y * G_R[2][0] +
                    x * G_R[2][1]);
  const T gx = 2 * (y * G_R[0][1] + z * G_R[0][2] + y * G_R[1][0] - 2 * x * G_R[1][1] -
                    w * G_R[1][2] + z * G_R[2][0] + w * G_R[2][1] - 2 * x * G_R[2][2]);
  const T gy = 2 * (-2 * y * G_R[0][0] + x * G_R[0][1] + w * G_R[0][2] + x * G_R[1][0] +
                    z * G_R[1][2] - w * G_R[2][0] + z * G_R[2][1] - 2 * y * G_R[2][2]);
  const T gz = 2 * (-2 * z * G_R[0][0] - w * G_R[0][1] + x * G_R[0][2] + w * G_R[1][0] -
                    2 * z * G_R[1][1] + y * G_R[1][2] + x * G_R[2][0] + y * G_R[2][1]);
  const T dot = w * gw + x * gx + y * gy + z * gz;
  d_quat[0] = (gw - w * dot) / qnorm;
  d_quat[1] = (gx - x * dot) / qnorm;
  d_quat[2] = (gy - y * dot) / qnorm;
  d_quat[3] = (gz - z * dot) / qnorm;

  // (J, u, v, depth) -> p_cam.
  const T inv_z2 = inv_z * inv_z, inv_z3 = inv_z2 * inv_z;
  T d_p[3];
  d_p[0] = G_J[0][2] * (-cam.fx * inv_z2) + G.u * cam.fx * inv_z;
  d_p[1] = G_J[1][2] * (-cam.fy * inv_z2) + G.v * cam.fy * inv_z;
  d_p[2] = G_J[0][0] * (-cam.fx * inv_z2) + G_J[1][1] * (-cam.fy * inv_z2) +
           G_J[0][2] * (2 * cam.fx * X * inv_z3) + G_J[1][2] * (2 * cam.fy * Y * inv_z3) -
           G.u * cam.fx * X * inv_z2 - G.v * cam.fy * Y * inv_z2 + G.depth;
  // p_cam -> mean, W, t.
  for (int j = 0; j < 3; ++j) d_mean[j] = W[0][j] * d_p[0] + W[1][j] * d_p[1] + W[2][j] * d_p[2];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) d_W[i][j] += d_p[i] * mean[j];
    d_t[i] += d_p[i];
  }
  *d_opacity_logit = G.opacity * proj.opacity * (T(1) - proj.opacity);
}

}  // namespace glc::raster
