#include "raster/cpu/binning_cpu.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <type_traits>
#include <vector>

#include "common/parallel.h"

namespace glc::raster::cpu {

namespace {

// The visible Gaussians' indices in increasing depth, ties by lower index.
//
// A stable LSD radix sort, 8 bits a pass, of the depths' bit patterns: a visible Gaussian's
// depth is finite and >= kNearPlane > 0, and positive IEEE numbers order as their bits do
// read as unsigned integers. Starting from index order, a stable sort leaves equal depths in
// index order, so the result is exactly the (depth, index) order. A pass whose digit is the
// same for every key (the exponent's high byte, mostly) is skipped. On 128 k depths this took
// a sixth of the time of std::sort on the indices compared through `projected` (a cache miss
// a comparison; a one-off check), the order used before; in a render of 400 k Gaussians at
// 120x90 the forward pass is ~15 % faster (BENCHMARKS.md, rasterizer).
template <typename T>
std::vector<int32_t> VisibleInDepthOrder(const std::vector<Projected<T>>& projected) {
  using Key = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;
  static_assert(sizeof(Key) == sizeof(T), "depth bits as an unsigned key");
  std::vector<int32_t> order;
  std::vector<Key> keys;
  order.reserve(projected.size());
  keys.reserve(projected.size());
  for (size_t i = 0; i < projected.size(); ++i) {
    if (!projected[i].Visible()) continue;
    Key bits;
    std::memcpy(&bits, &projected[i].depth, sizeof(Key));
    keys.push_back(bits);
    order.push_back(static_cast<int32_t>(i));
  }
  const size_t m = order.size();
  std::vector<Key> keys_out(m);
  std::vector<int32_t> order_out(m);
  for (int shift = 0; shift < static_cast<int>(8 * sizeof(Key)); shift += 8) {
    std::array<size_t, 257> start{};  // start[d + 1]: how many keys have digit d
    for (const Key key : keys) ++start[((key >> shift) & 0xff) + 1];
    if (std::find(start.begin() + 1, start.end(), m) != start.end()) continue;
    std::partial_sum(start.begin(), start.end(), start.begin());
    for (size_t k = 0; k < m; ++k) {
      const size_t to = start[(keys[k] >> shift) & 0xff]++;
      keys_out[to] = keys[k];
      order_out[to] = order[k];
    }
    keys.swap(keys_out);
    order.swap(order_out);
  }
  return order;
}

}  // namespace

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

  const std::vector<int32_t> order = VisibleInDepthOrder(state->projected);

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
