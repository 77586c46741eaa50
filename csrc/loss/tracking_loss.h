// Public API of the fused tracking loss (the model: tracking_loss_impl.h). One call replaces
// the ~25 elementwise, reduction and median operations of the torch formulation and their
// backward (tests/python/reference_losses.py); on the GPU that is 8 forward + 1 backward
// launches instead, and no host read-back.
#pragma once

#include <cstddef>
#include <cstdint>

#include "loss/tracking_loss_impl.h"

namespace glc::loss {

// All (H, W[, 3]) row-major float32 arrays, P = H W pixels, on the backend's device.
struct TrackingLossInputs {
  const float* rendered_color = nullptr;  // (H, W, 3)
  const float* rendered_depth = nullptr;  // (H, W) sum w Z (not divided by alpha)
  const float* rendered_alpha = nullptr;  // (H, W)
  const float* observed_color = nullptr;  // (H, W, 3)
  const float* observed_depth = nullptr;  // (H, W) metres, 0 = invalid
  int64_t pixels = 0;                     // P
};

struct TrackingLossGrads {
  float* rendered_color = nullptr;  // (H, W, 3)
  float* rendered_depth = nullptr;  // (H, W)
};

struct TrackingLossValue {
  float loss = 0.0f;
  float median = 0.0f;  // m (0 when no pixel is in M)
  int64_t masked = 0;   // |M|
};

// Throws std::invalid_argument naming the parameter when one is not finite or out of range.
void ValidateTrackingLossParams(const TrackingLossParams& params);

// CPU reference.
TrackingLossValue TrackingLossCpu(const TrackingLossInputs& in, const TrackingLossParams& params,
                                  int num_threads);

// grad_loss = dOut/dL; m from the forward pass.
void TrackingLossBackwardCpu(const TrackingLossInputs& in, const TrackingLossParams& params,
                             float median, float grad_loss, const TrackingLossGrads& grads,
                             int num_threads);

namespace cuda {

// Device scratch the forward pass needs for P pixels (the caller allocates it).
size_t TrackingLossWorkspaceBytes(int64_t pixels);

// Everything stays on the device: loss (1,) and median (1,) are device outputs; the median
// is the exact lower median, found by a three-pass radix select over the errors' bit
// patterns (no sort, no host read-back).
void TrackingLossCuda(const TrackingLossInputs& in, const TrackingLossParams& params, float* loss,
                      float* median, void* workspace, uintptr_t stream);

// median (1,) and grad_loss (1,) are device pointers.
void TrackingLossBackwardCuda(const TrackingLossInputs& in, const TrackingLossParams& params,
                              const float* median, const float* grad_loss,
                              const TrackingLossGrads& grads, uintptr_t stream);

}  // namespace cuda
}  // namespace glc::loss
