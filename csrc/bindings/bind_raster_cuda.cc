// CUDA raster bindings (built only with the CUDA backend). As in bind_raster.cc, tensors cross
// as device pointers checked by glc_slam/render_cuda.py. `allocate(nbytes) -> int` is a Python
// callable that returns torch-owned device memory (the caching allocator) and keeps it alive.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>

#include "bindings/bind.h"
#include "raster/cuda/raster_cuda.h"

namespace py = pybind11;

namespace glc::bindings {
namespace {

using raster::cuda::ForwardStateCuda;

template <typename P>
P* Ptr(uintptr_t address) {
  return reinterpret_cast<P*>(address);
}

// The returned allocator refers to `allocate` (owned by pybind11's argument loader, so that
// it is released with the GIL held) and takes the GIL for each call.
raster::cuda::DeviceAllocator WrapAllocator(const py::function& allocate) {
  return [&allocate](size_t bytes) {
    py::gil_scoped_acquire gil;
    return reinterpret_cast<void*>(allocate(bytes).cast<uintptr_t>());
  };
}

raster::GaussianParams<float> Gaussians(const std::array<uintptr_t, 5>& ptrs, int64_t count) {
  raster::GaussianParams<float> g;
  g.means = Ptr<const float>(ptrs[0]);
  g.quats_wxyz = Ptr<const float>(ptrs[1]);
  g.log_scales = Ptr<const float>(ptrs[2]);
  g.opacity_logits = Ptr<const float>(ptrs[3]);
  g.colors = Ptr<const float>(ptrs[4]);
  g.count = count;
  return g;
}

raster::Camera<float> Intrinsics(const std::array<float, 4>& fx_fy_cx_cy, int width, int height) {
  const float identity[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  return raster::MakeCamera(identity, fx_fy_cx_cy[0], fx_fy_cx_cy[1], fx_fy_cx_cy[2],
                            fx_fy_cx_cy[3], width, height);
}

}  // namespace

void BindRasterCuda(py::module_& m) {
  py::class_<ForwardStateCuda>(m, "RasterStateCuda",
                               "Device pointers a CUDA forward pass keeps for its backward pass.")
      .def_readonly("instances", &ForwardStateCuda::instances);

  m.def(
      "raster_forward_cuda",
      [](std::array<uintptr_t, 5> gaussians, int64_t count, uintptr_t cam_from_world,
         std::array<float, 4> fx_fy_cx_cy, int width, int height, uintptr_t background,
         std::array<uintptr_t, 4> images, const py::function& allocate, uintptr_t stream) {
        const raster::Camera<float> camera = Intrinsics(fx_fy_cx_cy, width, height);
        raster::ValidateCamera(camera);
        raster::Images<float> out{Ptr<float>(images[0]), Ptr<float>(images[1]),
                                  Ptr<float>(images[2]), Ptr<float>(images[3])};
        return raster::cuda::ForwardCuda(
            Gaussians(gaussians, count), camera, Ptr<const float>(cam_from_world),
            Ptr<const float>(background), out, WrapAllocator(allocate), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_backward_cuda",
      [](const ForwardStateCuda& state, std::array<uintptr_t, 5> gaussians, uintptr_t background,
         std::array<uintptr_t, 4> grad_images, std::array<uintptr_t, 7> grads_out,
         const py::function& allocate, uintptr_t stream) {
        raster::ImageGrads<float> upstream{
            Ptr<const float>(grad_images[0]), Ptr<const float>(grad_images[1]),
            Ptr<const float>(grad_images[2]), Ptr<const float>(grad_images[3])};
        raster::Grads<float> grads{Ptr<float>(grads_out[0]), Ptr<float>(grads_out[1]),
                                   Ptr<float>(grads_out[2]), Ptr<float>(grads_out[3]),
                                   Ptr<float>(grads_out[4]), Ptr<float>(grads_out[5]),
                                   Ptr<float>(grads_out[6])};
        raster::cuda::BackwardCuda(state, Gaussians(gaussians, state.count),
                                   Ptr<const float>(background), upstream, grads,
                                   WrapAllocator(allocate), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "raster_stats_cuda",
      [](std::array<uintptr_t, 5> gaussians, int64_t count, uintptr_t cam_from_world,
         std::array<float, 4> fx_fy_cx_cy, int width, int height, uintptr_t observed_depth,
         std::array<uintptr_t, 4> stats_out, const py::function& allocate, uintptr_t stream) {
        const raster::Camera<float> camera = Intrinsics(fx_fy_cx_cy, width, height);
        raster::ValidateCamera(camera);
        raster::Stats<float> out{Ptr<float>(stats_out[0]), Ptr<int32_t>(stats_out[1]),
                                 Ptr<float>(stats_out[2]), Ptr<int32_t>(stats_out[3])};
        raster::cuda::StatsCuda(Gaussians(gaussians, count), camera,
                                Ptr<const float>(cam_from_world), Ptr<const float>(observed_depth),
                                out, WrapAllocator(allocate), stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
