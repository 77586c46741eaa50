// CPU reference forward pass: project, bin, then blend every tile's pixels front to back.
#include <algorithm>

#include "common/check.h"
#include "common/parallel.h"
#include "raster/cpu/binning_cpu.h"
#include "raster/raster.h"

namespace glc::raster {

template <typename T>
std::unique_ptr<ForwardState<T>> ForwardCpu(const GaussianParams<T>& gaussians,
                                            const Camera<T>& camera, const T background[3],
                                            const Images<T>& out, const Options& options) {
  ValidateCamera(camera);
  GLC_CHECK_ARG(gaussians.count >= 0, "the number of Gaussians must be >= 0");
  const int workers = ResolveThreadCount(options.num_threads);
  auto state = std::make_unique<ForwardState<T>>();
  cpu::ProjectAndBin(gaussians, camera, workers, state.get());
  const int64_t pixels = static_cast<int64_t>(camera.width) * camera.height;
  state->final_transmittance.assign(pixels, T(1));
  state->list_end.assign(pixels, 0);

  const int64_t tiles = static_cast<int64_t>(camera.TilesX()) * camera.TilesY();
  ParallelForStrided(tiles, workers, [&](int, int64_t tile) {
    const cpu::TilePixels box = cpu::PixelsOfTile(camera, tile);
    const int64_t begin = state->tile_offsets[tile], end = state->tile_offsets[tile + 1];
    for (int py = box.y0; py < box.y1; ++py) {
      for (int px = box.x0; px < box.x1; ++px) {
        T transmittance = 1, rgb[3] = {0, 0, 0}, depth = 0, depth_sq = 0, weight_sum = 0;
        int64_t k = begin;
        for (; k < end; ++k) {
          const Projected<T>& g = state->projected[state->tile_gaussians[k]];
          T power;
          bool clamped;
          const T alpha = PixelAlpha(g, T(px), T(py), &power, &clamped);
          if (alpha == T(0)) continue;
          const BlendStep<T> step = BlendFrontToBack(transmittance, alpha);
          if (step.stop) break;
          const T w = step.weight;
          const T* color = gaussians.colors + 3 * state->tile_gaussians[k];
          for (int ch = 0; ch < 3; ++ch) rgb[ch] += w * color[ch];
          depth += w * g.depth;
          depth_sq += w * g.depth * g.depth;
          weight_sum += w;
          transmittance = step.next_transmittance;
        }
        const int64_t pixel = static_cast<int64_t>(py) * camera.width + px;
        state->final_transmittance[pixel] = transmittance;
        state->list_end[pixel] = static_cast<int32_t>(k - begin);
        for (int ch = 0; ch < 3; ++ch)
          out.color[3 * pixel + ch] = rgb[ch] + transmittance * background[ch];
        out.depth[pixel] = depth;
        out.depth_sq[pixel] = depth_sq;
        out.alpha[pixel] = weight_sum;
      }
    }
  });
  return state;
}

template std::unique_ptr<ForwardState<float>> ForwardCpu<float>(const GaussianParams<float>&,
                                                                const Camera<float>&,
                                                                const float[3],
                                                                const Images<float>&,
                                                                const Options&);
template std::unique_ptr<ForwardState<double>> ForwardCpu<double>(const GaussianParams<double>&,
                                                                  const Camera<double>&,
                                                                  const double[3],
                                                                  const Images<double>&,
                                                                  const Options&);

}  // namespace glc::raster
