// Helpers every CUDA module of the core uses (raster/, align/, loss/, pose/): error checks,
// grid sizes and warp reductions. Module-specific ones (the rasterizer's tile size, camera
// loading) stay in their module.
#pragma once

#include <cuda_runtime.h>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace glc::cuda {

inline constexpr unsigned kFullMask = 0xffffffffu;

// Throws on a failed CUDA call; `what` names the step (the bindings turn it into a Python
// RuntimeError with this text).
inline void CheckCuda(cudaError_t status, const char* what) {
  if (status != cudaSuccess)
    throw std::runtime_error(std::string("glc_slam CUDA: ") + what + ": " +
                             cudaGetErrorString(status));
}

// Blocks of `threads` threads covering `items` items.
inline int Blocks(int64_t items, int threads) {
  return static_cast<int>((items + threads - 1) / threads);
}

// The sum over a full warp, in lane 0 (float or double).
template <typename T>
__device__ __forceinline__ T WarpSum(T value) {
#pragma unroll
  for (int offset = 16; offset > 0; offset /= 2)
    value += __shfl_down_sync(kFullMask, value, offset);
  return value;
}

}  // namespace glc::cuda
