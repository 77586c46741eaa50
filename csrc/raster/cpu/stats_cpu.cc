// CPU statistics pass: per-Gaussian total weight, dominated pixels and the depth-error sum
// of the paper's Eq. 5. The blending walk is the forward one; no images are written.
// A pixel is dominated by the Gaussian with the largest w_i on it (the front-most on ties).
#include <algorithm>
#include <vector>

#include "common/parallel.h"
#include "raster/cpu/binning_cpu.h"
#include "raster/raster.h"

namespace glc::raster {

template <typename T>
void StatsCpu(const GaussianParams<T>& gaussians, const Camera<T>& camera, const T* observed_depth,
              const Stats<T>& out, const Options& options) {
  ValidateCamera(camera);
  const int64_t n = gaussians.count;
  const int workers = std::max(1, std::min<int>(ResolveThreadCount(options.num_threads),
                                                static_cast<int>(std::max<int64_t>(n, 1))));
  ForwardState<T> state;
  cpu::ProjectAndBin(gaussians, camera, workers, &state);

  struct Accumulator {
    std::vector<T> weight, depth_error;
    std::vector<int32_t> dominated, valid;
  };
  std::vector<Accumulator> acc(workers);
  for (Accumulator& a : acc) {
    a.weight.assign(n, T(0));
    a.depth_error.assign(n, T(0));
    a.dominated.assign(n, 0);
    a.valid.assign(n, 0);
  }

  const int64_t tiles = static_cast<int64_t>(camera.TilesX()) * camera.TilesY();
  ParallelForStrided(tiles, workers, [&](int worker, int64_t tile) {
    Accumulator& a = acc[worker];
    const cpu::TilePixels box = cpu::PixelsOfTile(camera, tile);
    const int64_t begin = state.tile_offsets[tile], end = state.tile_offsets[tile + 1];
    for (int py = box.y0; py < box.y1; ++py) {
      for (int px = box.x0; px < box.x1; ++px) {
        T transmittance = 1, best_weight = 0;
        int32_t best = -1;
        for (int64_t k = begin; k < end; ++k) {
          const int32_t id = state.tile_gaussians[k];
          const Projected<T>& g = state.projected[id];
          T power;
          bool clamped;
          const T alpha = PixelAlpha(g, T(px), T(py), &power, &clamped);
          if (alpha == T(0)) continue;
          const BlendStep<T> step = BlendFrontToBack(transmittance, alpha);
          if (step.stop) break;
          const T w = step.weight;
          a.weight[id] += w;
          if (w > best_weight) {
            best_weight = w;
            best = id;
          }
          transmittance = step.next_transmittance;
        }
        if (best < 0) continue;
        ++a.dominated[best];
        if (observed_depth == nullptr) continue;
        const T d = observed_depth[static_cast<int64_t>(py) * camera.width + px];
        if (!(d > T(0))) continue;
        const T err = d - state.projected[best].depth;
        a.depth_error[best] += best_weight * err * err;
        ++a.valid[best];
      }
    }
  });

  for (int64_t i = 0; i < n; ++i) {
    T weight = 0, depth_error = 0;
    int32_t dominated = 0, valid = 0;
    for (const Accumulator& a : acc) {
      weight += a.weight[i];
      depth_error += a.depth_error[i];
      dominated += a.dominated[i];
      valid += a.valid[i];
    }
    if (out.total_weight) out.total_weight[i] = weight;
    if (out.depth_error_sum) out.depth_error_sum[i] = depth_error;
    if (out.dominated_pixels) out.dominated_pixels[i] = dominated;
    if (out.dominated_valid) out.dominated_valid[i] = valid;
  }
}

template void StatsCpu<float>(const GaussianParams<float>&, const Camera<float>&, const float*,
                              const Stats<float>&, const Options&);
template void StatsCpu<double>(const GaussianParams<double>&, const Camera<double>&, const double*,
                               const Stats<double>&, const Options&);

}  // namespace glc::raster
