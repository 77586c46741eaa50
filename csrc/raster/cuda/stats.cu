// CUDA statistics pass (see cpu/stats_cpu.cc): the forward walk, with each Gaussian's weight
// summed over a warp's pixels by shuffles (one atomic per warp), and the dominating Gaussian
// of every pixel credited with one atomic per pixel.
#include "raster/cuda/binning.cuh"
#include "raster/cuda/common.cuh"

namespace glc::raster::cuda {
namespace {

__global__ void __launch_bounds__(kBlockPixels)
    StatsKernel(int width, int height, const int2* __restrict__ ranges,
                const int32_t* __restrict__ tile_gaussians,
                const Projected<float>* __restrict__ projected,
                const float* __restrict__ observed_depth, Stats<float> out) {
  __shared__ Projected<float> batch[kBlockPixels];
  __shared__ int32_t batch_id[kBlockPixels];
  const int tile = blockIdx.y * gridDim.x + blockIdx.x;
  const int thread = threadIdx.y * kTileSize + threadIdx.x;
  const int lane = thread % 32;
  const int px = blockIdx.x * kTileSize + threadIdx.x, py = blockIdx.y * kTileSize + threadIdx.y;
  const bool inside = px < width && py < height;
  const int2 range = ranges[tile];

  bool done = !inside;
  float transmittance = 1.f, best_weight = 0.f;
  int32_t best = -1;
  for (int start = range.x; start < range.y; start += kBlockPixels) {
    if (__syncthreads_count(done) == kBlockPixels) break;
    const int k = start + thread;
    if (k < range.y) {
      batch_id[thread] = tile_gaussians[k];
      batch[thread] = projected[batch_id[thread]];
    }
    __syncthreads();
    const int count = min(kBlockPixels, range.y - start);
    for (int j = 0; j < count; ++j) {  // warp-uniform: finished pixels contribute zero
      float w = 0.f;
      if (!done) {
        float power;
        bool clamped;
        const float alpha = PixelAlpha(batch[j], float(px), float(py), &power, &clamped);
        if (alpha != 0.f) {
          const BlendStep<float> step = BlendFrontToBack(transmittance, alpha);
          if (step.stop) {
            done = true;
          } else {
            w = step.weight;
            transmittance = step.next_transmittance;
            if (w > best_weight) {
              best_weight = w;
              best = batch_id[j];
            }
          }
        }
      }
      if (!__any_sync(kFullMask, w != 0.f)) continue;
      const float sum = WarpSum(w);
      if (lane == 0 && out.total_weight) atomicAdd(&out.total_weight[batch_id[j]], sum);
    }
  }
  if (!inside || best < 0) return;
  if (out.dominated_pixels) atomicAdd(&out.dominated_pixels[best], 1);
  if (observed_depth == nullptr) return;
  const float d = observed_depth[py * width + px];
  if (!(d > 0.f)) return;
  const float err = d - projected[best].depth;
  if (out.depth_error_sum) atomicAdd(&out.depth_error_sum[best], best_weight * err * err);
  if (out.dominated_valid) atomicAdd(&out.dominated_valid[best], 1);
}

}  // namespace

void StatsCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
               const float* cam_from_world, const float* observed_depth, const Stats<float>& out,
               const DeviceAllocator& allocate, uintptr_t stream_handle) {
  ValidateCamera(camera);  // image size and intrinsics (the pose is on the device)
  cudaStream_t stream = reinterpret_cast<cudaStream_t>(stream_handle);
  const size_t n = static_cast<size_t>(gaussians.count);
  if (out.total_weight) CheckCuda(cudaMemsetAsync(out.total_weight, 0, n * 4, stream), "memset");
  if (out.dominated_pixels)
    CheckCuda(cudaMemsetAsync(out.dominated_pixels, 0, n * 4, stream), "memset");
  if (out.depth_error_sum)
    CheckCuda(cudaMemsetAsync(out.depth_error_sum, 0, n * 4, stream), "memset");
  if (out.dominated_valid)
    CheckCuda(cudaMemsetAsync(out.dominated_valid, 0, n * 4, stream), "memset");
  const Binning bins =
      ProjectAndBinCuda(gaussians, camera, cam_from_world, InstanceBound{}, allocate, stream);
  const dim3 grid(camera.TilesX(), camera.TilesY()), block(kTileSize, kTileSize);
  StatsKernel<<<grid, block, 0, stream>>>(camera.width, camera.height, bins.tile_ranges,
                                          bins.tile_gaussians, bins.projected, observed_depth, out);
  CheckCuda(cudaGetLastError(), "statistics kernel");
}

}  // namespace glc::raster::cuda
