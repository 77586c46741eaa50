// Raster bindings (CPU backend). Tensors cross as TensorArgs checked by one TensorChecker
// (tensor_arg.h); the argument groups are those of raster_args.h, the same for the CUDA
// backend (bind_raster_cuda.cc), which differs only in its last arguments (allocator and
// stream instead of a thread count). The GIL is released while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bind.h"
#include "bindings/raster_args.h"
#include "raster/raster.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {

using raster::ForwardState;
constexpr auto kCpu = TensorChecker::Backend::kCpu;

raster::Options Threads(int num_threads) {
  raster::Options options;
  options.num_threads = num_threads;
  return options;
}

}  // namespace

void BindRaster(py::module_& m) {
  py::class_<ForwardState<float>>(m, "RasterStateF32",
                                  "What a CPU forward pass keeps for its backward pass.")
      .def_property_readonly("instances", &ForwardState<float>::Instances,
                             "Gaussian-tile pairs that were blended.");

  m.def(
      "raster_forward_cpu",
      [](const GaussianArgs& gaussians, const MaybeTensor& cam_from_world,
         const Intrinsics& fx_fy_cx_cy, int width, int height, const MaybeTensor& background,
         const ImageArgs& images, int num_threads) {
        TensorChecker check(kCpu);
        const auto g = GaussiansFrom(check, gaussians, true);
        const float* pose = check.Required<const float>(cam_from_world, "cam_from_world", {4, 4});
        const float* bg = check.Required<const float>(background, "background", {3});
        return raster::ForwardCpu(g, CameraFrom(fx_fy_cx_cy, width, height, pose), bg,
                                  ImagesFrom(check, images, width, height), Threads(num_threads));
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_backward_cpu",
      [](const ForwardState<float>& state, const GaussianArgs& gaussians,
         const MaybeTensor& background, const ImageArgs& grad_images, const GradArgs& grads,
         int num_threads) {
        TensorChecker check(kCpu);
        const auto g = GaussiansFrom(check, gaussians, true);
        const float* bg = check.Required<const float>(background, "background", {3});
        const int width = state.camera.width, height = state.camera.height;
        raster::BackwardCpu(state, g, bg, ImageGradsFrom(check, grad_images, width, height),
                            GradsFrom(check, grads, g.count), Threads(num_threads));
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_stats_cpu",
      [](const GaussianArgs& gaussians, const MaybeTensor& cam_from_world,
         const Intrinsics& fx_fy_cx_cy, int width, int height, const MaybeTensor& observed_depth,
         const StatsArgs& stats, int num_threads) {
        TensorChecker check(kCpu);
        const auto g = GaussiansFrom(check, gaussians, false);
        const float* pose = check.Required<const float>(cam_from_world, "cam_from_world", {4, 4});
        const float* depth =
            check.Optional<const float>(observed_depth, "observed_depth", {height, width});
        raster::StatsCpu(g, CameraFrom(fx_fy_cx_cy, width, height, pose), depth,
                         StatsFrom(check, stats, g.count), Threads(num_threads));
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
