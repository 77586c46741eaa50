// Public API of the fused mapping loss terms (the model: mapping_loss_impl.h): the depth term
// weighted by the rendered uncertainty and the colour L1 of Eq. 10-13 in one pass, instead of
// the ~20 elementwise and reduction operations of the torch formulation and their backward
// (tests/python/reference_losses.py).
#pragma once

#include <cstddef>
#include <cstdint>

#include "loss/mapping_loss_impl.h"

namespace glc::loss {

// All row-major float32, P = H W pixels, on the backend's device.
struct MappingLossInputs {
  const float* rendered_color = nullptr;     // (H, W, 3)
  const float* rendered_depth = nullptr;     // (H, W) sum w Z
  const float* rendered_depth_sq = nullptr;  // (H, W) sum w Z^2
  const float* rendered_alpha = nullptr;     // (H, W)
  const float* observed_color = nullptr;     // (H, W, 3)
  const float* observed_depth = nullptr;     // (H, W) metres, 0 = invalid
  int64_t pixels = 0;
};

struct MappingLossGrads {
  float* rendered_color = nullptr;  // (H, W, 3)
  float* rendered_depth = nullptr;  // (H, W)
};

// Throws std::invalid_argument naming the parameter when one is not finite or out of range.
void ValidateMappingLossParams(const MappingLossParams& params);

// CPU reference: -> L; *depth_scale = s (the backward pass's scalar).
float MappingLossCpu(const MappingLossInputs& in, const MappingLossParams& params,
                     float* depth_scale, int num_threads);
void MappingLossBackwardCpu(const MappingLossInputs& in, const MappingLossParams& params,
                            float depth_scale, float grad_loss, const MappingLossGrads& grads,
                            int num_threads);

namespace cuda {

size_t MappingLossWorkspaceBytes(int64_t pixels);

// loss (1,) and depth_scale (1,) are device outputs: no host read-back. Two launches.
void MappingLossCuda(const MappingLossInputs& in, const MappingLossParams& params, float* loss,
                     float* depth_scale, void* workspace, uintptr_t stream);
// depth_scale (1,) and grad_loss (1,) are device pointers. One launch.
void MappingLossBackwardCuda(const MappingLossInputs& in, const MappingLossParams& params,
                             const float* depth_scale, const float* grad_loss,
                             const MappingLossGrads& grads, uintptr_t stream);

}  // namespace cuda
}  // namespace glc::loss
