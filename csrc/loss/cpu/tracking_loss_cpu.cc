// CPU reference of the fused tracking loss. The median is std::nth_element at (|M| - 1) / 2
// (torch.nanmedian's lower median); the loss sum is accumulated per worker in double over
// contiguous row blocks and added in worker order, so the result does not depend on
// scheduling.
#include <algorithm>
#include <cmath>
#include <vector>

#include "common/check.h"
#include "common/parallel.h"
#include "loss/tracking_loss.h"

namespace glc::loss {
namespace {

float LowerMedianOfMasked(const TrackingLossInputs& in, const TrackingLossParams& params,
                          int64_t* masked) {
  std::vector<float> errors;
  errors.reserve(static_cast<size_t>(in.pixels));
  for (int64_t p = 0; p < in.pixels; ++p) {
    const PixelTerms t = Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
    if (t.in_mask) errors.push_back(t.depth_error);
  }
  *masked = static_cast<int64_t>(errors.size());
  if (errors.empty()) return 0.0f;
  const auto middle = errors.begin() + (errors.size() - 1) / 2;
  std::nth_element(errors.begin(), middle, errors.end());
  return *middle;
}

}  // namespace

void ValidateTrackingLossParams(const TrackingLossParams& params) {
  GLC_CHECK_ARG(std::isfinite(params.color_weight) && params.color_weight >= 0.0f &&
                    params.color_weight <= 1.0f,
                "tracking loss: color_weight must be in [0, 1], got ", params.color_weight);
  GLC_CHECK_ARG(std::isfinite(params.alpha_threshold) && params.alpha_threshold >= 0.0f &&
                    params.alpha_threshold <= 1.0f,
                "tracking loss: alpha_threshold must be in [0, 1], got ", params.alpha_threshold);
  GLC_CHECK_ARG(std::isfinite(params.inlier_factor) && params.inlier_factor > 0.0f,
                "tracking loss: inlier_factor must be finite and > 0, got ", params.inlier_factor);
}

TrackingLossValue TrackingLossCpu(const TrackingLossInputs& in, const TrackingLossParams& params,
                                  int num_threads) {
  ValidateTrackingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "tracking loss: the images have no pixels");
  TrackingLossValue value;
  value.median = LowerMedianOfMasked(in, params, &value.masked);
  const float bound = InlierBound(value.median, params);
  const int workers = PixelWorkers(in.pixels, num_threads);
  const int64_t chunks = PixelChunks(in.pixels);
  std::vector<double> partial(static_cast<size_t>(chunks), 0.0);
  ParallelForStrided(chunks, workers, [&](int, int64_t chunk) {
    const int64_t end = std::min(in.pixels, (chunk + 1) * kChunkPixels);
    double sum = 0.0;
    for (int64_t p = chunk * kChunkPixels; p < end; ++p) {
      const PixelTerms t =
          Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
      if (t.in_mask && t.depth_error < bound)
        sum += PixelLoss(in.rendered_color, in.observed_color, p, t.depth_error, params);
    }
    partial[static_cast<size_t>(chunk)] = sum;
  });
  double total = 0.0;
  for (const double s : partial) total += s;
  value.loss = static_cast<float>(total / static_cast<double>(in.pixels));
  return value;
}

void TrackingLossBackwardCpu(const TrackingLossInputs& in, const TrackingLossParams& params,
                             float median, float grad_loss, const TrackingLossGrads& grads,
                             int num_threads) {
  ValidateTrackingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "tracking loss: the images have no pixels");
  const float bound = InlierBound(median, params);
  const float scale = grad_loss / static_cast<float>(in.pixels);
  const int64_t chunks = PixelChunks(in.pixels);
  ParallelForStrided(chunks, PixelWorkers(in.pixels, num_threads), [&](int, int64_t chunk) {
    const int64_t end = std::min(in.pixels, (chunk + 1) * kChunkPixels);
    for (int64_t p = chunk * kChunkPixels; p < end; ++p) {
      const PixelTerms t =
          Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
      PixelGrads(in.rendered_color, in.observed_color, in.rendered_alpha, p, t,
                 t.in_mask && t.depth_error < bound, scale, grads.rendered_color,
                 grads.rendered_depth, params);
    }
  });
}

}  // namespace glc::loss
