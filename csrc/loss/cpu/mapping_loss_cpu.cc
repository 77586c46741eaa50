// CPU reference of the fused mapping loss terms. Sums are accumulated per chunk in double and
// added in chunk order, so the result does not depend on scheduling.
#include <algorithm>
#include <cmath>
#include <vector>

#include "common/check.h"
#include "common/cpu_dispatch.h"
#include "common/parallel.h"
#include "loss/mapping_loss.h"

namespace glc::loss {
namespace {

// The sums of pixels [begin, end): float within the chunk (4096 pixels: relative rounding
// ~1e-6), double across chunks.
GLC_CPU_HOT MappingPixelSums ChunkSums(const MappingLossInputs& in, const MappingLossParams& params,
                                       int64_t begin, int64_t end) {
  float weighted = 0.0f, weight = 0.0f, valid = 0.0f, color = 0.0f;
  for (int64_t p = begin; p < end; ++p) {
    const MappingPixelTerms t =
        MappingPixel(in.rendered_color, in.rendered_depth, in.rendered_depth_sq, in.rendered_alpha,
                     in.observed_color, in.observed_depth, p, params);
    weighted += t.weighted_depth_error;
    weight += t.weight;
    valid += t.valid;
    color += t.color_error;
  }
  MappingPixelSums sum;
  sum.weighted_depth_error = weighted;
  sum.weight = weight;
  sum.valid = valid;
  sum.color_error = color;
  return sum;
}

GLC_CPU_HOT void ChunkGrads(const MappingLossInputs& in, const MappingLossParams& params,
                            int64_t begin, int64_t end, MappingGradScales scales,
                            const MappingLossGrads& grads) {
  for (int64_t p = begin; p < end; ++p)
    MappingPixelGrads(in.rendered_color, in.rendered_depth, in.rendered_depth_sq, in.rendered_alpha,
                      in.observed_color, in.observed_depth, p, scales, params, grads.rendered_color,
                      grads.rendered_depth);
}

}  // namespace

void ValidateMappingLossParams(const MappingLossParams& params) {
  GLC_CHECK_ARG(std::isfinite(params.color_l1_weight) && params.color_l1_weight >= 0.0f,
                "mapping loss: color_l1_weight must be finite and >= 0, got ",
                params.color_l1_weight);
  GLC_CHECK_ARG(std::isfinite(params.depth_weight) && params.depth_weight >= 0.0f,
                "mapping loss: depth_weight must be finite and >= 0, got ", params.depth_weight);
  GLC_CHECK_ARG(std::isfinite(params.uncertainty_floor) && params.uncertainty_floor > 0.0f,
                "mapping loss: uncertainty_floor must be finite and > 0, got ",
                params.uncertainty_floor);
}

float MappingLossCpu(const MappingLossInputs& in, const MappingLossParams& params,
                     float* depth_scale, int num_threads) {
  ValidateMappingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "mapping loss: the images have no pixels");
  const int64_t chunks = PixelChunks(in.pixels);
  std::vector<MappingPixelSums> partial(static_cast<size_t>(chunks));
  ParallelForStrided(chunks, PixelWorkers(in.pixels, num_threads), [&](int, int64_t chunk) {
    const int64_t end = std::min(in.pixels, (chunk + 1) * kChunkPixels);
    const MappingPixelSums sum = ChunkSums(in, params, chunk * kChunkPixels, end);
    partial[static_cast<size_t>(chunk)] = sum;
  });
  MappingPixelSums total;
  for (const MappingPixelSums& s : partial) {
    total.weighted_depth_error += s.weighted_depth_error;
    total.weight += s.weight;
    total.valid += s.valid;
    total.color_error += s.color_error;
  }
  const double scale = MappingDepthScale(total.weight, total.valid);
  *depth_scale = static_cast<float>(scale);
  return static_cast<float>(MappingLossValue(total, scale, in.pixels, params));
}

void MappingLossBackwardCpu(const MappingLossInputs& in, const MappingLossParams& params,
                            float depth_scale, float grad_loss, const MappingLossGrads& grads,
                            int num_threads) {
  ValidateMappingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "mapping loss: the images have no pixels");
  const MappingGradScales scales = MappingScales(grad_loss, depth_scale, in.pixels, params);
  const int64_t chunks = PixelChunks(in.pixels);
  ParallelForStrided(chunks, PixelWorkers(in.pixels, num_threads), [&](int, int64_t chunk) {
    const int64_t end = std::min(in.pixels, (chunk + 1) * kChunkPixels);
    ChunkGrads(in, params, chunk * kChunkPixels, end, scales, grads);
  });
}

}  // namespace glc::loss
