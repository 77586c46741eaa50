// CUDA backend of the fused mapping loss terms (the model: mapping_loss_impl.h).
//
// Forward: one kernel whose blocks reduce their pixels' four sums (double, cub) into a
// per-block slot; the last block to finish (a ticket) adds the slots in block order
// (deterministic) and writes L and s. With the ticket's memset: two launches, no host
// read-back. Backward: one elementwise kernel.
#include <cub/cub.cuh>

#include "common/check.h"
#include "common/cuda_helpers.cuh"
#include "loss/mapping_loss.h"

namespace glc::loss::cuda {
namespace {

using glc::cuda::Blocks;
using glc::cuda::CheckCuda;

constexpr int kThreads = 256;

struct Sums4 {
  double v[4];
};

struct AddSums4 {
  __device__ Sums4 operator()(const Sums4& a, const Sums4& b) const {
    Sums4 out;
    for (int k = 0; k < 4; ++k) out.v[k] = a.v[k] + b.v[k];
    return out;
  }
};

__device__ Sums4 Pack(const MappingPixelTerms& s) {
  return {{s.weighted_depth_error, s.weight, s.valid, s.color_error}};
}

size_t PartialOffset() { return 256; }  // after the ticket

__global__ void ForwardKernel(MappingLossInputs in, MappingLossParams params, uint32_t* ticket,
                              Sums4* partial, float* loss, float* depth_scale) {
  using Reduce = cub::BlockReduce<Sums4, kThreads>;
  __shared__ typename Reduce::TempStorage storage;
  __shared__ bool last_block;
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  Sums4 mine = {{0.0, 0.0, 0.0, 0.0}};
  if (p < in.pixels)
    mine = Pack(MappingPixel(in.rendered_color, in.rendered_depth, in.rendered_depth_sq,
                             in.rendered_alpha, in.observed_color, in.observed_depth, p, params));
  const Sums4 block = Reduce(storage).Reduce(mine, AddSums4());
  if (threadIdx.x == 0) {
    partial[blockIdx.x] = block;
    __threadfence();
    last_block = atomicAdd(ticket, 1u) == gridDim.x - 1;
  }
  __syncthreads();
  if (!last_block) return;
  __threadfence();
  Sums4 sum = {{0.0, 0.0, 0.0, 0.0}};
  for (int b = threadIdx.x; b < static_cast<int>(gridDim.x); b += kThreads) {
    const volatile Sums4* slot = partial + b;
    for (int k = 0; k < 4; ++k) sum.v[k] += slot->v[k];
  }
  __syncthreads();  // the storage is reused
  const Sums4 total = Reduce(storage).Reduce(sum, AddSums4());
  if (threadIdx.x == 0) {
    MappingPixelSums t;
    t.weighted_depth_error = total.v[0];
    t.weight = total.v[1];
    t.valid = total.v[2];
    t.color_error = total.v[3];
    const double scale = MappingDepthScale(t.weight, t.valid);
    *depth_scale = static_cast<float>(scale);
    *loss = static_cast<float>(MappingLossValue(t, scale, in.pixels, params));
  }
}

__global__ void BackwardKernel(MappingLossInputs in, MappingLossParams params,
                               const float* depth_scale, const float* grad_loss,
                               MappingLossGrads grads) {
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p >= in.pixels) return;
  const MappingGradScales scales = MappingScales(*grad_loss, *depth_scale, in.pixels, params);
  MappingPixelGrads(in.rendered_color, in.rendered_depth, in.rendered_depth_sq, in.rendered_alpha,
                    in.observed_color, in.observed_depth, p, scales, params, grads.rendered_color,
                    grads.rendered_depth);
}

}  // namespace

size_t MappingLossWorkspaceBytes(int64_t pixels) {
  return PartialOffset() + sizeof(Sums4) * static_cast<size_t>(Blocks(pixels, kThreads));
}

void MappingLossCuda(const MappingLossInputs& in, const MappingLossParams& params, float* loss,
                     float* depth_scale, void* workspace, uintptr_t stream_handle) {
  ValidateMappingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "mapping loss: the images have no pixels");
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  auto* bytes = static_cast<char*>(workspace);
  auto* ticket = reinterpret_cast<uint32_t*>(bytes);
  auto* partial = reinterpret_cast<Sums4*>(bytes + PartialOffset());
  CheckCuda(cudaMemsetAsync(ticket, 0, sizeof(uint32_t), stream), "mapping loss: clear");
  ForwardKernel<<<Blocks(in.pixels, kThreads), kThreads, 0, stream>>>(in, params, ticket, partial,
                                                                      loss, depth_scale);
  CheckCuda(cudaGetLastError(), "mapping loss kernel");
}

void MappingLossBackwardCuda(const MappingLossInputs& in, const MappingLossParams& params,
                             const float* depth_scale, const float* grad_loss,
                             const MappingLossGrads& grads, uintptr_t stream_handle) {
  ValidateMappingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "mapping loss: the images have no pixels");
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  BackwardKernel<<<Blocks(in.pixels, kThreads), kThreads, 0, stream>>>(in, params, depth_scale,
                                                                       grad_loss, grads);
  CheckCuda(cudaGetLastError(), "mapping loss backward kernel");
}

}  // namespace glc::loss::cuda
