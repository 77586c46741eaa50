#include <cub/cub.cuh>
#include <stdexcept>

#include "raster/cuda/binning.cuh"
#include "raster/cuda/common.cuh"

namespace glc::raster::cuda {
namespace {

__global__ void ProjectKernel(GaussianParams<float> g, Camera<float> intrinsics,
                              const float* cam_from_world, Projected<float>* projected,
                              int64_t* tiles_touched) {
  const int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (i >= g.count) return;
  const Camera<float> camera = LoadCamera(intrinsics, cam_from_world);
  const Projected<float> p = ProjectGaussian(g.means + 3 * i, g.quats_wxyz + 4 * i,
                                             g.log_scales + 3 * i, g.opacity_logits[i], camera);
  projected[i] = p;
  tiles_touched[i] =
      p.Visible() ? int64_t(p.tile_max_x - p.tile_min_x) * (p.tile_max_y - p.tile_min_y) : 0;
}

// Key = tile << 32 | bits of the (positive) depth: sorting the keys sorts by tile, then depth;
// the radix sort is stable and Gaussians are emitted in index order, so ties keep the lower
// index first, as in the CPU reference. Slots at or past `capacity` are not written (an
// overflowing bound, see PadKernel).
__global__ void EmitKernel(int64_t count, int tiles_x, const Projected<float>* projected,
                           const int64_t* offsets, int64_t capacity, uint64_t* keys,
                           int32_t* values) {
  const int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (i >= count) return;
  const Projected<float> p = projected[i];
  if (!p.Visible()) return;
  int64_t cursor = i == 0 ? 0 : offsets[i - 1];
  const uint64_t depth_bits = __float_as_uint(p.depth);
  for (int ty = p.tile_min_y; ty < p.tile_max_y; ++ty)
    for (int tx = p.tile_min_x; tx < p.tile_max_x; ++tx) {
      if (cursor >= capacity) return;
      keys[cursor] = (static_cast<uint64_t>(ty * tiles_x + tx) << 32) | depth_bits;
      values[cursor] = static_cast<int32_t>(i);
      ++cursor;
    }
}

// With a bound: the slots from the true count (*total, on the device) to the capacity get the
// key of the tile index `tiles` (one past the last tile), which sorts after every real key and
// which RangesKernel skips; a true count above the capacity sets the overflow flag instead.
__global__ void PadKernel(int64_t capacity, const int64_t* total, int64_t tiles, uint64_t* keys,
                          int32_t* values, int32_t* overflow) {
  const int64_t k = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (k >= capacity) return;
  const int64_t used = *total;
  if (k == 0 && used > capacity) *overflow = 1;
  if (k < used) return;
  keys[k] = static_cast<uint64_t>(tiles) << 32;
  values[k] = 0;  // a valid Gaussian index, never read: no range covers a padding slot
}

__global__ void RangesKernel(int64_t instances, int64_t tiles, const uint64_t* keys, int2* ranges) {
  const int64_t k = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (k >= instances) return;
  const int64_t tile = static_cast<int64_t>(keys[k] >> 32);
  if (tile >= tiles) return;  // padding
  if (k == 0 || static_cast<int64_t>(keys[k - 1] >> 32) != tile)
    ranges[tile].x = static_cast<int>(k);
  if (k == instances - 1 || static_cast<int64_t>(keys[k + 1] >> 32) != tile)
    ranges[tile].y = static_cast<int>(k + 1);
}

int SignificantBits(uint32_t value) {
  int bits = 0;
  while (value > 0) {
    ++bits;
    value >>= 1;
  }
  return bits;
}

template <typename T>
T* Allocate(const DeviceAllocator& allocate, int64_t count) {
  return static_cast<T*>(allocate(static_cast<size_t>(count > 0 ? count : 1) * sizeof(T)));
}

}  // namespace

Binning ProjectAndBinCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
                          const float* cam_from_world, const InstanceBound& bound,
                          const DeviceAllocator& allocate, cudaStream_t stream) {
  if (bound.capacity < 0 || bound.capacity >= (int64_t(1) << 31))
    throw std::invalid_argument("glc_slam CUDA rasterizer: instance capacity must be in [0, 2^31)");
  if (bound.capacity > 0 && bound.overflow == nullptr)
    throw std::invalid_argument(
        "glc_slam CUDA rasterizer: an instance capacity needs an overflow flag");
  const int64_t n = gaussians.count;
  const int tiles_x = camera.TilesX();
  const int64_t tiles = static_cast<int64_t>(tiles_x) * camera.TilesY();
  Binning bins;
  bins.projected = Allocate<Projected<float>>(allocate, n);
  bins.tile_ranges = Allocate<int2>(allocate, tiles);
  CheckCuda(cudaMemsetAsync(bins.tile_ranges, 0, tiles * sizeof(int2), stream), "memset");
  if (n == 0) {
    bins.tile_gaussians = Allocate<int32_t>(allocate, 1);
    return bins;
  }
  int64_t* tiles_touched = Allocate<int64_t>(allocate, n);
  int64_t* offsets = Allocate<int64_t>(allocate, n);
  constexpr int kThreads = 256;
  ProjectKernel<<<Blocks(n, kThreads), kThreads, 0, stream>>>(gaussians, camera, cam_from_world,
                                                              bins.projected, tiles_touched);
  size_t scan_bytes = 0;
  CheckCuda(cub::DeviceScan::InclusiveSum(nullptr, scan_bytes, tiles_touched, offsets, n, stream),
            "scan size");
  void* scan_temp = allocate(scan_bytes > 0 ? scan_bytes : 1);
  CheckCuda(cub::DeviceScan::InclusiveSum(scan_temp, scan_bytes, tiles_touched, offsets, n, stream),
            "scan");
  if (bound.capacity > 0) {
    bins.instances = bound.capacity;
  } else {
    // The one host sync of an unbounded render: cub's radix sort takes its item count on the
    // host. (The tile count depends on the pose and on every Gaussian's extent, so no cheap
    // bound holds in general; a caller that renders the same view repeatedly, as mapping does,
    // learns one from a counted render and passes an InstanceBound.)
    CheckCuda(cudaMemcpyAsync(&bins.instances, offsets + n - 1, sizeof(int64_t),
                              cudaMemcpyDeviceToHost, stream),
              "instance count read-back");
    CheckCuda(cudaStreamSynchronize(stream), "projection");
    if (bins.instances >= (int64_t(1) << 31))
      throw std::runtime_error("glc_slam CUDA rasterizer: more than 2^31 Gaussian-tile pairs");
  }

  const int64_t m = bins.instances;
  uint64_t* keys_in = Allocate<uint64_t>(allocate, m);
  uint64_t* keys_out = Allocate<uint64_t>(allocate, m);
  int32_t* values_in = Allocate<int32_t>(allocate, m);
  bins.tile_gaussians = Allocate<int32_t>(allocate, m);
  if (m == 0) return bins;
  EmitKernel<<<Blocks(n, kThreads), kThreads, 0, stream>>>(n, tiles_x, bins.projected, offsets, m,
                                                           keys_in, values_in);
  if (bound.capacity > 0)
    PadKernel<<<Blocks(m, kThreads), kThreads, 0, stream>>>(m, offsets + n - 1, tiles, keys_in,
                                                            values_in, bound.overflow);
  // Bits up to the padding tile index `tiles` itself, so that padding sorts last.
  const int end_bit = 32 + SignificantBits(static_cast<uint32_t>(tiles));
  size_t sort_bytes = 0;
  CheckCuda(cub::DeviceRadixSort::SortPairs(nullptr, sort_bytes, keys_in, keys_out, values_in,
                                            bins.tile_gaussians, m, 0, end_bit, stream),
            "sort size");
  void* sort_temp = allocate(sort_bytes > 0 ? sort_bytes : 1);
  CheckCuda(cub::DeviceRadixSort::SortPairs(sort_temp, sort_bytes, keys_in, keys_out, values_in,
                                            bins.tile_gaussians, m, 0, end_bit, stream),
            "sort");
  RangesKernel<<<Blocks(m, kThreads), kThreads, 0, stream>>>(m, tiles, keys_out, bins.tile_ranges);
  CheckCuda(cudaGetLastError(), "binning kernels");
  return bins;
}

}  // namespace glc::raster::cuda
