// CUDA loss bindings (built only with the CUDA backend): the arguments of bind_loss.cc,
// checked the same way, then the workspace (torch's caching allocator) and the stream.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>

#include "bindings/bind.h"
#include "bindings/loss_args.h"

namespace py = pybind11;

namespace glc::bindings {

namespace {
constexpr auto kCuda = TensorChecker::Backend::kCuda;
}

void BindLossCuda(py::module_& m) {
  m.def("tracking_loss_workspace_bytes", &loss::cuda::TrackingLossWorkspaceBytes,
        "Device scratch bytes tracking_loss_cuda needs for this many pixels.");

  m.def(
      "tracking_loss_cuda",
      [](const LossInputArgs& inputs, const std::array<float, 3>& params, const MaybeTensor& loss,
         const MaybeTensor& median, const MaybeTensor& workspace, uintptr_t stream) {
        TensorChecker check(kCuda);
        const loss::TrackingLossInputs in = TrackingInputsFrom(check, inputs);
        float* loss_out = check.Required<float>(loss, "loss", {});
        float* median_out = check.Required<float>(median, "median", {});
        void* scratch = check.Workspace(workspace, "workspace",
                                        loss::cuda::TrackingLossWorkspaceBytes(in.pixels));
        loss::cuda::TrackingLossCuda(in, TrackingParams(params), loss_out, median_out, scratch,
                                     stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "tracking_loss_backward_cuda",
      [](const LossInputArgs& inputs, const std::array<float, 3>& params, const MaybeTensor& median,
         const MaybeTensor& grad_loss, const LossGradArgs& grads, uintptr_t stream) {
        TensorChecker check(kCuda);
        const loss::TrackingLossInputs in = TrackingInputsFrom(check, inputs);
        const float* m = check.Required<const float>(median, "median", {});
        const float* g = check.Required<const float>(grad_loss, "grad_loss", {});
        loss::cuda::TrackingLossBackwardCuda(in, TrackingParams(params), m, g,
                                             TrackingGradsFrom(check, grads, inputs), stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def("mapping_loss_workspace_bytes", &loss::cuda::MappingLossWorkspaceBytes,
        "Device scratch bytes mapping_loss_cuda needs for this many pixels.");

  m.def(
      "mapping_loss_cuda",
      [](const MappingInputArgs& inputs, const std::array<float, 3>& params,
         const MaybeTensor& loss, const MaybeTensor& depth_scale, const MaybeTensor& workspace,
         uintptr_t stream) {
        TensorChecker check(kCuda);
        const loss::MappingLossInputs in = MappingInputsFrom(check, inputs);
        float* loss_out = check.Required<float>(loss, "loss", {});
        float* scale_out = check.Required<float>(depth_scale, "depth_scale", {});
        void* scratch = check.Workspace(workspace, "workspace",
                                        loss::cuda::MappingLossWorkspaceBytes(in.pixels));
        loss::cuda::MappingLossCuda(in, MappingParams(params), loss_out, scale_out, scratch,
                                    stream);
      },
      py::call_guard<py::gil_scoped_release>());

  m.def(
      "mapping_loss_backward_cuda",
      [](const MappingInputArgs& inputs, const std::array<float, 3>& params,
         const MaybeTensor& depth_scale, const MaybeTensor& grad_loss, const LossGradArgs& grads,
         uintptr_t stream) {
        TensorChecker check(kCuda);
        const loss::MappingLossInputs in = MappingInputsFrom(check, inputs);
        const float* s = check.Required<const float>(depth_scale, "depth_scale", {});
        const float* g = check.Required<const float>(grad_loss, "grad_loss", {});
        loss::cuda::MappingLossBackwardCuda(in, MappingParams(params), s, g,
                                            MappingGradsFrom(check, grads, inputs), stream);
      },
      py::call_guard<py::gil_scoped_release>());
}

}  // namespace glc::bindings
