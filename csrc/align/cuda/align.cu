// CUDA backend of the dense RGB-D aligner (the model: align_impl.h).
//
// One evaluation = two launches and one small read-back: a grid-stride kernel over the
// live pixels of the level (a fixed grid of at most kMaxBlocks blocks, each thread summing
// its pixels in double, then warp shuffles and the block's warps in order), and one block
// that adds the per-block sums in block order. The order of every addition depends only on
// the image size, so results are identical from run to run.
#include <algorithm>

#include "align/align.h"
#include "common/cuda_helpers.cuh"

namespace glc::align::cuda {
namespace {

using glc::cuda::Blocks;
using glc::cuda::CheckCuda;
using glc::cuda::WarpSum;

constexpr int kThreads = 256;
constexpr int kWarps = kThreads / 32;
constexpr int kMaxBlocks = 256;

struct References {
  AlignImage images[kMaxReferences];
  RigidTransform<float> ref_from_live[kMaxReferences];
  int count;
};

__global__ void __launch_bounds__(kThreads)
    EvaluateKernel(LevelCamera camera, AlignImage live, References refs, AlignParams params,
                   int64_t pixels, double* block_sums) {
  double acc[kSumCount];
#pragma unroll
  for (int k = 0; k < kSumCount; ++k) acc[k] = 0.0;
  const int64_t stride = static_cast<int64_t>(gridDim.x) * blockDim.x;
  for (int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x; p < pixels;
       p += stride)
    AccumulatePixel<float, double>(camera, live, refs.images, refs.ref_from_live, refs.count, p,
                                   params, acc);
  __shared__ double warp_sums[kWarps][kSumCount];
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32;
#pragma unroll
  for (int k = 0; k < kSumCount; ++k) {
    const double v = WarpSum(acc[k]);
    if (lane == 0) warp_sums[warp][k] = v;
  }
  __syncthreads();
  if (threadIdx.x < kSumCount) {
    double total = 0.0;
    for (int w = 0; w < kWarps; ++w) total += warp_sums[w][threadIdx.x];
    block_sums[static_cast<int64_t>(blockIdx.x) * kSumCount + threadIdx.x] = total;
  }
}

__global__ void SumBlocksKernel(const double* block_sums, int blocks, double* sums) {
  const int k = threadIdx.x;
  if (k >= kSumCount) return;
  double total = 0.0;
  for (int b = 0; b < blocks; ++b) total += block_sums[b * kSumCount + k];
  sums[k] = total;
}

}  // namespace

size_t AlignWorkspaceBytes() { return sizeof(double) * kSumCount * (kMaxBlocks + 1); }

void EvaluateCuda(const AlignProblem& problem, int level, const std::array<double, 16>& x,
                  double* sums, void* workspace, uintptr_t stream_handle) {
  const AlignLevel& l = problem.levels[level];
  const auto transforms = RefFromLive(problem, x);
  References refs{};
  refs.count = problem.num_references;
  for (int r = 0; r < problem.num_references; ++r) {
    refs.images[r] = l.references[r];
    refs.ref_from_live[r] = transforms[r];
  }
  const int64_t pixels = static_cast<int64_t>(l.camera.width) * l.camera.height;
  const int blocks = std::max(1, std::min(Blocks(pixels, kThreads), kMaxBlocks));
  auto* block_sums = static_cast<double*>(workspace);
  double* device_sums = block_sums + static_cast<size_t>(kMaxBlocks) * kSumCount;
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  EvaluateKernel<<<blocks, kThreads, 0, stream>>>(l.camera, l.live, refs, problem.params, pixels,
                                                  block_sums);
  CheckCuda(cudaGetLastError(), "align evaluate");
  SumBlocksKernel<<<1, 64, 0, stream>>>(block_sums, blocks, device_sums);
  CheckCuda(cudaGetLastError(), "align block sums");
  CheckCuda(cudaMemcpyAsync(sums, device_sums, sizeof(double) * kSumCount, cudaMemcpyDeviceToHost,
                            stream),
            "align read-back");
  CheckCuda(cudaStreamSynchronize(stream), "align synchronise");
}

AlignResult AlignCuda(const AlignProblem& problem, void* workspace, uintptr_t stream) {
  return SolveAlignment(problem, [&](int level, const std::array<double, 16>& x, double* sums) {
    EvaluateCuda(problem, level, x, sums, workspace, stream);
  });
}

}  // namespace glc::align::cuda
