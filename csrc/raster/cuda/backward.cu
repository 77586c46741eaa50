// CUDA backward pass (the blending derivation is above UnblendBackToFront in raster_impl.h).
//
// Blending backward: one 16x16 block per tile walks the tile's list back to front in
// shared-memory batches. All threads of a warp visit the same Gaussian at the same step, so
// each Gaussian's per-pixel gradients are summed with warp shuffles and written with one
// atomicAdd per warp (never one per pixel). Projection backward: one thread per Gaussian;
// the camera-pose gradient is reduced in the kernel (warp, then block, then one atomic per
// block), so the pose-only mode (tracking) writes no per-Gaussian gradient at all.
#include "raster/cuda/common.cuh"
#include "raster/cuda/raster_cuda.h"

namespace glc::raster::cuda {
namespace {

// Per-Gaussian accumulator layout, floats.
enum Slot { kU, kV, kA, kB, kC, kDepth, kOpacity, kRed, kGreen, kBlue, kSlots };

__global__ void __launch_bounds__(kBlockPixels)
    BlendBackwardKernel(int width, int height, const int2* __restrict__ ranges,
                        const int32_t* __restrict__ tile_gaussians,
                        const Projected<float>* __restrict__ projected,
                        const float* __restrict__ colors, const float* __restrict__ background,
                        const float* __restrict__ final_transmittance,
                        const int32_t* __restrict__ list_end, ImageGrads<float> upstream,
                        float* __restrict__ accum, float* __restrict__ grad_background) {
  __shared__ Projected<float> batch[kBlockPixels];
  __shared__ float3 batch_color[kBlockPixels];
  __shared__ int32_t batch_id[kBlockPixels];
  __shared__ int block_end;
  __shared__ float background_partial[kBlockPixels / 32][3];
  const int tile = blockIdx.y * gridDim.x + blockIdx.x;
  const int thread = threadIdx.y * kTileSize + threadIdx.x;
  const int lane = thread % 32, warp = thread / 32;
  const int px = blockIdx.x * kTileSize + threadIdx.x, py = blockIdx.y * kTileSize + threadIdx.y;
  const bool inside = px < width && py < height;
  const int pixel = py * width + px;
  const int2 range = ranges[tile];

  float g_rgb[3] = {0.f, 0.f, 0.f}, g_depth = 0.f, g_depth_sq = 0.f, g_alpha = 0.f;
  float transmittance = 1.f, later = 0.f;
  int my_end = 0;
  if (inside) {
    if (upstream.color)
      for (int ch = 0; ch < 3; ++ch) g_rgb[ch] = upstream.color[3 * pixel + ch];
    if (upstream.depth) g_depth = upstream.depth[pixel];
    if (upstream.depth_sq) g_depth_sq = upstream.depth_sq[pixel];
    if (upstream.alpha) g_alpha = upstream.alpha[pixel];
    transmittance = final_transmittance[pixel];
    later = transmittance *
            (g_rgb[0] * background[0] + g_rgb[1] * background[1] + g_rgb[2] * background[2]);
    my_end = list_end[pixel];
  }
  // dL/dbackground = sum of T_final g_color: warp sums, then one atomic per block and channel.
  if (thread == 0) block_end = 0;
  for (int ch = 0; ch < 3; ++ch) {
    const float sum = WarpSum(inside ? transmittance * g_rgb[ch] : 0.f);
    if (lane == 0) background_partial[warp][ch] = sum;
  }
  __syncthreads();
  atomicMax(&block_end, my_end);
  if (thread < 3 && grad_background != nullptr) {
    float sum = 0.f;
    for (int w = 0; w < kBlockPixels / 32; ++w) sum += background_partial[w][thread];
    atomicAdd(&grad_background[thread], sum);
  }
  __syncthreads();
  const int walk_end = block_end;  // entries relative to range.x, the furthest any pixel went

  for (int top = walk_end; top > 0; top -= kBlockPixels) {
    const int bottom = max(0, top - kBlockPixels);
    __syncthreads();  // the previous batch is no longer read
    const int k = bottom + thread;
    if (k < top) {
      const int32_t id = tile_gaussians[range.x + k];
      batch_id[thread] = id;
      batch[thread] = projected[id];
      batch_color[thread] = make_float3(colors[3 * id], colors[3 * id + 1], colors[3 * id + 2]);
    }
    __syncthreads();
    for (int j = top - bottom - 1; j >= 0; --j) {
      const int entry = bottom + j;
      const Projected<float>& p = batch[j];
      float grad[kSlots];
#pragma unroll
      for (int s = 0; s < kSlots; ++s) grad[s] = 0.f;
      bool contributes = inside && entry < my_end;
      if (contributes) {
        float power;
        bool clamped;
        const float alpha = PixelAlpha(p, float(px), float(py), &power, &clamped);
        contributes = alpha != 0.f;
        if (contributes) {
          const float3 c = batch_color[j];
          const float g_dot_f = g_rgb[0] * c.x + g_rgb[1] * c.y + g_rgb[2] * c.z +
                                g_depth * p.depth + g_depth_sq * p.depth * p.depth + g_alpha;
          const UnblendStep<float> step = UnblendBackToFront(transmittance, alpha, g_dot_f, later);
          transmittance = step.transmittance;
          const float w = step.weight, d_alpha = step.d_alpha;
          later += w * g_dot_f;
          grad[kRed] = w * g_rgb[0];
          grad[kGreen] = w * g_rgb[1];
          grad[kBlue] = w * g_rgb[2];
          grad[kDepth] = w * (g_depth + 2.f * p.depth * g_depth_sq);
          if (!clamped) {
            ProjectedGrad<float> pg;
            PixelAlphaBackward(p, float(px), float(py), alpha, d_alpha, &pg);
            grad[kU] = pg.u;
            grad[kV] = pg.v;
            grad[kA] = pg.a;
            grad[kB] = pg.b;
            grad[kC] = pg.c;
            grad[kOpacity] = pg.opacity;
          }
        }
      }
      if (!__any_sync(kFullMask, contributes)) continue;
#pragma unroll
      for (int s = 0; s < kSlots; ++s) grad[s] = WarpSum(grad[s]);
      if (lane == 0) {
        float* dst = accum + int64_t(batch_id[j]) * kSlots;
#pragma unroll
        for (int s = 0; s < kSlots; ++s) atomicAdd(dst + s, grad[s]);
      }
    }
  }
}

__global__ void ProjectBackwardKernel(GaussianParams<float> g, Camera<float> intrinsics,
                                      const float* cam_from_world,
                                      const Projected<float>* __restrict__ projected,
                                      const float* __restrict__ accum, Grads<float> grads) {
  constexpr int kThreads = 256;
  __shared__ float pose_partial[kThreads / 32][12];
  const int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32;
  float pose[12];
#pragma unroll
  for (int k = 0; k < 12; ++k) pose[k] = 0.f;
  if (i < g.count) {
    const Projected<float> proj = projected[i];
    float d_mean[3] = {0.f, 0.f, 0.f}, d_quat[4] = {0.f, 0.f, 0.f, 0.f},
          d_log_scale[3] = {0.f, 0.f, 0.f}, d_logit = 0.f;
    const float* a = accum + i * kSlots;
    if (proj.Visible()) {
      const Camera<float> camera = LoadCamera(intrinsics, cam_from_world);
      ProjectedGrad<float> G;
      G.u = a[kU];
      G.v = a[kV];
      G.a = a[kA];
      G.b = a[kB];
      G.c = a[kC];
      G.depth = a[kDepth];
      G.opacity = a[kOpacity];
      float d_W[3][3] = {{0.f, 0.f, 0.f}, {0.f, 0.f, 0.f}, {0.f, 0.f, 0.f}}, d_t[3] = {0, 0, 0};
      ProjectGaussianBackward(g.means + 3 * i, g.quats_wxyz + 4 * i, g.log_scales + 3 * i, camera,
                              proj, G, d_mean, d_quat, d_log_scale, &d_logit, d_W, d_t);
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) pose[4 * r + c] = d_W[r][c];
        pose[4 * r + 3] = d_t[r];
      }
    }
    if (grads.means)
      for (int k = 0; k < 3; ++k) grads.means[3 * i + k] = d_mean[k];
    if (grads.quats_wxyz)
      for (int k = 0; k < 4; ++k) grads.quats_wxyz[4 * i + k] = d_quat[k];
    if (grads.log_scales)
      for (int k = 0; k < 3; ++k) grads.log_scales[3 * i + k] = d_log_scale[k];
    if (grads.opacity_logits) grads.opacity_logits[i] = d_logit;
    if (grads.colors) {
      grads.colors[3 * i] = a[kRed];
      grads.colors[3 * i + 1] = a[kGreen];
      grads.colors[3 * i + 2] = a[kBlue];
    }
  }
  if (grads.cam_from_world == nullptr) return;  // uniform over the launch
#pragma unroll
  for (int k = 0; k < 12; ++k) {
    const float sum = WarpSum(pose[k]);
    if (lane == 0) pose_partial[warp][k] = sum;
  }
  __syncthreads();
  if (threadIdx.x < 12) {
    float sum = 0.f;
    for (int w = 0; w < kThreads / 32; ++w) sum += pose_partial[w][threadIdx.x];
    atomicAdd(&grads.cam_from_world[threadIdx.x], sum);
  }
}

}  // namespace

void BackwardCuda(const ForwardStateCuda& state, const GaussianParams<float>& gaussians,
                  const float* background, const ImageGrads<float>& grad_images,
                  const Grads<float>& grads, const DeviceAllocator& allocate,
                  uintptr_t stream_handle) {
  cudaStream_t stream = reinterpret_cast<cudaStream_t>(stream_handle);
  const int64_t n = state.count;
  if (grads.cam_from_world)
    CheckCuda(cudaMemsetAsync(grads.cam_from_world, 0, 16 * sizeof(float), stream), "memset");
  if (grads.background)
    CheckCuda(cudaMemsetAsync(grads.background, 0, 3 * sizeof(float), stream), "memset");
  const size_t accum_bytes = static_cast<size_t>(n > 0 ? n : 1) * kSlots * sizeof(float);
  float* accum = static_cast<float*>(allocate(accum_bytes));
  CheckCuda(cudaMemsetAsync(accum, 0, accum_bytes, stream), "memset");
  const Camera<float>& camera = state.camera;
  const dim3 grid(camera.TilesX(), camera.TilesY()), block(kTileSize, kTileSize);
  BlendBackwardKernel<<<grid, block, 0, stream>>>(
      camera.width, camera.height, state.tile_ranges, state.tile_gaussians, state.projected,
      gaussians.colors, background, state.final_transmittance, state.list_end, grad_images, accum,
      grads.background);
  if (n > 0 && (grads.WantsGaussianGrads() || grads.cam_from_world)) {
    constexpr int kThreads = 256;
    ProjectBackwardKernel<<<Blocks(n, kThreads), kThreads, 0, stream>>>(
        gaussians, camera, state.cam_from_world, state.projected, accum, grads);
  }
  CheckCuda(cudaGetLastError(), "backward kernels");
}

}  // namespace glc::raster::cuda
