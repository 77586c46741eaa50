// Helpers of the CUDA rasterizer kernels (the ones every CUDA module uses:
// common/cuda_helpers.cuh).
#pragma once

#include <cuda_runtime.h>

#include "common/cuda_helpers.cuh"
#include "raster/raster_impl.h"

namespace glc::raster::cuda {

using glc::cuda::Blocks;
using glc::cuda::CheckCuda;
using glc::cuda::kFullMask;
using glc::cuda::WarpSum;

inline constexpr int kBlockPixels = kTileSize * kTileSize;  // one thread per pixel of a tile

// The camera with its pose loaded from device memory (row-major 4x4, last row ignored).
__device__ __forceinline__ Camera<float> LoadCamera(const Camera<float>& intrinsics,
                                                    const float* cam_from_world) {
  Camera<float> camera = intrinsics;
#pragma unroll
  for (int k = 0; k < 12; ++k) camera.cam_from_world[k] = cam_from_world[k];
  return camera;
}

}  // namespace glc::raster::cuda
