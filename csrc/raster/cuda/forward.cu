// CUDA forward pass: one 16x16 block per tile, Gaussians staged through shared memory in
// batches of 256, each thread blending its pixel front to back (the CPU reference's loop).
#include "raster/cuda/binning.cuh"
#include "raster/cuda/common.cuh"

namespace glc::raster::cuda {
namespace {

__global__ void __launch_bounds__(kBlockPixels)
    ForwardKernel(int width, int height, const int2* __restrict__ ranges,
                  const int32_t* __restrict__ tile_gaussians,
                  const Projected<float>* __restrict__ projected, const float* __restrict__ colors,
                  const float* __restrict__ background, Images<float> out,
                  float* __restrict__ final_transmittance, int32_t* __restrict__ list_end) {
  __shared__ Projected<float> batch[kBlockPixels];
  __shared__ float3 batch_color[kBlockPixels];
  const int tile = blockIdx.y * gridDim.x + blockIdx.x;
  const int thread = threadIdx.y * kTileSize + threadIdx.x;
  const int px = blockIdx.x * kTileSize + threadIdx.x, py = blockIdx.y * kTileSize + threadIdx.y;
  const bool inside = px < width && py < height;
  const int2 range = ranges[tile];

  bool done = !inside;
  float transmittance = 1.f, r = 0.f, g = 0.f, b = 0.f, depth = 0.f, depth_sq = 0.f, weight = 0.f;
  int walked = range.y;  // absolute index where the walk stopped
  for (int start = range.x; start < range.y; start += kBlockPixels) {
    if (__syncthreads_count(done) == kBlockPixels) break;
    const int k = start + thread;
    if (k < range.y) {
      const int32_t id = tile_gaussians[k];
      batch[thread] = projected[id];
      batch_color[thread] = make_float3(colors[3 * id], colors[3 * id + 1], colors[3 * id + 2]);
    }
    __syncthreads();
    const int count = min(kBlockPixels, range.y - start);
    for (int j = 0; j < count && !done; ++j) {
      float power;
      bool clamped;
      const Projected<float>& p = batch[j];
      const float alpha = PixelAlpha(p, float(px), float(py), &power, &clamped);
      if (alpha == 0.f) continue;
      const BlendStep<float> step = BlendFrontToBack(transmittance, alpha);
      if (step.stop) {
        done = true;
        walked = start + j;
        break;
      }
      const float w = step.weight;
      r += w * batch_color[j].x;
      g += w * batch_color[j].y;
      b += w * batch_color[j].z;
      depth += w * p.depth;
      depth_sq += w * p.depth * p.depth;
      weight += w;
      transmittance = step.next_transmittance;
    }
  }
  if (!inside) return;
  const int pixel = py * width + px;
  final_transmittance[pixel] = transmittance;
  list_end[pixel] = walked - range.x;
  out.color[3 * pixel] = r + transmittance * background[0];
  out.color[3 * pixel + 1] = g + transmittance * background[1];
  out.color[3 * pixel + 2] = b + transmittance * background[2];
  out.depth[pixel] = depth;
  out.depth_sq[pixel] = depth_sq;
  out.alpha[pixel] = weight;
}

}  // namespace

ForwardStateCuda ForwardCuda(const GaussianParams<float>& gaussians, const Camera<float>& camera,
                             const float* cam_from_world, const float* background,
                             const Images<float>& out, const InstanceBound& bound,
                             const DeviceAllocator& allocate, uintptr_t stream_handle) {
  ValidateCamera(camera);  // image size and intrinsics (the pose is on the device)
  cudaStream_t stream = reinterpret_cast<cudaStream_t>(stream_handle);
  const Binning bins =
      ProjectAndBinCuda(gaussians, camera, cam_from_world, bound, allocate, stream);
  ForwardStateCuda state;
  state.camera = camera;
  state.cam_from_world = cam_from_world;
  state.count = gaussians.count;
  state.instances = bins.instances;
  state.projected = bins.projected;
  state.tile_ranges = bins.tile_ranges;
  state.tile_gaussians = bins.tile_gaussians;
  const int64_t pixels = int64_t(camera.width) * camera.height;
  state.final_transmittance = static_cast<float*>(allocate(pixels * sizeof(float)));
  state.list_end = static_cast<int32_t*>(allocate(pixels * sizeof(int32_t)));
  const dim3 grid(camera.TilesX(), camera.TilesY()), block(kTileSize, kTileSize);
  ForwardKernel<<<grid, block, 0, stream>>>(
      camera.width, camera.height, bins.tile_ranges, bins.tile_gaussians, bins.projected,
      gaussians.colors, background, out, state.final_transmittance, state.list_end);
  CheckCuda(cudaGetLastError(), "forward kernel");
  return state;
}

}  // namespace glc::raster::cuda
