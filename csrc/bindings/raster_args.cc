#include "bindings/raster_args.h"

namespace glc::bindings {

namespace {
constexpr int64_t kAny = TensorChecker::kAny;
}

raster::GaussianParams<float> GaussiansFrom(TensorChecker& check, const GaussianArgs& args,
                                            bool need_colors) {
  raster::GaussianParams<float> g;
  g.means = check.Required<const float>(args[0], "means", {kAny, 3});
  const int64_t n = args[0]->shape[0];
  g.quats_wxyz = check.Required<const float>(args[1], "quats_wxyz", {n, 4});
  g.log_scales = check.Required<const float>(args[2], "log_scales", {n, 3});
  g.opacity_logits = check.Required<const float>(args[3], "opacity_logits", {n, 1});
  g.colors = need_colors ? check.Required<const float>(args[4], "colors", {n, 3})
                         : check.Optional<const float>(args[4], "colors", {n, 3});
  g.count = n;
  return g;
}

raster::Camera<float> CameraFrom(const Intrinsics& k, int width, int height,
                                 const float* cam_from_world_host) {
  static const float kIdentity[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  return raster::MakeCamera(cam_from_world_host ? cam_from_world_host : kIdentity, k[0], k[1], k[2],
                            k[3], width, height);
}

raster::Images<float> ImagesFrom(TensorChecker& check, const ImageArgs& args, int width,
                                 int height) {
  return {check.Required<float>(args[0], "color", {height, width, 3}),
          check.Required<float>(args[1], "depth", {height, width}),
          check.Required<float>(args[2], "depth_sq", {height, width}),
          check.Required<float>(args[3], "alpha", {height, width})};
}

raster::ImageGrads<float> ImageGradsFrom(TensorChecker& check, const ImageArgs& args, int width,
                                         int height) {
  return {check.Optional<const float>(args[0], "grad_color", {height, width, 3}),
          check.Optional<const float>(args[1], "grad_depth", {height, width}),
          check.Optional<const float>(args[2], "grad_depth_sq", {height, width}),
          check.Optional<const float>(args[3], "grad_alpha", {height, width})};
}

raster::Grads<float> GradsFrom(TensorChecker& check, const GradArgs& args, int64_t n) {
  raster::Grads<float> g;
  g.means = check.Optional<float>(args[0], "grad_means", {n, 3});
  g.quats_wxyz = check.Optional<float>(args[1], "grad_quats_wxyz", {n, 4});
  g.log_scales = check.Optional<float>(args[2], "grad_log_scales", {n, 3});
  g.opacity_logits = check.Optional<float>(args[3], "grad_opacity_logits", {n, 1});
  g.colors = check.Optional<float>(args[4], "grad_colors", {n, 3});
  g.cam_from_world = check.Optional<float>(args[5], "grad_cam_from_world", {4, 4});
  g.background = check.Optional<float>(args[6], "grad_background", {3});
  return g;
}

raster::Stats<float> StatsFrom(TensorChecker& check, const StatsArgs& args, int64_t n) {
  return {check.Required<float>(args[0], "total_weight", {n}),
          check.Required<int32_t>(args[1], "dominated_pixels", {n}),
          check.Required<float>(args[2], "depth_error_sum", {n}),
          check.Required<int32_t>(args[3], "dominated_valid", {n})};
}

}  // namespace glc::bindings
