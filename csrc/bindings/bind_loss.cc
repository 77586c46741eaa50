// Loss bindings. As for the rasterizer, tensors cross as raw data pointers that the Python
// wrapper (glc_slam/losses.py) has checked for shape, dtype, device and contiguity; the GIL
// is released while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>
#include <tuple>

#include "bindings/bind.h"
#include "loss/tracking_loss.h"

namespace py = pybind11;

namespace glc::bindings {

loss::TrackingLossInputs TrackingInputs(const std::array<uintptr_t, 5>& ptrs, int64_t pixels) {
  loss::TrackingLossInputs in;
  in.rendered_color = reinterpret_cast<const float*>(ptrs[0]);
  in.rendered_depth = reinterpret_cast<const float*>(ptrs[1]);
  in.rendered_alpha = reinterpret_cast<const float*>(ptrs[2]);
  in.observed_color = reinterpret_cast<const float*>(ptrs[3]);
  in.observed_depth = reinterpret_cast<const float*>(ptrs[4]);
  in.pixels = pixels;
  return in;
}

loss::TrackingLossParams TrackingParams(const std::array<float, 3>& params) {
  loss::TrackingLossParams p;
  p.color_weight = params[0];
  p.alpha_threshold = params[1];
  p.inlier_factor = params[2];
  return p;
}

void BindLoss(py::module_& m) {
  m.def(
      "tracking_loss_cpu",
      [](std::array<uintptr_t, 5> inputs, int64_t pixels, std::array<float, 3> params,
         int num_threads) {
        const loss::TrackingLossValue v = loss::TrackingLossCpu(
            TrackingInputs(inputs, pixels), TrackingParams(params), num_threads);
        return std::make_tuple(v.loss, v.median, v.masked);
      },
      "inputs: (rendered colour, depth, alpha, observed colour, depth) pointers; params: "
      "(color_weight, alpha_threshold, inlier_factor). Returns (loss, median, masked).",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "tracking_loss_backward_cpu",
      [](std::array<uintptr_t, 5> inputs, int64_t pixels, std::array<float, 3> params, float median,
         float grad_loss, std::array<uintptr_t, 2> grads, int num_threads) {
        loss::TrackingLossGrads g;
        g.rendered_color = reinterpret_cast<float*>(grads[0]);
        g.rendered_depth = reinterpret_cast<float*>(grads[1]);
        loss::TrackingLossBackwardCpu(TrackingInputs(inputs, pixels), TrackingParams(params),
                                      median, grad_loss, g, num_threads);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
