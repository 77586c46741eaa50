#include "raster/cpu/binning_cpu.h"

#include <algorithm>
#include <numeric>

#include "common/parallel.h"

namespace glc::raster::cpu {

template <typename T>
void ProjectAndBin(const GaussianParams<T>& gaussians, const Camera<T>& camera, int workers,
                   ForwardState<T>* state) {
  const int64_t n = gaussians.count;
  state->camera = camera;
  state->projected.assign(n, Projected<T>{});
  ParallelForStrided(n, workers, [&](int, int64_t i) {
    state->projected[i] =
        ProjectGaussian(gaussians.means + 3 * i, gaussians.quats_wxyz + 4 * i,
                        gaussians.log_scales + 3 * i, gaussians.opacity_logits[i], camera);
  });

  std::vector<int32_t> order;
  order.reserve(n);
  for (int64_t i = 0; i < n; ++i)
    if (state->projected[i].Visible()) order.push_back(static_cast<int32_t>(i));
  std::sort(order.begin(), order.end(), [&](int32_t lhs, int32_t rhs) {
    const T dl = state->projected[lhs].depth, dr = state->projected[rhs].depth;
    return dl < dr || (dl == dr && lhs < rhs);
  });

  const int tiles_x = camera.TilesX();
  const int64_t tiles = static_cast<int64_t>(tiles_x) * camera.TilesY();
  std::vector<int64_t> counts(tiles, 0);
  for (const int32_t id : order) {
    const Projected<T>& p = state->projected[id];
    for (int ty = p.tile_min_y; ty < p.tile_max_y; ++ty)
      for (int tx = p.tile_min_x; tx < p.tile_max_x; ++tx) ++counts[ty * tiles_x + tx];
  }
  state->tile_offsets.assign(tiles + 1, 0);
  std::partial_sum(counts.begin(), counts.end(), state->tile_offsets.begin() + 1);
  state->tile_gaussians.assign(state->tile_offsets.back(), 0);
  std::vector<int64_t> cursor(state->tile_offsets.begin(), state->tile_offsets.end() - 1);
  for (const int32_t id : order) {
    const Projected<T>& p = state->projected[id];
    for (int ty = p.tile_min_y; ty < p.tile_max_y; ++ty)
      for (int tx = p.tile_min_x; tx < p.tile_max_x; ++tx)
        state->tile_gaussians[cursor[ty * tiles_x + tx]++] = id;
  }
}

template void ProjectAndBin<float>(const GaussianParams<float>&, const Camera<float>&, int,
                                   ForwardState<float>*);
template void ProjectAndBin<double>(const GaussianParams<double>&, const Camera<double>&, int,
                                    ForwardState<double>*);

}  // namespace glc::raster::cpu
