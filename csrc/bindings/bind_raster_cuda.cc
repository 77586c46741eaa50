// CUDA raster bindings (built only with the CUDA backend): the arguments of bind_raster.cc,
// checked the same way, then (forward only) the instance bound — capacity, 0 for none, and
// its overflow flag, int32 (1,) — then `allocate(nbytes) -> int`, a Python callable that
// returns torch-owned device memory (the caching allocator) and keeps it alive, and the stream.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>

#include "bindings/bind.h"
#include "bindings/raster_args.h"
#include "raster/cuda/raster_cuda.h"

namespace py = pybind11;

namespace glc::bindings {
namespace {

using raster::cuda::ForwardStateCuda;
constexpr auto kCuda = TensorChecker::Backend::kCuda;

// The returned allocator refers to `allocate` (owned by pybind11's argument loader, so that
// it is released with the GIL held) and takes the GIL for each call.
raster::cuda::DeviceAllocator WrapAllocator(const py::function& allocate) {
  return [&allocate](size_t bytes) {
    py::gil_scoped_acquire gil;
    return reinterpret_cast<void*>(allocate(bytes).cast<uintptr_t>());
  };
}

}  // namespace

void BindRasterCuda(py::module_& m) {
  py::class_<ForwardStateCuda>(m, "RasterStateCuda",
                               "Device pointers a CUDA forward pass keeps for its backward pass.")
      .def_readonly("instances", &ForwardStateCuda::instances);

  m.def(
      "raster_forward_cuda",
      [](const GaussianArgs& gaussians, const MaybeTensor& cam_from_world,
         const Intrinsics& fx_fy_cx_cy, int width, int height, const MaybeTensor& background,
         const ImageArgs& images, int64_t instance_capacity, const MaybeTensor& overflow,
         const py::function& allocate, uintptr_t stream) {
        TensorChecker check(kCuda);
        const auto g = GaussiansFrom(check, gaussians, true);
        const float* pose = check.Required<const float>(cam_from_world, "cam_from_world", {4, 4});
        const float* bg = check.Required<const float>(background, "background", {3});
        const raster::cuda::InstanceBound bound{instance_capacity,
                                                check.Optional<int32_t>(overflow, "overflow", {1})};
        return raster::cuda::ForwardCuda(g, CameraFrom(fx_fy_cx_cy, width, height, nullptr), pose,
                                         bg, ImagesFrom(check, images, width, height), bound,
                                         WrapAllocator(allocate), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_backward_cuda",
      [](const ForwardStateCuda& state, const GaussianArgs& gaussians,
         const MaybeTensor& background, const ImageArgs& grad_images, const GradArgs& grads,
         const py::function& allocate, uintptr_t stream) {
        TensorChecker check(kCuda);
        const auto g = GaussiansFrom(check, gaussians, true);
        const float* bg = check.Required<const float>(background, "background", {3});
        const int width = state.camera.width, height = state.camera.height;
        raster::cuda::BackwardCuda(state, g, bg, ImageGradsFrom(check, grad_images, width, height),
                                   GradsFrom(check, grads, g.count), WrapAllocator(allocate),
                                   stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_stats_cuda",
      [](const GaussianArgs& gaussians, const MaybeTensor& cam_from_world,
         const Intrinsics& fx_fy_cx_cy, int width, int height, const MaybeTensor& observed_depth,
         const StatsArgs& stats, const py::function& allocate, uintptr_t stream) {
        TensorChecker check(kCuda);
        const auto g = GaussiansFrom(check, gaussians, false);
        const float* pose = check.Required<const float>(cam_from_world, "cam_from_world", {4, 4});
        const float* depth =
            check.Optional<const float>(observed_depth, "observed_depth", {height, width});
        raster::cuda::StatsCuda(g, CameraFrom(fx_fy_cx_cy, width, height, nullptr), pose, depth,
                                StatsFrom(check, stats, g.count), WrapAllocator(allocate), stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
