// The per-pixel part of the mapping loss of glc_slam/slam/mapping.py (the paper's Eq. 10-13),
// written once for the CPU reference and the CUDA kernels. SSIM and the scale regulariser
// stay in torch (glc_slam.ops.ssim; a per-Gaussian mean).
//
// Per pixel p, from the rendered colour C_hat, depth sum S = sum w Z, its second moment
// Q = sum w Z^2 and alpha A, and the observed colour C and depth D:
//
//   U     = max(Q - 2 D S + D^2 A, u_floor)      Eq. 4 (treated as a constant: detached)
//   a     = [D > 0] / U
//   e     = S - D                                 (the raw sum, as the torch formulation)
//   N     = max(#{D > 0}, 1),   P = H W
//   L_d   = sum_p a |e| / (N max(sum_p a / N, 1e-12))        Eq. 10 with the weights of mean 1
//   L_c1  = sum_p sum_k |C_hat_k - C_k| / (3 P)               the L1 half of Eq. 11
//   L     = w_c1 L_c1 + w_d L_d
//
// with w_c1 = lambda_color (1 - lambda_ssim) and w_d = lambda_depth. With
// s = 1 / (N max(sum a / N, 1e-12)) from the forward pass:
//
//   dL/dC_hat_k = w_c1 sign(C_hat_k - C_k) / (3 P)
//   dL/dS       = w_d a sign(e) s
//   dL/dQ = dL/dA = 0 (U is detached).
#pragma once

#include <cmath>
#include <cstdint>

#include "common/host_device.h"

namespace glc::loss {

// Set from glc_slam.config.MappingConfig (no defaults here, so that there is one source).
struct MappingLossParams {
  float color_l1_weight = 0.0f;    // w_c1 >= 0
  float depth_weight = 0.0f;       // w_d >= 0
  float uncertainty_floor = 0.0f;  // u_floor > 0, m^2
};

inline constexpr double kMeanWeightFloor = 1e-12;

// What one pixel adds to the sums: a |e|, a, [D > 0], sum_k |C_hat_k - C_k| (float per
// pixel; the backends accumulate them in double, the CPU per 4096-pixel chunk in float first).
struct MappingPixelTerms {
  float weighted_depth_error = 0.0f;
  float weight = 0.0f;
  float valid = 0.0f;
  float color_error = 0.0f;
};

// The whole image's sums.
struct MappingPixelSums {
  double weighted_depth_error = 0.0;
  double weight = 0.0;
  double valid = 0.0;
  double color_error = 0.0;
};

// a of the header comment. Arithmetic without branches (fmaxf: a NaN U takes the floor; then
// 1 / U is finite, and the mask multiplies it): the CPU loop vectorises.
GLC_HOST_DEVICE float MappingDepthWeight(float depth_sum, float depth_sq, float alpha,
                                         float observed_depth, const MappingLossParams& params) {
  const float u =
      fmaxf(depth_sq - 2.0f * observed_depth * depth_sum + observed_depth * observed_depth * alpha,
            params.uncertainty_floor);
  return static_cast<float>(observed_depth > 0.0f) / u;
}

// Branch-free (compare and select: the CPU loops vectorise, random signs cost no mispredicted
// branches).
GLC_HOST_DEVICE float MappingAbs(float x) { return fabsf(x); }
GLC_HOST_DEVICE float MappingSign(float x) {
  return static_cast<float>(x > 0.0f) - static_cast<float>(x < 0.0f);
}

GLC_HOST_DEVICE MappingPixelTerms MappingPixel(const float* color, const float* depth_sum,
                                               const float* depth_sq, const float* alpha,
                                               const float* observed_color,
                                               const float* observed_depth, int64_t p,
                                               const MappingLossParams& params) {
  MappingPixelTerms t;
  if (observed_depth[p] > 0.0f) {  // else a = 0, and a NaN error stays out
    t.weight = MappingDepthWeight(depth_sum[p], depth_sq[p], alpha[p], observed_depth[p], params);
    t.weighted_depth_error = t.weight * MappingAbs(depth_sum[p] - observed_depth[p]);
    t.valid = 1.0f;
  }
  const float* c = color + 3 * p;
  const float* o = observed_color + 3 * p;
  t.color_error = MappingAbs(c[0] - o[0]) + MappingAbs(c[1] - o[1]) + MappingAbs(c[2] - o[2]);
  return t;
}

// s of the header comment, from the whole image's sums.
GLC_HOST_DEVICE double MappingDepthScale(double weight_sum, double valid_count) {
  const double n = valid_count < 1.0 ? 1.0 : valid_count;
  const double mean = weight_sum / n;
  return 1.0 / (n * (mean < kMeanWeightFloor ? kMeanWeightFloor : mean));
}

GLC_HOST_DEVICE double MappingLossValue(const MappingPixelSums& total, double depth_scale,
                                        int64_t pixels, const MappingLossParams& params) {
  return params.color_l1_weight * total.color_error / (3.0 * static_cast<double>(pixels)) +
         params.depth_weight * total.weighted_depth_error * depth_scale;
}

// The backward pass's two factors, once per call: g w_c1 / (3 P) and g w_d s, with
// g = dLoss_total/dL.
struct MappingGradScales {
  float color;
  float depth;
};

GLC_HOST_DEVICE MappingGradScales MappingScales(float grad_loss, float depth_scale, int64_t pixels,
                                                const MappingLossParams& params) {
  return {grad_loss * params.color_l1_weight / (3.0f * static_cast<float>(pixels)),
          grad_loss * params.depth_weight * depth_scale};
}

// dL/dC_hat (3 values) and dL/dS of pixel p.
GLC_HOST_DEVICE void MappingPixelGrads(const float* color, const float* depth_sum,
                                       const float* depth_sq, const float* alpha,
                                       const float* observed_color, const float* observed_depth,
                                       int64_t p, const MappingGradScales& scales,
                                       const MappingLossParams& params, float* grad_color,
                                       float* grad_depth_sum) {
  for (int k = 0; k < 3; ++k)
    grad_color[3 * p + k] =
        scales.color * MappingSign(color[3 * p + k] - observed_color[3 * p + k]);
  // sign(NaN) = 0: a NaN rendered depth gets no gradient, not a NaN one.
  const float a =
      MappingDepthWeight(depth_sum[p], depth_sq[p], alpha[p], observed_depth[p], params);
  const float grad_depth = scales.depth * a * MappingSign(depth_sum[p] - observed_depth[p]);
  grad_depth_sum[p] = grad_depth;
}

}  // namespace glc::loss
