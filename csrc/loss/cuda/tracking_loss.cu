// CUDA backend of the fused tracking loss (the model: tracking_loss_impl.h).
//
// The lower median of e_d over M, exactly and without a host read-back: non-negative floats
// order as their bit patterns, so the k-th smallest error (k = (|M| - 1) / 2) is found by a
// radix select over the 32-bit keys, 11 + 11 + 10 bits at a time. Pixels outside M get the
// key 0xffffffff, above every valid key, so they never displace the k-th valid one. Per pass:
// one histogram kernel over the pixels whose key matches the prefix found so far, then one
// block that scans the histogram and extends the prefix. After the third pass the prefix is
// the median's bit pattern.
//
// Launches per forward: one memset of the header, 3 histograms (the first also writes the
// keys and counts |M|), 3 selects, one loss kernel whose last block adds the per-block sums
// in block order (deterministic). Backward: one kernel.
#include <cub/cub.cuh>

#include "common/check.h"
#include "common/cuda_helpers.cuh"
#include "loss/tracking_loss.h"

namespace glc::loss::cuda {
namespace {

using glc::cuda::Blocks;
using glc::cuda::CheckCuda;

constexpr int kThreads = 256;
constexpr int kSelectThreads = 1024;
constexpr int kPasses = 3;
constexpr int kMaxBins = 2048;  // 2^11

// Key bits [PassShift, PassShift + PassBits) are resolved in pass 0, 1, 2 (high to low).
__host__ __device__ constexpr int PassBits(int pass) { return pass == 2 ? 10 : 11; }
__host__ __device__ constexpr int PassShift(int pass) {
  return pass == 0 ? 21 : (pass == 1 ? 10 : 0);
}

// Workspace layout: Header, then per-block loss sums, then the keys.
struct Header {
  uint32_t masked;           // |M|
  uint32_t prefix;           // key bits found so far (in place)
  uint32_t rank;             // k among the keys matching the prefix
  uint32_t finished_blocks;  // ticket of the loss kernel
  uint32_t histogram[kPasses][kMaxBins];
};

size_t Align(size_t bytes) { return (bytes + 255) / 256 * 256; }

size_t PartialOffset() { return Align(sizeof(Header)); }

size_t KeysOffset(int64_t pixels) {
  return PartialOffset() + Align(sizeof(double) * Blocks(pixels, kThreads));
}

__device__ __forceinline__ uint32_t Key(const TrackingLossInputs& in, int64_t p,
                                        const TrackingLossParams& params) {
  const PixelTerms t = Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
  return t.in_mask ? __float_as_uint(t.depth_error) : kMaskedKey;
}

// Pass 0 computes the keys; later passes read them. Only keys whose bits above this pass
// equal the prefix are counted.
template <int kPass>
__global__ void HistogramKernel(TrackingLossInputs in, TrackingLossParams params, Header* header,
                                uint32_t* keys) {
  __shared__ uint32_t bins[kMaxBins];
  for (int b = threadIdx.x; b < kMaxBins; b += blockDim.x) bins[b] = 0;
  __syncthreads();
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  constexpr int shift = PassShift(kPass);
  constexpr int high_shift = shift + PassBits(kPass);  // 32 in pass 0: nothing above
  uint32_t key = kMaskedKey;
  if (p < in.pixels) key = kPass == 0 ? Key(in, p, params) : keys[p];
  if (kPass == 0) {
    if (p < in.pixels) keys[p] = key;
    const int block_masked = __syncthreads_count(p < in.pixels && key != kMaskedKey);
    if (threadIdx.x == 0 && block_masked > 0) atomicAdd(&header->masked, block_masked);
  }
  if (p < in.pixels) {
    bool matches = true;
    if constexpr (kPass > 0) matches = (key >> high_shift) == (header->prefix >> high_shift);
    if (matches) atomicAdd(&bins[(key >> shift) & ((1u << PassBits(kPass)) - 1)], 1u);
  }
  __syncthreads();
  for (int b = threadIdx.x; b < kMaxBins; b += blockDim.x)
    if (bins[b] != 0) atomicAdd(&header->histogram[kPass][b], bins[b]);
}

// One block: the bin holding the rank-th key among those counted extends the prefix.
template <int kPass>
__global__ void SelectKernel(Header* header, float* median) {
  constexpr int per_thread = kMaxBins / kSelectThreads;
  using Scan = cub::BlockScan<uint32_t, kSelectThreads>;
  __shared__ typename Scan::TempStorage scan_storage;
  const uint32_t rank =
      kPass == 0 ? (header->masked == 0 ? 0u : (header->masked - 1) / 2) : header->rank;
  uint32_t counts[per_thread];
  uint32_t local = 0;
  for (int j = 0; j < per_thread; ++j) {
    counts[j] = header->histogram[kPass][threadIdx.x * per_thread + j];
    local += counts[j];
  }
  uint32_t before = 0;
  Scan(scan_storage).ExclusiveSum(local, before);
  for (int j = 0; j < per_thread; ++j) {
    if (before <= rank && rank < before + counts[j]) {
      const uint32_t bin = threadIdx.x * per_thread + j;
      const uint32_t prefix = (kPass == 0 ? 0u : header->prefix) | (bin << PassShift(kPass));
      header->prefix = prefix;
      header->rank = rank - before;
      // |M| = 0: every key is masked, rank 0 falls in the top bin, and the median is 0.
      if (kPass == kPasses - 1) *median = header->masked == 0 ? 0.0f : __uint_as_float(prefix);
    }
    before += counts[j];
  }
}

__global__ void LossKernel(TrackingLossInputs in, TrackingLossParams params, Header* header,
                           double* partial, const float* median, float* loss) {
  using Reduce = cub::BlockReduce<double, kThreads>;
  __shared__ typename Reduce::TempStorage reduce_storage;
  __shared__ bool last_block;
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  const float bound = InlierBound(*median, params);
  double value = 0.0;
  if (p < in.pixels) {
    const PixelTerms t = Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
    if (t.in_mask && t.depth_error < bound)
      value = PixelLoss(in.rendered_color, in.observed_color, p, t.depth_error, params);
  }
  const double block_sum = Reduce(reduce_storage).Sum(value);
  if (threadIdx.x == 0) {
    partial[blockIdx.x] = block_sum;
    __threadfence();
    last_block = atomicAdd(&header->finished_blocks, 1u) == gridDim.x - 1;
  }
  __syncthreads();
  if (!last_block) return;
  __threadfence();
  // Fixed order: thread j adds blocks j, j + kThreads, ...; then one block reduction.
  double sum = 0.0;
  for (int b = threadIdx.x; b < static_cast<int>(gridDim.x); b += kThreads)
    sum += static_cast<volatile double*>(partial)[b];
  const double total = Reduce(reduce_storage).Sum(sum);
  if (threadIdx.x == 0) *loss = static_cast<float>(total / static_cast<double>(in.pixels));
}

__global__ void BackwardKernel(TrackingLossInputs in, TrackingLossParams params,
                               const float* median, const float* grad_loss,
                               TrackingLossGrads grads) {
  const int64_t p = static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p >= in.pixels) return;
  const float bound = InlierBound(*median, params);
  const float scale = *grad_loss / static_cast<float>(in.pixels);
  const PixelTerms t = Terms(in.rendered_depth, in.rendered_alpha, in.observed_depth, p, params);
  PixelGrads(in.rendered_color, in.observed_color, in.rendered_alpha, p, t,
             t.in_mask && t.depth_error < bound, scale, grads.rendered_color, grads.rendered_depth,
             params);
}

}  // namespace

size_t TrackingLossWorkspaceBytes(int64_t pixels) {
  return KeysOffset(pixels) + sizeof(uint32_t) * static_cast<size_t>(pixels);
}

void TrackingLossCuda(const TrackingLossInputs& in, const TrackingLossParams& params, float* loss,
                      float* median, void* workspace, uintptr_t stream_handle) {
  ValidateTrackingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "tracking loss: the images have no pixels");
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  auto* bytes = static_cast<char*>(workspace);
  auto* header = reinterpret_cast<Header*>(bytes);
  auto* partial = reinterpret_cast<double*>(bytes + PartialOffset());
  auto* keys = reinterpret_cast<uint32_t*>(bytes + KeysOffset(in.pixels));
  const int blocks = Blocks(in.pixels, kThreads);
  CheckCuda(cudaMemsetAsync(header, 0, sizeof(Header), stream), "tracking loss: clear");
  HistogramKernel<0><<<blocks, kThreads, 0, stream>>>(in, params, header, keys);
  SelectKernel<0><<<1, kSelectThreads, 0, stream>>>(header, median);
  HistogramKernel<1><<<blocks, kThreads, 0, stream>>>(in, params, header, keys);
  SelectKernel<1><<<1, kSelectThreads, 0, stream>>>(header, median);
  HistogramKernel<2><<<blocks, kThreads, 0, stream>>>(in, params, header, keys);
  SelectKernel<2><<<1, kSelectThreads, 0, stream>>>(header, median);
  LossKernel<<<blocks, kThreads, 0, stream>>>(in, params, header, partial, median, loss);
  CheckCuda(cudaGetLastError(), "tracking loss kernels");
}

void TrackingLossBackwardCuda(const TrackingLossInputs& in, const TrackingLossParams& params,
                              const float* median, const float* grad_loss,
                              const TrackingLossGrads& grads, uintptr_t stream_handle) {
  ValidateTrackingLossParams(params);
  GLC_CHECK_ARG(in.pixels > 0, "tracking loss: the images have no pixels");
  auto stream = reinterpret_cast<cudaStream_t>(stream_handle);
  BackwardKernel<<<Blocks(in.pixels, kThreads), kThreads, 0, stream>>>(in, params, median,
                                                                       grad_loss, grads);
  CheckCuda(cudaGetLastError(), "tracking loss backward kernel");
}

}  // namespace glc::loss::cuda
