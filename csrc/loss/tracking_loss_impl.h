// The tracking loss of glc_slam/tracking.py (the paper's Eq. 7), per pixel, written once for
// the CPU reference and the CUDA kernels.
//
// Per pixel p, from the rendered colour C_hat, depth sum S = sum w Z and alpha A, and the
// observed colour C and depth D:
//
//   D_hat   = S / max(A, eps)                     eps = 1e-6 (A is treated as a constant)
//   e_d     = |D_hat - D|,   e_c = (1/3) sum_k |C_hat_k - C_k|
//   M       = [A > alpha_threshold] [D > 0] [e_d is not NaN]
//   m       = the lower median of e_d over M      (torch.nanmedian; 0 when M is empty)
//   w       = M [e_d < inlier_factor m]
//   L       = sum_p w (lambda e_c + (1 - lambda) e_d) / P,      P = H W
//
// M and m do not depend on the inputs differentiably (they are masks and an order
// statistic; torch's reference detaches them), so
//
//   dL/dC_hat_k = w lambda sign(C_hat_k - C_k) / (3 P)
//   dL/dS       = w (1 - lambda) sign(D_hat - D) / (max(A, eps) P)
//   dL/dA       = 0.
//
// Pixels with w = 0 contribute exactly nothing (not 0 x NaN): a NaN in an unused pixel stays
// out of the loss.
#pragma once

#include <cstdint>

#include "common/host_device.h"

namespace glc::loss {

// Set from glc_slam.config.TrackingConfig (no defaults here, so that there is one source).
struct TrackingLossParams {
  float color_weight = 0.0f;     // lambda in [0, 1]
  float alpha_threshold = 0.0f;  // in [0, 1]
  float inlier_factor = 0.0f;    // > 0
};

inline constexpr float kAlphaFloor = 1e-6f;
// Radix-select key of a pixel outside M: above every finite non-negative float's bit pattern.
inline constexpr uint32_t kMaskedKey = 0xffffffffu;

GLC_HOST_DEVICE float NormalisedDepth(float depth_sum, float alpha) {
  return depth_sum / (alpha < kAlphaFloor ? kAlphaFloor : alpha);
}

GLC_HOST_DEVICE bool InMask(float alpha, float observed_depth, const TrackingLossParams& params) {
  return alpha > params.alpha_threshold && observed_depth > 0.0f;
}

GLC_HOST_DEVICE float Abs(float x) { return x < 0.0f ? -x : x; }

GLC_HOST_DEVICE float Sign(float x) { return x > 0.0f ? 1.0f : (x < 0.0f ? -1.0f : 0.0f); }

// The inlier bound inlier_factor x m (e_d must be strictly below it).
GLC_HOST_DEVICE float InlierBound(float median, const TrackingLossParams& params) {
  return params.inlier_factor * median;
}

// All the per-pixel quantities of one pixel p.
struct PixelTerms {
  float depth_residual;  // D_hat - D
  float depth_error;     // e_d
  bool in_mask;          // M (a NaN error is left out, as torch.nanmedian does)
};

GLC_HOST_DEVICE PixelTerms Terms(const float* depth_sum, const float* alpha,
                                 const float* observed_depth, int64_t p,
                                 const TrackingLossParams& params) {
  PixelTerms t;
  t.depth_residual = NormalisedDepth(depth_sum[p], alpha[p]) - observed_depth[p];
  t.depth_error = Abs(t.depth_residual);
  t.in_mask = InMask(alpha[p], observed_depth[p], params) && t.depth_error == t.depth_error;
  return t;
}

// w (lambda e_c + (1 - lambda) e_d) for a pixel with w = 1.
GLC_HOST_DEVICE float PixelLoss(const float* rendered_color, const float* observed_color, int64_t p,
                                float depth_error, const TrackingLossParams& params) {
  float color_error = 0.0f;
  for (int k = 0; k < 3; ++k)
    color_error += Abs(rendered_color[3 * p + k] - observed_color[3 * p + k]);
  color_error /= 3.0f;
  return params.color_weight * color_error + (1.0f - params.color_weight) * depth_error;
}

// Writes dL/dC_hat (3 values) and dL/dS of pixel p, scaled by g = dLoss_total/dL / P.
GLC_HOST_DEVICE void PixelGrads(const float* rendered_color, const float* observed_color,
                                const float* alpha, int64_t p, const PixelTerms& t, bool inlier,
                                float scale, float* grad_color, float* grad_depth_sum,
                                const TrackingLossParams& params) {
  if (!inlier) {
    for (int k = 0; k < 3; ++k) grad_color[3 * p + k] = 0.0f;
    grad_depth_sum[p] = 0.0f;
    return;
  }
  const float color_scale = params.color_weight * scale / 3.0f;
  for (int k = 0; k < 3; ++k)
    grad_color[3 * p + k] =
        color_scale * Sign(rendered_color[3 * p + k] - observed_color[3 * p + k]);
  const float a = alpha[p];
  grad_depth_sum[p] = (1.0f - params.color_weight) * scale * Sign(t.depth_residual) /
                      (a < kAlphaFloor ? kAlphaFloor : a);
}

}  // namespace glc::loss
