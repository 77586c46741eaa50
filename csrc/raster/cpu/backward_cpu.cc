// CPU reference backward pass. The blending backward (dL/dalpha, the running sum S, the
// transmittance recovered back to front) is derived and written once in raster_impl.h
// (UnblendBackToFront); the projection backward is ProjectGaussianBackward there too.
#include <algorithm>
#include <array>
#include <vector>

#include "common/parallel.h"
#include "raster/cpu/binning_cpu.h"
#include "raster/raster.h"

namespace glc::raster {

template <typename T>
void BackwardCpu(const ForwardState<T>& state, const GaussianParams<T>& gaussians,
                 const T background[3], const ImageGrads<T>& grad_images, const Grads<T>& grads,
                 const Options& options) {
  const Camera<T>& camera = state.camera;
  const int64_t n = gaussians.count;
  const int workers = std::max(1, std::min<int>(ResolveThreadCount(options.num_threads),
                                                static_cast<int>(std::max<int64_t>(n, 1))));
  const int64_t tiles = static_cast<int64_t>(camera.TilesX()) * camera.TilesY();

  // Per-worker accumulators so that no two threads write the same memory.
  std::vector<std::vector<ProjectedGrad<T>>> proj_grads(workers, std::vector<ProjectedGrad<T>>(n));
  std::vector<std::vector<T>> color_grads(workers, std::vector<T>(3 * n, T(0)));
  std::vector<std::array<T, 3>> background_grads(workers, std::array<T, 3>{0, 0, 0});

  ParallelForStrided(tiles, workers, [&](int worker, int64_t tile) {
    const cpu::TilePixels box = cpu::PixelsOfTile(camera, tile);
    const int64_t begin = state.tile_offsets[tile];
    ProjectedGrad<T>* pg = proj_grads[worker].data();
    T* cg = color_grads[worker].data();
    for (int py = box.y0; py < box.y1; ++py) {
      for (int px = box.x0; px < box.x1; ++px) {
        const int64_t pixel = static_cast<int64_t>(py) * camera.width + px;
        T g_rgb[3] = {T(0), T(0), T(0)};
        if (grad_images.color)
          for (int ch = 0; ch < 3; ++ch) g_rgb[ch] = grad_images.color[3 * pixel + ch];
        const T g_depth = grad_images.depth ? grad_images.depth[pixel] : T(0);
        const T g_depth_sq = grad_images.depth_sq ? grad_images.depth_sq[pixel] : T(0);
        const T g_alpha = grad_images.alpha ? grad_images.alpha[pixel] : T(0);
        const T t_final = state.final_transmittance[pixel];
        T later = t_final *
                  (g_rgb[0] * background[0] + g_rgb[1] * background[1] + g_rgb[2] * background[2]);
        for (int ch = 0; ch < 3; ++ch) background_grads[worker][ch] += t_final * g_rgb[ch];
        T transmittance = t_final;
        for (int64_t k = begin + state.list_end[pixel] - 1; k >= begin; --k) {
          const int32_t id = state.tile_gaussians[k];
          const Projected<T>& g = state.projected[id];
          T power;
          bool clamped;
          const T alpha = PixelAlpha(g, T(px), T(py), &power, &clamped);
          if (alpha == T(0)) continue;
          const T* color = gaussians.colors + 3 * id;
          const T g_dot_f = g_rgb[0] * color[0] + g_rgb[1] * color[1] + g_rgb[2] * color[2] +
                            g_depth * g.depth + g_depth_sq * g.depth * g.depth + g_alpha;
          const UnblendStep<T> step = UnblendBackToFront(transmittance, alpha, g_dot_f, later);
          transmittance = step.transmittance;
          const T w = step.weight, d_alpha = step.d_alpha;
          later += w * g_dot_f;
          for (int ch = 0; ch < 3; ++ch) cg[3 * id + ch] += w * g_rgb[ch];
          pg[id].depth += w * (g_depth + 2 * g.depth * g_depth_sq);
          if (!clamped) PixelAlphaBackward(g, T(px), T(py), alpha, d_alpha, &pg[id]);
        }
      }
    }
  });

  // Reduce the workers' accumulators into worker 0's.
  for (int worker = 1; worker < workers; ++worker) {
    for (int64_t i = 0; i < n; ++i) {
      ProjectedGrad<T>& dst = proj_grads[0][i];
      const ProjectedGrad<T>& src = proj_grads[worker][i];
      dst.u += src.u;
      dst.v += src.v;
      dst.a += src.a;
      dst.b += src.b;
      dst.c += src.c;
      dst.depth += src.depth;
      dst.opacity += src.opacity;
    }
    for (int64_t j = 0; j < 3 * n; ++j) color_grads[0][j] += color_grads[worker][j];
    for (int ch = 0; ch < 3; ++ch) background_grads[0][ch] += background_grads[worker][ch];
  }

  // Projection backward; the pose gradient is reduced per worker, then summed.
  const bool per_gaussian = grads.WantsGaussianGrads();
  std::vector<std::array<T, 12>> pose_grads(workers, std::array<T, 12>{});
  ParallelForStrided(n, workers, [&](int worker, int64_t i) {
    const Projected<T>& proj = state.projected[i];
    T d_mean[3] = {0, 0, 0}, d_quat[4] = {0, 0, 0, 0}, d_log_scale[3] = {0, 0, 0}, d_logit = 0;
    if (proj.Visible()) {
      T d_W[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, d_t[3] = {0, 0, 0};
      ProjectGaussianBackward(gaussians.means + 3 * i, gaussians.quats_wxyz + 4 * i,
                              gaussians.log_scales + 3 * i, camera, proj, proj_grads[0][i], d_mean,
                              d_quat, d_log_scale, &d_logit, d_W, d_t);
      std::array<T, 12>& pose = pose_grads[worker];
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) pose[4 * r + c] += d_W[r][c];
        pose[4 * r + 3] += d_t[r];
      }
    }
    if (!per_gaussian) return;
    if (grads.means) std::copy(d_mean, d_mean + 3, grads.means + 3 * i);
    if (grads.quats_wxyz) std::copy(d_quat, d_quat + 4, grads.quats_wxyz + 4 * i);
    if (grads.log_scales) std::copy(d_log_scale, d_log_scale + 3, grads.log_scales + 3 * i);
    if (grads.opacity_logits) grads.opacity_logits[i] = d_logit;
    if (grads.colors)
      std::copy(color_grads[0].begin() + 3 * i, color_grads[0].begin() + 3 * i + 3,
                grads.colors + 3 * i);
  });

  if (grads.cam_from_world) {
    std::fill(grads.cam_from_world, grads.cam_from_world + 16, T(0));
    for (const auto& pose : pose_grads)
      for (int k = 0; k < 12; ++k) grads.cam_from_world[k] += pose[k];
  }
  if (grads.background)
    for (int ch = 0; ch < 3; ++ch) grads.background[ch] = background_grads[0][ch];
}

template void BackwardCpu<float>(const ForwardState<float>&, const GaussianParams<float>&,
                                 const float[3], const ImageGrads<float>&, const Grads<float>&,
                                 const Options&);
template void BackwardCpu<double>(const ForwardState<double>&, const GaussianParams<double>&,
                                  const double[3], const ImageGrads<double>&, const Grads<double>&,
                                  const Options&);

}  // namespace glc::raster
