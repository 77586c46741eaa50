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

  m.def(
      "mapping_loss_cpu",
      [](const MappingInputArgs& inputs, const std::array<float, 3>& params,
         const MaybeTensor& loss, const MaybeTensor& depth_scale, int num_threads) {
        TensorChecker check(kCpu);
        const loss::MappingLossInputs in = MappingInputsFrom(check, inputs);
        float* loss_out = check.Required<float>(loss, "loss", {});
        float* scale_out = check.Required<float>(depth_scale, "depth_scale", {});
        *loss_out = loss::MappingLossCpu(in, MappingParams(params), scale_out, num_threads);
      },
      "inputs: (rendered colour, depth, depth_sq, alpha, observed colour, depth); params: "
      "(color_l1_weight, depth_weight, uncertainty_floor); writes the loss and the backward's "
      "depth scale (0-d tensors).",
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "mapping_loss_backward_cpu",
      [](const MappingInputArgs& inputs, const std::array<float, 3>& params,
         const MaybeTensor& depth_scale, const MaybeTensor& grad_loss, const LossGradArgs& grads,
         int num_threads) {
        TensorChecker check(kCpu);
        const loss::MappingLossInputs in = MappingInputsFrom(check, inputs);
        const float s = *check.Required<const float>(depth_scale, "depth_scale", {});
        const float g = *check.Required<const float>(grad_loss, "grad_loss", {});
        loss::MappingLossBackwardCpu(in, MappingParams(params), s, g,
                                     MappingGradsFrom(check, grads, inputs), num_threads);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
