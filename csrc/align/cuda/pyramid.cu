// CUDA backend of the aligner's pyramid (the math: pyramid_impl.h): per level one kernel that
// fills intensity, depth (and alpha) and one for the gradients, one thread per output pixel,
// all on the caller's stream with no read-back.
#include "align/pyramid.h"
#include "common/cuda_helpers.cuh"

namespace glc::align::cuda {
namespace {

using glc::cuda::Blocks;
using glc::cuda::CheckCuda;

constexpr int kThreads = 256;

__global__ void FinestKernel(PyramidSource source, PyramidPlanes out) {
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p < static_cast<int64_t>(out.width) * out.height) FinestPixel(source, out, p);
}

__global__ void HalveKernel(PyramidPlanes fine, PyramidPlanes coarse, float depth_jump) {
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p >= static_cast<int64_t>(coarse.width) * coarse.height) return;
  HalvePixel(fine, coarse, depth_jump, static_cast<int>(p % coarse.width),
             static_cast<int>(p / coarse.width));
}

__global__ void GradientKernel(PyramidPlanes level) {
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p >= static_cast<int64_t>(level.width) * level.height) return;
  GradientPixel(level, static_cast<int>(p % level.width), static_cast<int>(p / level.width));
}

}  // namespace

void BuildPyramidCuda(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                      float depth_jump, uintptr_t stream_handle) {
  ValidatePyramid(source, levels, depth_jump);
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  for (size_t l = 0; l < levels.size(); ++l) {
    const PyramidPlanes& level = levels[l];
    const int blocks = Blocks(static_cast<int64_t>(level.width) * level.height, kThreads);
    if (l == 0)
      FinestKernel<<<blocks, kThreads, 0, stream>>>(source, level);
    else
      HalveKernel<<<blocks, kThreads, 0, stream>>>(levels[l - 1], level, depth_jump);
    CheckCuda(cudaGetLastError(), "pyramid level");
    if (level.grad_x == nullptr) continue;
    GradientKernel<<<blocks, kThreads, 0, stream>>>(level);
    CheckCuda(cudaGetLastError(), "pyramid gradients");
  }
}

}  // namespace glc::align::cuda
