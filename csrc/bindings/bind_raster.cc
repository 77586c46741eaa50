// Raster bindings. Tensors cross as raw data pointers (uintptr_t, 0 = absent) that the Python
// wrapper (glc_slam/render.py) has already checked for shape, dtype, device and contiguity;
// the GIL is released while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>

#include "bindings/bind.h"
#include "raster/raster.h"

namespace py = pybind11;

namespace glc::bindings {
namespace {

using raster::Camera;
using raster::ForwardState;
using raster::GaussianParams;

template <typename P>
P* Ptr(uintptr_t address) {
  return reinterpret_cast<P*>(address);
}

GaussianParams<float> Gaussians(uintptr_t means, uintptr_t quats_wxyz, uintptr_t log_scales,
                                uintptr_t opacity_logits, uintptr_t colors, int64_t count) {
  GaussianParams<float> g;
  g.means = Ptr<const float>(means);
  g.quats_wxyz = Ptr<const float>(quats_wxyz);
  g.log_scales = Ptr<const float>(log_scales);
  g.opacity_logits = Ptr<const float>(opacity_logits);
  g.colors = Ptr<const float>(colors);
  g.count = count;
  return g;
}

Camera<float> MakeCamera(uintptr_t cam_from_world, const std::array<float, 4>& fx_fy_cx_cy,
                         int width, int height) {
  return raster::MakeCamera(Ptr<const float>(cam_from_world), fx_fy_cx_cy[0], fx_fy_cx_cy[1],
                            fx_fy_cx_cy[2], fx_fy_cx_cy[3], width, height);
}

}  // namespace

void BindRaster(py::module_& m) {
  py::class_<ForwardState<float>>(m, "RasterStateF32",
                                  "What a CPU forward pass keeps for its backward pass.")
      .def_property_readonly("instances", &ForwardState<float>::Instances,
                             "Gaussian-tile pairs that were blended.");

  m.def(
      "raster_forward_cpu",
      [](uintptr_t means, uintptr_t quats_wxyz, uintptr_t log_scales, uintptr_t opacity_logits,
         uintptr_t colors, int64_t count, uintptr_t cam_from_world,
         std::array<float, 4> fx_fy_cx_cy, int width, int height, std::array<float, 3> background,
         uintptr_t out_color, uintptr_t out_depth, uintptr_t out_depth_sq, uintptr_t out_alpha,
         int num_threads) {
        raster::Images<float> out{Ptr<float>(out_color), Ptr<float>(out_depth),
                                  Ptr<float>(out_depth_sq), Ptr<float>(out_alpha)};
        raster::Options options;
        options.num_threads = num_threads;
        return raster::ForwardCpu(
            Gaussians(means, quats_wxyz, log_scales, opacity_logits, colors, count),
            MakeCamera(cam_from_world, fx_fy_cx_cy, width, height), background.data(), out,
            options);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_backward_cpu",
      [](const ForwardState<float>& state, uintptr_t means, uintptr_t quats_wxyz,
         uintptr_t log_scales, uintptr_t opacity_logits, uintptr_t colors, int64_t count,
         std::array<float, 3> background, uintptr_t grad_color, uintptr_t grad_depth,
         uintptr_t grad_depth_sq, uintptr_t grad_alpha, uintptr_t out_means,
         uintptr_t out_quats_wxyz, uintptr_t out_log_scales, uintptr_t out_opacity_logits,
         uintptr_t out_colors, uintptr_t out_cam_from_world, uintptr_t out_background,
         int num_threads) {
        raster::ImageGrads<float> grad_images{
            Ptr<const float>(grad_color), Ptr<const float>(grad_depth),
            Ptr<const float>(grad_depth_sq), Ptr<const float>(grad_alpha)};
        raster::Grads<float> grads;
        grads.means = Ptr<float>(out_means);
        grads.quats_wxyz = Ptr<float>(out_quats_wxyz);
        grads.log_scales = Ptr<float>(out_log_scales);
        grads.opacity_logits = Ptr<float>(out_opacity_logits);
        grads.colors = Ptr<float>(out_colors);
        grads.cam_from_world = Ptr<float>(out_cam_from_world);
        grads.background = Ptr<float>(out_background);
        raster::Options options;
        options.num_threads = num_threads;
        raster::BackwardCpu(state,
                            Gaussians(means, quats_wxyz, log_scales, opacity_logits, colors, count),
                            background.data(), grad_images, grads, options);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_stats_cpu",
      [](uintptr_t means, uintptr_t quats_wxyz, uintptr_t log_scales, uintptr_t opacity_logits,
         int64_t count, uintptr_t cam_from_world, std::array<float, 4> fx_fy_cx_cy, int width,
         int height, uintptr_t observed_depth, uintptr_t out_total_weight,
         uintptr_t out_dominated_pixels, uintptr_t out_depth_error_sum,
         uintptr_t out_dominated_valid, int num_threads) {
        raster::Stats<float> out{Ptr<float>(out_total_weight), Ptr<int32_t>(out_dominated_pixels),
                                 Ptr<float>(out_depth_error_sum),
                                 Ptr<int32_t>(out_dominated_valid)};
        raster::Options options;
        options.num_threads = num_threads;
        raster::StatsCpu(Gaussians(means, quats_wxyz, log_scales, opacity_logits, 0, count),
                         MakeCamera(cam_from_world, fx_fy_cx_cy, width, height),
                         Ptr<const float>(observed_depth), out, options);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
