// CUDA loss bindings (built only with the CUDA backend): device pointers checked by
// glc_slam/losses.py; the workspace comes from torch's caching allocator.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>

#include "bindings/bind.h"
#include "loss/tracking_loss.h"

namespace py = pybind11;

namespace glc::bindings {

void BindLossCuda(py::module_& m) {
  m.def("tracking_loss_workspace_bytes", &loss::cuda::TrackingLossWorkspaceBytes,
        "Device scratch bytes tracking_loss_cuda needs for this many pixels.");

  m.def(
      "tracking_loss_cuda",
      [](std::array<uintptr_t, 5> inputs, int64_t pixels, std::array<float, 3> params,
         uintptr_t loss, uintptr_t median, uintptr_t workspace, uintptr_t stream) {
        loss::cuda::TrackingLossCuda(
            TrackingInputs(inputs, pixels), TrackingParams(params), reinterpret_cast<float*>(loss),
            reinterpret_cast<float*>(median), reinterpret_cast<void*>(workspace), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "tracking_loss_backward_cuda",
      [](std::array<uintptr_t, 5> inputs, int64_t pixels, std::array<float, 3> params,
         uintptr_t median, uintptr_t grad_loss, std::array<uintptr_t, 2> grads, uintptr_t stream) {
        loss::TrackingLossGrads g;
        g.rendered_color = reinterpret_cast<float*>(grads[0]);
        g.rendered_depth = reinterpret_cast<float*>(grads[1]);
        loss::cuda::TrackingLossBackwardCuda(TrackingInputs(inputs, pixels), TrackingParams(params),
                                             reinterpret_cast<const float*>(median),
                                             reinterpret_cast<const float*>(grad_loss), g, stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
