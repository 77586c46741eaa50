// Loss bindings (CPU backend), with the argument groups of loss_args.h, the same for the
// CUDA backend (bind_loss_cuda.cc) but for the last arguments (a thread count here; the
// workspace and stream there). The GIL is released while the core runs.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>

#include "bindings/bind.h"
#include "bindings/loss_args.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {
constexpr auto kCpu = TensorChecker::Backend::kCpu;
}

void BindLoss(py::module_& m) {
  m.def(
      "tracking_loss_cpu",
      [](const LossInputArgs& inputs, const std::array<float, 3>& params, const MaybeTensor& loss,
         const MaybeTensor& median, int num_threads) {
        TensorChecker check(kCpu);
        const loss::TrackingLossInputs in = TrackingInputsFrom(check, inputs);
        float* loss_out = check.Required<float>(loss, "loss", {});
        float* median_out = check.Required<float>(median, "median", {});
        const loss::TrackingLossValue v =
            loss::TrackingLossCpu(in, TrackingParams(params), num_threads);
        *loss_out = v.loss;
        *median_out = v.median;
      },
      "inputs: (rendered colour, depth, alpha, observed colour, depth); params: (color_weight, "
      "alpha_threshold, inlier_factor); writes the loss and the median (0-d tensors).",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "tracking_loss_backward_cpu",
      [](const LossInputArgs& inputs, const std::array<float, 3>& params, const MaybeTensor& median,
         const MaybeTensor& grad_loss, const LossGradArgs& grads, int num_threads) {
        TensorChecker check(kCpu);
        const loss::TrackingLossInputs in = TrackingInputsFrom(check, inputs);
        const float m = *check.Required<const float>(median, "median", {});
        const float g = *check.Required<const float>(grad_loss, "grad_loss", {});
        loss::TrackingLossBackwardCpu(in, TrackingParams(params), m, g,
                                      TrackingGradsFrom(check, grads, inputs), num_threads);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
