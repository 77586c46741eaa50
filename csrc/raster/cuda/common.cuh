// Helpers shared by the CUDA rasterizer kernels.
#pragma once

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "raster/raster_impl.h"

namespace glc::raster::cuda {

inline constexpr int kBlockPixels = kTileSize * kTileSize;  // one thread per pixel of a tile
inline constexpr unsigned kFullMask = 0xffffffffu;

inline void CheckCuda(cudaError_t status, const char* what) {
  if (status != cudaSuccess)
    throw std::runtime_error(std::string("glc_slam CUDA rasterizer: ") + what + ": " +
                             cudaGetErrorString(status));
}

inline int Blocks(int64_t items, int threads) {
  return static_cast<int>((items + threads - 1) / threads);
}

// The camera with its pose loaded from device memory (row-major 4x4, last row ignored).
__device__ __forceinline__ Camera<float> LoadCamera(const Camera<float>& intrinsics,
                                                    const float* cam_from_world) {
  Camera<float> camera = intrinsics;
#pragma unroll
  for (int k = 0; k < 12; ++k) camera.cam_from_world[k] = cam_from_world[k];
  return camera;
}

__device__ __forceinline__ float WarpSum(float value) {
#pragma unroll
  for (int offset = 16; offset > 0; offset /= 2)
    value += __shfl_down_sync(kFullMask, value, offset);
  return value;
}

}  // namespace glc::raster::cuda
