#include <cub/cub.cuh>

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
// index first, as in the CPU reference.
__global__ void EmitKernel(int64_t count, int tiles_x, const Projected<float>* projected,
                           const int64_t* offsets, uint64_t* keys, int32_t* values) {
  const int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (i >= count) return;
  const Projected<float> p = projected[i];
  if (!p.Visible()) return;
  int64_t cursor = i == 0 ? 0 : offsets[i - 1];
  const uint64_t depth_bits = __float_as_uint(p.depth);
  for (int ty = p.tile_min_y; ty < p.tile_max_y; ++ty)
    for (int tx = p.tile_min_x; tx < p.tile_max_x; ++tx) {
      keys[cursor] = (static_cast<uint64_t>(ty * tiles_x + tx) << 32) | depth_bits;
      values[cursor] = static_cast<int32_t>(i);
      ++cursor;
    }
}

__global__ void RangesKernel(int64_t instances, const uint64_t* keys, int2* ranges) {
  const int64_t k = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  if (k >= instances) return;
  const int tile = static_cast<int>(keys[k] >> 32);
  if (k == 0 || static_cast<int>(keys[k - 1] >> 32) != tile) ranges[tile].x = static_cast<int>(k);
  if (k == instances - 1 || static_cast<int>(keys[k + 1] >> 32) != tile)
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
                          const float* cam_from_world, const DeviceAllocator& allocate,
                          cudaStream_t stream) {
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
  // The one host sync of a render. cub's radix sort takes its item count on the host; an
  // upper-bound allocation instead would sort the padding as well, and an overflow of the
  // bound (the tile count depends on the pose, so no cheap bound holds) could only be noticed
  // by reading a flag back: a sync too, or, deferred, the renders since then redone. So the
  // count is read here, and a render is not captured in a CUDA graph.
  CheckCuda(cudaMemcpyAsync(&bins.instances, offsets + n - 1, sizeof(int64_t),
                            cudaMemcpyDeviceToHost, stream),
            "instance count read-back");
  CheckCuda(cudaStreamSynchronize(stream), "projection");
  if (bins.instances >= (int64_t(1) << 31))
    throw std::runtime_error("glc_slam CUDA rasterizer: more than 2^31 Gaussian-tile pairs");

  const int64_t m = bins.instances;
  uint64_t* keys_in = Allocate<uint64_t>(allocate, m);
  uint64_t* keys_out = Allocate<uint64_t>(allocate, m);
  int32_t* values_in = Allocate<int32_t>(allocate, m);
  bins.tile_gaussians = Allocate<int32_t>(allocate, m);
  if (m == 0) return bins;
  EmitKernel<<<Blocks(n, kThreads), kThreads, 0, stream>>>(n, tiles_x, bins.projected, offsets,
                                                           keys_in, values_in);
  const int end_bit = 32 + SignificantBits(static_cast<uint32_t>(tiles));
  size_t sort_bytes = 0;
  CheckCuda(cub::DeviceRadixSort::SortPairs(nullptr, sort_bytes, keys_in, keys_out, values_in,
                                            bins.tile_gaussians, m, 0, end_bit, stream),
            "sort size");
  void* sort_temp = allocate(sort_bytes > 0 ? sort_bytes : 1);
  CheckCuda(cub::DeviceRadixSort::SortPairs(sort_temp, sort_bytes, keys_in, keys_out, values_in,
                                            bins.tile_gaussians, m, 0, end_bit, stream),
            "sort");
  RangesKernel<<<Blocks(m, kThreads), kThreads, 0, stream>>>(m, keys_out, bins.tile_ranges);
  CheckCuda(cudaGetLastError(), "binning kernels");
  return bins;
}

}  // namespace glc::raster::cuda
